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

from hmpc.config.scenario import parse_scenario
from hmpc.metrics.metrics import error_curves, pair_geometry

SRC = Path(__file__).resolve().parents[1] / "src"

# hmpc.plots.run and matplotlib are imported by this module's first test (_plot_modules below),
# not when pytest collects it: matplotlib is slow to import, and most workers of the fast
# suite need it for no other test.
hp: Any = None
hc: Any = None
Figure: Any = None


@pytest.fixture(autouse=True, scope="module")
def _plot_modules() -> None:
    global hp, hc, Figure
    from matplotlib.figure import Figure

    import hmpc.plots.common as hc
    import hmpc.plots.run as hp


@pytest.fixture(scope="module")
def result() -> Any:
    from conftest import MINIMAL
    from hmpc.sim.simulation import simulate

    return simulate(parse_scenario({**MINIMAL, "duration_s": 120.0}))


@pytest.mark.slow
def test_importing_and_plotting_leave_the_backend_alone(tmp_path: Path) -> None:
    code = textwrap.dedent(f"""
        import sys
        import matplotlib
        assert matplotlib.get_backend() == "template", matplotlib.get_backend()
        import hmpc, hmpc.plots.run, hmpc.plots.planning, hmpc.plots.stability
        import hmpc.analysis.report, hmpc.app.cli
        import hmpc.app.commands.stability, hmpc.app.commands.plan
        assert matplotlib.get_backend() == "template", matplotlib.get_backend()
        import numpy as np
        from hmpc.io.recorder import Recording
        t = np.arange(3.0)
        rec = Recording(
            uavs={{"t": t, "uav": np.ones(3, int), "x": t, "y": t,
                   "assigned_emitter": np.ones(3, int)}},
            emitters={{"t": t, "emitter": np.ones(3, int), "x": t, "y": 5 + t}},
            tracks={{}}, detections={{}})
        for fig in (hmpc.plots.run.trajectories(rec), hmpc.plots.run.terminal(rec),
                    hmpc.plots.stability.surface(t, t, np.outer(t, t), "s", "z")):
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
    title = hc.run_title(scn)
    fig = hp.trajectories(result)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert ax.get_title() == title == "minimal: hierarchical controller, idealized UAVs"
    assert len(ax.patches) == 1  # the scenario's one circular zone
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "no-fly zone", "UAV 1", "UAV 2", "start", "end", "stationary emitter"]  # vx = vy = 0
    assert [t.get_text() for t in ax.texts] == ["Z", "E1"]  # the zone's name, the emitter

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


@pytest.mark.slow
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


@pytest.mark.slow
def test_write_run_plots(tmp_path: Path, result: Any) -> None:
    written = hp.write_run_plots(tmp_path / "plots", result.scenario, result.recording)
    names = ["trajectories.png", "errors.png", "pair_geometry.png", "terminal.png"]
    assert [p.name for p in written] == names
    for p in written:
        assert p.parent == tmp_path / "plots" and p.stat().st_size > 10_000


@pytest.mark.slow
def test_plan_and_stability_figures() -> None:
    from hmpc.plots import stability as sp
    from hmpc.plots.planning import plan_paths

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


def _recording(emitters: dict[int, tuple[float, float, float, float]]) -> Any:
    """A Recording of two UAVs and emitters moving at constant velocity from (x, y) (m) with
    (vx, vy) (m/s), sampled every 10 s for 100 s."""
    from hmpc.io.recorder import Recording

    t = np.arange(0.0, 101.0, 10.0)
    n = len(t)
    ids = list(emitters)
    e = {"t": np.tile(t, len(ids)), "emitter": np.repeat(ids, n),
         "x": np.concatenate([x + vx * t for x, _, vx, _ in emitters.values()]),
         "y": np.concatenate([y + vy * t for _, y, _, vy in emitters.values()])}
    u = {"t": np.tile(t, 2), "uav": np.repeat([1, 2], n), "x": np.tile(30 * t, 2),
         "y": np.concatenate([t * 0, t * 0 + 500]), "assigned_emitter": np.full(2 * n, -1)}
    return Recording(uavs=u, emitters=e, tracks={}, detections={})


def _apex_heading(marker: Any) -> float:
    """Direction (deg, from +x counter-clockwise) of a triangle marker's apex as drawn."""
    from matplotlib.markers import MarkerStyle

    ms = MarkerStyle(marker)
    v = ms.get_transform().transform(ms.get_path().vertices)
    v = v[np.argmax(np.hypot(v[:, 0], v[:, 1]))]  # the vertices are equidistant: the first
    return float(np.degrees(np.arctan2(v[1], v[0])))


def test_emitter_end_marker_points_along_its_final_velocity() -> None:
    rec = _recording({1: (0.0, 9000.0, 0.0, -5.0),     # south
                      2: (4000.0, 9000.0, 3.0, 3.0),   # north-east
                      3: (8000.0, 9000.0, 0.0, 0.0)})  # stationary
    ax = hp.trajectories(rec).axes[0]
    ends = {ln.get_gid(): ln for ln in ax.lines if ln.get_gid()}
    south, ne, still = (ends[f"emitter {i} end"] for i in (1, 2, 3))
    assert south.get_marker() == (3, 0, -180.0) and ne.get_marker() == (3, 0, -45.0)
    assert still.get_marker() == "*"
    np.testing.assert_array_equal(south.get_xydata(), [[0.0, 8.5]])  # the last position, km
    # the drawn triangle's apex points along the velocity (not up)
    for vx, vy in ((0.0, -5.0), (3.0, 3.0), (-2.0, 0.0), (1.0, -3.0)):
        marker, kind = hp.emitter_marker(vx, vy)
        assert kind == "moving"
        assert np.isclose(np.cos(np.radians(_apex_heading(marker) - np.degrees(
            np.arctan2(vy, vx)))), 1.0)
    assert hp.emitter_marker(0.3, -0.3) == ("*", "stationary")  # 0.42 m/s < 0.5 m/s
    assert hp.final_velocity(np.array([0.0, 10.0]), np.array([0.0, 50.0]),
                             np.array([100.0, 70.0])) == (5.0, -3.0)
    assert hp.final_velocity(np.array([5.0]), np.array([1.0]), np.array([1.0])) == (0.0, 0.0)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["UAV 1", "UAV 2", "start", "end", "emitter (end: along its course)",
                      "stationary emitter"]


def test_zone_names_are_written_inside_their_zones() -> None:
    from hmpc.core.geometry import contains, make_zones

    ell = np.array([[0, 0], [6000, 0], [6000, 2000], [2000, 2000], [2000, 8000], [0, 8000]],
                   float)
    zones = make_zones([
        ("notch", [(0.0, 20000.0, 3000.0), (4000.0, 20000.0, 3000.0),
                   (2000.0, 23000.0, 3000.0)], []),
        ("L", [], [ell]),
        ("disc", [(20000.0, 0.0, 1000.0)], []),
    ])
    pts = hc.zone_label_points(zones)
    for k in range(zones.n_zones):
        assert contains(zones.subset(k), pts[k:k + 1])[0], zones.names[k]
    np.testing.assert_allclose(pts[2], [20000.0, 0.0])  # a disc: its centre
    assert not contains(zones.subset(1), ell.mean(axis=0)[None])[0]  # the L's mean is outside
    ax = hp.trajectories(_recording({1: (0.0, 9000.0, 0.0, 5.0)}), zones).axes[0]
    names = {t.get_text(): t.get_position() for t in ax.texts}
    for k, name in enumerate(zones.names):
        np.testing.assert_allclose(names[name], pts[k] / 1e3)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels.count("no-fly zone") == 1 and labels.count("start") == 1


def test_errors_mark_the_time_to_localize() -> None:
    from hmpc.metrics.metrics import ErrorCurve, time_to_localize

    t = np.arange(0.0, 80.0, 10.0)
    curves = {1: ErrorCurve(t, np.array([900, 800, 600, 400, 300, 550, 450, 200.0])),
              2: ErrorCurve(t, np.full(8, 700.0))}  # never localized
    ax = hp.errors(curves, 500.0).axes[0]
    marks = [ln for ln in ax.lines if ln.get_gid() and ln.get_gid().startswith("localized")]
    assert [ln.get_gid() for ln in marks] == ["localized 1"]
    assert time_to_localize(curves[1], 500.0) == 60.0  # the summary's time_to_localize_s
    np.testing.assert_array_equal(marks[0].get_xdata(), [60.0, 60.0])
    assert marks[0].get_color() == ax.lines[0].get_color()  # emitter 1's colour
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["emitter 1", "emitter 1 localized at 60 s", "emitter 2",
                      "localize threshold"]
    assert [tx.get_text() for tx in ax.texts] == []
    assert hp.errors(curves).axes[0].get_legend().get_texts()[1].get_text() == "emitter 2"


def test_errors_without_detections_say_so() -> None:
    from hmpc.metrics.metrics import ErrorCurve

    empty = {1: ErrorCurve(np.zeros(0), np.zeros(0))}
    ax = hp.errors(empty, 500.0, end=600.0).axes[0]
    assert [tx.get_text() for tx in ax.texts] == ["no detections: no tracks"]
    assert ax.get_xlim() == (0.0, 600.0)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["emitter 1: no track", "localize threshold"]
    assert [tx.get_text() for tx in hp.errors({}).axes[0].texts] == ["no detections: no tracks"]


def test_figure_6_6_has_a_legend() -> None:
    from hmpc.plots import stability as sp

    t0, y0 = np.linspace(-1, 1, 6), np.linspace(-50, 50, 6)
    ax = sp.transitions(t0, y0, t0 / 2, y0 / 2, np.arange(6) % 2 == 0).axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "state at k", "state at k + 1", "$C_P$ decreases", "$C_P$ does not decrease"]


