"""``[numerics]``: one backend switch (issue 29), its parts, older files, and what a
reference run does not import."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hmpc.config.load import load_scenario
from hmpc.config.numerics import BACKENDS, PARTS, BackendParts, Numerics, backend_label
from hmpc.config.scenario import parse_scenario
from hmpc.core.schema import ScenarioError

SRC = str(Path(__file__).resolve().parents[1] / "src")


def test_the_default_is_the_compiled_backend() -> None:
    scn = load_scenario("thesis-5.5")
    assert scn.numerics.backend == "compiled"
    assert scn.numerics.parts == BackendParts("numba", "incremental", True, "closed-form")
    assert BACKENDS["reference"] == BackendParts("numpy", "all", False, "advance")
    # a dump names the backend and leaves out the parts it did not set
    assert scn.model_dump(mode="json")["numerics"] == {"backend": "compiled",
                                                       "planner_warm_start": False}


def test_a_part_overrides_its_backend() -> None:
    scn = load_scenario("thesis-5.5").with_overrides(**{"numerics.kernels": "numpy"})
    assert scn.numerics.parts == BackendParts("numpy", "incremental", True, "closed-form")
    assert backend_label(scn.numerics) == "compiled+kernels=numpy"
    ref = scn.with_overrides(**{"numerics.backend": "reference"})
    # the part set stays set; the others follow the new backend
    assert ref.numerics.parts == BACKENDS["reference"]
    assert backend_label(ref.numerics) == "reference"
    on = ref.with_overrides(**{"numerics.lookahead_table": True})
    assert backend_label(on.numerics) == "reference+lookahead_table=true"


@pytest.mark.parametrize(("older", "parts"), [
    # before the backend existed, every part left out was the reference's
    ({"crossings": "all", "lookahead_table": False, "planner_warm_start": False},
     BACKENDS["reference"]),
    ({"kernels": "numba"}, BackendParts("numba", "all", False, "advance")),
    ({"kernels": "numba", "crossings": "incremental", "lookahead_table": True,
      "uav_positions": "closed-form"}, BACKENDS["compiled"]),
    ({}, BACKENDS["compiled"]),  # no [numerics] table at all: the default
    ({"planner_warm_start": True}, BACKENDS["compiled"]),  # not a part of the backend
])
def test_older_files_keep_their_meaning(older: dict[str, object],
                                        parts: BackendParts) -> None:
    n = Numerics.model_validate(older)
    assert n.parts == parts
    assert Numerics.model_validate(n.model_dump(mode="json")).parts == parts  # round trip


def test_backend_is_validated_naming_the_field() -> None:
    scn = load_scenario("thesis-4.6.1")
    with pytest.raises(ScenarioError, match=r"numerics\.backend"):
        scn.with_overrides(**{"numerics.backend": "gpu"})
    data = scn.model_dump(mode="json")
    data["numerics"] = {"backend": "reference", "kernel": "numba"}
    with pytest.raises(ScenarioError, match=r"numerics\.kernel"):
        parse_scenario(data, source="x")
    assert set(PARTS) < set(Numerics.model_fields)


def test_summary_names_the_backend() -> None:
    import hmpc
    from hmpc.app.cli import format_summary

    res = hmpc.simulate(load_scenario("thesis-fig4.1").with_overrides(duration_s=20.0))
    assert res.summary()["backend"] == "compiled"
    assert "backend=compiled" in format_summary(res.summary()).splitlines()[0]
    ref = hmpc.simulate(load_scenario("thesis-fig4.1").with_overrides(
        duration_s=20.0, **{"numerics.backend": "reference"}))
    assert ref.summary()["backend"] == "reference"


@pytest.mark.slow
@pytest.mark.parametrize(("name", "overrides", "modules"), [
    ("thesis-4.4.4", {"planner.name": "rollout", "duration_s": 5.0}, ("numba",)),
    ("thesis-4.6.1", {"duration_s": 5.0}, ("numba",)),
    ("thesis-5.5", {"duration_s": 9.0}, ("numba", "hmpc.kernels.numba.sequential")),
])
def test_a_reference_run_never_imports_numba(name: str, overrides: dict[str, object],
                                             modules: tuple[str, ...]) -> None:
    code = ("import sys, hmpc\n"
            f"scn = hmpc.load_scenario({name!r}).with_overrides(**{overrides!r}, "
            "**{'numerics.backend': 'reference'})\n"
            "hmpc.simulate(scn)\n"
            f"print([m for m in {modules!r} if m in sys.modules])\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env={"PYTHONPATH": SRC, "PATH": "/usr/bin:/bin"})
    assert done.stdout.strip() == "[]"
