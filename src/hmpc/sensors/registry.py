"""Sensor kinds as plug-ins: what ``sensor.model`` names, and everything that depends on it.

A :class:`SensorKind` holds what is specific to one kind of sensor: how a scenario builds
its measurement model, the filters of its own that fuse its detections, the check of the
scenario's sensor/tracker pairing, the track bound (PCRLB) of its detections and how an
online report (``hmpc serve``) becomes a detection.  The rest of hmpc asks the registry
(:func:`kind`, :func:`filter_kind`) instead of naming a sensor: adding a sensor is one
folder with a ``kind.py`` and one :func:`register` call (``examples/custom_sensor.py``).

The built-in kinds live in ``hmpc/sensors/<kind>/kind.py``: ``es`` (section 4.3),
``bearing-only``, ``received-power``, ``scan-based`` and ``tdoa``.  They are imported on
the first lookup, in :data:`BUILTIN` order (the order their scenario checks run in).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

if TYPE_CHECKING:
    from pydantic import BaseModel

    from hmpc.bounds.pcrlb import TrackQuality
    from hmpc.config.scenario import Scenario
    from hmpc.config.sensor import PluginSensorConfig
    from hmpc.core.arrays import FloatArray
    from hmpc.core.components import MeasurementModel, Tracker

__all__ = [
    "BUILTIN", "BUILTIN_TRACKERS", "OnlineFix", "QualityInputs", "SensorKind", "filter_kind",
    "kind", "kinds", "register", "require_together", "sensor_models", "tracker_models",
    "unregister",
]

#: The built-in kinds, ``sensor.model`` -> the module whose import registers it.
BUILTIN: dict[str, str] = {
    "es": "hmpc.sensors.es.kind",
    "bearing-only": "hmpc.sensors.bearing.kind",
    "received-power": "hmpc.sensors.power.kind",
    "scan-based": "hmpc.sensors.scan.kind",
    "tdoa": "hmpc.sensors.tdoa.kind",
}


#: The built-in ``tracker.model`` values: the filters of any fix, then the kinds' own.
BUILTIN_TRACKERS: tuple[str, ...] = (
    "kalman", "imm", "bearing-ekf", "power-ekf", "scan-ekf", "tdoa-ekf")


@dataclass(frozen=True)
class QualityInputs:
    """What a kind's track bound needs for one emitter of a finished run.

    Attributes
    ----------
    scenario : Scenario
    sensor : MeasurementModel
        The run's sensor, as :attr:`SensorKind.build` made it.
    tracks, detections : dict of str to arrays
        The recording's tables for this bound (the emitter view's rows with clutter).
    all_tracks, all_detections : dict of str to arrays
        The recording's tables as recorded (without the emitter view).
    truth_at : callable
        ``truth_at(t)`` (N, 2): the emitter's true position at times ``t`` (s), m.
    emitter : int
        Index of the emitter in ``scenario.emitters``.
    q : float, m^2/s^3
        The truth's white-noise acceleration spectral density.
    """

    scenario: Scenario
    sensor: MeasurementModel
    tracks: dict[str, FloatArray]
    detections: dict[str, FloatArray]
    all_tracks: dict[str, FloatArray]
    all_detections: dict[str, FloatArray]
    truth_at: Callable[[FloatArray], FloatArray]
    emitter: int
    q: float

    @property
    def emitter_id(self) -> int:
        """The emitter's scenario id."""
        return int(self.scenario.emitters[self.emitter].id)


@dataclass(frozen=True)
class OnlineFix:
    """An online report made a detection: what :class:`hmpc.sim.online.OnlineController`
    passes to the mission.

    Attributes
    ----------
    z : (2,) float array, m
    R : (2, 2) float array, m^2
    range : float, m
        The range the detection carries (NaN: the sensor has none).
    payload : dict of str to float
        The kind's own fields of :class:`hmpc.core.measurement.Measurement`.
    """

    z: FloatArray
    R: FloatArray
    range: float
    payload: dict[str, float] = field(default_factory=dict)


#: ``online(sensor, t, uav_pos, bearing, range, fields, track_range)``: an online report as
#: a detection; ``range`` may be None, ``fields`` holds the report's extra fields (e.g.
#: ``power_dbm``), ``track_range()`` the predicted range of the report's track (or None).
OnlineFn = Callable[
    ["MeasurementModel", float, "FloatArray", float, "float | None", Mapping[str, Any],
     Callable[[], "float | None"]],
    OnlineFix,
]


