"""A single-agent Gymnasium view of :class:`~hmpc.env.parallel.HmpcParallelEnv` (issue 32;
not in the thesis): one policy for the whole team.

Observation: every agent's observation, concatenated in UAV order (``Box`` float32);
action: ``MultiDiscrete`` with one option index per UAV; reward: the team's, the sum of the
agents' rewards (the information gain counted once per agent, the zone penalties added);
``truncated`` at the scenario's end.  ``info["baseline_action"]`` is the array of the
scenario's own controller's options at this tick.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hmpc.config.scenario import Scenario
from hmpc.env.parallel import HmpcParallelEnv


class HmpcGymEnv(gym.Env):
    """The team as one Gymnasium agent (module docstring); parameters as
    :class:`HmpcParallelEnv`.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, scenario: str | Path | Scenario = "thesis-4.6.1",
                 zone_penalty: float = 10.0, **overrides: Any) -> None:
        self.team = HmpcParallelEnv(scenario, zone_penalty, **overrides)
        n = len(self.team.possible_agents)
        one = self.team.observation_space(self.team.possible_agents[0])
        self.observation_space = spaces.Box(-np.inf, np.inf, (n * one.shape[0],), np.float32)
        self.action_space = spaces.MultiDiscrete([self.team.n_actions] * n)
        self._last: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new run (the scenario's seed, or ``seed``) at its first tick."""
        super().reset(seed=seed)
        obs, infos = self.team.reset(seed=seed, options=options)
        self._last = self._stack(obs)
        return self._last, self._info(infos)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One option per UAV; run to the next tick."""
        a = np.asarray(action, dtype=np.int64).reshape(-1)
        agents = self.team.possible_agents
        obs, rewards, _, truncations, infos = self.team.step(
            {name: int(a[i]) for i, name in enumerate(agents)})
        done = bool(truncations) and all(truncations.values())
        if obs:
            self._last = self._stack(obs)
        assert self._last is not None
        return self._last, float(sum(rewards.values())), False, done, self._info(infos)

    def _stack(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([obs[a] for a in self.team.possible_agents]).astype(np.float32)

    def _info(self, infos: dict[str, dict[str, Any]]) -> dict[str, Any]:
        if not infos:
            return {}
        agents = self.team.possible_agents
        return {"t_s": infos[agents[0]]["t_s"],
                "baseline_action": np.array([infos[a]["baseline_action"] for a in agents])}
