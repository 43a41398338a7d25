"""The base of the EKF trackers that fuse a sensor's raw measurements (issue 28).

:class:`EkfTracker` is a :class:`hmpc.tracking.kalman.TrackerBase` (the track table, its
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

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from hmpc.tracking.kalman import TrackerBase

__all__ = ["EkfTracker", "NoFixUpdateError"]


class NoFixUpdateError(AttributeError, TypeError):
    """``tracker.update`` of a tracker without a Cartesian-fix update.

    An :class:`AttributeError`, so ``hasattr`` and an ``isinstance`` check against
    :class:`hmpc.core.components.FixTracker` see no ``update``; also a :class:`TypeError`,
    what the EKF trackers' ``update`` raised before they stopped pretending to have one.
    """


@dataclass
class EkfTracker(TrackerBase):
    """A :class:`~hmpc.tracking.kalman.TrackerBase` fed raw measurements (module
    docstring); a subclass implements :meth:`fuse` and names, in ``fix_update_hint``, what
    to call instead of a fix update.
    """

    fix_update_hint: ClassVar[str] = "use fuse(), not a Cartesian fix"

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
