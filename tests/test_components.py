"""The composable core: parts behind Protocols, assembled once, swapped without editing hmpc."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hmpc
from hmpc.core.components import Controller, MeasurementModel, Tracker

SRC = Path(hmpc.__file__).resolve().parent


@pytest.mark.parametrize("name", ["thesis-4.6.1", "thesis-5.5"])
def test_assembled_parts_satisfy_the_protocols(name: str) -> None:
    parts = hmpc.assemble(hmpc.load_scenario(name))
    assert isinstance(parts.controller, Controller)
    assert isinstance(parts.tracker, Tracker)
    assert isinstance(parts.sensor, MeasurementModel)
    fixed = name == "thesis-5.5"
    s = parts.controller.schedule
    assert (s.on_detection, s.fixed_grid) == (not fixed, fixed)
    assert s.interval_s == (3.0 if fixed else 2.5)
    opts = parts.dynamics.options(parts.initial_state)
    assert opts.heading.shape[0] == len(parts.uav_ids)
    assert (opts.accel is not None) == fixed


class _Strict:
    """A part seen only through its Protocol: a delegate that offers the Protocol's members
    and nothing else (no concrete class to test, no extra attribute to probe).
    """

    def __init__(self, inner: Any) -> None:
        self._inner = inner


class StrictSensor(_Strict):
    @property
    def detection_range(self) -> float:
        return float(self._inner.detection_range)

    def measure(self, *args: Any) -> Any:
        return self._inner.measure(*args)

    def covariance(self, delta: Any) -> Any:
        return self._inner.covariance(delta)

    def information(self, delta: Any) -> Any:
        return self._inner.information(delta)


class StrictTracker(_Strict):
    def __contains__(self, emitter: object) -> bool:
        return emitter in self._inner

    def initiate(self, *args: Any) -> None:
        self._inner.initiate(*args)

    def update(self, *args: Any) -> None:
        self._inner.update(*args)

    def fuse(self, emitter: int, m: Any, uav_pos: Any, sensor: Any) -> None:
        self._inner.fuse(emitter, m, uav_pos, sensor)

    def predicted(self, emitter: int, t: float) -> Any:
        return self._inner.predicted(emitter, t)

    def position(self, emitter: int, t: float) -> Any:
        return self._inner.position(emitter, t)

    def estimate(self, emitter: int) -> Any:
        return self._inner.estimate(emitter)

    def active(self, t: float) -> list[int]:
        return list(self._inner.active(t))

    def ids(self) -> list[int]:
        return list(self._inner.ids())


class StrictDynamics(_Strict):
    @property
    def name(self) -> str:
        return str(self._inner.name)

    @property
    def cruise_speed(self) -> Any:
        return self._inner.cruise_speed

    def options(self, state: Any) -> Any:
        return self._inner.options(state)

    def advance(self, state: Any, dt: float) -> Any:
        return self._inner.advance(state, dt)

    def motion(self, state: Any, t0: float) -> Any:
        return self._inner.motion(state, t0)

    def apply(self, state: Any, command: Any) -> Any:
        return self._inner.apply(state, command)


class StrictController(_Strict):
    @property
    def horizon_s(self) -> float:
        return float(self._inner.horizon_s)

    @property
    def schedule(self) -> hmpc.TickSchedule:
        return self._inner.schedule

    @property
    def guided(self) -> bool:
        return bool(self._inner.guided)

    def decide(self, state: Any, context: Any) -> hmpc.Command:
        return self._inner.decide(state, context)


class StrictPlanner(_Strict):
    def __call__(self, *args: Any) -> Any:
        return self._inner(*args)


class StrictAssociator(_Strict):
    def associate(self, detection: Any) -> int | None:
        return self._inner.associate(detection)


@pytest.mark.parametrize(("name", "duration"), [("thesis-4.6.1", 150.0), ("thesis-5.5", 90.0)])
def test_the_loop_treats_every_part_through_its_protocol_only(name: str,
                                                               duration: float) -> None:
    """Each part replaced by a delegate that offers only its Protocol: the loop can neither
    ask a part its class nor reach past the Protocol, so the run is the same bit for bit.
    """
    scn = hmpc.load_scenario(name).with_overrides(duration_s=duration)
    parts = hmpc.assemble(scn)
    strict = dataclasses.replace(
        parts, sensor=StrictSensor(parts.sensor), tracker=StrictTracker(parts.tracker),
        dynamics=StrictDynamics(parts.dynamics), controller=StrictController(parts.controller),
        planner=None if parts.planner is None else StrictPlanner(parts.planner),
        associator=StrictAssociator(parts.associator))
    assert isinstance(strict.sensor, MeasurementModel) and isinstance(strict.tracker, Tracker)
    assert isinstance(strict.controller, Controller)
    base, res = hmpc.simulate(scn), hmpc.simulate(scn, parts=strict)
    for table in ("uavs", "tracks", "detections"):
        a, b = getattr(base.recording, table), getattr(res.recording, table)
        assert a.keys() == b.keys()
        assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a), table
    assert len(res.recording.detections["t"]) > 20


class CountingTracker:
    """A user's tracker: the built-in one, counting its calls (delegation, no subclassing)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.calls = {"initiate": 0, "update": 0}

    def __contains__(self, emitter: object) -> bool:
        return emitter in self.inner

    def initiate(self, emitter: int, t: float, z: Any, R: Any) -> None:
        self.calls["initiate"] += 1
        self.inner.initiate(emitter, t, z, R)

    def update(self, emitter: int, t: float, z: Any, R: Any) -> None:
        self.calls["update"] += 1
        self.inner.update(emitter, t, z, R)

    def __getattr__(self, name: str) -> Any:  # predicted, position, estimate, active, ids
        if name == "inner":  # while copy.deepcopy builds the copy
            raise AttributeError(name)
        return getattr(self.inner, name)


