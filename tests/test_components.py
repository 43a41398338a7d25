"""The composable core: parts behind Protocols, assembled once, swapped without editing hmpc."""

from __future__ import annotations

import dataclasses
import re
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


def test_the_loop_builds_no_part_and_asks_no_part_its_kind() -> None:
    loop = (SRC / "sim" / "simulation.py").read_text()
    mission = (SRC / "sim" / "mission.py").read_text()
    for text in (loop, mission):
        assert "isinstance" not in text
        assert not re.search(r"\b(SensorModel|KalmanTracker|TrackTable|FixedWingDynamics|"
                             r"IdealizedDynamics|OneStepController|FixedWingController|"
                             r"PerfectAssociator)\(", text)
        assert "build_planner" not in text and "fixed_wing" not in text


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
