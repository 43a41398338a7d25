"""hmpc's one-step controller decision against Stone Soup 1.9.1's greedy sensor manager.

Usage::

    python benchmarks/bench_stonesoup.py [--cases fixed-wing idealized] [--ticks N]
                                         [--repeats N] [--ss-repeats N] [--metric M]
                                         [--no-kld] [--duration S] [--json PATH]
                                         [--set KEY=VALUE ...]

Stone Soup is an optional benchmark extra (``pip install -e .[bench]``, i.e.
``stonesoup==1.9.1``); without it this script says so and exits 0.  No test needs it.

Both libraries make the SAME one-step decision, measured side by side in this process, on
states taken from real hmpc runs: :func:`hmpc.simulate` of thesis-5.5 (fixed-wing) and
thesis-4.6.1 (idealized) records, at every controller tick, the UAV states, the controller's
:class:`~hmpc.core.components.Context` and the tracker's latest posterior of every active
track.  ``--ticks`` of the ticks with 4 UAVs and 2 active tracks are picked, evenly spaced,
and each decision is timed ``--repeats`` times in hmpc and ``--ss-repeats`` times in Stone
Soup (a Stone Soup decision takes 0.1-2 s, so fewer calls give as steady a median),
interleaved tick by tick; medians over all of them are reported, with the load average.

What is equal between the two problems
--------------------------------------
* **Options.**  The same candidate positions per UAV: fixed-wing, the 11 transverse
  accelerations of ``dynamics.accelerations`` flown for T = 3 s (coordinated turn,
  :meth:`~hmpc.world.dynamics.FixedWingDynamics.option_states`); idealized, the 72 heading
  changes of 5 deg plus the stop option (73), flown straight for H = 2.5 s
  (:func:`~hmpc.control.one_step.idealized_options`).  hmpc computes them once per tick
  (outside Stone Soup's timing) and each UAV becomes a Stone Soup ``FixedPlatform``
  whose movable offers them as ``MovePositionAction`` s ending at ``t + horizon``.
* **Horizon.**  The tracks are predicted to ``t + horizon`` (3 s / 2.5 s), the time of the
  measurement the option buys, in both.
* **Tracks and covariances.**  Each emitter is a Stone Soup ``Track`` holding one
  ``GaussianState`` (4-state constant velocity ``[x, x', y, y']``): hmpc's latest
  posterior mean and covariance at its own time.  Stone Soup's ``KalmanPredictor`` predicts
  it with hmpc's transition model (piecewise-constant white acceleration, sigma_a of the
  scenario: :func:`hmpc.tracking.kalman.cv_transition`, :func:`hmpc.tracking.kalman.process_noise`,
  wrapped as a Stone Soup ``LinearGaussianTransitionModel``), so the predicted position
  covariance equals ``context.targets.pos_cov`` (checked below; Stone Soup's datetime
  timestamps round hmpc's times to 1 us, hence differences of order 1e-8).
* **Measurement model.**  hmpc's ES sensor (bearing with sigma 5 deg, range with sigma
  0.2 r, detection range 40 km) as a Stone Soup ``Sensor`` that makes a
  ``CartesianToBearingRange`` detection with noise ``diag(sigma_b^2, (0.2 r)^2)`` at the
  predicted geometry; the ``ExtendedKalmanUpdater`` linearizes it at the predicted mean.
  The posterior position covariance equals hmpc's ``inv(inv(P) + R^-1)`` (checked below).
* **Reward.**  The main Stone Soup reward is the uncertainty reduction of hmpc's C_E metric:
  sum over tracks in range of ``lambda_max(P_pos) - lambda_max(P_pos | z)`` (``--metric``
  may pick the trace or the determinant of the position covariance instead).  It is a
  Stone Soup ``RewardFunction`` built from Stone Soup's predictor, sensor, hypothesis and
  updater: Stone Soup 1.9.1's own ``UncertaintyRewardFunction`` ignores actionable
  *platforms* (it only re-measures actionable sensors), so it cannot score movements.
  Stone Soup's built-in ``ExpectedKLDivergence`` does handle platforms and is timed too,
  as a second Stone Soup column (same options, tracks, sensor and updater).
* **Manager.**  ``GreedySensorManager.choose_actions(tracks, t + horizon)``: each platform's
  options are scored in isolation, best one kept.  ``take_sensors_from_platforms`` is off,
  so the (non-actionable) sensors are not scored as extra actionables.

What is not equal (hmpc does more)
----------------------------------
* hmpc's decision is the real controller's ``decide(state, context)`` as the simulation
  runs it: the fixed-wing controller's Algorithm 5.1 look-ahead (a 7-step tree per option
  against the no-fly zones, terminal loiter set) and Algorithm 5.2 (others extrapolated,
  UAVs chosen in turn); the no-fly-zone segment test of the idealized options; the
  planner's path costs C_d and C_v (the assignment and legs come from the planner, whose
  time is not counted); the range cost C_R or the minimum-range exclusion; the other UAVs'
  expected measurements in every posterior; S = the assigned target only.
* Stone Soup does no look-ahead, no zone test and no planning; it scores the information
  reward alone, every track in range, each platform in isolation.  Stone Soup is also
  handed the candidate positions (hmpc computes them inside its timing), and platforms
  with a one-state history (its reward deep-copies each platform per option, so a longer
  history would cost more).  Both favour Stone Soup.
* So the choices need not agree.  The script reports how often Stone Soup's greedy choice
  equals (a) the argmax of the same reward computed in numpy (should be 100 %: a check of
  the correspondence) and (b) hmpc's actual decision (informational only).

Timings are CPU seconds of this process (``time.process_time``) per whole decision (all 4
UAVs).  These machines are shared; the load average is recorded beside the numbers.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import datetime as dt
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import hmpc
from hmpc.control.costs import posterior_lambda_max
from hmpc.control.one_step import idealized_options
from hmpc.tracking.kalman import cv_transition, process_noise

try:
    import stonesoup
    from stonesoup.base import Property
    from stonesoup.models.base import TimeVariantModel
    from stonesoup.models.measurement.nonlinear import CartesianToBearingRange
    from stonesoup.models.transition.linear import LinearGaussianTransitionModel
    from stonesoup.movable import FixedMovable
    from stonesoup.movable.action.move_position_action import MovePositionAction
    from stonesoup.platform import FixedPlatform, Platform
    from stonesoup.predictor.kalman import KalmanPredictor
    from stonesoup.sensor.sensor import Sensor
    from stonesoup.sensormanager import GreedySensorManager
    from stonesoup.sensormanager.action import ActionGenerator
    from stonesoup.sensormanager.reward import ExpectedKLDivergence, RewardFunction
    from stonesoup.types.array import CovarianceMatrix, StateVector
    from stonesoup.types.detection import TrueDetection
    from stonesoup.types.groundtruth import GroundTruthState
    from stonesoup.types.hypothesis import SingleHypothesis
    from stonesoup.types.state import GaussianState, State
    from stonesoup.types.track import Track
    from stonesoup.updater.kalman import ExtendedKalmanUpdater
except ImportError:
    stonesoup = None

CASES = {"fixed-wing": "thesis-5.5", "idealized": "thesis-4.6.1"}
EPOCH = dt.datetime(2000, 1, 1)
_POS = np.array([0, 2])


def stamp(t: float) -> dt.datetime:
    """Stone Soup timestamp of hmpc time ``t`` (s)."""
    return EPOCH + dt.timedelta(seconds=float(t))


def position_metric(p: np.ndarray, metric: str) -> float:
    """The uncertainty of a (2, 2) position covariance that the reward reduces."""
    if metric == "lambda_max":
        return float(np.linalg.eigvalsh(p)[-1])
    if metric == "trace":
        return float(np.trace(p))
    return float(np.linalg.det(p))


if stonesoup is not None:

    class PiecewiseCV(LinearGaussianTransitionModel, TimeVariantModel):
        """hmpc's tracker model (thesis 4.3) as a Stone Soup transition model."""

        sigma_a: float = Property(doc="Acceleration noise, m/s^2")

        @property
        def ndim_state(self) -> int:
            return 4

        def matrix(self, time_interval: dt.timedelta, **kwargs: Any) -> np.ndarray:
            return cv_transition(time_interval.total_seconds())

        def covar(self, time_interval: dt.timedelta, **kwargs: Any) -> CovarianceMatrix:
            return CovarianceMatrix(process_noise(time_interval.total_seconds(), self.sigma_a))

    class ESSensor(Sensor):
        """hmpc's ES sensor: bearing, and a coarse range whose sigma is a fraction of it."""

        bearing_sigma: float = Property(doc="Bearing sigma, rad")
        range_sigma_frac: float = Property(doc="Range sigma / range")
        max_range: float = Property(doc="Detection range, m")

        def _model(self, rng: float) -> CartesianToBearingRange:
            noise = np.diag([self.bearing_sigma ** 2, (self.range_sigma_frac * rng) ** 2])
            return CartesianToBearingRange(ndim_state=4, mapping=(0, 2),
                                           noise_covar=CovarianceMatrix(noise),
                                           translation_offset=self.position[:2])

        @property
        def measurement_model(self) -> CartesianToBearingRange:
            return self._model(1.0)

        def measure(self, ground_truths: set[Any], noise: Any = True,
                    **kwargs: Any) -> set[Any]:
            out = set()
            own = np.asarray(self.position[:2], dtype=float).ravel()
            for truth in ground_truths:
                d = np.asarray(truth.state_vector[_POS], dtype=float).ravel() - own
                rng = float(np.hypot(d[0], d[1]))
                if rng > self.max_range:
                    continue
                model = self._model(max(rng, 1.0))
                out.add(TrueDetection(model.function(truth, noise=noise),
                                      measurement_model=model, timestamp=truth.timestamp,
                                      groundtruth_path=truth))
            return out

    class OptionGenerator(ActionGenerator):
        """The candidate end positions of one UAV's control options, as Stone Soup actions."""

        positions: np.ndarray = Property(doc="(P, 2) end positions, m")

        def __iter__(self) -> Any:
            for p in self.positions:
                yield MovePositionAction(generator=self, end_time=self.end_time,
                                         target_value=StateVector(p))

        def __contains__(self, item: Any) -> bool:
            v = np.asarray(getattr(item, "target_value", item), dtype=float).ravel()
            return bool(np.any(np.all(self.positions == v, axis=1)))

        @property
        def default_action(self) -> Any:
            return MovePositionAction(generator=self, end_time=self.end_time,
                                      target_value=StateVector(self.positions[0]))

    class OptionMovable(FixedMovable):
        """A platform's movement: one of the UAV's option end positions per decision."""

        positions: np.ndarray = Property(doc="(P, 2) option end positions, m")

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self._next_action = None

        def actions(self, timestamp: dt.datetime, start_timestamp: Any = None) -> set[Any]:
            return {OptionGenerator(owner=self, attribute="position",
                                    start_time=start_timestamp, end_time=timestamp,
                                    positions=self.positions)}

        def add_actions(self, actions: Any) -> bool:
            self._next_action = actions[0]
            return True

        def act(self, timestamp: dt.datetime, *args: Any, **kwargs: Any) -> None:
            new = State.from_state(self.state, timestamp=timestamp)
            new.state_vector = new.state_vector.copy()
            self.states.append(new)
            if self._next_action is not None:
                self.position = self._next_action.target_value
            self._next_action = None

    class PositionUncertaintyReward(RewardFunction):
        """Reduction of a position-covariance metric by the measurements a config buys."""

        predictor: KalmanPredictor = Property(doc="Track predictor")
        updater: ExtendedKalmanUpdater = Property(doc="Track updater")
        metric: str = Property(default="lambda_max", doc="lambda_max, trace or det")

        def __call__(self, config: Any, tracks: set[Any], metric_time: dt.datetime,
                     *args: Any, **kwargs: Any) -> float:
            sensors = []
            memo: dict[int, Any] = {}
            for actionable, actions in config.items():
                moved = copy.deepcopy(actionable, memo)
                moved.add_actions(actions)
                moved.act(metric_time)
                sensors.extend(moved.sensors if isinstance(moved, Platform) else [moved])
            reward = 0.0
            for track in tracks:
                state = self.predictor.predict(track.state, timestamp=metric_time)
                truth = {GroundTruthState(state.state_vector, timestamp=metric_time)}
                for sensor in sensors:
                    for det in sensor.measure(truth, noise=False):
                        post = self.updater.update(SingleHypothesis(state, det))
                        reward += (position_metric(state.covar[np.ix_(_POS, _POS)], self.metric)
                                   - position_metric(post.covar[np.ix_(_POS, _POS)],
                                                     self.metric))
                        state = post
            return reward


