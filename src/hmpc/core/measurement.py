"""A detection: a common header (time, UAV, emitter, position fix) and its sensor's payload.

Every sensor kind (:mod:`hmpc.sensors.registry`) makes :class:`Measurement` s; what only
one kind reports (a received power, a beam-crossing time, a time of arrival) travels in
:attr:`Measurement.payload` under names that kind documents, not in a field of its own.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from hmpc.core.arrays import FloatArray

__all__ = ["NO_PAYLOAD", "Measurement"]

#: The payload of a detection that reports nothing beyond the header.
NO_PAYLOAD: Mapping[str, float] = MappingProxyType({})


@dataclass(frozen=True)
class Measurement:
    """One detection.

    Attributes
    ----------
    t : float, s
    uav, emitter : int
        Ids of the detecting UAV and of the true emitter (perfect association).
    z : (2,) float array, m
        Cartesian position measurement (a sensor without range: its starting fix).
    R : (2, 2) float array, m^2
        Its covariance, evaluated at the measured range and bearing (what a tracker knows).
    bearing : float, rad
        Bearing of z from the UAV, from +x counter-clockwise.
    range : float, m
        Range of z from the UAV (NaN: the sensor reports none).
    payload : mapping of str to float
        What the sensor kind reports beyond the header, e.g. ``power_dbm`` (dBm,
        received power), ``crossing_time`` (s, the reported beam-crossing time, scan-based)
        or ``arrival_time_s`` (s, the reported time of arrival, TDOA); empty for the ES
        sensor.
    """

    t: float
    uav: int
    emitter: int
    z: FloatArray
    R: FloatArray
    bearing: float
    range: float
    payload: Mapping[str, float] = field(default_factory=lambda: NO_PAYLOAD)