@pytest.mark.slow
def test_a_plugged_in_tracker_sees_every_detection_and_changes_nothing() -> None:
    scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(duration_s=200.0)
    parts = hmpc.assemble(scn)
    counting = CountingTracker(parts.tracker)
    mine = dataclasses.replace(parts, tracker=counting)
    base, res = hmpc.simulate(scn), hmpc.simulate(scn, parts=mine)
    for table in ("uavs", "tracks", "detections"):
        a, b = getattr(base.recording, table), getattr(res.recording, table)
        assert all(np.array_equal(a[k], b[k]) for k in a), table
    # simulate copies its parts: the template saw nothing, the run's copy saw everything.
    assert counting.calls == {"initiate": 0, "update": 0}
    n_det = len(res.recording.detections["t"])
    n_emitters = len(np.unique(res.recording.detections["emitter"]))
    assert n_det > 100
    assert int(res.recording.tracks["update"].sum()) == n_det
    assert n_emitters == 2


def test_a_stateful_user_controller_is_copied_per_run() -> None:
    scn = hmpc.load_scenario("thesis-fig4.1").with_overrides(duration_s=60.0)
    parts = hmpc.assemble(scn)

    @dataclasses.dataclass
    class Straight:
        horizon_s: float = 2.5
        schedule: hmpc.TickSchedule = hmpc.TickSchedule(5.0, on_detection=False,
                                                        fixed_grid=True)
        guided: bool = False
        ticks: int = 0

        def decide(self, state: Any, context: Any) -> hmpc.Command:
            self.ticks += 1
            return hmpc.Command(heading=state.heading, speed=state.speed, accel=None,
                                choice=np.zeros(len(state.pos), dtype=np.int64))

    ctl = Straight()
    res = hmpc.simulate(scn, parts=dataclasses.replace(parts, controller=ctl, planner=None))
    assert ctl.ticks == 0
    u = res.recording.uavs
    # Straight at 30 m/s: the path length is exactly speed x time.
    assert np.isclose(np.hypot(u["x"][-1] - u["x"][0], u["y"][-1] - u["y"][0]), 30.0 * 60.0)
    assert np.unique(u["t"][np.isin(u["t"], np.arange(0, 61, 5.0))]).size == 13


def test_a_capability_is_what_the_class_offers() -> None:
    """``offers`` answers a Protocol check once per class, and as isinstance would."""
    from hmpc.core.components import ClosedFormInformation, JointEmission, closed_form, offers
    from hmpc.sensors.es.model import SensorModel
    from hmpc.sensors.tdoa.model import TdoaSensor

    es = SensorModel(detection_range=4e4, bearing_sigma=0.087, range_sigma_frac=0.2)
    td = TdoaSensor(detection_range=4e4, bearing_sigma=0.087, tdoa_sigma=3e-8)
    for part in (es, td):
        for cap in (ClosedFormInformation, JointEmission):
            assert offers(part, cap) is isinstance(part, cap)
            assert offers(part, cap) is isinstance(part, cap)  # the remembered answer
    assert closed_form(es) is es and closed_form(td) is None

    class OwnInformation(SensorModel):  # a subclass with information of its own
        def information(self, delta: Any) -> Any:
            return super().information(delta)

    own = OwnInformation(detection_range=4e4, bearing_sigma=0.087, range_sigma_frac=0.2)
    assert offers(own, ClosedFormInformation) and closed_form(own) is None