@dataclasses.dataclass
class Tick:
    """One controller decision of a run: its inputs and what hmpc chose."""

    t: float
    state: Any
    context: Any
    estimates: dict[int, tuple[float, np.ndarray, np.ndarray]]
    choice: np.ndarray


class TrackerSpy:
    """The run's tracker; the copy a mission makes is left where the controller spy finds it."""

    def __init__(self, inner: Any, holder: dict[str, Any]) -> None:
        self.inner = inner
        self.holder = holder

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def __contains__(self, emitter: object) -> bool:
        return emitter in self.inner

    def __deepcopy__(self, memo: dict[int, Any]) -> TrackerSpy:
        new = TrackerSpy(copy.deepcopy(self.inner, memo), self.holder)
        self.holder["tracker"] = new
        return new


class ControllerSpy:
    """The run's controller; records every tick's inputs and choice in a shared list."""

    def __init__(self, inner: Any, holder: dict[str, Any], ticks: list[Tick]) -> None:
        self.inner = inner
        self.holder = holder
        self.ticks = ticks

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def __deepcopy__(self, memo: dict[int, Any]) -> ControllerSpy:
        return ControllerSpy(copy.deepcopy(self.inner, memo), self.holder, self.ticks)

    def decide(self, state: Any, context: Any) -> Any:
        cmd = self.inner.decide(state, context)
        tracker = self.holder["tracker"]
        est = {k: tracker.estimate(k) for k in context.track_ids}
        self.ticks.append(Tick(context.t, copy.deepcopy(state), copy.deepcopy(context),
                               copy.deepcopy(est), np.array(cmd.choice)))
        return cmd


