"""The truth side of a simulation: emitter motion, scanning beams, comms bursts, on windows,
noise streams.

Randomness follows the conventions (docs/architecture.md): the master seed is split with
``numpy.random.SeedSequence`` into independent streams per subsystem and per emitter or
(UAV, emitter) pair, so changing the controller changes neither the emitters' motion nor
their beams' phases, and the n-th measurement of a given UAV-emitter pair draws the same
noise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from hmpc.config.scenario import Scenario
from hmpc.core.arrays import FloatArray
from hmpc.core.components import MeasurementModel
from hmpc.core.measurement import Measurement
from hmpc.world.bursts import (
    BurstSchedule,
    detection_instants,
    draw_bursts,
    next_detections,
    pad_instants,
)
from hmpc.world.clutter import FALSE_ALARM, FalseAlarms, detected, draw_false_alarms, merge
from hmpc.world.dynamics import MotionFn
from hmpc.world.emitters import EmitterTrajectories, next_crossings, simulate_trajectories

#: Subsystem keys of the random streams (part of the reproducibility contract).
STREAM_EMITTER_MOTION = 0
STREAM_BEAM_PHASE = 1
STREAM_MEASUREMENT = 2
STREAM_COMMS_BURSTS = 3
STREAM_DETECTION = 4
STREAM_CLUTTER = 5
STREAM_DELAY = 6
STREAM_PLATFORMS = 7  # a mixed team's platforms (hmpc.sim.platforms)


def stream(seed: int, *key: int) -> np.random.Generator:
    """The independent random stream ``key`` of the master ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


@runtime_checkable
class ValidCrossings(Protocol):
    """A crossing solver that also says which crossings are detections, in one call (the
    compiled one, :func:`hmpc.kernels.numba.crossings.crossing_solver`).
    """

    def with_valid(self, t_now: float | FloatArray, phase0: FloatArray, omega: FloatArray,
                   motion: object, n_uavs: int, win_start: FloatArray, win_end: FloatArray,
                   detection_range: float) -> tuple[FloatArray, FloatArray] | None:
        """The crossings and the detections among them (None: solve by the reference)."""
        ...


