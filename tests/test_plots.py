"""Plot functions return Figures, draw into a given Axes, and never change the backend."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.figure import Figure

import hmpc.plots as hp
from hmpc.metrics import error_curves, pair_geometry
from hmpc.scenario import parse_scenario

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.fixture(scope="module")
def result() -> Any:
    from conftest import MINIMAL
    from hmpc.simulation import simulate

    return simulate(parse_scenario({**MINIMAL, "duration_s": 120.0}))


@pytest.mark.slow
def test_importing_and_plotting_leave_the_backend_alone(tmp_path: Path) -> None:
    code = textwrap.dedent(f"""
        import sys
        import matplotlib
        assert matplotlib.get_backend() == "template", matplotlib.get_backend()
        import hmpc, hmpc.plots, hmpc.planning.plots, hmpc.analysis.stability_plots
        import hmpc.analysis.report, hmpc.cli, hmpc.commands.stability, hmpc.commands.plan
        assert matplotlib.get_backend() == "template", matplotlib.get_backend()
        import numpy as np
        from hmpc.recorder import Recording
        t = np.arange(3.0)
        rec = Recording(
            uavs={{"t": t, "uav": np.ones(3, int), "x": t, "y": t,
                   "assigned_emitter": np.ones(3, int)}},
            emitters={{"t": t, "emitter": np.ones(3, int), "x": t, "y": 5 + t}},
            tracks={{}}, detections={{}})
        for fig in (hmpc.plots.trajectories(rec), hmpc.plots.terminal(rec),
                    hmpc.analysis.stability_plots.surface(t, t, np.outer(t, t), "s", "z")):
            fig.savefig({str(tmp_path)!r} + "/f.png")
        assert matplotlib.get_backend() == "template", matplotlib.get_backend()
        assert "matplotlib.pyplot" not in sys.modules
        print("ok")
    """)
    env = {**os.environ, "MPLBACKEND": "template", "PYTHONPATH": str(SRC)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
    assert (tmp_path / "f.png").stat().st_size > 1000


def test_functions_take_a_run_result(result: Any) -> None:
    scn = result.scenario
    title = hp.run_title(scn)
    fig = hp.trajectories(result)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert ax.get_title() == title == "minimal: hierarchical controller, idealized UAVs"
    assert len(ax.patches) == 1  # the scenario's one circular zone
    assert {t.get_text() for t in ax.get_legend().get_texts()} == {"UAV 1", "UAV 2"}

    fig = hp.errors(result)
    (ax,) = fig.axes
    assert ax.get_yscale() == "log" and ax.get_title() == title
    thresholds = [ln for ln in ax.lines if ln.get_label() == "localize threshold"]
    assert thresholds[0].get_ydata()[0] == scn.localize_threshold_m
    want = error_curves(result.recording)[1]
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), want.t)

    fig = hp.pair_geometry(result)
    ax_r, ax_a = fig.axes
    assert ax_r.get_ylabel() == "UAV-emitter range (km)" and ax_r.get_title() == title
    assert any(ln.get_label() == "R_min" for ln in ax_r.lines)

    fig = hp.terminal(result)
    (ax,) = fig.axes
    assert ax.get_title() == "minimal: last 10 minutes around emitter 1"
    assert any(ln.get_label() == "emitter 1" for ln in ax.lines)


def test_functions_take_plain_data(result: Any) -> None:
    rec = result.recording
    fig = hp.trajectories(rec)
    (ax,) = fig.axes
    assert len(ax.patches) == 0 and ax.get_title() == ""  # no scenario: no zones, no title
    assert len(hp.trajectories(rec, result.scenario.zones(), "T").axes[0].patches) == 1
    curves = error_curves(rec)
    ax = hp.errors(curves, 250.0, "E").axes[0]
    assert ax.get_title() == "E" and ax.lines[-1].get_ydata()[0] == 250.0
    assert len(hp.errors(rec).axes[0].lines) == len(curves)  # no threshold line
    geometry = {1: pair_geometry(rec, 1)}
    assert isinstance(hp.pair_geometry(geometry, 1000.0), Figure)
    assert isinstance(hp.pair_geometry(rec), Figure)
    assert isinstance(hp.terminal(rec, emitter_id=1, start=60.0), Figure)
    with pytest.raises(TypeError, match="trajectories: expected a Recording"):
        hp.trajectories(42)


def test_ax_draws_into_the_given_axes(result: Any) -> None:
    fig = Figure()
    left, right = fig.subplots(1, 2)
    assert hp.trajectories(result, ax=right) is fig
    assert len(left.lines) == 0 and len(right.lines) > 0
    assert hp.errors(result, ax=left) is fig
    assert left.get_yscale() == "log" and len(fig.axes) == 2
    sub = Figure().subfigures(1, 2)[1]  # a SubFigure's Axes: the root Figure comes back
    sax = sub.subplots()
    assert hp.terminal(result, ax=sax) is sub.figure
    fig2 = Figure()
    pair = fig2.subplots(2, 1)
    assert hp.pair_geometry(result, ax=pair) is fig2
    assert len(pair[0].lines) > 0 and len(pair[1].lines) > 0


def test_write_run_plots(tmp_path: Path, result: Any) -> None:
    written = hp.write_run_plots(tmp_path / "plots", result.scenario, result.recording)
    names = ["trajectories.png", "errors.png", "pair_geometry.png", "terminal.png"]
    assert [p.name for p in written] == names
    for p in written:
        assert p.parent == tmp_path / "plots" and p.stat().st_size > 10_000


def test_plan_and_stability_figures() -> None:
    from hmpc.analysis import stability_plots as sp
    from hmpc.planning.plots import plan_paths

    path = np.array([[0.0, 0.0], [1000.0, 2000.0]])
    fig = plan_paths([path, None], np.zeros((2, 2)), np.array([[1000.0, 2000.0]]))
    assert isinstance(fig, Figure)
    assert {t.get_text() for t in fig.axes[0].texts} == {"T1"}
    fig = Figure()
    ax = fig.subplots()
    assert plan_paths([path], np.zeros((1, 2)), path[1:], ax=ax, title="p") is fig
    assert ax.get_title() == "p"

    th, y = np.linspace(-3, 3, 7), np.linspace(-100, 100, 5)
    z = np.add.outer(y**2, th**2)
    assert isinstance(sp.surface(th, y, z, "s", "z"), Figure)
    fig = Figure()
    ax3 = fig.add_subplot(projection="3d")
    assert sp.surface(th, y, z, "s", "z", ax=ax3) is fig
    n = 6
    t0, y0 = np.linspace(-1, 1, n), np.linspace(-50, 50, n)
    fig = Figure()
    ax = fig.subplots()
    assert sp.transitions(t0, y0, t0 / 2, y0 / 2, np.ones(n, bool), ax=ax) is fig
    traj = np.stack([t0 * 0.5**k for k in range(4)])
    assert isinstance(sp.trajectories(traj, traj * 10, traj**2), Figure)
    steps = {"a": np.full((5, 7), 3), "b": np.where(z > 5000, -1, 2)}
    fig = Figure()
    axes = fig.subplots(1, 2)
    assert sp.convergence_map(th, y, steps, 1.0, ax=axes) is fig
    with pytest.raises(ValueError, match="expected 2 Axes"):
        sp.convergence_map(th, y, steps, 1.0, ax=[axes[0]])
    fig = sp.idealized_check(th, y, -np.abs(z), y, th, y, z - 10.0, "opts")
    assert len(fig.axes) == 4  # three panels and a colour bar