def record_ticks(scn: Any) -> tuple[Any, list[Tick]]:
    """The parts of ``scn`` and every controller tick of one run of it."""
    parts = hmpc.assemble(scn)
    holder: dict[str, Any] = {}
    ticks: list[Tick] = []
    spied = dataclasses.replace(parts, tracker=TrackerSpy(parts.tracker, holder),
                                controller=ControllerSpy(parts.controller, holder, ticks))
    hmpc.simulate(scn, parts=spied)
    return parts, ticks


def option_positions(parts: Any, tick: Tick) -> np.ndarray:
    """(U, P, 2) where each option of each UAV leads at ``t + horizon``, m."""
    ctl, dyn = parts.controller, parts.dynamics
    if parts.dynamics.name == "fixed-wing":
        q, _ = dyn.option_states(tick.state, dyn.update_interval)
        return np.asarray(q)
    opts = idealized_options(tick.state, dyn.options(tick.state), parts.zones, ctl.params)
    return np.asarray(opts.q)


def numpy_reward(parts: Any, tick: Tick, q: np.ndarray, metric: str) -> np.ndarray:
    """(U, P) the same reward as the Stone Soup one, from hmpc's context, in numpy."""
    sensor = parts.sensor
    m, prior = tick.context.targets.pos, tick.context.targets.pos_cov
    out = np.zeros(q.shape[:2])
    for j in range(len(m)):
        delta = m[j] - q  # (U, P, 2)
        info = sensor.information(delta)
        post = np.linalg.inv(np.linalg.inv(prior[j]) + info)
        if metric == "lambda_max":
            # hmpc's own C_E kernel, the same number as position_metric's eigvalsh.
            after = posterior_lambda_max(np.linalg.inv(prior[j]) + info)
        else:
            after = np.array([[position_metric(pp, metric) for pp in row] for row in post])
        gain = position_metric(prior[j], metric) - after
        out += np.where(np.linalg.norm(delta, axis=-1) <= sensor.detection_range, gain, 0.0)
    return out