@dataclass
class Truth:
    """Emitters as they really are, and the detections they cause.

    Attributes
    ----------
    trajectories : EmitterTrajectories
        True emitter motion over the run.
    phase0 : (E,) float array, rad
        Beam pointing angle at t = 0.
    omega : (E,) float array, rad/s
        Scan rates.
    win_start, win_end : (E, J) float arrays, s
        On windows (an open end is inf; padding is [inf, inf)).
    emitter_ids, uav_ids : int arrays
        Scenario ids, in scenario order.
    meas_rng : list of lists of Generator
        ``meas_rng[i][k]``: the noise stream of UAV index i and emitter index k.
    comms : (E,) bool array, optional
        Which emitters are bursty comms transmitters (:mod:`hmpc.world.bursts`); None: none
        (every emitter a scanning radar).
    bursts : list of BurstSchedule or None
        Per emitter, its burst schedule (None for a radar).
    instants : (E, N) float array, s
        Per emitter, the detection instants of its bursts inside its on windows, padded
        with inf (:func:`hmpc.world.bursts.pad_instants`; a radar row is all inf).
    p_detection : float
        Probability an in-range detection opportunity is detected (:mod:`hmpc.world.clutter`).
    detect_rng : list of lists of Generator, optional
        ``detect_rng[i][k]``: the P_d draws of UAV index i and emitter index k (None: P_d 1).
    false_alarms : FalseAlarms, optional
        Every UAV's false alarms in time order (None: none).
    fa_rng : list of Generator, optional
        Per UAV index, the measurement noise stream of its false alarms.
    delay_rng : list of lists of Generator, optional
        ``delay_rng[i][k]``: the latency draws of UAV index i and emitter index k
        (:mod:`hmpc.world.delays`; None: detections reach the fusion centre at once).
    delay_fixed_s, delay_jitter_s : float, s
        The latency's fixed part and its jitter's mean (exponential) or width (uniform).
    delay_uniform : bool
        Uniform jitter instead of exponential.
    solver : callable
        The beam-crossing solver, :func:`hmpc.world.emitters.next_crossings` or its compiled form
        (``numerics.kernels = "numba"``, :func:`hmpc.kernels.numba.crossings.crossing_solver`);
        one with a ``with_valid`` method (:class:`hmpc.kernels.numba.crossings.CompiledCrossings`)
        also tests range and on windows in compiled code (:meth:`crossings`).
    """

    trajectories: EmitterTrajectories
    phase0: FloatArray
    omega: FloatArray
    win_start: FloatArray
    win_end: FloatArray
    emitter_ids: NDArray[np.int64]
    uav_ids: NDArray[np.int64]
    meas_rng: list[list[np.random.Generator]]
    comms: NDArray[np.bool_] | None = None
    bursts: list[BurstSchedule | None] | None = None
    instants: FloatArray | None = None
    p_detection: float = 1.0
    detect_rng: list[list[np.random.Generator]] | None = None
    false_alarms: FalseAlarms | None = None
    fa_rng: list[np.random.Generator] | None = None
    delay_rng: list[list[np.random.Generator]] | None = None
    delay_fixed_s: float = 0.0
    delay_jitter_s: float = 0.0
    delay_uniform: bool = False
    solver: Callable[..., FloatArray] = next_crossings
    _last_positions: tuple[float, FloatArray] | None = field(
        default=None, init=False, repr=False, compare=False)
    _window_columns: list[tuple[FloatArray, FloatArray]] | None = field(
        default=None, init=False, repr=False, compare=False)
    _valid: ValidCrossings | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # the solver's optional capability, resolved once
        self._valid = self.solver if isinstance(self.solver, ValidCrossings) else None

    @property
    def max_step_s(self) -> float:
        """Half the fastest scan period, s: the loop never jumps further, so a crossing found
        invalid (out of range, emitter off) is looked at again before the next one.

        Comms emitters do not count (their detection times are solved to the first one in
        range); with no radar at all, inf.
        """
        if self.comms is None:
            return 0.5 * float(np.min(2 * np.pi / self.omega))
        radar = ~self.comms
        return 0.5 * float(np.min(2 * np.pi / self.omega[radar])) if radar.any() else np.inf

    def positions_at(self, t: float) -> FloatArray:
        """(E, 2) true emitter positions at ``t`` (s), m (read-only).

        The last time's positions are kept: a detection, the controller tick it causes and
        the recorder sample all ask for the same time.
        """
        if self._last_positions is None or self._last_positions[0] != t:
            pos = self.trajectories.positions_at(t)
            pos.flags.writeable = False
            self._last_positions = (t, pos)
        return self._last_positions[1]

    def positions_over(self, times: FloatArray) -> FloatArray:
        """(T, E, 2) true emitter positions at each of ``times`` (T,), s, m: the values
        :meth:`positions_at` gives at each time (the recorder's emitter rows, in one call).
        """
        tt = np.broadcast_to(np.asarray(times, dtype=float), (self.trajectories.n_emitters,
                                                               len(times)))
        return np.asarray(self.trajectories.state(tt)[0].transpose(1, 0, 2))

    def crossings(self, t: float | FloatArray, motion: MotionFn,
                  detection_range: float) -> tuple[FloatArray, FloatArray]:
        """Next beam crossings after ``t`` of every (emitter, UAV) pair under ``motion``.

        ``t`` (s) is one time, or an (E, U) array of per-pair search starts.  A comms
        emitter's "crossing" is its next detection instant with the UAV in range
        (:func:`hmpc.world.bursts.next_detections`), in both outputs.

        Returns
        -------
        tc : (E, U) float array, s
            Next time each emitter's main beam sweeps over each UAV.
        valid : (E, U) float array, s
            ``tc`` where that crossing is a detection (in range, emitter on), else inf.
        """
        if self.comms is not None and self.comms.all():
            return self._comms_crossings(t, motion, detection_range)
        both = None if self._valid is None else self._valid.with_valid(
            t, self.phase0, self.omega, motion, len(self.uav_ids), self.win_start,
            self.win_end, detection_range)
        if both is not None:  # compiled: the same crossings and booleans
            tc, valid = both
        else:
            tc, valid = self._radar_crossings(t, motion, detection_range)
        if self.comms is not None and self.comms.any():
            tb, _ = self._comms_crossings(t, motion, detection_range)
            rows = self.comms[:, None]
            tc, valid = np.where(rows, tb, tc), np.where(rows, tb, valid)
        return tc, valid

    def _radar_crossings(self, t: float | FloatArray, motion: MotionFn,
                         detection_range: float) -> tuple[FloatArray, FloatArray]:
        """:meth:`crossings` of every row as a scanning radar, in numpy."""
        tc = self.solver(t, self.phase0, self.omega, self.trajectories.state, motion,
                         n_uavs=len(self.uav_ids))
        e_pos, _ = self.trajectories.state(tc)
        u_pos, _ = motion(tc)
        d = e_pos - u_pos
        # |d| as np.linalg.norm computes it (sqrt of x^2 + y^2, same bits), fewer calls
        d *= d
        dist = np.sqrt(d[..., 0] + d[..., 1])
        on = self._on(tc)
        on &= dist <= detection_range
        return tc, np.where(on, tc, np.inf)

    def _on(self, tc: FloatArray) -> NDArray[np.bool_]:
        """(E, U): whether each emitter radiates at its row of times ``tc`` (E, U), s:
        :func:`hmpc.world.emitters.in_windows`'s booleans, one window column at a time (the
        columns (E, 1) kept; padding windows ``[inf, inf)`` never hold, so skipped when a
        whole column is padding).
        """
        cols = self._window_columns
        if cols is None:
            keep = [j for j in range(self.win_start.shape[1])
                    if not np.all(np.isinf(self.win_start[:, j]) & (self.win_start[:, j] > 0))]
            cols = self._window_columns = [
                (np.ascontiguousarray(self.win_start[:, j:j + 1]),
                 np.ascontiguousarray(self.win_end[:, j:j + 1])) for j in keep]
        if not cols:
            return np.zeros(tc.shape, dtype=bool)
        s, e = cols[0]
        on = tc >= s
        on &= tc < e
        for s, e in cols[1:]:
            on_j = tc >= s
            on_j &= tc < e
            on |= on_j
        return on

    def _comms_crossings(self, t: float | FloatArray, motion: MotionFn,
                         detection_range: float) -> tuple[FloatArray, FloatArray]:
        """The comms rows of :meth:`crossings` (radar rows inf), twice."""
        assert self.comms is not None and self.instants is not None
        shape = (len(self.emitter_ids), len(self.uav_ids))
        t_from = np.broadcast_to(np.asarray(t, dtype=float), shape)
        tb = next_detections(t_from, self.instants, self.comms, self.trajectories.state,
                             motion, detection_range)
        return tb, tb

    def detected(self, uav: int, emitter: int) -> bool:
        """Whether the current opportunity of UAV index ``uav`` and emitter index
        ``emitter`` is detected (P_d thinning; always True at P_d = 1, nothing drawn).
        """
        if self.detect_rng is None:
            return True
        return detected(self.detect_rng[uav][emitter], self.p_detection)

    def latency(self, uav: int, emitter: int) -> float:
        """Latency (s) of the current detection of UAV index ``uav`` and emitter index
        ``emitter``: the fixed part plus one jitter draw from that pair's own stream, so the
        n-th detection of a pair always waits the same (0 without delays, nothing drawn).
        """
        if self.delay_rng is None:
            return 0.0
        from hmpc.world.delays import draw_latency

        return draw_latency(self.delay_rng[uav][emitter], self.delay_fixed_s,
                            self.delay_jitter_s, self.delay_uniform)

    def next_false_alarm(self, k: int) -> float:
        """Time (s) of false alarm number ``k`` (inf: none left)."""
        fa = self.false_alarms
        return float(fa.t[k]) if fa is not None and k < len(fa) else np.inf

    def measure_false_alarm(self, k: int, uav_pos: FloatArray,
                            sensor: MeasurementModel) -> Measurement:
        """False alarm number ``k``: its source measured from ``uav_pos`` (emitter -1)."""
        fa = self.false_alarms
        assert fa is not None and self.fa_rng is not None
        i = int(fa.uav[k])
        return sensor.measure(float(fa.t[k]), int(self.uav_ids[i]), FALSE_ALARM, uav_pos,
                              fa.source(k, uav_pos), self.fa_rng[i])

    def measure(self, t: float, uav: int, emitter: int, uav_pos: FloatArray,
                sensor: MeasurementModel) -> Measurement:
        """The detection of emitter index ``emitter`` by UAV index ``uav`` at ``t``.

        The emitter's true position is that one emitter's (the same bits as
        :meth:`positions_at`'s row, :meth:`EmitterTrajectories.position`).
        """
        return sensor.measure(t, int(self.uav_ids[uav]), int(self.emitter_ids[emitter]),
                              uav_pos, np.array(self.trajectories.position(emitter, t)),
                              self.meas_rng[uav][emitter])


