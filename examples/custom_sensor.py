"""A sensor kind of one's own, added without editing hmpc: a bearing sensor whose noise
grows with range, with its own EKF, flown in the thesis-4.6.1 scenario.

The sensor: a passive receiver that measures bearing only, with a 1-sigma error that grows
with range as the signal weakens,

    sigma(r) = sigma_0 (1 + r / r_g)          (sigma_0 = sensor.bearing_sigma_deg,
                                               r_g = sensor.options.growth_m),

so its Fisher information across the line of sight is 1 / (r sigma(r))^2.  Its filter: a
constant-velocity EKF that updates with each bearing through hmpc's one EKF update
(:func:`hmpc.tracking.iekf.iekf_update`), with R evaluated at the *predicted* range.

Everything hmpc needs to know goes into one :class:`hmpc.sensors.registry.SensorKind`:
how a scenario builds the sensor, the filter it brings, the check of the scenario's
pairing and options, and its track bound.  After :func:`register`, a scenario says
``sensor.model = "ranging-bearing"`` and ``tracker.model = "ranging-bearing-ekf"``, and
``hmpc.simulate`` flies it: the controller's C_E, the planner, the recorder and the summary
(with its PCRLB) use the new sensor through its Protocol.

    python examples/custom_sensor.py [--duration 600] [--growth 20000]
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

import hmpc
from hmpc.bounds.pcrlb import TrackQuality, track_quality
from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray
from hmpc.core.measurement import Measurement
from hmpc.sensors.registry import QualityInputs, SensorKind, register, require_together
from hmpc.tracking.ekf import EkfTracker
from hmpc.tracking.iekf import iekf_update


@dataclass(frozen=True)
class RangingBearingSensor:
    """Bearing only, 1-sigma ``bearing_sigma (1 + r / growth_m)`` rad at range ``r`` (m)."""

    detection_range: float
    bearing_sigma: float
    growth_m: float

    def sigma(self, r: FloatArray | float) -> FloatArray:
        """The bearing error's 1-sigma at range ``r`` (m), rad."""
        return np.asarray(self.bearing_sigma * (1.0 + np.asarray(r) / self.growth_m))

    @property
    def prior_range(self) -> tuple[float, float]:
        """A new track's range prior, m: uniform over the detection disc's area."""
        return 2.0 * self.detection_range / 3.0, self.detection_range / math.sqrt(18.0)

    def covariance(self, delta: FloatArray) -> FloatArray:
        """(..., 2, 2) m^2: the range prior along the line of sight, the bearing across."""
        d = np.asarray(delta, dtype=float)
        r = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1.0)
        c, s = d[..., 0] / r, d[..., 1] / r
        var_r = self.prior_range[1] ** 2
        var_t = (r * self.sigma(r)) ** 2
        out = np.empty(d.shape[:-1] + (2, 2))
        out[..., 0, 0] = var_r * c * c + var_t * s * s
        out[..., 1, 1] = var_r * s * s + var_t * c * c
        out[..., 0, 1] = out[..., 1, 0] = (var_r - var_t) * c * s
        return out

    def information(self, delta: FloatArray) -> FloatArray:
        """Rank-one Fisher information (..., 2, 2), 1/m^2, of one bearing at ``delta``."""
        d = np.asarray(delta, dtype=float)
        r2 = np.maximum(d[..., 0] ** 2 + d[..., 1] ** 2, 1.0)
        w = 1.0 / (r2 * r2 * self.sigma(np.sqrt(r2)) ** 2)  # u = (-dy, dx) / r
        out = np.empty(d.shape[:-1] + (2, 2))
        out[..., 0, 0] = w * d[..., 1] ** 2
        out[..., 1, 1] = w * d[..., 0] ** 2
        out[..., 0, 1] = out[..., 1, 0] = -w * d[..., 0] * d[..., 1]
        return out

    def measure(self, t: float, uav: int, emitter: int, uav_pos: FloatArray,
                emitter_pos: FloatArray, rng: np.random.Generator) -> Measurement:
        """One simulated bearing; ``z`` is the point at the prior range along it."""
        d = np.asarray(emitter_pos, float) - np.asarray(uav_pos, float)
        r = float(np.hypot(d[0], d[1]))
        bearing = float(wrap_angle(math.atan2(d[1], d[0])
                                   + float(self.sigma(r)) * rng.standard_normal()))
        u = np.array([math.cos(bearing), math.sin(bearing)])
        z = np.asarray(uav_pos, float) + self.prior_range[0] * u
        return Measurement(t=t, uav=uav, emitter=emitter, z=z,
                           R=self.covariance(z - np.asarray(uav_pos, float)),
                           bearing=bearing, range=math.nan)