class StoneSoupProblem:
    """One tick's decision as a Stone Soup problem: platforms, tracks and managers."""

    def __init__(self, parts: Any, tick: Tick, q: np.ndarray, sigma_a: float,
                 metric: str) -> None:
        s = parts.sensor
        self.t_meas = stamp(tick.t + parts.controller.horizon_s)
        self.q = q
        self.platforms = []
        for i, pos in enumerate(tick.state.pos):
            mov = OptionMovable(states=[State(StateVector(pos), timestamp=stamp(tick.t))],
                                position_mapping=(0, 1), positions=q[i])
            es = ESSensor(bearing_sigma=s.bearing_sigma, range_sigma_frac=s.range_sigma_frac,
                          max_range=s.detection_range)
            self.platforms.append(FixedPlatform(movement_controller=mov, sensors=[es]))
        self.tracks = []
        for k in tick.context.track_ids:
            tk, x, p = tick.estimates[k]
            self.tracks.append(Track([GaussianState(StateVector(x), CovarianceMatrix(p),
                                                    timestamp=stamp(tk))], id=str(k)))
        self.predictor = KalmanPredictor(PiecewiseCV(sigma_a=sigma_a))
        self.updater = ExtendedKalmanUpdater(measurement_model=None)
        self.reward = PositionUncertaintyReward(predictor=self.predictor,
                                                updater=self.updater, metric=metric)
        self.kld = ExpectedKLDivergence(predictor=self.predictor, updater=self.updater)
        self.greedy = self.manager(self.reward)
        self.greedy_kld = self.manager(self.kld)

    def manager(self, reward: Any) -> Any:
        return GreedySensorManager(platforms=set(self.platforms), reward_function=reward,
                                   take_sensors_from_platforms=False)

    def choose(self, manager: Any) -> Any:
        return manager.choose_actions(set(self.tracks), self.t_meas)

    def choice(self, configs: Any) -> np.ndarray:
        """(U,) option index of each UAV in a manager's answer."""
        cfg = configs[0]
        out = np.empty(len(self.platforms), dtype=np.int64)
        for i, plat in enumerate(self.platforms):
            tv = np.asarray(cfg[plat][0].target_value, dtype=float).ravel()
            out[i] = int(np.argmin(np.linalg.norm(self.q[i] - tv, axis=1)))
        return out

    def rewards(self) -> np.ndarray:
        """(U, P) the Stone Soup reward of every option, one call each."""
        out = np.zeros(self.q.shape[:2])
        tracks = set(self.tracks)
        for i, plat in enumerate(self.platforms):
            gen = next(iter(plat.actions(self.t_meas)))
            for p, action in enumerate(gen):
                out[i, p] = self.reward({plat: (action,)}, tracks, self.t_meas)
        return out

    def predicted_pos_cov(self) -> np.ndarray:
        """(J, 2, 2) Stone Soup's predicted position covariances at the measurement time."""
        return np.array([self.predictor.predict(tr.state, timestamp=self.t_meas)
                         .covar[np.ix_(_POS, _POS)] for tr in self.tracks])


