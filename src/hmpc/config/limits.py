"""Resource limits of a run: the memory estimate that scenario validation checks.

The physical limits of single values (coordinates, speeds, rates) are another table,
:mod:`hmpc.core.limits`: the sections below ``config`` (sensors, tracking) use it too.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario

#: Validation rejects a scenario whose run is estimated (:func:`memory_estimate`) to need
#: more memory than this, bytes.  A 30-minute thesis scenario needs about 20 MB; the limit
#: only stops sizes that would exhaust memory (``duration_s = 1e7``,
#: ``truth_accel_interval_s = 1e-9``) before they allocate.
MAX_RUN_BYTES = 2 * 2**30

#: Bytes per emitter truth step: position, velocity and acceleration with their
#: temporaries, and the evaluation table of :class:`hmpc.world.emitters.EmitterTrajectories`.
_TRUTH_STEP_BYTES = 200
#: Bytes per recorded row (a UAV, emitter or track sample, a detection): the recorder's
#: buffers, the stacked columns and the Parquet copy.
_ROW_BYTES = 300
#: Bytes per heading option of one UAV in one idealized-controller tick (end points, zone
#: tests, costs; measured about 160).
_OPTION_BYTES = 200
#: Bytes per path step of one UAV-emitter pair in a planner step of Algorithm 4.1 or the
#: rollout: the straight run's end points and their temporaries, the tree vertex in Python
#: lists, the path array (measured at most 300 B per step of the walk's cap, hmpc.planning
#: .walk, numpy kernels).
_PATH_STEP_BYTES = 300
#: Bytes per heading option of one pair in a planner step (the bypass steps' end points,
#: the rollout's options; measured about 80).
_HEADING_BYTES = 100


def memory_estimate(scn: Scenario) -> list[tuple[float, str, str]]:
    """Rough memory of one run, as (bytes, what needs them, which field to change) terms.

    An upper-bound estimate from counts alone: emitter truth steps, recorder samples,
    controller ticks (each recorded) and detections (every beam crossing, in range or not),
    the peak of one idealized-controller tick over its heading options, and of one planner
    step over its path steps and heading options (:func:`_planner_terms`).
    """
    n_u, n_e = len(scn.uavs), len(scn.emitters)
    dur = scn.duration_s
    truth = n_e * (dur + 10.0) / scn.truth_accel_interval_s
    samples = dur / scn.record_interval_s
    fixed_wing = scn.dynamics.model == "fixed-wing"
    tick_field = "dynamics.update_interval_s" if fixed_wing else "controller.max_interval_s"
    tick_dt = scn.dynamics.update_interval_s if fixed_wing else scn.controller.max_interval_s
    ticks = dur / tick_dt
    # Radars: one crossing per scan; comms: a burst's start plus one per dwell_s of it.
    per_s = sum(e.scan_rate_deg_s for e in scn.emitters if e.kind == "radar") / 360.0
    per_s += sum((1.0 + (0.0 if e.dwell_s is None else e.burst_length_s / e.dwell_s))
                 / e.burst_interval_s for e in scn.emitters if e.kind == "comms")
    detections = dur * n_u * per_s
    # False alarms: a Poisson process per UAV (hmpc.world.clutter); each is a detection
    # (and, under GNN, can start a tentative track).
    false_alarms = dur * n_u * scn.sensor.false_alarm_rate_hz
    options = 360.0 / scn.dynamics.heading_increment_deg
    # Chapter 4: every detection is also a controller tick, recorded for all UAVs and emitters.
    det_rows = 2 + (0 if fixed_wing else n_u + n_e)
    return [
        (truth * _TRUTH_STEP_BYTES,
         f"{truth:.3g} emitter truth steps ({n_e} emitters x (duration_s + 10 s) / "
         "truth_accel_interval_s)", "shorten duration_s or lengthen truth_accel_interval_s"),
        (samples * (n_u + 2 * n_e) * _ROW_BYTES,
         f"{samples:.3g} recorder samples (duration_s / record_interval_s)",
         "shorten duration_s or lengthen record_interval_s"),
        (ticks * (n_u + n_e) * _ROW_BYTES,
         f"{ticks:.3g} controller ticks (duration_s / {tick_field})",
         f"shorten duration_s or lengthen {tick_field}"),
        (detections * det_rows * _ROW_BYTES,
         f"{detections:.3g} detections (duration_s x {n_u} UAVs x scans per second, "
         "emitters[].scan_rate_deg_s / 360, or comms detections per second, (1 + "
         "burst_length_s / dwell_s) / burst_interval_s)",
         "shorten duration_s, lower emitters[].scan_rate_deg_s or raise "
         "emitters[].burst_interval_s or dwell_s"),
        (false_alarms * det_rows * _ROW_BYTES,
         f"{false_alarms:.3g} false alarms (duration_s x {n_u} UAVs x "
         "sensor.false_alarm_rate_hz)", "lower sensor.false_alarm_rate_hz or shorten "
         "duration_s"),
        # Not accumulated: the idealized controller's options of one tick, all UAVs at once.
        (0.0 if fixed_wing else n_u * options * _OPTION_BYTES,
         f"{options:.3g} heading options per UAV and tick (360 deg / "
         "dynamics.heading_increment_deg)", "raise dynamics.heading_increment_deg"),
        *_planner_terms(scn),
    ]


def field_extent(scn: Scenario) -> float:
    """The largest distance the planner may plan over, m: the diagonal of the box of every
    UAV's and emitter's start, plus how far the fastest UAV and the fastest emitter (its
    manoeuvres' velocities included) can move apart in ``duration_s``.
    """
    xs = [u.x for u in scn.uavs] + [e.x for e in scn.emitters]
    ys = [u.y for u in scn.uavs] + [e.y for e in scn.emitters]
    diagonal = math.hypot(max(xs) - min(xs), max(ys) - min(ys)) if xs else 0.0
    v_uav = max((u.speed for u in scn.uavs), default=0.0)
    v_emitter = max([math.hypot(e.vx, e.vy) for e in scn.emitters]
                    + [math.hypot(m.vx, m.vy) for e in scn.emitters for m in e.manoeuvres
                       if m.kind == "velocity"], default=0.0)
    return diagonal + (v_uav + v_emitter) * scn.duration_s


def _planner_terms(scn: Scenario) -> list[tuple[float, str, str]]:
    """The planner's part of :func:`memory_estimate`: path steps and heading options.

    Algorithm 4.1 and the rollout (hmpc.planning.walk, .rollout) step ``planner.step_m`` at
    a time and hold every step: a branch may take up to ``4 d / step_m + 50`` steps (the
    walk's cap, d the pair's distance; the first round holds the straight runs of every
    pair at once), with a heading option every ``planner.heading_step_deg``.  Counted for
    every UAV-emitter pair at the :func:`field_extent`; nothing where no such planner runs
    (the exact planner, the myopic controller).
    """
    p = scn.planner
    if scn.controller.name != "hierarchical" or p.name == "exact":
        return []
    pairs = len(scn.uavs) * len(scn.emitters)
    d = field_extent(scn)
    steps = 4.0 * d / p.step_m + 50.0
    headings = 360.0 / p.heading_step_deg  # a float: 5e-324 gives inf, not an OverflowError
    return [
        (pairs * steps * _PATH_STEP_BYTES,
         f"{steps:.3g} planner path steps for each of {pairs} UAV-emitter pairs (4 x the "
         f"field's extent, {d / 1e3:.3g} km, / planner.step_m, + 50: the steps Algorithm 4.1 "
         "and the rollout may take and hold)", "raise planner.step_m"),
        (pairs * headings * _HEADING_BYTES,
         f"{headings:.3g} planner heading options for each of {pairs} UAV-emitter pairs "
         "(360 deg / planner.heading_step_deg)", "raise planner.heading_step_deg"),
    ]