@dataclass(frozen=True)
class SensorKind:
    """One kind of sensor (``sensor.model = name``).

    Attributes
    ----------
    name : str
        The ``sensor.model`` value.
    build : callable
        ``build(scenario) -> MeasurementModel``: the sensor, in SI units.
    filters : mapping of str to callable
        The filters this kind brings, ``tracker.model`` -> ``build(scenario) -> Tracker``
        (filters of any Cartesian fix, ``kalman`` and ``imm``, are not a kind's).
    check : callable or None
        ``check(scenario)``: raise ValueError (its message names the field) where the
        scenario's pairing with this kind is wrong.  Every kind's check runs on every
        scenario, in registration order: a filter of this kind used with another sensor
        is this kind's error to report.
    quality : callable or None
        ``quality(inputs) -> TrackQuality``: the PCRLB and NEES of one emitter's track;
        None: the Cartesian-fix bound of :func:`hmpc.bounds.pcrlb.track_quality` with the
        sensor's ``covariance``.
    online : callable or None
        ``online(...) -> OnlineFix`` (:data:`OnlineFn`): an online report as a detection;
        None: a bearing and range made Cartesian (:func:`hmpc.sensors.es.model.fix`).
    fields : tuple of str
        The payload entries this kind reports (:attr:`hmpc.core.measurement.Measurement.payload`):
        required numbers of an online report (``hmpc serve``'s detection message, beside
        ``bearing`` and ``range``), columns of the detections table and fields of the run
        log's detection messages.
    options : pydantic model class or None
        The model of ``sensor.options``, this kind's own parameters (validated with the
        scenario; errors name ``sensor.options.<field>``); None: the kind takes none.
    """

    name: str
    build: Callable[[Scenario], MeasurementModel]
    filters: Mapping[str, Callable[[Scenario], Tracker]] = field(default_factory=dict)
    check: Callable[[Scenario], None] | None = None
    quality: Callable[[QualityInputs], TrackQuality] | None = None
    online: OnlineFn | None = None
    fields: tuple[str, ...] = ()
    options: type[BaseModel] | None = None

    def parameters(self, scn: Scenario) -> BaseModel:
        """``scn.sensor.options`` as this kind's :attr:`options` model (validated)."""
        if self.options is None:
            raise TypeError(f"sensor kind {self.name!r} takes no options")
        options = cast("PluginSensorConfig", scn.sensor).options
        return self.options.model_validate(options or {})


def require_together(scn: Scenario, sensor_model: str, tracker_model: str, why: str) -> None:
    """The pairing check of a kind whose filter fuses only its detections: raise ValueError
    unless ``sensor.model == sensor_model`` exactly when ``tracker.model ==
    tracker_model``; ``why`` ends the message ("the filter estimates ...").
    """
    if (scn.sensor.model == sensor_model) != (scn.tracker.model == tracker_model):
        raise ValueError(
            f"tracker.model: {scn.tracker.model!r} with sensor.model = "
            f"{scn.sensor.model!r}: sensor.model = {sensor_model!r} and tracker.model = "
            f"{tracker_model!r} go together ({why})")


_KINDS: dict[str, SensorKind] = {}


def register(k: SensorKind, *, replace: bool = False) -> SensorKind:
    """Add ``k`` to the registry and return it.

    Raises
    ------
    ValueError
        A kind of that name, or a filter of that ``tracker.model``, is registered already
        (``replace=True``: replace the kind of that name).
    """
    _load_builtins()
    if k.name in _KINDS and not replace:
        raise ValueError(f"sensor kind {k.name!r} is registered already")
    taken = {f: o.name for o in _KINDS.values() if o.name != k.name for f in o.filters}
    clash = sorted(set(k.filters) & (set(taken) | {"kalman", "imm"}))
    if clash:
        raise ValueError(f"sensor kind {k.name!r}: tracker.model {clash[0]!r} is taken")
    _KINDS[k.name] = k
    return k


def unregister(name: str) -> None:
    """Remove the plug-in kind ``name`` (a test's clean-up).

    Raises
    ------
    KeyError
        No plug-in kind of that name (the built-ins cannot be removed).
    """
    _load_builtins()
    if name in BUILTIN or name not in _KINDS:
        raise KeyError(f"no plug-in sensor kind {name!r}")
    del _KINDS[name]


def kind(name: str) -> SensorKind:
    """The kind ``sensor.model = name``.

    Raises
    ------
    KeyError
        No kind of that name; the message lists the registered ones.
    """
    _load_builtins()
    try:
        return _KINDS[name]
    except KeyError:
        raise KeyError(f"unknown sensor.model {name!r}; registered: "
                       f"{', '.join(repr(k.name) for k in kinds())}") from None


def kinds() -> tuple[SensorKind, ...]:
    """Every registered kind: the built-ins in :data:`BUILTIN` order, then the others in
    registration order.
    """
    _load_builtins()
    first = [_KINDS[n] for n in BUILTIN if n in _KINDS]
    return (*first, *(k for n, k in _KINDS.items() if n not in BUILTIN))


def sensor_models() -> tuple[str, ...]:
    """Every ``sensor.model`` value: the registered kinds' names."""
    return tuple(k.name for k in kinds())


def tracker_models() -> tuple[str, ...]:
    """Every ``tracker.model`` value: the filters of any Cartesian fix (``kalman``,
    ``imm``), then each kind's own filters in kind order.
    """
    return ("kalman", "imm", *(f for k in kinds() for f in k.filters))


def filter_kind(tracker_model: str) -> SensorKind | None:
    """The kind that brings the filter ``tracker.model = tracker_model`` (None: a filter of
    any Cartesian fix, or unknown).
    """
    for k in kinds():
        if tracker_model in k.filters:
            return k
    return None


_loading = False


def _load_builtins() -> None:
    """Import the built-in kinds once (each registers itself on import)."""
    global _loading
    if _loading or all(name in _KINDS for name in BUILTIN):
        return
    _loading = True
    try:
        for module in BUILTIN.values():
            importlib.import_module(module)
    finally:
        _loading = False