def cpu_times(fn: Any, repeats: int) -> list[float]:
    """CPU time of each of ``repeats`` calls of ``fn``, s."""
    out = []
    for _ in range(repeats):
        c0 = time.process_time()
        fn()
        out.append(time.process_time() - c0)
    return out


def run_case(case: str, n_ticks: int, repeats: int, ss_repeats: int, metric: str, kld: bool,
             duration_s: float | None, overrides: dict[str, str] | None = None
             ) -> dict[str, Any]:
    """Record a run of the case's scenario (with the dotted ``overrides``, e.g. the
    compiled decisions' ``numerics.kernels = numba``), then time both decisions on its
    ticks."""
    scn = hmpc.load_scenario(CASES[case]).with_overrides(**(overrides or {}))
    if duration_s is not None:
        scn = scn.with_overrides(duration_s=duration_s)
    parts, ticks = record_ticks(scn)
    usable = [tk for tk in ticks if len(tk.context.track_ids) == 2]
    if not usable:
        raise RuntimeError(f"{CASES[case]}: no tick with 2 active tracks")
    pick = [usable[i] for i in np.linspace(0, len(usable) - 1, min(n_ticks, len(usable)))
            .round().astype(int)]
    sigma_a = parts.tracker.sigma_a
    ctl = parts.controller
    t_hmpc: list[float] = []
    t_ss: list[float] = []
    t_kld: list[float] = []
    agree_np = agree_tol = agree_hmpc = n_uav = 0
    max_rel_reward = max_rel_cov = 0.0
    for tick in pick:
        q = option_positions(parts, tick)
        prob = StoneSoupProblem(parts, tick, q, sigma_a, metric)
        # Correspondence checks (not timed): covariances, rewards, the greedy choice.
        cov = prob.predicted_pos_cov()
        ref = tick.context.targets.pos_cov
        max_rel_cov = max(max_rel_cov, float(np.max(np.abs(cov - ref)) / np.max(np.abs(ref))))
        r_ss, r_np = prob.rewards(), numpy_reward(parts, tick, q, metric)
        scale = max(float(np.max(np.abs(r_np))), 1e-300)
        max_rel_reward = max(max_rel_reward, float(np.max(np.abs(r_ss - r_np))) / scale)
        ss_choice = prob.choice(prob.choose(prob.greedy))
        agree_np += int(np.sum(ss_choice == np.argmax(r_np, axis=1)))
        best = r_np[np.arange(len(ss_choice)), ss_choice]
        agree_tol += int(np.sum(best >= r_np.max(axis=1) - 1e-6 * scale))
        agree_hmpc += int(np.sum(ss_choice == tick.choice))
        n_uav += len(ss_choice)
        # Side by side, interleaved per tick so both see the same machine load.
        t_hmpc += cpu_times(lambda tick=tick: ctl.decide(tick.state, tick.context), repeats)
        t_ss += cpu_times(lambda prob=prob: prob.choose(prob.greedy), ss_repeats)
        if kld:
            t_kld += cpu_times(lambda prob=prob: prob.choose(prob.greedy_kld), ss_repeats)
    med_h, med_s = statistics.median(t_hmpc), statistics.median(t_ss)
    out: dict[str, Any] = {
        "scenario": CASES[case],
        "n_uavs": len(parts.uav_ids),
        "n_emitters": 2,
        "n_options": int(q.shape[1]),
        "horizon_s": ctl.horizon_s,
        "ticks_t_s": [tk.t for tk in pick],
        "repeats_per_tick": {"hmpc": repeats, "stonesoup": ss_repeats},
        "reward_metric": metric,
        "hmpc_decide_median_s": med_h,
        "hmpc_decide_min_s": min(t_hmpc),
        "stonesoup_greedy_median_s": med_s,
        "stonesoup_greedy_min_s": min(t_ss),
        "ratio_stonesoup_over_hmpc": med_s / med_h,
        "check_max_rel_pos_cov_diff": max_rel_cov,
        "check_max_rel_reward_diff": max_rel_reward,
        "greedy_equals_numpy_argmax": agree_np / n_uav,
        "greedy_within_1e-6_of_numpy_max": agree_tol / n_uav,
        "greedy_equals_hmpc_choice": agree_hmpc / n_uav,
    }
    if kld:
        out["stonesoup_greedy_kld_median_s"] = statistics.median(t_kld)
        out["ratio_kld_over_hmpc"] = statistics.median(t_kld) / med_h
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="*", choices=list(CASES), default=list(CASES))
    ap.add_argument("--ticks", type=int, default=6, help="decisions (ticks) per case")
    ap.add_argument("--repeats", type=int, default=20, help="timed hmpc calls per tick")
    ap.add_argument("--ss-repeats", type=int, default=3,
                    help="timed Stone Soup calls per tick and reward (each takes 0.1-2 s)")
    ap.add_argument("--duration", type=float, default=None,
                    help="simulated seconds of the recorded runs (default: the scenario's)")
    ap.add_argument("--metric", choices=("lambda_max", "trace", "det"), default="lambda_max",
                    help="position-covariance metric of the Stone Soup reward")
    ap.add_argument("--no-kld", action="store_true",
                    help="skip the second Stone Soup column (built-in ExpectedKLDivergence)")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY=VALUE",
                    help="dotted scenario override for hmpc's side (repeatable), e.g. "
                         "--set numerics.kernels=numba for the compiled decisions")
    args = ap.parse_args()
    ov = dict(kv.split("=", 1) for kv in args.overrides)
    if stonesoup is None:
        print("Stone Soup is not installed; this optional benchmark needs it "
              "(pip install -e .[bench], i.e. stonesoup==1.9.1). Nothing measured.")
        return 0
    load0 = os.getloadavg()
    res = {case: run_case(case, args.ticks, args.repeats, args.ss_repeats, args.metric,
                          not args.no_kld, args.duration, ov)
           for case in args.cases}
    load1 = os.getloadavg()
    print(f"{'decision':34s} {'opts':>4} {'hmpc':>9} {'StoneSoup':>10} {'ratio':>6}"
          f" {'SS KLD':>9} {'ratio':>6}  checks (cov, reward, =argmax, ~argmax, =hmpc)")
    for case, r in res.items():
        kld = (f" {r['stonesoup_greedy_kld_median_s'] * 1e3:7.2f}ms"
               f" {r['ratio_kld_over_hmpc']:5.0f}x" if "ratio_kld_over_hmpc" in r else "")
        print(f"{case + ' (' + r['scenario'] + '), 4 UAVs, 2 em.':34s} {r['n_options']:4d}"
              f" {r['hmpc_decide_median_s'] * 1e3:7.3f}ms"
              f" {r['stonesoup_greedy_median_s'] * 1e3:8.2f}ms"
              f" {r['ratio_stonesoup_over_hmpc']:5.0f}x{kld}"
              f"  {r['check_max_rel_pos_cov_diff']:.1e}, {r['check_max_rel_reward_diff']:.1e},"
              f" {r['greedy_equals_numpy_argmax']:.0%}, {r['greedy_within_1e-6_of_numpy_max']:.0%},"
              f" {r['greedy_equals_hmpc_choice']:.0%}")
    print(f"medians over {args.ticks} ticks of {args.repeats} (hmpc) and {args.ss_repeats} "
          f"(Stone Soup) CPU-timed calls per tick; "
          f"load average before {load0}, after {load1}; {os.cpu_count()} CPUs")
    if args.json:
        table = {"cases": res, "stonesoup": stonesoup.__version__,
                 "load_average": [load0, load1], "machine": platform.platform(),
                 "python": platform.python_version(), "cpus": os.cpu_count(),
                 "date": time.strftime("%Y-%m-%d %H:%M"), "argv": sys.argv[1:],
                 "overrides": ov}
        args.json.write_text(json.dumps(table, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
