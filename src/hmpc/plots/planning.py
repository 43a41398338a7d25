"""Figures of a planner step: the planned paths around the no-fly zones (thesis figures 4.2
and 4.3 for the section 4.4.4 scenario).

:func:`plan_paths` returns a :class:`matplotlib.figure.Figure` (never pyplot; importing
this module leaves the matplotlib backend alone); :func:`plot_plan` writes it as a PNG.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from hmpc.core.geometry import Zones
from hmpc.plots.common import draw_zones, figure_of, finish_map, save_figure


def plan_paths(
    paths: Sequence[NDArray[np.float64] | None],
    uavs: NDArray[np.float64],
    targets: NDArray[np.float64],
    zones: Zones | None = None,
    title: str | None = None,
    uav_labels: Sequence[str] | None = None,
    target_labels: Sequence[str] | None = None,
    *,
    ax: Axes | None = None,
) -> Figure:
    """Planned path of each UAV (km) with the zones, UAV starts and targets.

    Parameters
    ----------
    paths : sequence of (K, 2) float arrays (m) or None
        Path of each UAV (None: unassigned, only its start is drawn).
    uavs : (N_U, 2) float array, m
        UAV start positions.
    targets : (N_T, 2) float array, m
        Target positions.
    zones : Zones, optional
        No-fly zones.
    title : str, optional
        Axes title.
    uav_labels, target_labels : sequences of str, optional
        Legend and annotation labels (default ``UAV 1, ...`` and ``T1, ...``).
    ax : Axes, optional
        Draw into this Axes instead of a new 7 x 7 in figure.

    Returns
    -------
    Figure
        The new figure, or ``ax``'s.
    """
    if uav_labels is None:
        uav_labels = [f"UAV {i + 1}" for i in range(len(paths))]
    if target_labels is None:
        target_labels = [f"T{k + 1}" for k in range(len(targets))]
    new = ax is None
    if ax is None:
        fig = Figure(figsize=(7, 7))
        ax = fig.subplots()
    else:
        fig = figure_of(ax)
    if zones is not None:
        draw_zones(ax, zones)
    for i, p in enumerate(paths):
        color = f"C{i % 10}"
        if p is not None:
            ax.plot(p[:, 0] / 1e3, p[:, 1] / 1e3, "-", color=color, lw=1.3, label=uav_labels[i])
            if len(p) < 60:  # stepped paths: mark the vertices as the thesis's figures do
                ax.plot(p[:, 0] / 1e3, p[:, 1] / 1e3, ".", color=color, ms=3)
        ax.plot(uavs[i, 0] / 1e3, uavs[i, 1] / 1e3, "s", color=color, ms=5)
    if len(paths):
        ax.plot([], [], "s", color="0.4", ms=5, label="start")
    for k, t in enumerate(targets):
        ax.plot(t[0] / 1e3, t[1] / 1e3, "k^", ms=8, label="target" if k == 0 else None)
        ax.annotate(target_labels[k], (t[0] / 1e3, t[1] / 1e3), textcoords="offset points",
                    xytext=(5, 5))
    finish_map(ax, title)
    if new:
        fig.tight_layout()
    return fig


def plot_plan(
    path: Path,
    paths: Sequence[NDArray[np.float64] | None],
    uavs: NDArray[np.float64],
    targets: NDArray[np.float64],
    zones: Zones,
    title: str,
    uav_labels: Sequence[str],
    target_labels: Sequence[str],
) -> None:
    """Write :func:`plan_paths` of these arguments as a PNG to ``path``."""
    save_figure(plan_paths(paths, uavs, targets, zones, title, uav_labels, target_labels), path)
