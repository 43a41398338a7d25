"""The compiled rollout step (:mod:`hmpc.kernels.numba.rollout_step`) against the numpy
step it replaces (:func:`hmpc.planning.rollout_step._q_factors`), both with the compiled
circle walk (``numerics.kernels = "numba"``).

Oracle.  The kernel takes numpy's ``arctan2``, ``cos`` and ``sin`` of the headings and
otherwise makes the numpy step's operations in the same order (``hypot`` is the C
library's in both, no fused multiply-adds), and it calls the same compiled walk on the
same option ends; so the rolled-out paths, their lengths, the evaluation counts and the
fallbacks must be equal bit for bit, ties (mirror-symmetric fields) included.  Against the
all-numpy planner (``kernels = "numpy"``) the lengths differ only by the walk's rounding
(``tests/test_kernels_numba.py``: 1e-12 relative).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

import hmpc.planning.rollout_step as rollout_step
from hmpc.core.geometry import Zones
from hmpc.kernels.numba.rollout_step import CompiledQ  # noqa: E402
from hmpc.planning.params import PathParams
from hmpc.planning.planner import build_planner
from hmpc.planning.rollout import RolloutResult, rollout_all_branches, rollout_paths
from reference.backend import load_reference

REL_TOL = 1e-12


def _numpy_step(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make every rollout context of the test take the numpy ``_q_factors``."""
    of = rollout_step.RolloutContext.of.__func__  # type: ignore[attr-defined]

    def numpy_of(cls: Any, *args: Any, **kw: Any) -> rollout_step.RolloutContext:
        return replace(of(cls, *args, **kw), compiled=None)

    monkeypatch.setattr(rollout_step.RolloutContext, "of", classmethod(numpy_of))


def _both(monkeypatch: pytest.MonkeyPatch, call: Callable[..., Any], *args: Any
          ) -> tuple[Any, Any]:
    """``call(*args)`` with the compiled step, then with the numpy step."""
    new = call(*args)
    with monkeypatch.context() as m:
        _numpy_step(m)
        ref = call(*args)
    return new, ref


def _same(new: list[RolloutResult], ref: list[RolloutResult]) -> int:
    """Assert equal results bit for bit; the number of evaluations made."""
    assert len(new) == len(ref)
    for a, b in zip(new, ref, strict=True):
        assert (a.path is None) == (b.path is None)
        if a.path is not None and b.path is not None:
            assert a.path.shape == b.path.shape and np.array_equal(a.path, b.path)
        assert a.length == b.length or (np.isinf(a.length) and np.isinf(b.length))
        assert a.base_length == b.base_length or np.isinf(a.base_length)
        assert (a.fallback, a.evaluations) == (b.fallback, b.evaluations)
    return sum(r.evaluations for r in ref)


def _field(rng: np.random.Generator, n_circles: int, n_pairs: int
           ) -> tuple[np.ndarray, np.ndarray, Zones]:
    c = np.column_stack([rng.uniform(0, 3e4, n_circles), rng.uniform(5e3, 25e3, n_circles),
                         rng.uniform(1e3, 5e3, n_circles)])
    s = np.column_stack([rng.uniform(0, 3e4, n_pairs), rng.uniform(-5e3, 2e3, n_pairs)])
    t = np.column_stack([rng.uniform(0, 3e4, n_pairs), rng.uniform(28e3, 34e3, n_pairs)])
    return s, t, Zones(circles=c)


PARAMS = [
    PathParams(kernels="numba"),
    PathParams(kernels="numba", fortified=False, variable_last_step=True),
    PathParams(kernels="numba", prune=False, heading_step_deg=7.0, max_branches=6),
    PathParams(kernels="numba", margin=300.0, max_steps=40, rollout_max_steps=30),
]


@pytest.mark.parametrize("k", range(len(PARAMS)))
def test_random_fields_same_paths(monkeypatch: pytest.MonkeyPatch, k: int) -> None:
    rng = np.random.default_rng(40 + k)
    params = PARAMS[k]
    n_evals = n_paths = 0
    for _ in range(3):
        s, t, zones = _field(rng, int(rng.integers(3, 8)), 4)
        new, ref = _both(monkeypatch, rollout_paths, s, t, zones, params)
        n_evals += _same(new, ref)
        n_paths += sum(r.path is not None for r in ref)
    assert n_evals > 50 and n_paths >= 8  # options were evaluated: not vacuous


def test_all_branches_labels_same_paths(monkeypatch: pytest.MonkeyPatch) -> None:
    # labelled base policies (mixed with the unlabelled rollout in the same steps)
    rng = np.random.default_rng(7)
    params = PathParams(kernels="numba", max_branches=8)
    n_evals = 0
    for _ in range(2):
        s, t, zones = _field(rng, 6, 3)
        new, ref = _both(monkeypatch, rollout_all_branches, s, t, zones, params)
        n_evals += _same(new, ref)
    assert n_evals > 50


def test_mirror_field_ties_broken_alike(monkeypatch: pytest.MonkeyPatch) -> None:
    # a circle straight across the line to the target: the options at +k and -k headings
    # tie (mirror images); both steps must take the same (anticlockwise) one
    s, t = np.array([[0.0, 0.0]]), np.array([[0.0, 30000.0]])
    zones = Zones(circles=np.array([[0.0, 15000.0, 4000.0]]))
    for params in (PathParams(kernels="numba"), PathParams(kernels="numba", prune=False)):
        new, ref = _both(monkeypatch, rollout_paths, s, t, zones, params)
        _same(new, ref)
        assert new[0].path is not None and new[0].path[1, 0] < 0  # anticlockwise: west


@pytest.mark.parametrize("name", ["thesis-4.4.4", "thesis-5.5"])
def test_planner_step_same_plan(monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    scn = load_reference(name)
    # no wall-clock budget: a cold kernel cache must not cut either step short
    cfg = scn.planner.model_copy(update={"name": "rollout", "time_budget_s": None})
    uavs = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    zones = scn.zones()
    new, ref = _both(monkeypatch, lambda: build_planner(cfg, kernels="numba")(
        0.0, uavs, targets, zones))
    assert np.array_equal(new.lengths, ref.lengths)
    assert len(new.paths) == len(ref.paths)
    for a, b in zip(new.paths, ref.paths, strict=True):
        assert (a is None) == (b is None)
        if a is not None and b is not None:
            assert np.array_equal(a, b)
    plain = build_planner(cfg)(0.0, uavs, targets, zones)  # numpy throughout
    fin = np.isfinite(plain.lengths)
    assert np.array_equal(fin, np.isfinite(new.lengths)) and fin.any()
    assert np.all(np.abs(new.lengths[fin] - plain.lengths[fin])
                  <= REL_TOL * plain.lengths[fin])


def test_wiring() -> None:
    circles = Zones(circles=np.array([[0.0, 0.0, 1000.0]]))
    polygon = Zones(circles=circles.circles,
                    polygons=(np.array([[5e3, 5e3], [6e3, 5e3], [6e3, 6e3]]),))
    of = rollout_step.RolloutContext.of
    assert isinstance(of(circles, PathParams(kernels="numba")).compiled, CompiledQ)
    assert of(circles, PathParams()).compiled is None
    assert of(polygon, PathParams(kernels="numba")).compiled is None
    assert of(circles, PathParams(kernels="numba", step_test="endpoint")).compiled is None
