"""The ES sensor of thesis section 4.3 as a sensor kind (``sensor.model = "es"``).

Its detections are Cartesian fixes (bearing and a coarse range), so any filter of a fix
fuses them (``tracker.model = "kalman"`` or ``"imm"``, or ``"bearing-ekf"`` ignoring the
range); its bound is the Cartesian-fix PCRLB (:func:`hmpc.bounds.pcrlb.track_quality`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.core.backend import compiled
from hmpc.sensors.es.model import SensorModel, fix
from hmpc.sensors.registry import OnlineFix, SensorKind, register

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario
    from hmpc.core.components import MeasurementModel


def build(scn: Scenario) -> SensorModel:
    """The ``[sensor]`` table's ES sensor, in SI units; with ``numerics.kernels = "numba"``
    its compiled twin (the same model, the measurement compiled).
    """
    cls = compiled("CompiledSensorModel") if scn.numerics.parts.kernels == "numba" else SensorModel
    sensor: SensorModel = cls(
        detection_range=scn.sensor.detection_range_m,
        bearing_sigma=np.deg2rad(scn.sensor.bearing_sigma_deg),
        range_sigma_frac=scn.sensor.range_sigma_frac,
    )
    return sensor


def init_r_scale(scn: Scenario) -> float:
    """R of an ES fix scales with range squared (both its range and cross-range terms), so
    R at the upper range ``r / (1 - k f)`` is R at ``r`` times this
    (``tracker.init_range_sigmas`` k, ``sensor.range_sigma_frac`` f).
    """
    return 1.0 / (1.0 - scn.tracker.init_range_sigmas * scn.sensor.range_sigma_frac) ** 2


def range_fix(sensor: MeasurementModel, t: float, uav_pos: FloatArray, bearing: float,
              range: float | None, fields: Mapping[str, Any],
              track_range: Callable[[], float | None]) -> OnlineFix:
    """An online bearing (rad) and range (m) made Cartesian; without a range, the range of
    the report's track predicted to ``t`` (a new track: half the detection range).
    """
    if range is None:
        predicted = track_range()
        range = 0.5 * sensor.detection_range if predicted is None else predicted
    z, r = fix(uav_pos, bearing, range, sensor)
    return OnlineFix(z=z, R=r, range=range)


ES = register(SensorKind(name="es", build=build, online=range_fix))
