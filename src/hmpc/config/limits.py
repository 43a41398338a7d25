"""Resource limits of a run: the memory estimate that scenario validation checks."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario

#: Validation rejects a scenario whose run is estimated (:func:`memory_estimate`) to need
#: more memory than this, bytes.  A 30-minute thesis scenario needs about 20 MB; the limit
#: only stops sizes that would exhaust memory (``duration_s = 1e12``,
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


def memory_estimate(scn: Scenario) -> list[tuple[float, str, str]]:
    """Rough memory of one run, as (bytes, what needs them, which field to change) terms.

    An upper-bound estimate from counts alone: emitter truth steps, recorder samples,
    controller ticks (each recorded) and detections (every beam crossing, in range or not),
    and the peak of one idealized-controller tick over its heading options.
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
    ]