@dataclass
class RangingBearingEkf(EkfTracker):
    """A constant-velocity EKF on ``[x, x', y, y']`` updated with bearings, R at the
    predicted range; a new track starts from the range-prior fix."""

    sensor: RangingBearingSensor | None = None

    def fuse(self, emitter: int, m: Measurement, uav_pos: FloatArray,
             sensor: hmpc.MeasurementModel) -> None:
        """Start ``emitter``'s track from ``m``'s fix, or update it with ``m.bearing``."""
        if emitter not in self.table:
            self.initiate(emitter, m.t, m.z, m.R)
            return
        s = self.sensor if self.sensor is not None else sensor
        assert isinstance(s, RangingBearingSensor)
        x, p = self.table.predicted(emitter, m.t)
        pos = np.asarray(uav_pos, float)

        def hx(xi: FloatArray) -> FloatArray:
            return np.array([math.atan2(xi[2] - pos[1], xi[0] - pos[0])])

        def h_jacobian(xi: FloatArray) -> FloatArray:
            dx, dy = xi[0] - pos[0], xi[2] - pos[1]
            r2 = max(dx * dx + dy * dy, 1.0)
            return np.array([[-dy / r2, 0.0, dx / r2, 0.0]])

        r_pred = math.hypot(x[0] - pos[0], x[2] - pos[1])
        post = iekf_update(x, p, np.array([m.bearing]), h_jacobian, hx,
                           float(s.sigma(r_pred)) ** 2,
                           residual=lambda z, h: np.asarray(wrap_angle(z - h)))
        self.table.set_posterior(emitter, m.t, post.x, post.P)


class RangingOptions(BaseModel):
    """``sensor.options`` of this kind (validated with the scenario)."""

    model_config = ConfigDict(extra="forbid")
    growth_m: float = Field(gt=0.0, description="range at which the bearing error doubles, m")


def build_sensor(scn: hmpc.Scenario) -> RangingBearingSensor:
    """The sensor of a scenario's ``[sensor]`` table (``options.growth_m``, m)."""
    opts = RANGING_BEARING.parameters(scn)
    assert isinstance(opts, RangingOptions)
    return RangingBearingSensor(detection_range=scn.sensor.detection_range_m,
                                bearing_sigma=math.radians(scn.sensor.bearing_sigma_deg),
                                growth_m=opts.growth_m)


def build_filter(scn: hmpc.Scenario) -> RangingBearingEkf:
    """The ``[tracker]`` table's filter for this sensor."""
    t = scn.tracker
    return RangingBearingEkf(t.accel_sigma, t.init_velocity_sigma, t.track_timeout_s,
                             sensor=build_sensor(scn))


def check(scn: hmpc.Scenario) -> None:
    """The sensor and its filter go together (its options are :class:`RangingOptions`)."""
    require_together(scn, "ranging-bearing", "ranging-bearing-ekf",
                     "the filter knows the range-dependent error")


def quality(q: QualityInputs) -> TrackQuality:
    """The PCRLB with every bearing after the first entering as rank-one information."""
    return track_quality(q.tracks, q.detections, q.truth_at, q.sensor.covariance,
                         q.emitter_id, q=q.q,
                         velocity_sigma=q.scenario.tracker.init_velocity_sigma,
                         information=q.sensor.information)


RANGING_BEARING = SensorKind(name="ranging-bearing", build=build_sensor,
                             filters={"ranging-bearing-ekf": build_filter}, check=check,
                             quality=quality, options=RangingOptions)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="simulated seconds")
    ap.add_argument("--growth", type=float, default=20000.0,
                    help="range at which the bearing error doubles, m")
    args = ap.parse_args()

    register(RANGING_BEARING, replace=True)
    scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(**{
        "duration_s": args.duration, "sensor.model": "ranging-bearing",
        "tracker.model": "ranging-bearing-ekf",
        "sensor.options": {"growth_m": args.growth}})
    res = hmpc.simulate(scn)
    s = res.summary()
    det = res.recording.detections
    print(f"sensor.model = {scn.sensor.model}, tracker.model = {scn.tracker.model}")
    print(f"detections: {len(det['t'])}")
    print(f"no-fly-zone intrusions: {s['nfz_intrusions']}")
    for e in s["emitters"]:
        print(f"emitter {e['id']}: final error {e['final_error_m']:.0f} m, rms of the last "
              f"300 s {e['rms_error_last_300s_m']:.0f} m, PCRLB {e['pcrlb_rms_last_300s_m']:.0f}"
              f" m, NEES in the 95 % band {e['nees_in_band_frac']:.2f}")


if __name__ == "__main__":
    main()
