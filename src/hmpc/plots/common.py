"""What every figure module shares: Axes and figure handling, PNG output, titles, zones.

:func:`figure_of`, :func:`save_figure` (at :data:`DPI`), :func:`run_title`, and the plan
view's zones and styling (:func:`draw_zones`, :func:`zone_label_points`,
:func:`finish_map`), used by :mod:`hmpc.plots.run`, :mod:`hmpc.plots.planning`,
:mod:`hmpc.plots.stability` and the campaign reports; re-exported as ``hmpc.plots``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Patch
from matplotlib.patches import Polygon as PolygonPatch

from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones, distance_to_zones
from hmpc.io.recorder import Recording

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario

__all__ = [
    "draw_zones",
    "figure_of",
    "finish_map",
    "run_title",
    "save_figure",
    "zone_label_points",
]

#: Resolution of the PNG files written by :func:`save_figure`, dots per inch.
DPI = 110

_ZONE_STYLE = {"facecolor": "#d62728", "alpha": 0.25, "edgecolor": "#d62728", "lw": 1.0}
_ZONE_TEXT = "#8c1c1c"

def figure_of(ax: Axes) -> Figure:
    """The (root) figure an Axes belongs to."""
    fig: Any = ax.figure
    while not isinstance(fig, Figure):  # a SubFigure: its ``figure`` is the root figure
        fig = fig.figure
    return fig


def _axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes, bool]:
    """(figure, axes, whether the figure is new): ``ax`` itself or a new one-axes figure."""
    if ax is not None:
        return figure_of(ax), ax, False
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(), True


def _legend(ax: Axes, **kwargs: Any) -> None:
    """A legend, only when something is labelled (no empty-legend warning)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kwargs)


def save_figure(fig: Figure, path: str | Path, dpi: int = DPI) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix, parent folders created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def run_title(scn: Scenario) -> str:
    """The title of a run's figures: scenario, controller and dynamics."""
    return f"{scn.name}: {scn.controller.name} controller, {scn.dynamics.model} UAVs"


def _run_parts(data: Any) -> tuple[Any, Scenario | None]:
    """(the data or the recording of a run result, its scenario or None)."""
    if hasattr(data, "recording"):
        return data.recording, getattr(data, "scenario", None)
    return data, None


def _recording(data: Any, what: str) -> Recording:
    if not hasattr(data, "uavs") or not hasattr(data, "emitters"):
        raise TypeError(f"{what}: expected a Recording or a run result (an object with "
                        f".recording and .scenario), got {type(data).__name__}")
    rec: Recording = data
    return rec


def draw_zones(ax: Axes, zones: Zones, *, names: bool = True,
               label: str | None = "no-fly zone") -> None:
    """No-fly zones as translucent red shapes, axes in km; with ``names``, each zone's name
    written inside it (at :func:`zone_label_points`); ``label``: the zones' one legend
    entry (None: none).
    """
    patches: list[Patch] = [CirclePatch((cx / 1e3, cy / 1e3), r / 1e3, **_ZONE_STYLE)
                            for cx, cy, r in zones.circles]
    patches += [PolygonPatch(poly / 1e3, closed=True, **_ZONE_STYLE) for poly in zones.polygons]
    for k, patch in enumerate(patches):
        if k == 0 and label is not None:
            patch.set_label(label)
        ax.add_patch(patch)
    if names:
        for name, (x, y) in zip(zones.names, zone_label_points(zones), strict=True):
            ax.text(x / 1e3, y / 1e3, name, ha="center", va="center", fontsize=8,
                    color=_ZONE_TEXT, clip_on=True)


def finish_map(ax: Axes, title: str | None, *, legend_outside: bool = False) -> None:
    """Style a plan view: equal axes in km, grid, legend (``legend_outside``: to the right
    of the axes, off the map), title.
    """
    ax.set_aspect("equal")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if legend_outside:
        _legend(ax, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                fontsize=8)
    else:
        _legend(ax, loc="best", fontsize=8)


def zone_label_points(zones: Zones, n: int = 41) -> FloatArray:
    """(n_zones, 2) points (m) to write each zone's name at: of an ``n`` x ``n`` grid over
    the zone's bounding box and its circles' centres, the point deepest inside the zone
    (largest distance to its boundary; for a concave zone, not the outside centroid).
    """
    out = np.zeros((zones.n_zones, 2))
    for k in range(zones.n_zones):
        z = zones.subset(k)
        c = z.circles
        pts = np.vstack([c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3], *z.polygons])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n))
        cand = np.vstack([c[:, :2], np.stack([gx.ravel(), gy.ravel()], -1)])
        out[k] = cand[int(np.argmin(distance_to_zones(z, cand)))]
    return out