def _planned(e: Any) -> Callable[[float, float, int], FloatArray] | None:
    """An emitter's planned accelerations (:mod:`hmpc.world.manoeuvres`), None without
    manoeuvres.
    """
    if not e.manoeuvres:
        return None
    from hmpc.world.manoeuvres import nominal_accelerations

    v0 = (e.vx, e.vy)
    return lambda t0, dt, n_k: nominal_accelerations(v0, e.manoeuvres, t0, dt, n_k)


def build_truth(scn: Scenario) -> Truth:
    """The truth of a scenario: trajectories, beam phases and noise streams from its seed."""
    em = scn.emitters
    n_e = len(em)
    traj = simulate_trajectories(
        np.array([[e.x, e.y] for e in em]),
        np.array([[e.vx, e.vy] for e in em]),
        np.array([e.accel_sigma for e in em]),
        scn.duration_s + 10.0,
        scn.truth_accel_interval_s,
        [stream(scn.seed, STREAM_EMITTER_MOTION, k) for k in range(n_e)],
        nominal=[_planned(e) for e in em],
    )
    phase0 = np.array(
        [stream(scn.seed, STREAM_BEAM_PHASE, k).uniform(0, 2 * np.pi) for k in range(n_e)]
    )
    n_win = max(len(e.windows) for e in em)
    win_start = np.full((n_e, n_win), np.inf)
    win_end = np.full((n_e, n_win), np.inf)
    for k, e in enumerate(em):
        for j, (start, end) in enumerate(e.windows):
            win_start[k, j] = start
            win_end[k, j] = np.inf if end is None else end
    comms = np.array([e.kind == "comms" for e in em])
    bursts: list[BurstSchedule | None] = [
        draw_bursts(stream(scn.seed, STREAM_COMMS_BURSTS, k), e.burst_interval_s,
                    e.burst_length_s, scn.duration_s) if e.kind == "comms" else None
        for k, e in enumerate(em)
    ]
    instants = pad_instants([
        None if b is None else detection_instants(b, e.dwell_s, win_start[k], win_end[k])
        for k, (b, e) in enumerate(zip(bursts, em, strict=True))
    ])
    sn = scn.sensor
    n_u = len(scn.uavs)
    false_alarms = fa_rng = None
    if sn.false_alarm_rate_hz > 0:
        false_alarms = merge([
            draw_false_alarms(stream(scn.seed, STREAM_CLUTTER, i, 0), sn.false_alarm_rate_hz,
                              scn.duration_s, sn.detection_range_m) for i in range(n_u)])
        fa_rng = [stream(scn.seed, STREAM_CLUTTER, i, 1) for i in range(n_u)]
    detect_rng = None if sn.p_detection >= 1 else [
        [stream(scn.seed, STREAM_DETECTION, i, k) for k in range(n_e)] for i in range(n_u)]
    dl = scn.delays
    delay_rng = None if dl is None or not dl.measurement_delayed else [
        [stream(scn.seed, STREAM_DELAY, i, k) for k in range(n_e)] for i in range(n_u)]
    return Truth(
        trajectories=traj,
        phase0=phase0,
        omega=np.deg2rad([e.scan_rate_deg_s for e in em]),
        win_start=win_start,
        win_end=win_end,
        emitter_ids=np.array([e.id for e in em], dtype=np.int64),
        uav_ids=np.array([u.id for u in scn.uavs], dtype=np.int64),
        meas_rng=[[stream(scn.seed, STREAM_MEASUREMENT, i, k) for k in range(n_e)]
                  for i in range(len(scn.uavs))],
        comms=comms if comms.any() else None,
        bursts=bursts if comms.any() else None,
        instants=instants if comms.any() else None,
        p_detection=sn.p_detection,
        detect_rng=detect_rng,
        false_alarms=false_alarms,
        fa_rng=fa_rng,
        delay_rng=delay_rng,
        delay_fixed_s=0.0 if dl is None else dl.measurement_s,
        delay_jitter_s=0.0 if dl is None else dl.measurement_jitter_s,
        delay_uniform=dl is not None and dl.measurement_jitter == "uniform",
        solver=_crossing_solver(scn, traj),
    )


def _crossing_solver(scn: Scenario, traj: EmitterTrajectories) -> Callable[..., FloatArray]:
    """The crossing solver of ``numerics.kernels``; numba is imported only for "numba"."""
    if scn.numerics.parts.kernels == "numba":
        from hmpc.sim.assembly import require_numba

        require_numba(scn)
        from hmpc.kernels.numba.crossings import crossing_solver

        return crossing_solver(traj)
    return next_crossings
