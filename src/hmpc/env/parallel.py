"""A PettingZoo ``ParallelEnv`` of any hmpc scenario (issue 32; not in the thesis).

Agents are the UAVs (``uav_ID``).  One environment step is one controller tick of the
simulation (section 4.5: at most every ``controller.max_interval_s`` and at every
detection; chapter 5: every update interval T), the truth, sensing and tracker running as
in :func:`hmpc.simulate` between them.

- **Actions**: ``Discrete(P)``, the index of a control option of the scenario's dynamics
  model (:meth:`hmpc.world.dynamics.IdealizedDynamics.options`: heading changes
  ``k * heading_increment`` and, with ``dynamics.allow_stop``, stop last; fixed-wing: the
  transverse accelerations of ``dynamics.accelerations``), exactly the options the
  thesis's controller chooses from.  Nothing filters an action for the zones: a UAV may
  fly into one, and is penalized.
- **Observations**: ``Box`` of float32, per agent: its position (x, y) / 10 km, cos and sin
  of its heading, speed / 30 m/s, its signed distance to the nearest zone / 10 km
  (negative inside); then for each of N_E track slots (N_E = the scenario's emitters; the
  tracker's tracks in id order, with perfect association the emitter's own): 1 if the
  track exists, the estimate relative to the UAV / 10 km, the position standard deviations
  sqrt(P_xx), sqrt(P_yy) / 1 km and their correlation (zeros without a track).
- **Reward** (every agent): the information the team gained over the step, the drop of
  0.5 ln det P of every track that existed before and after it (nats), minus
  ``zone_penalty`` for the agent's own UAV inside a zone after the step.
- **Episode**: truncated at the scenario's ``duration_s`` (never terminated early).
- **The baseline**: ``infos[agent]["baseline_action"]`` is the option the scenario's own
  controller (the thesis's hierarchical one, or its myopic one) chose at this tick; taking
  it every step reproduces :func:`hmpc.simulate` bit for bit.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from hmpc.config.load import load_scenario
from hmpc.config.scenario import Scenario
from hmpc.core.components import Command
from hmpc.core.geometry import contains, distance_to_zones

#: Length and covariance scales of the observations, m.
POSITION_SCALE_M = 10_000.0
SIGMA_SCALE_M = 1_000.0
#: Per-agent features before the track slots, and per track slot.
OWN_FEATURES = 6
TRACK_FEATURES = 6


class HmpcParallelEnv(ParallelEnv):
    """hmpc's UAV team as a PettingZoo parallel environment (module docstring).

    Parameters
    ----------
    scenario : str, Path or Scenario
        A built-in name, a scenario file or a loaded scenario (default thesis-4.6.1).
    zone_penalty : float
        Reward subtracted for each step that ends with the agent's UAV inside a zone.
    **overrides
        Scenario fields (dotted, as ``Scenario.with_overrides``), e.g. ``duration_s=300``.
    """

    metadata: dict[str, Any] = {"name": "hmpc_v0", "render_modes": []}

    def __init__(self, scenario: str | Path | Scenario = "thesis-4.6.1",
                 zone_penalty: float = 10.0, **overrides: Any) -> None:
        base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.scenario = base.with_overrides(**overrides) if overrides else base
        self.zone_penalty = float(zone_penalty)
        self.possible_agents = [f"uav_{u.id}" for u in self.scenario.uavs]
        self.agents: list[str] = []
        self.render_mode = None
        dm = self.scenario.dynamics
        if dm.model == "fixed-wing":
            self.n_actions = len(dm.accelerations)
        else:
            self.n_actions = max(1, int(round(360.0 / dm.heading_increment_deg))) + (
                1 if dm.allow_stop else 0)
        self.n_slots = len(self.scenario.emitters)
        dim = OWN_FEATURES + TRACK_FEATURES * self.n_slots
        self._obs_space = spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        self._act_space = spaces.Discrete(self.n_actions)
        self._run: Any = None
        self._steps: Any = None
        self._proposed: Command | None = None
        self._logdet: dict[int, float] = {}

    def observation_space(self, agent: str) -> spaces.Box:
        """The same Box for every agent (module docstring)."""
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Discrete:
        """The dynamics model's control options (module docstring)."""
        return self._act_space

    # -- episode ------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """A new run of the scenario (its own seed, or ``seed``), at its first tick."""
        from hmpc.sim.assembly import assemble
        from hmpc.sim.simulation import _Run
        from hmpc.sim.truth import build_truth

        scn = self.scenario if seed is None else self.scenario.with_overrides(seed=int(seed))
        self._run = _Run(scn, assemble(scn), build_truth(scn))
        self._steps = self._run.steps()
        self._proposed = next(self._steps)
        self.agents = list(self.possible_agents)
        self._logdet = self._log_dets()
        return self._observations(), self._infos()

    def step(self, actions: dict[str, Any]) -> tuple[
            dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
            dict[str, dict[str, Any]]]:
        """Apply the agents' options (an agent left out keeps the baseline's) and run to
        the next tick.
        """
        if self._run is None or not self.agents:
            raise RuntimeError("step() before reset(), or after the episode ended")
        self._run.chosen = self._command(actions)
        done = False
        try:
            self._proposed = next(self._steps)
        except StopIteration:
            done = True
        before, self._logdet = self._logdet, self._log_dets()
        gain = sum(0.5 * (before[k] - v) for k, v in self._logdet.items() if k in before)
        inside = self.inside()
        agents = list(self.agents)
        rewards = {a: float(gain - self.zone_penalty * inside[a]) for a in agents}
        obs, infos = self._observations(), self._infos()
        truncations = {a: done for a in agents}
        terminations = {a: False for a in agents}
        if done:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def inside(self) -> dict[str, bool]:
        """Whether each agent's UAV is inside a zone now."""
        inside = np.asarray(contains(self._run.parts.zones, self._run.state.pos), bool)
        return {a: bool(v) for a, v in zip(self.possible_agents, inside, strict=True)}

    def errors(self) -> dict[int, float]:
        """Each emitter's position error now (m; NaN without a track), by emitter id (with
        perfect association a track's id is its emitter's).
        """
        run = self._run
        truth = run.truth.positions_over(np.array([run.t]))[0]
        ids = [int(i) for i in run.truth.emitter_ids]
        tracks = {k: xy for k, xy, _ in self._tracks()}
        return {e: float(np.hypot(*(tracks[e] - truth[j]))) if e in tracks else math.nan
                for j, e in enumerate(ids)}

    def close(self) -> None:
        """Drop the run."""
        self._run = self._steps = None

    # -- parts ---------------------------------------------------------------------------
    def _command(self, actions: dict[str, Any]) -> Command:
        """The agents' options as one Command (the baseline's for agents without one)."""
        run = self._run
        state = run.state
        opts = run.dyn.options(state)
        base = self.baseline()
        choice = np.array([int(actions.get(a, base[a])) for a in self.possible_agents],
                          dtype=np.int64)
        if np.any((choice < 0) | (choice >= self.n_actions)):
            raise ValueError(f"actions must be in [0, {self.n_actions}), got {choice.tolist()}")
        rows = np.arange(len(choice))
        accel = None if opts.accel is None else np.asarray(opts.accel)[rows, choice]
        proposed = self._proposed
        if proposed is not None and np.array_equal(choice, proposed.choice):
            return proposed  # the controller's own command, bit for bit
        return Command(heading=np.asarray(opts.heading)[rows, choice].copy(),
                       speed=np.asarray(opts.speed)[rows, choice].copy(),
                       accel=None if accel is None else accel.copy(), choice=choice)

    def baseline(self) -> dict[str, int]:
        """The scenario's controller's option for each agent at this tick (an emergency
        stop, choice -1, as the stop option where there is one, else option 0).
        """
        assert self._proposed is not None
        stop = self.n_actions - 1 if (self.scenario.dynamics.model != "fixed-wing"
                                      and self.scenario.dynamics.allow_stop) else 0
        return {a: int(c) if c >= 0 else stop
                for a, c in zip(self.possible_agents, self._proposed.choice, strict=True)}

    def _infos(self) -> dict[str, dict[str, Any]]:
        if not self.agents:
            return {}
        base = self.baseline()
        return {a: {"t_s": float(self._run.t), "baseline_action": base[a]} for a in self.agents}

    def _tracks(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """(id, position (2,), position covariance (2, 2)) of the first N_E tracks by id."""
        run = self._run
        tracker = run.mission.tracker
        out = []
        for k in sorted(tracker.ids())[: self.n_slots]:
            x, p = tracker.predicted(k, run.t)
            out.append((int(k), np.array([x[0], x[2]]), np.array(p)[np.ix_([0, 2], [0, 2])]))
        return out

    def _log_dets(self) -> dict[int, float]:
        out = {}
        for k, _, p in self._tracks():
            det = float(p[0, 0] * p[1, 1] - p[0, 1] * p[1, 0])  # 2 x 2, no LAPACK
            out[k] = math.log(det) if det > 0 else -math.inf
        return out

    def _observations(self) -> dict[str, np.ndarray]:
        if not self.agents:
            return {}
        state = self._run.state
        pos = np.asarray(state.pos, float)
        dz = np.asarray(distance_to_zones(self._run.parts.zones, pos), float) \
            if not self._run.parts.zones.empty else np.full(len(pos), np.inf)
        dz = np.where(np.isfinite(dz), dz, 1e6)
        tracks = self._tracks()
        out = {}
        for i, a in enumerate(self.possible_agents):
            v = np.zeros(self._obs_space.shape, np.float64)
            v[:OWN_FEATURES] = [pos[i, 0] / POSITION_SCALE_M, pos[i, 1] / POSITION_SCALE_M,
                                math.cos(state.heading[i]), math.sin(state.heading[i]),
                                state.speed[i] / 30.0, dz[i] / POSITION_SCALE_M]
            for j, (_, xy, p) in enumerate(tracks):
                sx, sy = math.sqrt(max(p[0, 0], 0.0)), math.sqrt(max(p[1, 1], 0.0))
                rho = p[0, 1] / (sx * sy) if sx > 0 and sy > 0 else 0.0
                o = OWN_FEATURES + TRACK_FEATURES * j
                v[o:o + TRACK_FEATURES] = [1.0, (xy[0] - pos[i, 0]) / POSITION_SCALE_M,
                                           (xy[1] - pos[i, 1]) / POSITION_SCALE_M,
                                           sx / SIGMA_SCALE_M, sy / SIGMA_SCALE_M, rho]
            out[a] = v.astype(np.float32)
        return out
