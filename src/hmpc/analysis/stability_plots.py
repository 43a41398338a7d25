"""Figures of the chapter 6 stability analysis (thesis figures 6.1 and 6.3-6.7, plus the
idealized-dynamics check and the dense convergence map).  Headless (matplotlib Agg).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_DECREASE = "#2ca02c"
_INCREASE = "#d62728"
#: At most this many grid lines per axis in a surface plot (keeps figures fast).
_SURFACE_LINES = 61
#: At most about this many cells per axis in a colour map.
_MAP_CELLS = 360


def _save(fig: plt.Figure, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def surface(
    path: Path, theta: FloatArray, y: FloatArray, z: FloatArray, title: str, zlabel: str,
    theta_scale: float = 1.0, theta_label: str = r"heading $\theta$ (rad)",
) -> None:
    """A surface z(theta, y) like figures 6.1 and 6.3-6.5.

    Parameters
    ----------
    path : Path
        PNG to write.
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
    """
    st = max(1, int(np.ceil(len(theta) / _SURFACE_LINES)))
    sy = max(1, int(np.ceil(len(y) / _SURFACE_LINES)))
    th, yy = np.meshgrid(theta[::st] * theta_scale, y[::sy])
    fig = plt.figure(figsize=(7.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(th, yy, z[::sy, ::st], cmap="viridis", linewidth=0, antialiased=False)
    ax.set_xlabel(theta_label)
    ax.set_ylabel("distance y (m)")
    ax.set_zlabel(zlabel, labelpad=14)
    ax.set_title(title)
    fig.tight_layout()
    _save(fig, path)


def idealized_check(
    path: Path, theta: FloatArray, y: FloatArray, dv: FloatArray, dv_stationary: FloatArray,
    opt_theta: FloatArray, opt_y: FloatArray, opt_dv: FloatArray, opt_label: str,
) -> None:
    """Section 6.3 check: Delta V of the chosen heading (moving and stationary), and where
    the controller's real heading options fail to decrease C_P near the equilibrium.

    Parameters
    ----------
    path : Path
        PNG to write.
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
    """
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    st = max(1, len(theta) // _MAP_CELLS)
    sy = max(1, len(y) // _MAP_CELLS)
    frac = np.mean(dv < 0)
    theta, y_map, dv = theta[::st], y[::sy], dv[::sy, ::st]
    with np.errstate(divide="ignore"):
        mag = np.log10(np.maximum(-dv, 1e-300))
    mag = np.where(dv < 0, mag, np.nan)
    im = ax.pcolormesh(theta, y_map, mag, shading="auto", cmap="viridis", vmin=-8)
    fig.colorbar(im, ax=ax, label=r"$\log_{10}(-\Delta V)$")
    ax.plot(0, 0, "o", color="tab:blue", ms=5)
    ax.set_title(f"any heading: $\\Delta V<0$ at {frac:.2%} of the grid")
    ax.set_xlabel(r"$\theta_k$ (rad)")
    ax.set_ylabel(r"$y_k$ (m)")
    ax = axes[1]
    ax.plot(y, dv_stationary, color="tab:blue")
    ax.set_title(r"from a stopped UAV (equation 6.16)")
    ax.set_xlabel(r"$y_k$ (m)")
    ax.set_ylabel(r"$\Delta V$")
    ax.grid(alpha=0.3)
    ax = axes[2]
    fail = (opt_dv >= 0).astype(float)
    ax.pcolormesh(np.rad2deg(opt_theta), opt_y, fail, shading="auto",
                  cmap=matplotlib.colors.ListedColormap([_DECREASE, _INCREASE]), vmin=0, vmax=1)
    ax.set_title(f"{opt_label}: red = no decrease")
    ax.set_xlabel(r"$\theta_k$ (deg)")
    ax.set_ylabel(r"$y_k$ (m)")
    fig.suptitle("Section 6.3, idealized dynamics: the controller's choice decreases $C_P$")
    fig.tight_layout()
    _save(fig, path)


def transitions(
    path: Path, theta0: FloatArray, y0: FloatArray, theta1: FloatArray, y1: FloatArray,
    decreasing: NDArray[np.bool_],
) -> None:
    """Figure 6.6: single-step transitions, circles at k, dots at k + 1, green = decreasing.

    Parameters
    ----------
    path : Path
        PNG to write.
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
    """
    t1 = theta0 + np.angle(np.exp(1j * (theta1 - theta0)))
    fig, ax = plt.subplots(figsize=(8, 6.5))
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
    fig.tight_layout()
    _save(fig, path)


def trajectories(path: Path, theta: FloatArray, y: FloatArray, cost: FloatArray) -> None:
    """Figure 6.7: (theta, y) trajectories to convergence, red where C_P increases.

    Parameters
    ----------
    path : Path
        PNG to write.
    theta : (K + 1, N) float array, rad
        Headings.
    y : (K + 1, N) float array, m
        Distances.
    cost : (K + 1, N) float array
        C_P along the trajectories.
    """
    th = np.unwrap(theta, axis=0)
    fig, ax = plt.subplots(figsize=(8, 6.5))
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
    fig.tight_layout()
    _save(fig, path)


def convergence_map(
    path: Path, theta: FloatArray, y: FloatArray, steps: dict[str, IntArray], dt: float,
) -> None:
    """Steps to convergence from every start of a dense grid; failures marked with x.

    Parameters
    ----------
    path : Path
        PNG to write.
    theta : (Nt,) float array, rad
        Starting headings.
    y : (Ny,) float array, m
        Starting distances.
    steps : name -> (Ny, Nt) int array
        Steps needed, -1 where the trajectory does not converge.
    dt : float, s
        Controller step, for the colour bar's second unit.
    """
    fig, axes = plt.subplots(1, len(steps), figsize=(6.5 * len(steps), 5.2), squeeze=False)
    vmax = max(int(s.max()) for s in steps.values())
    for ax, (name, s) in zip(axes[0], steps.items(), strict=True):
        im = ax.pcolormesh(theta, y, np.where(s >= 0, s, np.nan), shading="auto",
                           cmap="magma_r", vmin=0, vmax=max(vmax, 1))
        bad = s < 0
        if bad.any():
            tt, yy = np.meshgrid(theta, y)
            ax.plot(tt[bad], yy[bad], "x", color="tab:cyan", ms=4, label="does not converge")
            ax.legend(loc="upper right")
        ax.set_title(f"{name}: {np.mean(s >= 0):.2%} of {s.size:,} starts converge")
        ax.set_xlabel(r"$\theta_0$ (rad)")
        ax.set_ylabel(r"$y_0$ (m)")
        fig.colorbar(im, ax=ax, label=f"steps to convergence (x {dt:g} s)")
    fig.tight_layout()
    _save(fig, path)
