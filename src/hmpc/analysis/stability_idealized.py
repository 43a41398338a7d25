"""Stability of the idealized UAV's one-step-ahead controller under C_P (thesis section 6.3).

The state ``(theta, y)``, the x-axis leg and the parameters are those of
:mod:`hmpc.analysis.stability`; the idealized UAV flies straight for T at the chosen
heading (equation 6.8).  :func:`idealized_best_control` is the controller the proof
assumes (any heading), :func:`idealized_delta_v` its Delta V, :func:`idealized_option_delta_v`
that of the discrete options, :func:`idealized_stall_band` where the options stall;
:func:`equation_6_13` and :func:`equation_6_16` are the thesis's closed forms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hmpc.analysis.stability import X_AXIS_LEG, StabilityParams, cost_p
from hmpc.control.costs import path_cost
from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray
from hmpc.world.dynamics import velocity


def idealized_transition(
    y: FloatArray | float, heading: FloatArray | float, speed: FloatArray | float, dt: float
) -> tuple[FloatArray, FloatArray]:
    """Equation 6.8: the heading is set at once to theta_{k+1}, then the UAV flies straight.

    ``speed`` is v_M, or 0 for the stop option.  x does not enter C_P and is left out.

    Returns
    -------
    y_next : (...) float array, m
    vel_next : (..., 2) float array, m/s
    """
    vel = velocity(np.asarray(heading, float), np.asarray(speed, float))
    return np.asarray(np.asarray(y, float) + vel[..., 1] * dt), vel


def _idealized_next_cost(
    y: FloatArray, heading: FloatArray, speed: FloatArray | float, params: StabilityParams
) -> FloatArray:
    y_next, vel = idealized_transition(y, heading, speed, params.dt_idealized)
    q = np.stack([np.zeros_like(y_next), y_next], axis=-1)
    return path_cost(q, vel, X_AXIS_LEG, params.v_m, params.k_d, params.k_v)


@dataclass(frozen=True)
class IdealizedChoice:
    """The section 6.3 controller's choice for each cross-track distance.

    Attributes
    ----------
    heading : (N,) float array, rad
        theta_{k+1} (meaningless where ``stop``).
    stop : (N,) bool array
        Whether stopping is the cheapest option.
    cost_next : (N,) float array
        V_{k+1}.
    """

    heading: FloatArray
    stop: NDArray[np.bool_]
    cost_next: FloatArray


def idealized_best_control(
    y: FloatArray, params: StabilityParams, resolution: float = np.deg2rad(0.1),
    refine_iterations: int = 60,
) -> IdealizedChoice:
    """The control of section 6.3's controller: any heading theta_{k+1}, or stop.

    Under equation 6.8 the next state does not depend on theta_k, so neither does the
    choice.  Headings are searched every ``resolution`` over [-pi, pi) (0 included), and
    the best one is refined by golden-section search within one grid step, so the result
    is the minimizer "to within the resolution of the search" the proof relies on.

    Parameters
    ----------
    y : (N,) float array, m
        Cross-track distances y_k.
    params : StabilityParams
        Weights, v_M and T.
    resolution : float, rad
        Step of the heading search.
    refine_iterations : int
        Golden-section iterations (60 narrow a step to below 1e-12 rad).
    """
    if not 0 < resolution <= np.pi / 2:
        raise ValueError(f"resolution must be in (0, pi/2] rad, got {resolution}")
    y = np.asarray(y, dtype=float)
    n = int(round(2 * np.pi / resolution))
    grid = 2 * np.pi * (np.arange(n) - n // 2) / n  # 0 exactly at n // 2
    costs = _idealized_next_cost(y[:, None], grid[None, :], params.v_m, params)
    j = np.argmin(costs, axis=1)
    best = grid[j]
    best_cost = costs[np.arange(len(y)), j]
    step = 2 * np.pi / n

    def f(h: FloatArray) -> FloatArray:
        return _idealized_next_cost(y, h, params.v_m, params)

    g = (np.sqrt(5.0) - 1.0) / 2.0
    lo, hi = best - step, best + step
    for _ in range(refine_iterations):
        c, d = hi - g * (hi - lo), lo + g * (hi - lo)
        left = f(c) < f(d)
        hi = np.where(left, d, hi)
        lo = np.where(left, lo, c)
    mid = 0.5 * (lo + hi)
    refined = f(mid)
    better = refined < best_cost
    heading = np.where(better, mid, best)
    moving_cost = np.where(better, refined, best_cost)
    stop_cost = cost_p(0.0, y, params, speed=0.0)
    stop = stop_cost < moving_cost
    return IdealizedChoice(
        heading=np.asarray(wrap_angle(heading)),
        stop=np.asarray(stop),
        cost_next=np.asarray(np.where(stop, stop_cost, moving_cost)),
    )


def idealized_delta_v(
    theta: FloatArray, y: FloatArray, params: StabilityParams,
    resolution: float = np.deg2rad(0.1),
) -> tuple[FloatArray, FloatArray]:
    """Delta V of the section 6.3 controller on a (y, theta) grid, moving and stationary.

    Parameters
    ----------
    theta : (Nt,) float array, rad
        Headings theta_k.
    y : (Ny,) float array, m
        Cross-track distances y_k.
    params : StabilityParams
        Weights, v_M and T.
    resolution : float, rad
        Heading search step of :func:`idealized_best_control`.

    Returns
    -------
    moving : (Ny, Nt) float array
        Delta V from a UAV at speed v_M and heading theta_k (equation 6.13 at the choice).
    stationary : (Ny,) float array
        Delta V from a stopped UAV (equation 6.16 at the choice).
    """
    choice = idealized_best_control(np.asarray(y, float), params, resolution)
    th, yy = np.meshgrid(np.asarray(theta, float), np.asarray(y, float))
    moving = choice.cost_next[:, None] - cost_p(th, yy, params)
    stationary = choice.cost_next - cost_p(0.0, y, params, speed=0.0)
    return np.asarray(moving), np.asarray(stationary)


def idealized_option_delta_v(
    theta: FloatArray, y: FloatArray, heading_changes: FloatArray, allow_stop: bool,
    params: StabilityParams,
) -> FloatArray:
    """Delta V on a (y, theta) grid when only ``theta_k + heading_changes`` (or stop) exist.

    This is the option set hmpc's chapter 4 controller really has
    (:attr:`hmpc.world.dynamics.IdealizedDynamics.heading_changes`), not any heading.

    Returns
    -------
    (Ny, Nt) float array
    """
    th, yy = np.meshgrid(np.asarray(theta, float), np.asarray(y, float))
    heads = th[..., None] + np.asarray(heading_changes, float)
    best = _idealized_next_cost(yy[..., None], heads, params.v_m, params).min(axis=-1)
    if allow_stop:
        best = np.minimum(best, cost_p(0.0, yy, params, speed=0.0))
    return np.asarray(best - cost_p(th, yy, params))


def idealized_stall_band(increment: float, params: StabilityParams) -> float:
    """Half-width y* (m) of the band where heading options ``k * increment`` stall.

    Flying parallel to the leg (theta = 0) at 0 < |y| < y*, keeping the heading gives
    Delta V = 0 and turning by +-increment towards the leg gives (equation 6.13)
    ``k_d (v T s)^2 - 2 k_d |y| v T s + k_v v^2 (1 - c)^2 > 0`` (s, c: sine and cosine of
    the increment; larger turns cost more still), so such a state never converges:
    ``y* = (k_d (v T s)^2 + k_v v^2 (1 - c)^2) / (2 k_d v T s)``.
    """
    p = params
    s, c, vt = np.sin(increment), np.cos(increment), p.v_m * p.dt_idealized
    return float((p.k_d * (vt * s) ** 2 + p.k_v * p.v_m**2 * (1 - c) ** 2) / (2 * p.k_d * vt * s))


def equation_6_13(
    theta_k: FloatArray, theta_next: FloatArray, y: FloatArray, params: StabilityParams
) -> FloatArray:
    """Equation 6.13: Delta V at constant speed v_M for heading theta_{k+1}."""
    p, t = params, params.dt_idealized
    s = np.sin(theta_next)
    return np.asarray(
        p.k_d * (p.v_m**2 * t**2 * s**2 + 2 * y * p.v_m * t * s)
        + p.k_v * p.v_m**2 * ((np.cos(theta_next) ** 2 - np.cos(theta_k) ** 2)
                              - 2 * (np.cos(theta_next) - np.cos(theta_k)))
    )


def equation_6_16(theta_next: FloatArray, y: FloatArray, params: StabilityParams) -> FloatArray:
    """Equation 6.16: Delta V from a stationary UAV for heading theta_{k+1}."""
    p, t = params, params.dt_idealized
    s, c = np.sin(theta_next), np.cos(theta_next)
    return np.asarray(p.k_d * (p.v_m**2 * t**2 * s**2 + 2 * y * p.v_m * t * s)
                      + p.k_v * p.v_m**2 * (c**2 - 2 * c))
