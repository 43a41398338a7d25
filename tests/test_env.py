"""hmpc.env (issue 32): PettingZoo's and Gymnasium's own API checks, unmodified; the
baseline policy reproduces the simulation bit for bit; the reward is what it says."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pettingzoo")
pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from pettingzoo.test import parallel_api_test  # noqa: E402

import hmpc  # noqa: E402
from hmpc.env.parallel import HmpcParallelEnv  # noqa: E402
from hmpc.env.single import HmpcGymEnv  # noqa: E402


@pytest.mark.parametrize("scenario", ["thesis-4.6.1", "thesis-5.5"])
def test_pettingzoo_parallel_api_test(scenario: str) -> None:
    parallel_api_test(HmpcParallelEnv(scenario, duration_s=60.0), num_cycles=100)


def test_gymnasium_check_env() -> None:
    check_env(HmpcGymEnv("thesis-4.6.1", duration_s=60.0), skip_render_check=True)


@pytest.mark.parametrize("scenario", ["thesis-4.6.1", "thesis-5.5"])
def test_baseline_actions_reproduce_the_simulation(scenario: str) -> None:
    """Taking ``infos[agent]["baseline_action"]`` every step flies the scenario's own
    controller: the same UAV positions and tracks as hmpc.simulate, bit for bit."""
    env = HmpcParallelEnv(scenario, duration_s=150.0)
    _, infos = env.reset()
    while env.agents:
        _, _, _, _, infos = env.step({a: infos[a]["baseline_action"] for a in env.agents})
    res = hmpc.simulate(hmpc.load_scenario(scenario).with_overrides(duration_s=150.0))
    u = res.recording.uavs
    last = u["t"] == u["t"].max()
    assert np.array_equal(env._run.state.pos[:, 0], u["x"][last])
    assert np.array_equal(env._run.state.pos[:, 1], u["y"][last])
    for k in res.recording.tracks["emitter"][-2:]:
        x, _ = env._run.mission.tracker.predicted(int(k), 150.0)
        sel = (res.recording.tracks["emitter"] == k) & (res.recording.tracks["t"] == 150.0)
        assert x[0] in res.recording.tracks["x"][sel]


def test_reward_is_the_information_gain_less_the_zone_penalty() -> None:
    """Each step's reward: the drop of 0.5 ln det P over the tracks present before and
    after, the same for every agent, less the penalty for a UAV inside a zone; random
    actions are accepted and a bad one refused."""
    env = HmpcParallelEnv("thesis-4.6.1", zone_penalty=7.0, duration_s=120.0)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    saw_gain = False
    while env.agents:
        before = {k: math.log(np.linalg.det(p)) for k, _, p in env._tracks()}
        acts = {a: int(rng.integers(env.n_actions)) for a in env.agents}
        _, rewards, term, trunc, _ = env.step(acts)
        after = {k: math.log(np.linalg.det(p)) for k, _, p in env._tracks()}
        gain = sum(0.5 * (before[k] - after[k]) for k in after if k in before)
        inside = hmpc.core.geometry.contains(env._run.parts.zones, env._run.state.pos)
        for i, a in enumerate(env.possible_agents):
            assert rewards[a] == pytest.approx(gain - 7.0 * bool(inside[i]), abs=1e-9)
        saw_gain = saw_gain or gain > 0
        assert not any(term.values())
    assert saw_gain and all(trunc.values())
    env.reset()
    with pytest.raises(ValueError, match="actions must be in"):
        env.step({"uav_1": env.n_actions})


def test_observation_carries_the_tracks() -> None:
    env = HmpcParallelEnv("thesis-4.6.1", duration_s=300.0)
    obs, infos = env.reset()
    for _ in range(200):
        obs, _, _, _, infos = env.step({a: infos[a]["baseline_action"] for a in env.agents})
    tracks = env._tracks()
    assert tracks
    pos = env._run.state.pos
    for j, (_, xy, p) in enumerate(tracks):
        o = 6 + 6 * j
        v = obs["uav_2"][o:o + 6]
        assert v[0] == 1.0
        np.testing.assert_allclose(v[1:3], (xy - pos[1]) / 1e4, rtol=1e-6)
        np.testing.assert_allclose(v[3:5], np.sqrt(np.diag(p)) / 1e3, rtol=1e-6)
    assert obs["uav_2"].dtype == np.float32
    assert env.observation_space("uav_2").contains(obs["uav_2"])
