"""Stability of the one-step-ahead controller under the path cost C_P (thesis chapter 6).

The planner leg is the x axis (section 6.3, "without loss of generality"), so the part of a
UAV's state that C_P sees is ``(theta, y)``: heading theta (rad, from +x counter-clockwise,
wrapped to [-pi, pi)) and cross-track distance y (m, positive left of the leg).  C_P is
:func:`hmpc.control.costs.path_cost` on that leg; it is the Lyapunov function,
V_k = C_P(k) (equation 6.10) and Delta V_k = V_{k+1} - V_k (equation 6.11).

- Section 6.3 (idealized UAV, equation 6.8), in :mod:`hmpc.analysis.stability_idealized`:
  :func:`~hmpc.analysis.stability_idealized.idealized_best_control`,
  :func:`~hmpc.analysis.stability_idealized.idealized_delta_v`,
  :func:`~hmpc.analysis.stability_idealized.idealized_option_delta_v`,
  :func:`~hmpc.analysis.stability_idealized.idealized_stall_band`.
- Section 6.4 (coordinated turn, equation 5.1): :func:`turn_table`,
  :class:`OneStepController` (the brute force of figures 6.5-6.7 and the 11-option
  controller), :func:`follow`, :func:`convergence_steps`, and the approximations
  :func:`equation_6_34`, :func:`equation_6_35`.

The command ``hmpc stability`` (:mod:`hmpc.analysis.stability_report`) runs them all on
the thesis's grids; :mod:`hmpc.plots.stability` draws figures 6.1-6.7.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hmpc.control.costs import path_cost
from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.linalg import matmul
from hmpc.world.dynamics import coordinated_turn, velocity

#: The planner leg of chapter 6: the x axis, directed towards +x.
X_AXIS_LEG = np.array([[0.0, 0.0], [1.0, 0.0]])

#: Two separable scores closer than this are re-ranked with path_cost itself (see
#: :class:`OneStepController`); the scores' rounding error is below 1e-10 on the domain.
_TIE_TOLERANCE = 1e-9

#: Rows x options scored at once.  Small blocks stay in cache and keep each product below
#: OpenBLAS's multithreading threshold (65536 x 4 multiply-adds): on a busy machine the
#: threaded product was several times slower, in CPU and in wall time.
_BLOCK_ELEMENTS = 36_000


@dataclass(frozen=True)
class StabilityParams:
    """The thesis's chapter 6 parameters.

    Attributes
    ----------
    k_d : float, 1/m^2
        C_d weight (0.001).
    k_v : float, s^2/m^2
        C_v weight (3.6).
    v_m : float, m/s
        Cruise (and maximum) speed v_M (30).
    dt_idealized : float, s
        T of equation 6.8.  Section 6.3 leaves it open (the step is "the time between
        consecutive measurements"); 2.5 s is the controller's prediction time (section 4.5).
        The proof holds for any T > 0.
    dt_fixed_wing : float, s
        T of equation 5.1: the chapter 5 controller runs every 3 s (section 5.2).
    """

    k_d: float = 0.001
    k_v: float = 3.6
    v_m: float = 30.0
    dt_idealized: float = 2.5
    dt_fixed_wing: float = 3.0

    def __post_init__(self) -> None:
        for name in ("k_d", "k_v", "v_m", "dt_idealized", "dt_fixed_wing"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")


def cost_p(
    theta: FloatArray | float,
    y: FloatArray | float,
    params: StabilityParams,
    speed: FloatArray | float | None = None,
) -> FloatArray:
    """C_P of a UAV at cross-track ``y`` with heading ``theta`` (path_cost on the x axis).

    At ``speed = v_M`` (the default) this is equation 6.7,
    ``k_d y^2 + k_v v_M^2 (1 - cos theta)^2``; at speed 0 it is the stationary cost of
    equation 6.15, ``k_d y^2 + k_v v_M^2``.

    Parameters
    ----------
    theta : float or (...) array, rad
        Heading, broadcast with ``y`` and ``speed``.
    y : float or (...) array, m
        Cross-track distance.
    params : StabilityParams
        k_d, k_v, v_M.
    speed : float or (...) array, m/s, optional
        v_M if not given.
    """
    spd = params.v_m if speed is None else speed
    th, yy, sp = np.broadcast_arrays(np.asarray(theta, float), np.asarray(y, float),
                                     np.asarray(spd, float))
    q = np.stack([np.zeros_like(yy), yy], axis=-1)
    return path_cost(q, velocity(th, sp), X_AXIS_LEG, params.v_m, params.k_d, params.k_v)


# --------------------------------------------------------------------------- section 6.4


def brute_force_accelerations(a_max: float = 5.0, step: float = 0.01) -> FloatArray:
    """The accelerations of figures 6.5-6.7: -a_max to a_max in ``step`` (1001 values), m/s^2."""
    n = int(round(a_max / step))
    return np.asarray(np.arange(-n, n + 1) * step)


@dataclass(frozen=True)
class TurnTable:
    """One controller step of equation 5.1 per acceleration, from (0, 0) at heading 0.

    Equation 5.1 commutes with rotations, so the step from heading theta is this one
    rotated by theta (:class:`OneStepController` uses that to score every option at once).

    Attributes
    ----------
    accel : (M,) float array, m/s^2
    displacement : (M, 2) float array, m
    velocity : (M, 2) float array, m/s
    dt : float, s
    """

    accel: FloatArray
    displacement: FloatArray
    velocity: FloatArray
    dt: float


def turn_table(accel: FloatArray, params: StabilityParams) -> TurnTable:
    """The coordinated turn (equation 5.1) of each acceleration over T = ``dt_fixed_wing``."""
    a = np.asarray(accel, dtype=float)
    if a.ndim != 1 or len(a) == 0:
        raise ValueError(f"accel must be a non-empty 1-D array, got shape {a.shape}")
    start_v = np.broadcast_to([params.v_m, 0.0], (len(a), 2))
    disp, vel = coordinated_turn(np.zeros((len(a), 2)), start_v, a, params.dt_fixed_wing)
    return TurnTable(accel=a, displacement=disp, velocity=vel, dt=params.dt_fixed_wing)


def fixed_wing_step(
    theta: FloatArray, y: FloatArray, accel: FloatArray, params: StabilityParams
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """One controller step of equation 5.1 from ``(theta, y)`` at speed v_M.

    Returns
    -------
    theta_next : (...) float array, rad, in [-pi, pi)
    y_next : (...) float array, m
    cost_next : (...) float array
        V_{k+1} = C_P(theta_next, y_next).
    """
    th, yy, a = np.broadcast_arrays(np.asarray(theta, float), np.asarray(y, float),
                                    np.asarray(accel, float))
    pos = np.stack([np.zeros_like(yy), yy], axis=-1)
    vel = velocity(th, np.full_like(th, params.v_m))
    pos_n, vel_n = coordinated_turn(pos, vel, a, params.dt_fixed_wing)
    cost = path_cost(pos_n, vel_n, X_AXIS_LEG, params.v_m, params.k_d, params.k_v)
    return wrap_angle(np.arctan2(vel_n[..., 1], vel_n[..., 0])), pos_n[..., 1], cost


def option_costs(
    theta: FloatArray, y: FloatArray, accel: FloatArray, params: StabilityParams
) -> FloatArray:
    """V_{k+1} of every option: (N, M) from (N,) states and (M,) accelerations (direct)."""
    th = np.asarray(theta, float)[:, None]
    yy = np.asarray(y, float)[:, None]
    return fixed_wing_step(th, yy, np.asarray(accel, float)[None, :], params)[2]


def _score_matrix(table: TurnTable, params: StabilityParams) -> FloatArray:
    """Option factors G (7, M) of the separable score (see :func:`_separable_scores`)."""
    kd, kv, vm = params.k_d, params.k_v, params.v_m
    dx, dy = table.displacement[:, 0], table.displacement[:, 1]
    vx, vy = table.velocity[:, 0], table.velocity[:, 1]
    return np.stack([
        2 * kd * dx, 2 * kd * dy,
        kd * dx**2 + kv * vy**2, 2 * kd * dx * dy - 2 * kv * vx * vy, kd * dy**2 + kv * vx**2,
        -2 * kv * vm * vx, 2 * kv * vm * vy,
    ])


def _separable_scores(
    theta: FloatArray, y: FloatArray, g: FloatArray, out: FloatArray | None = None
) -> FloatArray:
    """V_{k+1} - k_d y^2 - k_v v_M^2 for every (state, option), as one matrix product.

    From heading theta the option moves the UAV by R(theta) D and gives it velocity
    R(theta) W (D, W from the turn table), so with (s, c) = (sin theta, cos theta)
    ``y_{k+1} = y + s D_x + c D_y`` and ``xdot_{k+1} = c W_x - s W_y``; expanding
    equation 6.6 gives state factors (y s, y c, s^2, s c, c^2, c, s) times option factors.
    """
    s, c = np.sin(theta), np.cos(theta)
    f = np.stack([y * s, y * c, s * s, s * c, c * c, c, s], axis=1)
    return matmul(f, g, out=out)


class OneStepController:
    """The section 6.4 one-step-ahead controller with C_P only, over a fixed option set.

    :meth:`choose` is the brute force of figures 6.5-6.7 with the 1001-option table, and
    hmpc's controller with :data:`hmpc.world.dynamics.FIXED_WING_ACCELERATIONS`.  Options are
    ranked by the separable score of :func:`_separable_scores` (one matrix product instead
    of equation 5.1 per option); rows whose two best scores lie within 1e-9 (ties, or
    rounding) are ranked again by path_cost itself (:func:`option_costs`), so the choice is
    the argmin of path_cost over all options (the first index on exact ties).
    """

    def __init__(self, table: TurnTable, params: StabilityParams) -> None:
        self.table = table
        self.params = params
        self._g = _score_matrix(table, params)
        m = len(table.accel)
        self._rows = max(1, _BLOCK_ELEMENTS // m)
        self._work = np.empty((self._rows, m))  # reused across blocks and calls

    def choose(self, theta: FloatArray, y: FloatArray) -> IntArray:
        """Index into ``table.accel`` of the option with the least V_{k+1}.

        Parameters
        ----------
        theta : (N,) float array, rad
            Headings theta_k.
        y : (N,) float array, m
            Cross-track distances y_k.
        """
        theta = np.asarray(theta, dtype=float)
        y = np.asarray(y, dtype=float)
        m = self._g.shape[1]
        out = np.empty(len(theta), dtype=np.int64)
        for start in range(0, len(theta), self._rows):
            sl = slice(start, start + self._rows)
            scores = self._work[: len(theta[sl])]
            _separable_scores(theta[sl], y[sl], self._g, out=scores)
            j = np.argmin(scores, axis=1)
            if m > 1:
                r = np.arange(len(j))
                best = scores[r, j]
                scores[r, j] = np.inf
                close = np.nonzero(scores.min(axis=1) - best <= _TIE_TOLERANCE)[0]
                if len(close):
                    exact = option_costs(theta[sl][close], y[sl][close], self.table.accel,
                                         self.params)
                    j[close] = np.argmin(exact, axis=1)
            out[sl] = j
        return out

    def step(self, theta: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The controller's step: (theta_{k+1}, y_{k+1}, V_{k+1}) under the chosen option."""
        j = self.choose(theta, y)
        return fixed_wing_step(theta, y, self.table.accel[j], self.params)


@dataclass(frozen=True)
class Trajectories:
    """Closed-loop (theta, y) trajectories of the fixed-wing controller.

    Attributes
    ----------
    theta : (K + 1, N) float array, rad
    y : (K + 1, N) float array, m
    cost : (K + 1, N) float array
        V_k = C_P(theta_k, y_k).
    """

    theta: FloatArray
    y: FloatArray
    cost: FloatArray


def follow(
    theta0: FloatArray, y0: FloatArray, table: TurnTable, params: StabilityParams,
    n_steps: int, stop: tuple[float, int] | None = None,
    progress: Callable[[int], None] | None = None,
) -> Trajectories:
    """Run the one-step-ahead controller (C_P only) up to ``n_steps`` steps from each start.

    Parameters
    ----------
    theta0 : (N,) float array, rad
        Starting headings.
    y0 : (N,) float array, m
        Starting cross-track distances.
    table : TurnTable
        The option set.
    params : StabilityParams
        Weights, v_M and T.
    n_steps : int
        Horizon, in controller steps.
    stop : (tolerance, hold), optional
        Stop a trajectory once it has had C_P <= tolerance for ``hold`` consecutive steps
        (its later entries are NaN); see :func:`convergence_steps`.
    progress : callable, optional
        Called with the number of steps done after each step.
    """
    th = np.full((n_steps + 1, len(theta0)), np.nan)
    yy = np.full_like(th, np.nan)
    cost = np.full_like(th, np.nan)
    th[0], yy[0] = wrap_angle(theta0), y0
    cost[0] = cost_p(th[0], yy[0], params)
    controller = OneStepController(table, params)
    run = np.zeros(len(theta0), dtype=np.int64)  # consecutive steps inside the set so far
    active = np.arange(len(theta0))
    for k in range(n_steps):
        if stop is not None:
            run[active] = np.where(cost[k, active] <= stop[0], run[active] + 1, 0)
            active = active[run[active] < stop[1]]
        t1, y1, c1 = controller.step(th[k, active], yy[k, active])
        th[k + 1, active], yy[k + 1, active], cost[k + 1, active] = t1, y1, c1
        if progress is not None:
            progress(k + 1)
    return Trajectories(theta=th, y=yy, cost=cost)


def convergence_steps(cost: FloatArray, tolerance: float, hold: int) -> IntArray:
    """Steps until each trajectory is in {C_P <= tolerance} for ``hold`` consecutive steps.

    Returns the first step k with C_P(k), ..., C_P(k + hold - 1) all <= tolerance, or -1.

    Parameters
    ----------
    cost : (K + 1, N) float array
        NaN (a stopped trajectory) counts as outside.
    tolerance : float
        The level of C_P that counts as converged.
    hold : int
        Consecutive steps required.
    """
    inside = (np.nan_to_num(np.asarray(cost), nan=np.inf) <= tolerance).astype(np.int64)
    if len(inside) < hold:
        return np.full(inside.shape[1], -1, dtype=np.int64)
    total = np.concatenate([np.zeros((1, inside.shape[1]), np.int64), np.cumsum(inside, 0)])
    full = (total[hold:] - total[:-hold]) == hold  # (K + 2 - hold, N): window from step k
    return np.asarray(np.where(full.any(axis=0), np.argmax(full, axis=0), -1), dtype=np.int64)


def left_after_converging(
    cost: FloatArray, steps: IntArray, tolerance: float
) -> NDArray[np.bool_]:
    """Whether each converged trajectory later has C_P > tolerance (NaN ignored), (N,) bool."""
    c = np.nan_to_num(np.asarray(cost), nan=-np.inf)
    k = np.arange(len(c))[:, None]
    after = (k >= np.asarray(steps)[None, :]) & (np.asarray(steps)[None, :] >= 0)
    return np.asarray(np.any(after & (c > tolerance), axis=0))


def sublevel_invariance(
    table: TurnTable, params: StabilityParams, level: float, n: int
) -> tuple[float, float]:
    """Fraction of an n x n grid of {C_P <= level} whose controller step stays in it.

    Returns
    -------
    fraction : float
    max_next : float
        The largest V_{k+1} from the set.
    """
    y_max = np.sqrt(level / params.k_d)
    th_max = float(np.arccos(1.0 - np.sqrt(level / (params.k_v * params.v_m**2))))
    th, yy = np.meshgrid(np.linspace(-th_max, th_max, n), np.linspace(-y_max, y_max, n))
    inside = cost_p(th, yy, params) <= level
    _, _, nxt = OneStepController(table, params).step(th[inside], yy[inside])
    return float(np.mean(nxt <= level)), float(nxt.max())


def delta_v(
    theta: FloatArray, y: FloatArray, controller: OneStepController
) -> FloatArray:
    """Delta V_k of the controller's step from each state (any common shape), equation 6.11."""
    th, yy = np.broadcast_arrays(np.asarray(theta, float), np.asarray(y, float))
    _, _, nxt = controller.step(th.ravel(), yy.ravel())
    return np.asarray(nxt.reshape(th.shape) - cost_p(th, yy, controller.params))


def relative_disagreement(approx: FloatArray, reference: FloatArray) -> float:
    """Largest |approx - reference| over a grid, relative to the largest |reference|."""
    scale = float(np.max(np.abs(reference)))
    diff = float(np.max(np.abs(np.asarray(approx) - np.asarray(reference))))
    return diff / scale if scale > 0 else diff


def _denominator(theta: FloatArray, params: StabilityParams) -> FloatArray:
    t = params.dt_fixed_wing
    return np.asarray(16 * params.k_v * theta**2 + t**2 * params.k_d * (theta**2 - 2) ** 2)


def equation_6_34(theta: FloatArray, y: FloatArray, params: StabilityParams) -> FloatArray:
    """Equation 6.34: Delta V near the equilibrium under the linearized turn (6.27).

    The minimum over omega (equation 6.33) of equation 6.32, expanded to the thesis's order
    in theta.
    """
    kd, kv, v, t = params.k_d, params.k_v, params.v_m, params.dt_fixed_wing
    th = np.asarray(theta, float)
    yy = np.asarray(y, float)
    num = (
        -4 * t**2 * kd**2 * yy**2
        + 4 * t**2 * kd**2 * yy**2 * th**2
        + 24 * t * kd * kv * v * yy * th**3
        + 8 * t**2 * kd * kv * v**2 * th**4
        - t**2 * kd**2 * yy**2 * th**4
        + 4 * t * kd * kv * v * yy * th**5
        + 4 * t**2 * kd * kv * v**2 * th**6
        - 4 * kv**2 * v**2 * th**6
    )
    return np.asarray(num / _denominator(th, params))


def equation_6_35(theta: FloatArray, y: FloatArray, params: StabilityParams) -> FloatArray:
    """Equation 6.35: the leading term of 6.34, -4 T^2 k_d^2 y^2 / (16 k_v theta^2 + ...)."""
    t = params.dt_fixed_wing
    th = np.asarray(theta, float)
    return np.asarray(-4 * t**2 * params.k_d**2 * np.asarray(y, float) ** 2
                      / _denominator(th, params))