def _crowded_tick_labels(fig: Figure, space: float = 0.3) -> list[tuple[str, str]]:
    """Pairs of tick labels of one axis, drawn as in the PNG written, closer than ``space``
    times their font size (a space is about 0.3 em): labels that touch or overlap.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig.set_dpi(hc.DPI)
    canvas = FigureCanvasAgg(fig)  # this figure's canvas only; the backend is left alone
    canvas.draw()
    renderer = canvas.get_renderer()
    bad = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            labels = [(t.get_text(), t.get_window_extent(renderer).padded(
                          space * t.get_fontsize() * hc.DPI / 72 / 2))
                      for tick in axis.get_major_ticks()
                      if lo <= tick.get_loc() <= hi
                      for t in (tick.label1,) if t.get_visible() and t.get_text()]
            for i in range(len(labels)):
                for j in range(i + 1, len(labels)):
                    if labels[i][1].overlaps(labels[j][1]):
                        bad.append((labels[i][0], labels[j][0]))
    return bad


@pytest.mark.slow
def test_idealized_check_tick_labels_do_not_touch() -> None:
    from hmpc.plots import stability as sp

    # the ranges of hmpc stability: headings over [-pi, pi], distances over +-3600 m
    th, y = np.linspace(-np.pi, np.pi, 61), np.linspace(-3600.0, 3600.0, 61)
    dv = -np.add.outer(np.abs(y), 1000 * th**2) - 1.0
    stat = -3240.0 - 210.0 * (y / 3600.0) ** 2
    ot, oy = np.deg2rad(np.linspace(-10, 10, 41)), np.linspace(-20.0, 20.0, 41)
    fig = sp.idealized_check(th, y, dv, stat, ot, oy, np.add.outer(np.abs(oy), ot) - 3.0,
                             "5 deg heading options + stop")
    assert _crowded_tick_labels(fig) == []
