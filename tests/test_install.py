"""Packaging: an sdist and a wheel build offline, the wheel installs into a fresh venv and
its ``hmpc`` runs outside the source tree from the wheel's files; LICENSE and CITATION.cff.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tarfile
import tomllib
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

import hmpc

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "hmpc"


def _data_files() -> set[str]:
    """Every file of src/hmpc that is not Python source: what package-data must carry."""
    return {
        p.relative_to(PACKAGE.parent).as_posix()
        for p in PACKAGE.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".py", ".pyc")
    }


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, f"{cmd}: {done.stdout}\n{done.stderr}"
    return done.stdout


def test_citation_cff_parses_and_matches_the_version() -> None:
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert cff["cff-version"] == "1.2.0"
    assert cff["version"] == hmpc.__version__ == project["version"]
    assert cff["license"] == project["license"] == "MIT"
    assert str(cff["date-released"]) == "2026-12-16"
    assert cff["authors"] == [{"name": "hmpc developers"}]
    (thesis,) = cff["references"]
    assert thesis["type"] == "thesis"
    assert thesis["authors"][0]["family-names"] == "Sarunic"
    assert thesis["title"].startswith("Hierarchical Model Predictive Control of an Unmanned")


def test_license_is_mit_and_named_by_pyproject() -> None:
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License")
    assert "Copyright (c) 2026 hmpc developers" in text
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["license-files"] == ["LICENSE"]
    assert "pandas" not in " ".join(project["dependencies"])
    assert project["optional-dependencies"]["pandas"] == ["pandas>=2"]


@pytest.mark.slow
def test_wheel_builds_installs_and_runs(tmp_path: Path) -> None:
    # SPDX `license = "MIT"` and `license-files` need setuptools>=77 (the test extra has it).
    major = int(metadata.version("setuptools").split(".")[0])
    assert major >= 77, "needs setuptools>=77 in the venv: pip install -e '.[test]'"

    # A clean copy of what a clone has, so no build/ or egg-info of the checkout leaks in.
    src = tmp_path / "clone"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(ROOT / "src", src / "src",
                    ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    dist = tmp_path / "dist"
    dist.mkdir()

    # sdist through the PEP 517 hook, then pip builds the wheel from that sdist, offline.
    sdist_name = _run([sys.executable, "-W", "error::UserWarning", "-c",
                       "import sys; from setuptools import build_meta as b; "
                       "print(b.build_sdist(sys.argv[1]))", str(dist)], cwd=src).split()[-1]
    sdist = dist / sdist_name
    with tarfile.open(sdist) as tar:
        members = {m.split("/", 1)[1] for m in tar.getnames() if "/" in m}
    assert {"LICENSE", "pyproject.toml", "src/hmpc/__init__.py"} <= members
    assert {f"src/{f}" for f in _data_files()} <= members
    _run([sys.executable, "-m", "pip", "wheel", str(sdist), "--no-deps", "--no-build-isolation",
          "--no-index", "-w", str(dist), "-q"], cwd=tmp_path)
    (wheel,) = dist.glob("hmpc-*.whl")
    assert wheel.name == f"hmpc-{hmpc.__version__}-py3-none-any.whl"
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        info = f"hmpc-{hmpc.__version__}.dist-info"
        meta = zf.read(f"{info}/METADATA").decode()
    assert _data_files() <= names  # scenarios, campaigns, py.typed, ...
    assert "hmpc/scenarios/thesis-4.6.1.toml" in names
    assert "hmpc/campaigns/thesis-4.6.1.toml" in names
    assert f"{info}/licenses/LICENSE" in names
    assert "License-Expression: MIT" in meta
    assert "Provides-Extra: pandas" in meta
    assert not any(n.startswith(("tests/", "src/")) for n in names)

    # A fresh venv; the wheel goes in with no dependencies and no index, and the test venv's
    # site-packages is added after the venv's own (a .pth), for numpy and the rest.
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=tmp_path)
    py = venv / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
          "--no-index", "-q", str(wheel)], cwd=tmp_path)
    site = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                     cwd=tmp_path).strip())
    deps = [p for p in sys.path if Path(p).name in ("site-packages", "dist-packages")]
    (site / "_test_deps.pth").write_text("".join(f"{p}\n" for p in deps))

    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = _run([str(py), "-c", "import hmpc, importlib.resources as r; print(hmpc.__file__); "
                  "print(r.files('hmpc') / 'scenarios')"], cwd=work, env=env).split()
    assert all(Path(w).is_relative_to(site) for w in where), where

    hmpc_bin = str(venv / "bin" / "hmpc")
    listed = _run([hmpc_bin, "scenarios"], cwd=work, env=env)
    names_listed = {line.split()[0] for line in listed.splitlines()}
    scenarios = {p.stem for p in (PACKAGE / "scenarios").glob("*.toml")}
    assert names_listed == scenarios
    assert _run([hmpc_bin, "--version"], cwd=work, env=env).split()[-1] == hmpc.__version__

    _run([hmpc_bin, "run", "thesis-4.6.1", "--duration", "60", "--no-plots", "--out", "X",
          "--quiet"], cwd=work, env=env)
    summary = json.loads((work / "X" / "summary.json").read_text())
    assert summary["sim_time_s"] == pytest.approx(60.0)
    assert summary["hmpc_version"] == hmpc.__version__
    assert summary["git_commit"] is None  # an installed package is no checkout
    assert {"uavs.parquet", "tracks.parquet", "scenario.json"} <= {
        p.name for p in (work / "X").iterdir()}
    campaigns = _run([str(py), "-c", "from hmpc.analysis.campaign import builtin_campaigns as b; "
                      "print(*b())"], cwd=work, env=env).split()
    assert set(campaigns) == {p.stem for p in (PACKAGE / "campaigns").glob("*.toml")}
