"""Figures of a run: trajectories with no-fly zones (thesis figures 4.4, 4.6), position
errors against time (figures 4.5, 4.7), the pair geometry (figure 5.5) and the terminal
phase around one emitter (figure 5.4).

Every plot function returns a :class:`matplotlib.figure.Figure`, built directly (not with
pyplot), so importing this module never changes the matplotlib backend and no GUI backend
is ever needed: ``fig.savefig("x.png")`` works headless, and in a notebook the returned
figure displays itself.  Pass ``ax=`` to draw into your own Axes instead (the function then
returns that Axes' figure and leaves its layout to you).

The first argument is a run's plain data (a :class:`~hmpc.io.recorder.Recording`, or the
curves computed from one) or any object with ``.recording`` and ``.scenario`` attributes (a
run result): from such an object the zones, thresholds and titles come from the scenario,
and arguments given explicitly win.  :func:`write_run_plots` writes the ``plots/*.png`` of a
run directory.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones
from hmpc.io.recorder import Recording
from hmpc.metrics import metrics
from hmpc.metrics.metrics import ErrorCurve, PairGeometry
from hmpc.plots.common import (
    _axes,
    _legend,
    _recording,
    _run_parts,
    draw_zones,
    figure_of,
    finish_map,
    run_title,
    save_figure,
)

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario

__all__ = [
    "emitter_marker",
    "errors",
    "final_velocity",
    "pair_geometry",
    "run_bounds",
    "terminal",
    "trajectories",
    "write_run_plots",
]

#: Below this speed (m/s) an emitter's end marker is non-directional (a star).
STATIONARY_SPEED = 0.5


# -- the figures -----------------------------------------------------------------------------

def emitter_marker(vx: float, vy: float) -> tuple[Any, str]:
    """The marker of an emitter's last position: a triangle pointing along its velocity
    (``vx``, ``vy``, m/s), or, below :data:`STATIONARY_SPEED` m/s, a non-directional star.

    Returns
    -------
    (marker, kind)
        A matplotlib marker (``(3, 0, angle_deg)``: a triangle rotated counter-clockwise from
        pointing up, so ``angle_deg = heading - 90`` deg) and ``"moving"`` or
        ``"stationary"``.
    """
    if math.hypot(vx, vy) < STATIONARY_SPEED:
        return "*", "stationary"
    heading = math.degrees(math.atan2(vy, vx))
    return (3, 0, heading - 90.0), "moving"


def final_velocity(t: FloatArray, x: FloatArray, y: FloatArray) -> tuple[float, float]:
    """Velocity (m/s) over the last sample interval of a track sampled at times ``t`` (s)
    with positions ``x``, ``y`` (m); (0, 0) with fewer than two samples.
    """
    if len(t) < 2 or t[-1] <= t[-2]:
        return 0.0, 0.0
    dt = float(t[-1] - t[-2])
    return float(x[-1] - x[-2]) / dt, float(y[-1] - y[-2]) / dt


def trajectories(data: Any, zones: Zones | None = None, title: str | None = None, *,
                 ax: Axes | None = None) -> Figure:
    """UAV and emitter trajectories (km) with the no-fly zones and their names; squares mark
    the UAVs' starts, open circles their ends; a triangle marks each emitter's last
    position, pointing along its final velocity (a star: a stationary emitter, slower than
    :data:`STATIONARY_SPEED`).

    Parameters
    ----------
    data : Recording or run result
        The run; from a result (``.recording``, ``.scenario``) the zones and the title
        default to the scenario's.
    zones : Zones, optional
        No-fly zones to draw (none by default for a bare Recording).
    title : str, optional
        Axes title.
    ax : Axes, optional
        Draw into this Axes instead of a new 8.6 x 7 in figure (whose legend is then
        placed beside the map, else inside the axes).

    Returns
    -------
    Figure
        The new figure, or ``ax``'s.
    """
    raw, scn = _run_parts(data)
    rec = _recording(raw, "trajectories")
    if scn is not None:
        zones = scn.zones() if zones is None else zones
        title = run_title(scn) if title is None else title
    fig, ax, new = _axes(ax, (8.6, 7))
    if zones is not None:
        draw_zones(ax, zones)
    u = rec.uavs
    for uid in np.unique(u["uav"]):
        sel = u["uav"] == uid
        x, y = u["x"][sel] / 1e3, u["y"][sel] / 1e3
        (line,) = ax.plot(x, y, lw=1.2, label=f"UAV {uid}")
        ax.plot(x[0], y[0], "s", color=line.get_color(), ms=4)
        ax.plot(x[-1], y[-1], "o", color=line.get_color(), ms=5, mfc="none")
    e = rec.emitters
    kinds = set()
    for eid in np.unique(e["emitter"]):
        sel = e["emitter"] == eid
        x, y = e["x"][sel], e["y"][sel]
        marker, kind = emitter_marker(*final_velocity(e["t"][sel], x, y))
        kinds.add(kind)
        ax.plot(x / 1e3, y / 1e3, "k-", lw=2)
        ax.plot(x[-1] / 1e3, y[-1] / 1e3, color="k", marker=marker, ls="none", ms=8,
                gid=f"emitter {eid} end")
        ax.annotate(f"E{eid}", (x[-1] / 1e3, y[-1] / 1e3), textcoords="offset points",
                    xytext=(5, 5))
    # one legend entry per kind of marker, drawn off-data (no second marker on the map)
    if len(u["uav"]):
        ax.plot([], [], "s", color="0.4", ms=4, label="start")
        ax.plot([], [], "o", color="0.4", ms=5, mfc="none", label="end")
    if "moving" in kinds:
        ax.plot([], [], "k-", lw=2, marker=">", ms=7, label="emitter (end: along its course)")
    if "stationary" in kinds:
        ax.plot([], [], "k*", ms=8, label="stationary emitter")
    finish_map(ax, title, legend_outside=new)
    if new:
        fig.tight_layout()
    return fig


def errors(data: Any, threshold: float | None = None, title: str | None = None, *,
           ax: Axes | None = None,
           bounds: Mapping[int, tuple[FloatArray, FloatArray]] | None = None,
           end: float | None = None) -> Figure:
    """Emitter position estimation error (m, log scale) against time (s); without any
    track sample the axes say "no detections: no tracks".

    Parameters
    ----------
    data : run result, Recording, or mapping emitter id -> ErrorCurve
        The curves, or what :func:`hmpc.metrics.metrics.error_curves` computes them from.  From a
        result the threshold and the title default to the scenario's.
    threshold : float, optional, m
        Draws the localize threshold as a dashed line, and each emitter's time to localize
        (:func:`hmpc.metrics.metrics.time_to_localize`, the summary's ``time_to_localize_s``) as a
        dash-dotted vertical line in its colour.
    title : str, optional
        Axes title.
    ax : Axes, optional
        Draw into this Axes instead of a new 8 x 4 in figure.
    bounds : mapping emitter id -> (t, pcrlb_m), optional
        The PCRLB (sqrt of the trace of the position bound, m, :mod:`hmpc.bounds.pcrlb`) at times t
        (s), drawn dotted in each emitter's colour; from a run result, its own.
    end : float, optional, s
        The time axis runs from 0 to ``end`` (default: a recording's last sample time;
        for bare curves, the curves' extent).

    Returns
    -------
    Figure
        The new figure, or ``ax``'s.
    """
    if bounds is None and hasattr(data, "track_columns"):
        bounds = run_bounds(data.track_columns())
    raw, scn = _run_parts(data)
    if scn is not None:
        threshold = scn.localize_threshold_m if threshold is None else threshold
        title = run_title(scn) if title is None else title
    curves: Mapping[int, ErrorCurve]
    if isinstance(raw, Mapping):
        curves = raw
    else:
        rec = _recording(raw, "errors")
        curves = metrics.error_curves(rec)
        if end is None and len(rec.uavs["t"]):
            end = float(np.max(rec.uavs["t"]))
    fig, ax, new = _axes(ax, (8, 4))
    for eid, c in curves.items():
        label = f"emitter {eid}" if len(c.t) else f"emitter {eid}: no track"
        (line,) = ax.semilogy(c.t, np.maximum(c.error, 1e-1), lw=1.0, label=label)
        if bounds is not None and eid in bounds:
            tb, b = bounds[eid]
            ax.semilogy(tb, b, ls=":", lw=1.2, color=line.get_color(),
                        label=f"emitter {eid} PCRLB")
        ttl = None if threshold is None else metrics.time_to_localize(c, threshold)
        if ttl is not None:
            ax.axvline(ttl, color=line.get_color(), ls="-.", lw=1.0,
                       label=f"emitter {eid} localized at {ttl:.0f} s", gid=f"localized {eid}")
    if threshold is not None:
        ax.axhline(threshold, color="gray", ls="--", lw=1, label="localize threshold")
    if not any(len(c.t) for c in curves.values()):
        ax.text(0.5, 0.5, "no detections: no tracks", transform=ax.transAxes, ha="center",
                va="center", fontsize=12, color="0.3")
    if end is not None and end > 0:
        ax.set_xlim(0.0, end)
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    if title:
        ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    _legend(ax, fontsize=8)
    if new:
        fig.tight_layout()
    return fig


def terminal(data: Any, zones: Zones | None = None, emitter_id: int | None = None,
             start: float | None = None, title: str | None = None, *,
             ax: Axes | None = None) -> Figure:
    """Enlarged view of the terminal phase around one emitter (thesis figure 5.4).

    Shows, from ``start`` on, the emitter's track and the UAVs assigned to it at the end;
    circles mark the final positions.

    Parameters
    ----------
    data : Recording or run result
        The run; from a result the zones, the emitter (the scenario's first) and the title
        default to the scenario's.
    zones : Zones, optional
        No-fly zones to draw.
    emitter_id : int, optional
        The emitter (default: the scenario's first, or the lowest id recorded).
    start : float, optional, s
        First time shown (default: the last 10 minutes, ``max(0, t_end - 600)``).
    title : str, optional
        Axes title.
    ax : Axes, optional
        Draw into this Axes instead of a new 6 x 6 in figure.

    Returns
    -------
    Figure
        The new figure, or ``ax``'s.
    """
    raw, scn = _run_parts(data)
    rec = _recording(raw, "terminal")
    u, e = rec.uavs, rec.emitters
    t_end = float(u["t"].max()) if len(u["t"]) else 0.0
    if emitter_id is None:
        if scn is not None:
            emitter_id = scn.emitters[0].id
        else:
            emitter_id = int(np.min(e["emitter"])) if len(e["emitter"]) else 0
    default_start = start is None
    start = max(0.0, t_end - 600.0) if start is None else start
    if scn is not None:
        zones = scn.zones() if zones is None else zones
        if title is None:
            title = (f"{scn.name}: last 10 minutes around emitter {emitter_id}" if default_start
                     else f"{scn.name}: emitter {emitter_id} from {start:.0f} s")
    final = (u["t"] == t_end) & (u["assigned_emitter"] == emitter_id)
    ids = np.unique(u["uav"][final])
    fig, ax, new = _axes(ax, (6, 6))
    if zones is not None:
        draw_zones(ax, zones, label=None)  # a zoom: the zones are often out of view
    sel = (e["emitter"] == emitter_id) & (e["t"] >= start)
    ex, ey = e["x"][sel] / 1e3, e["y"][sel] / 1e3
    ax.plot(ex, ey, "k-", lw=2, label=f"emitter {emitter_id}")
    if len(ex):
        ax.plot(ex[-1], ey[-1], "ko", ms=7, mfc="none")
    xs, ys = [ex], [ey]
    for uid in ids:
        s = (u["uav"] == uid) & (u["t"] >= start)
        x, y = u["x"][s] / 1e3, u["y"][s] / 1e3
        (line,) = ax.plot(x, y, lw=1.0, label=f"UAV {uid}")
        if len(x):
            ax.plot(x[-1], y[-1], "o", color=line.get_color(), ms=7, mfc="none")
        xs.append(x)
        ys.append(y)
    allx, ally = np.concatenate(xs), np.concatenate(ys)
    if len(allx):
        pad = 0.5
        ax.set_xlim(allx.min() - pad, allx.max() + pad)
        ax.set_ylim(ally.min() - pad, ally.max() + pad)
    finish_map(ax, title)
    if new:
        fig.tight_layout()
    return fig


def pair_geometry(data: Any, min_range: float | None = None, title: str | None = None, *,
                  ax: Sequence[Axes] | None = None) -> Figure:
    """UAV-emitter distances and the angle subtended at each emitter by its pair (fig. 5.5).

    Parameters
    ----------
    data : run result, Recording, or mapping emitter id -> PairGeometry
        The geometry, or what :func:`hmpc.metrics.metrics.pair_geometry` computes it from (every
        emitter of the scenario, or every emitter recorded).  From a result ``min_range``
        (the controller's R_min) and the title default to the scenario's.
    min_range : float, optional, m
        Draws R_min as a dashed line.
    title : str, optional
        Title (over the range panel).
    ax : pair of Axes, optional
        (range axes, angle axes) to draw into instead of a new 8 x 6 in figure.

    Returns
    -------
    Figure
        The new figure, or the axes' figure.
    """
    raw, scn = _run_parts(data)
    geometry: Mapping[int, PairGeometry]
    if isinstance(raw, Mapping):
        geometry = raw
    else:
        rec = _recording(raw, "pair_geometry")
        ids = ([em.id for em in scn.emitters] if scn is not None
               else [int(i) for i in np.unique(rec.emitters["emitter"])])
        geometry = {i: metrics.pair_geometry(rec, i) for i in ids}
    if scn is not None:
        min_range = scn.controller.min_range_m if min_range is None else min_range
        title = run_title(scn) if title is None else title
    if ax is None:
        fig = Figure(figsize=(8, 6))
        ax_r, ax_a = fig.subplots(2, 1, sharex=True)
        new = True
    else:
        ax_r, ax_a = ax
        fig, new = figure_of(ax_r), False
    for eid, g in geometry.items():
        if len(g.t) == 0:
            continue
        for k in range(2):
            ax_r.plot(g.t, g.ranges[:, k] / 1e3, lw=0.8,
                      label=f"emitter {eid}: UAV {g.uavs[-1, k]}")
        ax_a.plot(g.t, np.degrees(g.angle), lw=0.8, label=f"emitter {eid}")
    if min_range is not None:
        ax_r.axhline(min_range / 1e3, color="gray", ls="--", lw=1, label="R_min")
    ax_a.axhline(90.0, color="gray", ls="--", lw=1)
    ax_r.set_ylabel("UAV-emitter range (km)")
    ax_a.set_ylabel("angle subtended (deg)")
    ax_a.set_xlabel("time (s)")
    ax_r.set_yscale("log")
    ax_a.set_ylim(0, 180)
    for a in (ax_r, ax_a):
        a.grid(True, alpha=0.3)
        _legend(a, fontsize=7, ncol=2)
    if title:
        ax_r.set_title(title)
    if new:
        fig.tight_layout()
    return fig


# -- a run directory's plots -----------------------------------------------------------------

def run_bounds(tracks: Mapping[str, Any]) -> dict[int, tuple[FloatArray, FloatArray]]:
    """Per emitter id, the sample times (s) and PCRLB (m) of a tracks table that carries
    ``pcrlb_m`` (:meth:`hmpc.sim.result.RunResult.track_columns`).
    """
    sample = ~np.asarray(tracks["update"], bool)
    out = {}
    for eid in np.unique(tracks["emitter"]):
        sel = sample & (tracks["emitter"] == eid)
        out[int(eid)] = (np.asarray(tracks["t"])[sel], np.asarray(tracks["pcrlb_m"])[sel])
    return out


def write_run_plots(folder: str | Path, scn: Scenario, rec: Recording,
                    curves: Mapping[int, ErrorCurve] | None = None,
                    bounds: Mapping[int, tuple[FloatArray, FloatArray]] | None = None,
                    ) -> list[Path]:
    """Write a run's ``plots/*.png`` into ``folder``; returns the paths written.

    ``trajectories.png`` and ``errors.png`` always; ``pair_geometry.png`` when some
    emitter had a pair; ``terminal.png`` (the last 10 minutes around the scenario's first
    emitter) when that emitter was ever assigned.  ``curves`` (default: computed) are the
    error curves of ``rec``; ``bounds`` (:func:`run_bounds`) the PCRLB drawn with them.
    """
    folder = Path(folder)
    zones = scn.zones()
    title = run_title(scn)
    curves = metrics.error_curves(rec) if curves is None else curves
    written = [
        save_figure(trajectories(rec, zones, title), folder / "trajectories.png"),
        save_figure(errors(curves, scn.localize_threshold_m, title, bounds=bounds,
                           end=float(np.max(rec.uavs["t"])) if len(rec.uavs["t"]) else None),
                    folder / "errors.png"),
    ]
    geometry = {e.id: metrics.pair_geometry(rec, e.id) for e in scn.emitters}
    if any(len(g.t) for g in geometry.values()):
        fig = pair_geometry(geometry, scn.controller.min_range_m, title)
        written.append(save_figure(fig, folder / "pair_geometry.png"))
    first = scn.emitters[0].id
    if np.any(rec.uavs["assigned_emitter"] == first):
        fig = terminal(rec, zones, first, None, f"{scn.name}: last 10 minutes around emitter "
                       f"{first}")
        written.append(save_figure(fig, folder / "terminal.png"))
    return written
