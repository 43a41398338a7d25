"""Figures of a planner step: the planned paths around the no-fly zones (thesis figures 4.2
and 4.3 for the section 4.4.4 scenario).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from hmpc.geometry import Zones  # noqa: E402
from hmpc.plots import draw_zones, save_map  # noqa: E402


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
    """Planned path of each UAV (km) with the zones, UAV starts and targets; PNG to ``path``.

    Parameters
    ----------
    path : Path
        Output file.
    paths : sequence of (K, 2) float arrays (m) or None
        Path of each UAV (None: unassigned, only its start is drawn).
    uavs : (N_U, 2) float array, m
        UAV start positions.
    targets : (N_T, 2) float array, m
        Target positions.
    zones : Zones
        No-fly zones.
    title : str
        Figure title.
    uav_labels, target_labels : sequences of str
        Legend and annotation labels.
    """
    fig, ax = plt.subplots(figsize=(7, 7))
    draw_zones(ax, zones)
    for i, p in enumerate(paths):
        color = f"C{i % 10}"
        if p is not None:
            ax.plot(p[:, 0] / 1e3, p[:, 1] / 1e3, "-", color=color, lw=1.3, label=uav_labels[i])
            if len(p) < 60:  # stepped paths: mark the vertices as the thesis's figures do
                ax.plot(p[:, 0] / 1e3, p[:, 1] / 1e3, ".", color=color, ms=3)
        ax.plot(uavs[i, 0] / 1e3, uavs[i, 1] / 1e3, "s", color=color, ms=5)
    for k, t in enumerate(targets):
        ax.plot(t[0] / 1e3, t[1] / 1e3, "k^", ms=8)
        ax.annotate(target_labels[k], (t[0] / 1e3, t[1] / 1e3), textcoords="offset points",
                    xytext=(5, 5))
    save_map(fig, ax, path, title)
