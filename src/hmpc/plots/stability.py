"""Figures of the chapter 6 stability analysis (thesis figures 6.1 and 6.3-6.7, plus the
idealized-dynamics check and the dense convergence map).

Each function returns a :class:`matplotlib.figure.Figure` built without pyplot (importing
this module never changes the matplotlib backend; saving works headless with
``fig.savefig``) and takes ``ax=`` to draw into given Axes instead;
:func:`hmpc.plots.common.save_figure` writes one as a PNG.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator
from numpy.typing import NDArray

from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.plots.common import figure_of

_DECREASE = "#2ca02c"
_INCREASE = "#d62728"
#: At most this many grid lines per axis in a surface plot (keeps figures fast).
_SURFACE_LINES = 61
#: At most about this many cells per axis in a colour map.
_MAP_CELLS = 360


def _one(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes, bool]:
    if ax is not None:
        return figure_of(ax), ax, False
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(), True


def _many(ax: Sequence[Axes] | None, n: int, figsize: tuple[float, float]
          ) -> tuple[Figure, list[Axes], bool]:
    if ax is not None:
        axes = list(ax)
        if len(axes) != n:
            raise ValueError(f"ax: expected {n} Axes, got {len(axes)}")
        return figure_of(axes[0]), axes, False
    fig = Figure(figsize=figsize)
    return fig, list(fig.subplots(1, n, squeeze=False)[0]), True


def surface(
    theta: FloatArray, y: FloatArray, z: FloatArray, title: str, zlabel: str,
    theta_scale: float = 1.0, theta_label: str = r"heading $\theta$ (rad)", *,
    ax: Axes | None = None,
) -> Figure:
    """A surface z(theta, y) like figures 6.1 and 6.3-6.5.

    Parameters
    ----------
    theta : (Nt,) float array, rad
        Headings.
    y : (Ny,) float array, m
        Distances.
    z : (Ny, Nt) float array
        Values on the grid.
    title : str
        Figure title.
    zlabel : str
        Label of the vertical axis.
    theta_scale : float
        Multiplies theta on the axis (e.g. 1e3 for mrad).
    theta_label : str
        Label of the theta axis.
    ax : Axes3D, optional
        A 3D Axes (``projection="3d"``) to draw into instead of a new figure.
    """
    st = max(1, int(np.ceil(len(theta) / _SURFACE_LINES)))
    sy = max(1, int(np.ceil(len(y) / _SURFACE_LINES)))
    th, yy = np.meshgrid(theta[::st] * theta_scale, y[::sy])
    new = ax is None
    a: Any  # an Axes3D
    if ax is None:
        fig = Figure(figsize=(7.5, 5.5))
        a = fig.add_subplot(projection="3d")
    else:
        fig, a = figure_of(ax), ax
    a.plot_surface(th, yy, z[::sy, ::st], cmap="viridis", linewidth=0, antialiased=False)
    a.set_xlabel(theta_label)
    a.set_ylabel("distance y (m)")
    a.set_zlabel(zlabel, labelpad=14)
    a.set_title(title)
    if new:
        fig.tight_layout()
    return fig


def idealized_check(
    theta: FloatArray, y: FloatArray, dv: FloatArray, dv_stationary: FloatArray,
    opt_theta: FloatArray, opt_y: FloatArray, opt_dv: FloatArray, opt_label: str, *,
    ax: Sequence[Axes] | None = None,
) -> Figure:
    """Section 6.3 check: Delta V of the chosen heading (moving and stationary), and where
    the controller's real heading options fail to decrease C_P near the equilibrium.

    Parameters
    ----------
    theta : (Nt,) float array, rad
        Headings of the moving case.
    y : (Ny,) float array, m
        Distances of the moving case.
    dv : (Ny, Nt) float array
        Delta V of the moving case, any heading allowed.
    dv_stationary : (Ny,) float array
        Equation 6.16 at the chosen heading.
    opt_theta : (Mt,) float array, rad
        Headings near the equilibrium.
    opt_y : (My,) float array, m
        Distances near the equilibrium.
    opt_dv : (My, Mt) float array
        Delta V with the limited option set.
    opt_label : str
        Name of that option set.
    ax : three Axes, optional
        Draw into these instead of a new figure (no figure title then).
    """
    fig, axes, new = _many(ax, 3, (15, 4.6))
    a = axes[0]
    st = max(1, len(theta) // _MAP_CELLS)
    sy = max(1, len(y) // _MAP_CELLS)
    frac = np.mean(dv < 0)
    theta, y_map, dv = theta[::st], y[::sy], dv[::sy, ::st]
    with np.errstate(divide="ignore"):
        mag = np.log10(np.maximum(-dv, 1e-300))
    mag = np.where(dv < 0, mag, np.nan)
    im = a.pcolormesh(theta, y_map, mag, shading="auto", cmap="viridis", vmin=-8)
    fig.colorbar(im, ax=a, label=r"$\log_{10}(-\Delta V)$")
    a.plot(0, 0, "o", color="tab:blue", ms=5)
    a.set_title(f"any heading: $\\Delta V<0$ at {frac:.2%} of the grid")
    a.set_xlabel(r"$\theta_k$ (rad)")
    a.set_ylabel(r"$y_k$ (m)")
    for a in axes:  # at most 5 intervals on each x axis: labels like -3000 never touch
        a.xaxis.set_major_locator(MaxNLocator(5, steps=[1, 2, 5, 10]))
    a = axes[1]
    a.plot(y, dv_stationary, color="tab:blue")
    a.set_title(r"from a stopped UAV (equation 6.16)")
    a.set_xlabel(r"$y_k$ (m)")
    a.set_ylabel(r"$\Delta V$")
    a.grid(alpha=0.3)
    a = axes[2]
    fail = (opt_dv >= 0).astype(float)
    a.pcolormesh(np.rad2deg(opt_theta), opt_y, fail, shading="auto",
                 cmap=ListedColormap([_DECREASE, _INCREASE]), vmin=0, vmax=1)
    a.set_title(f"{opt_label}: red = no decrease")
    a.set_xlabel(r"$\theta_k$ (deg)")
    a.set_ylabel(r"$y_k$ (m)")
    if new:
        fig.suptitle("Section 6.3, idealized dynamics: the controller's choice decreases $C_P$")
        fig.tight_layout()
    return fig


def transitions(
    theta0: FloatArray, y0: FloatArray, theta1: FloatArray, y1: FloatArray,
    decreasing: NDArray[np.bool_], *, ax: Axes | None = None,
) -> Figure:
    """Figure 6.6: single-step transitions, circles at k, dots at k + 1, green = decreasing.

    Parameters
    ----------
    theta0 : (N,) float array, rad
        Headings at k.
    y0 : (N,) float array, m
        Distances at k.
    theta1 : (N,) float array, rad
        Headings at k + 1 (drawn unwrapped next to theta0).
    y1 : (N,) float array, m
        Distances at k + 1.
    decreasing : (N,) bool array
        Whether C_P decreased.
    ax : Axes, optional
        Draw into this Axes instead of a new figure.
    """
    t1 = theta0 + wrap_angle(theta1 - theta0)
    fig, ax, new = _one(ax, (8, 6.5))
    segs = np.stack([np.stack([theta0, y0], -1), np.stack([t1, y1], -1)], axis=1)
    colors = [_DECREASE if d else _INCREASE for d in decreasing]
    ax.add_collection(LineCollection(list(segs), colors=colors, linewidths=0.8))
    ax.scatter(theta0, y0, s=14, facecolors="none", edgecolors=colors, linewidths=0.7)
    ax.scatter(t1, y1, s=3, c=colors)
    ax.set_xlim(-np.pi - 0.3, np.pi + 0.3)
    ax.set_ylim(y0.min() * 1.05, y0.max() * 1.05)
    ax.set_xlabel(r"heading $\theta$ (rad)")
    ax.set_ylabel("distance y (m)")
    ax.set_title(f"Figure 6.6: single-step transitions (brute force), "
                 f"{np.mean(decreasing):.1%} decreasing")
    handles = [
        Line2D([], [], ls="none", marker="o", mfc="none", mec="0.3", ms=5, label="state at k"),
        Line2D([], [], ls="none", marker="o", color="0.3", ms=2.5, label="state at k + 1"),
        Line2D([], [], color=_DECREASE, lw=1.2, label="$C_P$ decreases"),
        Line2D([], [], color=_INCREASE, lw=1.2, label="$C_P$ does not decrease"),
    ]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4,
              fontsize=8, frameon=False)
    if new:
        fig.tight_layout()
    return fig


def trajectories(theta: FloatArray, y: FloatArray, cost: FloatArray, *,
                 ax: Axes | None = None) -> Figure:
    """Figure 6.7: (theta, y) trajectories to convergence, red where C_P increases.

    Parameters
    ----------
    theta : (K + 1, N) float array, rad
        Headings.
    y : (K + 1, N) float array, m
        Distances.
    cost : (K + 1, N) float array
        C_P along the trajectories.
    ax : Axes, optional
        Draw into this Axes instead of a new figure.
    """
    th = np.unwrap(theta, axis=0)
    fig, ax, new = _one(ax, (8, 6.5))
    for i in range(th.shape[1]):
        pts = np.stack([th[:, i], y[:, i]], -1)
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        up = cost[1:, i] >= cost[:-1, i]
        colors = np.where(up, _INCREASE, "0.35")
        ax.add_collection(LineCollection(list(segs), colors=list(colors), linewidths=0.9))
    ax.plot(th[0], y[0], "o", color="k", ms=4, label="start")
    ax.plot(0, 0, "o", color="tab:blue", ms=7, label="equilibrium")
    ax.autoscale()
    ax.set_xlabel(r"heading $\theta$ (rad)")
    ax.set_ylabel("distance y (m)")
    ax.set_title(f"Figure 6.7: {th.shape[1]} trajectories (brute force), red: $C_P$ increasing")
    ax.legend(loc="center left")
    if new:
        fig.tight_layout()
    return fig


def convergence_map(
    theta: FloatArray, y: FloatArray, steps: dict[str, IntArray], dt: float, *,
    ax: Sequence[Axes] | None = None,
) -> Figure:
    """Steps to convergence from every start of a dense grid; failures marked with x.

    Parameters
    ----------
    theta : (Nt,) float array, rad
        Starting headings.
    y : (Ny,) float array, m
        Starting distances.
    steps : name -> (Ny, Nt) int array
        Steps needed, -1 where the trajectory does not converge.
    dt : float, s
        Controller step, for the colour bar's second unit.
    ax : one Axes per entry of ``steps``, optional
        Draw into these instead of a new figure.
    """
    fig, axes, new = _many(ax, len(steps), (6.5 * len(steps), 5.2))
    vmax = max(int(s.max()) for s in steps.values())
    for a, (name, s) in zip(axes, steps.items(), strict=True):
        im = a.pcolormesh(theta, y, np.where(s >= 0, s, np.nan), shading="auto",
                          cmap="magma_r", vmin=0, vmax=max(vmax, 1))
        bad = s < 0
        if bad.any():
            tt, yy = np.meshgrid(theta, y)
            a.plot(tt[bad], yy[bad], "x", color="tab:cyan", ms=4, label="does not converge")
            a.legend(loc="upper right")
        a.set_title(f"{name}: {np.mean(s >= 0):.2%} of {s.size:,} starts converge")
        a.set_xlabel(r"$\theta_0$ (rad)")
        a.set_ylabel(r"$y_0$ (m)")
        fig.colorbar(im, ax=a, label=f"steps to convergence (x {dt:g} s)")
    if new:
        fig.tight_layout()
    return fig
