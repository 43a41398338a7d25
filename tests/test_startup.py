"""Start-up (issue 29): each command imports only what it needs.  ``hmpc --help`` needs no
numpy or pydantic, ``hmpc plan`` no tracker, and a run without figures neither pandas nor
matplotlib.  Checked in a fresh interpreter, on ``sys.modules`` after the command."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _modules_after(argv: list[str], cwd: Path) -> list[str]:
    code = ("import sys, io, contextlib\n"
            "from hmpc.app.cli import main\n"
            "out = io.StringIO()\n"
            "try:\n"
            "    with contextlib.redirect_stdout(out):\n"
            f"        rc = main({argv!r})\n"
            "except SystemExit as e:\n"
            "    rc = e.code\n"
            "assert rc in (0, None), (rc, out.getvalue())\n"
            "import json\n"
            "print(json.dumps(sorted(sys.modules)))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, cwd=cwd, timeout=300,
                          env={"PYTHONPATH": SRC, "PATH": "/usr/bin:/bin",
                               "MPLBACKEND": "template"})
    return list(json.loads(done.stdout.splitlines()[-1]))


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["--version"]])
def test_help_imports_no_numpy(argv: list[str], tmp_path: Path) -> None:
    mods = _modules_after(argv, tmp_path)
    heavy = [m for m in ("numpy", "pydantic", "numba", "scipy", "pyarrow") if m in mods]
    assert heavy == []


@pytest.mark.slow
def test_plan_imports_no_tracker(tmp_path: Path) -> None:
    mods = _modules_after(["plan", "thesis-4.4.4", "--no-plot", "--json"], tmp_path)
    # hmpc.tracking.config is the [tracker] table's schema (the scenario validates it), not
    # a tracker
    trackers = [m for m in mods if m.startswith(("hmpc.tracking.", "hmpc.sim", "pandas"))
                and m != "hmpc.tracking.config"]
    assert trackers == []
    assert "hmpc.planning.planner" in mods  # it did plan


@pytest.mark.slow
def test_run_without_plots_imports_no_pandas_or_matplotlib(tmp_path: Path) -> None:
    mods = _modules_after(["run", "thesis-fig4.1", "--duration", "30", "--no-plots",
                           "--quiet", "--out", str(tmp_path / "o")], tmp_path)
    assert [m for m in mods if m.split(".")[0] in ("pandas", "matplotlib")] == []
    assert "hmpc.kernels.numba.one_step" in mods  # the compiled backend ran
