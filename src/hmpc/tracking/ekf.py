"""The base of the EKF trackers that fuse a sensor's raw measurements (issue 28).

:class:`EkfTracker` is a :class:`hmpc.tracking.tracker.TrackerBase` (the track table, its
prediction, single-point initiation and the protocol's queries) whose :meth:`fuse` takes a
detection's bearings, powers, crossing or arrival times, updated with
:func:`hmpc.tracking.iekf.iekf_update`.  It has no Cartesian-fix update: it is a
:class:`hmpc.core.components.Tracker`, not a :class:`hmpc.core.components.FixTracker`,
and stands in for its base wherever the base goes.  Its subclasses live with their sensors:
:class:`hmpc.sensors.bearing.filter.BearingEkfTracker`,
:class:`hmpc.sensors.power.filter.PowerEkfTracker`,
:class:`hmpc.sensors.scan.filter.ScanEkfTracker`,
:class:`hmpc.sensors.tdoa.filter.TdoaEkfTracker`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from hmpc.core.arrays import FloatArray
from hmpc.core.measurement import Measurement
from hmpc.tracking.tracker import TrackerBase

__all__ = ["EkfTracker", "NoFixUpdateError", "reported"]


class NoFixUpdateError(AttributeError, TypeError):
    """``tracker.update`` of a tracker without a Cartesian-fix update.

    An :class:`AttributeError`, so ``hasattr`` and an ``isinstance`` check against
    :class:`hmpc.core.components.FixTracker` see no ``update``; also a :class:`TypeError`,
    what the EKF trackers' ``update`` raised before they stopped pretending to have one.
    """


@dataclass
class EkfTracker(TrackerBase):
    """A :class:`~hmpc.tracking.tracker.TrackerBase` fed raw measurements (module
    docstring); a subclass implements :meth:`fuse` and names, in ``fix_update_hint``, what
    to call instead of a fix update.
    """

    fix_update_hint: ClassVar[str] = "use fuse(), not a Cartesian fix"

    def augmented(self, emitter: int, t: float) -> tuple[FloatArray, FloatArray]:
        """The track's whole state (n,) and covariance (n, n) predicted to ``t`` (s): the
        kinematic block by the table's prediction, the augmented states ``m`` (k,) (n = 4
        + k) and their blocks by :meth:`predict_augmented`.
        """
        track = self.table[emitter]
        x4, p4 = self.table.predicted(emitter, t)
        n = len(track.x)
        if n == 4:
            return x4, p4
        mu, cross, v = self.predict_augmented(emitter, t - track.t, track.x[4:],
                                              track.P[:4, 4:], track.P[4:, 4:])
        x = np.concatenate([x4, mu])
        p = np.empty((n, n))
        p[:4, :4] = p4
        p[:4, 4:] = cross
        p[4:, :4] = cross.T
        p[4:, 4:] = v
        return x, p

    def predict_augmented(self, emitter: int, dt: float, mu: FloatArray, c: FloatArray,
                          v: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The augmented states' mean (k,), cross-covariance with the kinematic state (4, k)
        and covariance (k, k) predicted over ``dt`` (s) from ``mu``, ``c``, ``v``; a
        subclass with augmented states says how (no default).
        """
        raise NotImplementedError(f"{type(self).__name__} has no augmented states")

    if not TYPE_CHECKING:  # for mypy the attribute is simply absent
        def __getattr__(self, name: str) -> object:
            """Only for attributes not found otherwise: ``update`` raises
            :class:`NoFixUpdateError` with ``fix_update_hint`` (the class has no ``update``,
            so :class:`~hmpc.core.components.FixTracker` does not match), any other name
            :class:`AttributeError`.
            """
            if name == "update":
                raise NoFixUpdateError(f"{type(self).__name__} has no Cartesian-fix update: "
                                       f"{self.fix_update_hint}", name=name, obj=self)
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}",
                                 name=name, obj=self)


def reported(m: Measurement, name: str, tracker: str, what: str) -> float:
    """The finite payload entry ``name`` of detection ``m`` that ``tracker`` (its
    ``tracker.model``) fuses, ``what`` in words.

    Raises
    ------
    ValueError
        The entry is missing or not finite.
    """
    value = m.payload.get(name, math.nan)
    if not math.isfinite(value):
        raise ValueError(f"{tracker} needs the {what} of every detection "
                         f"(Measurement.payload['{name}']), got {value}")
    return value
