"""Figures of a run: trajectories with no-fly zones (thesis figures 4.4, 4.6) and position
errors against time (figures 4.5, 4.7).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle as CirclePatch  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402

from hmpc.geometry import Zones  # noqa: E402
from hmpc.metrics import ErrorCurve, PairGeometry  # noqa: E402
from hmpc.recorder import Recording  # noqa: E402

_ZONE_STYLE = {"facecolor": "#d62728", "alpha": 0.25, "edgecolor": "#d62728", "lw": 1.0}


def draw_zones(ax: plt.Axes, zones: Zones) -> None:
    """No-fly zones as translucent red shapes, axes in km."""
    for cx, cy, r in zones.circles:
        ax.add_patch(CirclePatch((cx / 1e3, cy / 1e3), r / 1e3, **_ZONE_STYLE))
    for poly in zones.polygons:
        ax.add_patch(PolygonPatch(poly / 1e3, closed=True, **_ZONE_STYLE))


def save_map(fig: plt.Figure, ax: plt.Axes, path: Path, title: str) -> None:
    """Finish a plan-view figure (equal axes in km, grid, legend) and write it to ``path``."""
    ax.set_aspect("equal")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_trajectories(path: Path, rec: Recording, zones: Zones, title: str) -> None:
    """UAV and emitter trajectories (km) with the no-fly zones; circles mark the ends."""
    fig, ax = plt.subplots(figsize=(7, 7))
    draw_zones(ax, zones)
    u = rec.uavs
    for uid in np.unique(u["uav"]):
        sel = u["uav"] == uid
        x, y = u["x"][sel] / 1e3, u["y"][sel] / 1e3
        (line,) = ax.plot(x, y, lw=1.2, label=f"UAV {uid}")
        ax.plot(x[0], y[0], "s", color=line.get_color(), ms=4)
        ax.plot(x[-1], y[-1], "o", color=line.get_color(), ms=5, mfc="none")
    e = rec.emitters
    for eid in np.unique(e["emitter"]):
        sel = e["emitter"] == eid
        x, y = e["x"][sel] / 1e3, e["y"][sel] / 1e3
        ax.plot(x, y, "k-", lw=2)
        ax.plot(x[-1], y[-1], "k^", ms=7)
        ax.annotate(f"E{eid}", (x[-1], y[-1]), textcoords="offset points", xytext=(5, 5))
    save_map(fig, ax, path, title)


def plot_errors(path: Path, curves: dict[int, ErrorCurve], threshold: float, title: str) -> None:
    """Emitter position estimation error (m, log scale) against time (s)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for eid, c in curves.items():
        ax.semilogy(c.t, np.maximum(c.error, 1e-1), lw=1.0, label=f"emitter {eid}")
    ax.axhline(threshold, color="gray", ls="--", lw=1, label="localize threshold")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_terminal(path: Path, rec: Recording, zones: Zones, emitter_id: int, start: float,
                  title: str) -> None:
    """Enlarged view of the terminal phase around one emitter (thesis figure 5.4).

    Shows, from ``start`` (s) on, the emitter's track and the UAVs assigned to it at the
    end; circles mark the final positions.
    """
    u, e = rec.uavs, rec.emitters
    t_end = u["t"].max()
    final = (u["t"] == t_end) & (u["assigned_emitter"] == emitter_id)
    ids = np.unique(u["uav"][final])
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_zones(ax, zones)
    sel = (e["emitter"] == emitter_id) & (e["t"] >= start)
    ex, ey = e["x"][sel] / 1e3, e["y"][sel] / 1e3
    ax.plot(ex, ey, "k-", lw=2, label=f"emitter {emitter_id}")
    ax.plot(ex[-1], ey[-1], "ko", ms=7, mfc="none")
    xs, ys = [ex], [ey]
    for uid in ids:
        s = (u["uav"] == uid) & (u["t"] >= start)
        x, y = u["x"][s] / 1e3, u["y"][s] / 1e3
        (line,) = ax.plot(x, y, lw=1.0, label=f"UAV {uid}")
        ax.plot(x[-1], y[-1], "o", color=line.get_color(), ms=7, mfc="none")
        xs.append(x)
        ys.append(y)
    allx, ally = np.concatenate(xs), np.concatenate(ys)
    pad = 0.5
    ax.set_xlim(allx.min() - pad, allx.max() + pad)
    ax.set_ylim(ally.min() - pad, ally.max() + pad)
    save_map(fig, ax, path, title)


def plot_pair_geometry(path: Path, geometry: dict[int, PairGeometry], min_range: float,
                       title: str) -> None:
    """UAV-emitter distances and the angle subtended at each emitter by its pair (fig. 5.5)."""
    fig, (ax_r, ax_a) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for eid, g in geometry.items():
        if len(g.t) == 0:
            continue
        for k in range(2):
            ax_r.plot(g.t, g.ranges[:, k] / 1e3, lw=0.8,
                      label=f"emitter {eid}: UAV {g.uavs[-1, k]}")
        ax_a.plot(g.t, np.degrees(g.angle), lw=0.8, label=f"emitter {eid}")
    ax_r.axhline(min_range / 1e3, color="gray", ls="--", lw=1, label="R_min")
    ax_a.axhline(90.0, color="gray", ls="--", lw=1)
    ax_r.set_ylabel("UAV-emitter range (km)")
    ax_a.set_ylabel("angle subtended (deg)")
    ax_a.set_xlabel("time (s)")
    ax_r.set_yscale("log")
    ax_a.set_ylim(0, 180)
    for ax in (ax_r, ax_a):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    ax_r.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
