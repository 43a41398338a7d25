"""The lock (requirements/*.txt) is complete, exact, hashed, consistent with pyproject.toml,
and the two files agree; requirements/check_lock.py reads it as pip would.
"""

from __future__ import annotations

import importlib.util
import tomllib
from pathlib import Path

import pytest
from packaging.markers import Marker
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
RUN, DEV = ROOT / "requirements" / "run.txt", ROOT / "requirements" / "dev.txt"
_spec = importlib.util.spec_from_file_location("check_lock",
                                               ROOT / "requirements" / "check_lock.py")
assert _spec is not None and _spec.loader is not None
check_lock = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check_lock)


@pytest.mark.parametrize("path", [RUN, DEV], ids=["run", "dev"])
def test_every_entry_is_an_exact_pin_with_hashes(path: Path) -> None:
    entries = check_lock.entries(path)
    assert len(entries) > 20
    assert all(hashes for *_, hashes in entries)
    # one version per package wherever its markers hold together (a universal lock forks
    # by Python version only where it must)
    here = [(n, v) for n, v, mk, _ in entries if mk is None or Marker(mk).evaluate()]
    assert len({n for n, _ in here}) == len(here)


def test_run_lock_is_the_dev_lock_restricted() -> None:
    dev = {(n, mk): v for n, v, mk, _ in check_lock.entries(DEV)}
    run = {(n, mk): v for n, v, mk, _ in check_lock.entries(RUN)}
    assert {k: dev.get(k) for k in run} == run


def _pyproject_requirements(extras: list[str]) -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    for e in extras:
        reqs += project["optional-dependencies"][e]
    return [Requirement(r) for r in reqs]


@pytest.mark.parametrize(("path", "extras"), [(RUN, []),
                                              (DEV, ["test", "docs", "pandas"])],
                         ids=["run", "dev"])
def test_lock_satisfies_pyproject(path: Path, extras: list[str]) -> None:
    # a range changed in pyproject.toml without `make lock` shows here, by name
    locked = check_lock.locked(path)
    build = [Requirement("pip"), Requirement("setuptools>=77")]  # requirements/build.in
    for req in _pyproject_requirements(extras) + build:
        if req.marker is not None and not req.marker.evaluate():
            continue
        name = canonicalize_name(req.name)
        assert name in locked, f"{req} is not in {path.name}: run `make lock`"
        assert req.specifier.contains(locked[name], prereleases=True), (
            f"{path.name} pins {name}=={locked[name]}, outside {req}: run `make lock`")


def test_check_lock_reads_markers_and_reports_drift(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    lock = tmp_path / "lock.txt"
    lock.write_text("numpy==0.0.1 ; python_full_version < '3.0' \\\n    --hash=sha256:" + "0" * 64
                    + "\nnumpy==0.0.2 ; python_full_version >= '3.0' \\\n    --hash=sha256:"
                    + "1" * 64 + "\nnot-installed-pkg==1.0 \\\n    --hash=sha256:" + "2" * 64
                    + "\n    # via something\n")
    assert check_lock.locked(lock) == {"numpy": "0.0.2", "not-installed-pkg": "1.0"}
    assert check_lock.main([str(lock)]) == 1
    err = capsys.readouterr().err
    assert "numpy: locked 0.0.2" in err
    assert "not-installed-pkg: locked 1.0, installed nothing" in err
    assert check_lock.main([str(lock), "--report"]) == 0
    assert "0 of 2 locked packages at the locked version" in capsys.readouterr().out
