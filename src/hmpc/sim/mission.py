"""The decision side of the hierarchical loop: detections in, commands out.

:class:`Mission` holds the stateful parts (tracker, associator, the current plan) and is
shared by the simulation (:mod:`hmpc.sim.simulation`) and the online controller
(:mod:`hmpc.sim.online`), so both process the same inputs the same way, bit for bit.

Per tick (docs/architecture.md, data flow): the planner runs at the first tick after the set of
active tracks changes (first detection of an emitter, a track going stale) and every
``T_P``; the controller then decides on the active tracks predicted to its horizon.
"""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np

from hmpc.control.one_step import TargetPrediction
from hmpc.core.arrays import FloatArray, IntArray
from hmpc.core.components import Command, Context, TrackerCapabilities
from hmpc.core.measurement import Measurement
from hmpc.planning.planner import Plan
from hmpc.sim.assembly import Components
from hmpc.world.dynamics import UavState


class Mission:
    """Tracker, planner and controller of one mission, fed in time order.

    The parts' tracker, associator and controller are copied, so the same
    :class:`~hmpc.sim.assembly.Components` can start any number of missions.

    Parameters
    ----------
    parts : Components
        What :func:`hmpc.sim.assembly.assemble` built (or a user's variant of it).
    """

    def __init__(self, parts: Components) -> None:
        self.parts = parts
        self.tracker = copy.deepcopy(parts.tracker)
        self.associator = copy.deepcopy(parts.associator)
        self.controller = copy.deepcopy(parts.controller)
        self.n_uavs = len(parts.uav_ids)
        self.plans: list[Plan] = []
        self.plan: Plan | None = None
        self.plan_ids: list[int] = []  # emitter ids of the plan's targets
        self.next_plan_t = np.inf
        self.active_prev: tuple[int, ...] = ()
        self._assignment_memo: tuple[tuple[Plan | None, tuple[int, ...]], IntArray,
                                     FloatArray] | None = None
        self._assigned_memo: tuple[Plan | None, list[int], IntArray] | None = None
        # what this mission's tracker offers beyond the Protocol, resolved once
        self.capabilities = TrackerCapabilities.of(self.tracker)

    def detection(self, m: Measurement, uav_pos: FloatArray) -> int | None:
        """Associate and fuse one detection made from ``uav_pos`` (2,), m.

        Returns the id of the track it updated or started (None: discarded).
        """
        k = self.associator.associate(m)
        if k is None:
            return None
        self.tracker.fuse(k, m, uav_pos, self.parts.sensor)
        return k

    @property
    def associating(self) -> bool:
        """Whether the tracker associates unlabelled detections itself
        (:class:`hmpc.tracking.association.GnnTracker`): then :meth:`detections` is the entry point.
        """
        return self.capabilities.batch_fusion is not None

    def detections(self, batch: list[Measurement], uav_pos: FloatArray) -> list[int | None]:
        """Associate and fuse one UAV's detections made at one time from ``uav_pos`` (2,), m.

        An associating tracker assigns the batch jointly (GNN); otherwise each detection
        goes through :meth:`detection` in turn.  Returns each one's track id (None:
        discarded).
        """
        batch_fusion = self.capabilities.batch_fusion
        if batch_fusion is not None:
            return list(batch_fusion.fuse_batch(batch, uav_pos, self.parts.sensor))
        return [self.detection(m, uav_pos) for m in batch]

    def tick(self, t: float, state: UavState) -> tuple[Command, Context]:
        """Planner (when due) and controller at ``t`` (s); the command and what it saw."""
        active = tuple(self.tracker.active(t))
        if self.controller.guided and self.parts.planner is not None:
            if active != self.active_prev or t >= self.next_plan_t:
                self.replan(t, active, state.pos)
            self.active_prev = active
        context = self.context(t, active)
        return self.controller.decide(state, context), context

    def context(self, t: float, active: tuple[int, ...]) -> Context:
        """The active tracks predicted to the controller's horizon, the assignment, legs."""
        tau = t + self.controller.horizon_s
        stacked = self.capabilities.batch_positions
        if stacked is not None:  # the same predictions, stacked by the tracker
            pos, cov = stacked.positions(active, tau)
            targets = TargetPrediction(pos=pos, pos_cov=cov)
        else:
            preds = [self.tracker.position(k, tau) for k in active]
            targets = TargetPrediction(
                pos=np.array([x for x, _ in preds]).reshape(-1, 2),
                pos_cov=np.array([p for _, p in preds]).reshape(-1, 2, 2),
            )
        assignment, legs = self._assignment(active)
        return Context(t=t, track_ids=active, targets=targets, assignment=assignment,
                       legs=legs)

    def _assignment(self, active: tuple[int, ...]) -> tuple[IntArray, FloatArray]:
        """The plan's assignment as rows of ``active`` (U,) and the legs (U, 2, 2), m.

        They change only with the plan or the active tracks, so the last ones are kept
        (read-only: every tick's context shares them until then).
        """
        key = (self.plan, active)
        memo = self._assignment_memo
        if memo is not None and memo[0][0] is key[0] and memo[0][1] == active:
            return memo[1], memo[2]
        assignment = np.full(self.n_uavs, -1, dtype=np.int64)
        legs = np.full((self.n_uavs, 2, 2), np.nan)
        if self.plan is not None and self.controller.guided:
            for i in range(self.n_uavs):
                a = self.plan.assignment[i]
                if a >= 0 and self.plan_ids[a] in active:
                    assignment[i] = active.index(self.plan_ids[a])
                    legs[i] = self.plan.legs[i]
        assignment.setflags(write=False)
        legs.setflags(write=False)
        self._assignment_memo = (key, assignment, legs)
        return assignment, legs

    def replan(self, t: float, active: tuple[int, ...], uav_pos: FloatArray) -> None:
        """Run the planner on the active tracks' current estimates."""
        self.next_plan_t = t + self.parts.replan_interval_s
        if not active or self.parts.planner is None:
            self.plan, self.plan_ids = None, []
            return
        est = np.array([self.tracker.position(k, t)[0] for k in active])
        plan = self.parts.planner(t, uav_pos, est, self.parts.zones)
        if isinstance(plan, Plan):  # a user planner's own plan type is kept as it is
            plan = replace(plan, target_ids=tuple(int(k) for k in active))
        self.plan = plan
        self.plan_ids = list(active)
        self.plans.append(self.plan)

    def assigned_ids(self) -> IntArray:
        """(U,) emitter id the current plan assigns to each UAV, -1 if none (read-only:
        kept until the plan changes, every recorder sample asks for it).
        """
        memo = self._assigned_memo
        if memo is not None and memo[0] is self.plan and memo[1] is self.plan_ids:
            return memo[2]
        if self.plan is None:
            out = np.full(self.n_uavs, -1, dtype=np.int64)
        else:
            a = self.plan.assignment
            ids = np.array(self.plan_ids, dtype=np.int64)
            out = np.where(a >= 0, ids[np.maximum(a, 0)] if len(ids) else -1, -1)
        out.setflags(write=False)
        self._assigned_memo = (self.plan, self.plan_ids, out)
        return out
