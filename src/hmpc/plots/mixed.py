"""Figures of a mixed team's run (issue 33): the geometry, and the mission over time.

:func:`mixed_geometry` draws the zones, the threat's lethal and release ranges, every
platform's path with its kind's marker, and the threat's track at the end;
:func:`mixed_timeline` the threat track's 95 % semi-major axis against the strike
accuracy, the aircraft's range from the threat against the lethal and release ranges
(its phases shaded), and the crew's exposure with the J/S along its line of sight.
:func:`write_mixed_plots` writes both into a run's ``plots/``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle as CirclePatch

from hmpc.metrics.mixed import semi_major_95
from hmpc.plots.common import draw_zones, finish_map, save_figure

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario
    from hmpc.io.recorder import Recording

__all__ = ["KIND_STYLE", "mixed_geometry", "mixed_timeline", "write_mixed_plots"]

#: Per ``platforms.parquet`` kind: (name, marker, colour).
KIND_STYLE = {0: ("optical UAV", "D", "#17becf"), 1: ("jammer UAV", "*", "#9467bd"),
              2: ("manned aircraft", "^", "#d62728")}
_PHASE_COLOURS = {1: "#ff7f0e", 2: "#2ca02c"}


def _threat(scn: Scenario) -> tuple[Any, np.ndarray]:
    mx = scn.mixed
    assert mx is not None
    e = next(e for e in scn.emitters if e.id == mx.threat_emitter)
    return mx, np.array([e.x, e.y])


def mixed_geometry(scn: Scenario, rec: Recording, platforms: Mapping[str, np.ndarray]
                   ) -> Figure:
    """The plan view of a mixed run (module docstring); axes in km."""
    mx, threat = _threat(scn)
    fig = Figure(figsize=(8.0, 7.5))
    ax = fig.subplots()
    draw_zones(ax, scn.zones())
    for r, style, label in ((mx.lethal_range_m, "--", "lethal range"),
                            (mx.release_range_m, ":", "release range")):
        ax.add_patch(CirclePatch(tuple(threat / 1e3), r / 1e3, fill=False, ls=style,
                                 color="#8c1c1c", lw=1.2, label=label))
    u = rec.uavs
    for k, uid in enumerate(np.unique(u["uav"])):
        s = u["uav"] == uid
        ax.plot(u["x"][s] / 1e3, u["y"][s] / 1e3, color="#1f77b4", lw=1.0,
                label="ES UAVs" if k == 0 else None)
        ax.plot(u["x"][s][-1] / 1e3, u["y"][s][-1] / 1e3, "o", color="#1f77b4", ms=5)
    kinds = np.asarray(platforms["kind"])
    seen: set[int] = set()
    for pid in np.unique(np.asarray(platforms["platform"])):
        s = np.asarray(platforms["platform"]) == pid
        kind = int(kinds[s][0])
        name, marker, colour = KIND_STYLE[kind]
        x, y = np.asarray(platforms["x"])[s] / 1e3, np.asarray(platforms["y"])[s] / 1e3
        ax.plot(x, y, color=colour, lw=1.0, label=None if kind in seen else name)
        ax.plot(x[-1], y[-1], marker, color=colour, ms=9 if kind == 2 else 7)
        seen.add(kind)
    ax.plot(*threat / 1e3, "kx", ms=9, mew=2, label="threat (truth)")
    trk = rec.tracks
    sel = np.flatnonzero(trk["emitter"] == mx.threat_emitter)
    if len(sel):
        k = sel[np.argmax(trk["t"][sel])]
        a = float(semi_major_95(trk["pxx"][k], trk["pyy"][k], trk["pxy"][k]))
        ax.plot(trk["x"][k] / 1e3, trk["y"][k] / 1e3, "+", color="k", ms=9,
                label=f"threat track (95 % semi-major {a:,.0f} m)")
    finish_map(ax, f"{scn.name}: team {mx.team}", legend_outside=False)
    fig.tight_layout()
    return fig


def mixed_timeline(scn: Scenario, rec: Recording, platforms: Mapping[str, np.ndarray]
                   ) -> Figure:
    """The mission over time (module docstring)."""
    mx, threat = _threat(scn)
    fig = Figure(figsize=(8.0, 8.0))
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    trk = rec.tracks
    sel = trk["emitter"] == mx.threat_emitter
    order = np.argsort(trk["t"][sel], kind="stable")
    t = trk["t"][sel][order]
    a95 = semi_major_95(trk["pxx"][sel], trk["pyy"][sel], trk["pxy"][sel])[order]
    ax1.semilogy(t, a95, color="k", lw=1.0, label="threat track, 95 % semi-major axis")
    ax1.axhline(mx.strike_accuracy_m, color="#2ca02c", ls="--", label="strike accuracy")
    ax1.set_ylabel("m")
    ax1.legend(fontsize=8, loc="upper right")
    kinds = np.asarray(platforms["kind"])
    air = kinds == 2
    ta = np.asarray(platforms["t"])[air]
    if air.any():
        d = np.hypot(np.asarray(platforms["x"])[air] - threat[0],
                     np.asarray(platforms["y"])[air] - threat[1]) / 1e3
        ax2.plot(ta, d, color=KIND_STYLE[2][2], lw=1.2, label="aircraft range from threat")
        phase = np.asarray(platforms["phase"])[air]
        for code, colour in _PHASE_COLOURS.items():
            on = phase == code
            if on.any():
                ax2.fill_between(ta, 0, 1, where=on, transform=ax2.get_xaxis_transform(),
                                 color=colour, alpha=0.12,
                                 label="ingress" if code == 1 else "egress")
        ax3.plot(ta, np.asarray(platforms["exposure"])[air], color="k", lw=1.2,
                 label="crew exposure (hazard integral)")
        ax3.set_ylabel("exposure")
        js = np.asarray(platforms["js_db"])[air]
        ax3b = ax3.twinx()
        ax3b.plot(ta, np.where(np.isfinite(js), js, np.nan), color=KIND_STYLE[1][2], lw=1.0,
                  label="J/S along the aircraft's line of sight")
        ax3b.axhline(mx.js_required_db, color=KIND_STYLE[1][2], ls=":", lw=1.0,
                     label="J/S required")
        ax3b.set_ylabel("J/S (dB)")
        ax3b.legend(fontsize=8, loc="lower right")
    ax2.axhline(mx.lethal_range_m / 1e3, color="#8c1c1c", ls="--", label="lethal range")
    ax2.axhline(mx.release_range_m / 1e3, color="#8c1c1c", ls=":", label="release range")
    ax2.set_ylabel("km")
    ax2.legend(fontsize=8, loc="upper right")
    ax3.legend(fontsize=8, loc="upper left")
    ax3.set_xlabel("t (s)")
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
    ax1.set_title(f"{scn.name}: team {mx.team}")
    fig.tight_layout()
    return fig


def write_mixed_plots(folder: str | Path, scn: Scenario, rec: Recording,
                      platforms: Mapping[str, np.ndarray]) -> list[Path]:
    """``mixed_geometry.png`` and ``mixed_timeline.png`` into ``folder``."""
    folder = Path(folder)
    return [save_figure(mixed_geometry(scn, rec, platforms), folder / "mixed_geometry.png"),
            save_figure(mixed_timeline(scn, rec, platforms), folder / "mixed_timeline.png")]
