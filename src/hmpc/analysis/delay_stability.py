"""Chapter 6's stability test with a command delay (issue 14, item 6; not in the thesis).

The fixed-wing one-step-ahead controller of section 6.4 (C_P only, on the x-axis leg,
:class:`hmpc.analysis.stability.OneStepController`) chooses a transverse acceleration every
T = 3 s.  With a command latency ``d`` the choice made at kT is flown from kT + d; until
then the UAV flies the choice before it.  Two controllers:

- **naive**: it chooses from the state at kT, as if there were no delay;
- **predictive** (what :mod:`hmpc.sim.simulation` does, :func:`hmpc.world.delays.predicted_state`):
  it chooses from the state predicted to kT + d under the pending choices.  That is the
  state the choice is applied to, so the closed loop sampled at kT + d is the undelayed
  loop: every chapter-6 margin holds unchanged, for every d.

:func:`follow_delayed` runs either from many starts; :func:`converged_fraction` is the dense
convergence test of docs/stability.md (C_P <= tolerance for ``hold`` consecutive steps
within the horizon); :func:`delay_margin` the largest delay at which the naive controller
still converges from every start of a grid.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from hmpc.analysis.stability import (
    OneStepController,
    StabilityParams,
    TurnTable,
    convergence_steps,
    cost_p,
)
from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray
from hmpc.world.dynamics import coordinated_turn, velocity


def arc(theta: FloatArray, y: FloatArray, accel: FloatArray, tau: float,
        params: StabilityParams) -> tuple[FloatArray, FloatArray]:
    """(theta, y) after flying transverse acceleration ``accel`` (m/s^2) for ``tau`` s at
    v_M (equation 5.1); theta in rad, wrapped to [-pi, pi), y in m.
    """
    if tau == 0:
        return theta, y
    pos = np.stack([np.zeros_like(y), y], axis=-1)
    vel = velocity(theta, np.full_like(theta, params.v_m))
    pos_n, vel_n = coordinated_turn(pos, vel, accel, tau)
    return wrap_angle(np.arctan2(vel_n[..., 1], vel_n[..., 0])), pos_n[..., 1]


@dataclass(frozen=True)
class DelayedRun:
    """Closed-loop trajectories with a command delay, sampled at the controller ticks kT.

    Attributes
    ----------
    theta, y, cost : (K + 1, N) float arrays
        Heading (rad), cross-track distance (m) and C_P at kT.
    theta_eff, y_eff : (K + 1, N) float arrays
        The same at kT + d, the times the choices take effect (NaN past the horizon).
    """

    theta: FloatArray
    y: FloatArray
    cost: FloatArray
    theta_eff: FloatArray
    y_eff: FloatArray


def follow_delayed(theta0: FloatArray, y0: FloatArray, table: TurnTable,
                   params: StabilityParams, n_steps: int, delay_s: float,
                   predictive: bool) -> DelayedRun:
    """Run the section 6.4 controller with a command latency of ``delay_s`` (s, >= 0).

    Before the first choice takes effect (at d) each UAV flies straight (acceleration 0)
    from its start.  The tick times kT and the effect times kT + d interleave; between two
    such instants the acceleration is constant, so the motion is exact arcs.
    """
    if not (np.isfinite(delay_s) and delay_s >= 0):
        raise ValueError(f"delay_s must be finite and >= 0, got {delay_s}")
    dt = params.dt_fixed_wing
    ctl = OneStepController(table, params)
    th, yy = wrap_angle(np.asarray(theta0, float)), np.asarray(y0, float)
    n = len(th)
    out_t = np.full((n_steps + 1, n), np.nan)
    out_y, eff_t, eff_y = (np.full_like(out_t, np.nan) for _ in range(3))
    a_now = np.zeros(n)
    # (effect time, acceleration, the tick that chose it), in time order
    pending: deque[tuple[float, FloatArray, int]] = deque()
    t = 0.0
    for k in range(n_steps + 1):
        tk = k * dt
        # the choices due by tk take effect first (as hmpc.sim.simulation's apply_due)
        while pending and pending[0][0] <= tk:
            te, a, kk = pending.popleft()
            th, yy = arc(th, yy, a_now, te - t, params)
            t, a_now = te, a
            eff_t[kk], eff_y[kk] = th, yy
        th, yy = arc(th, yy, a_now, tk - t, params)
        t = tk
        out_t[k], out_y[k] = th, yy
        if k == n_steps:
            break
        if predictive and delay_s > 0:
            pt, py, now, a_p = th, yy, tk, a_now
            for te, a, _ in pending:
                pt, py = arc(pt, py, a_p, te - now, params)
                a_p, now = a, te
            pt, py = arc(pt, py, a_p, tk + delay_s - now, params)
            j = ctl.choose(pt, py)
        else:
            j = ctl.choose(th, yy)
        if delay_s == 0:
            a_now = table.accel[j]
            eff_t[k], eff_y[k] = th, yy
        else:
            pending.append((tk + delay_s, table.accel[j], k))
    cost = np.asarray(cost_p(out_t, out_y, params))
    return DelayedRun(theta=out_t, y=out_y, cost=cost, theta_eff=eff_t, y_eff=eff_y)


def converged_fraction(run: DelayedRun, tolerance: float = 0.01, hold: int = 50) -> float:
    """Fraction of the starts whose C_P (at the ticks) stays <= ``tolerance`` for ``hold``
    consecutive steps within the horizon (docs/stability.md's test).
    """
    return float(np.mean(convergence_steps(run.cost, tolerance, hold) >= 0))


def start_grid(n_theta: int, n_y: int, y_max: float = 3600.0) -> tuple[FloatArray, FloatArray]:
    """Starts (theta0, y0) on an n_theta x n_y grid over [-pi, pi) x [-y_max, y_max] m."""
    th = -np.pi + 2 * np.pi * np.arange(n_theta) / n_theta
    yy = np.linspace(-y_max, y_max, n_y)
    g_t, g_y = np.meshgrid(th, yy, indexing="ij")
    return g_t.ravel(), g_y.ravel()


def delay_margin(table: TurnTable, params: StabilityParams, theta0: FloatArray,
                 y0: FloatArray, n_steps: int, step_s: float = 0.25,
                 max_s: float = 12.0) -> float:
    """The largest delay on the grid 0, step_s, 2 step_s, ... (up to ``max_s``) up to which
    the naive controller converges from every start; inf if it does up to ``max_s``.
    """
    d = 0.0
    last = -np.inf
    while d <= max_s + 1e-12:
        run = follow_delayed(theta0, y0, table, params, n_steps, d, predictive=False)
        if converged_fraction(run) < 1.0:
            return last
        last = d
        d += step_s
    return np.inf
