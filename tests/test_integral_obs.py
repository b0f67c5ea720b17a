"""obs_mode "error_integral": the error layout plus the env-kept integral of the position error."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import TINY_AGENT

from uav_track.agents import default_agent_config, make_agent
from uav_track.envs import TrackingEnv, TrackingVectorEnv
from uav_track.task.observation import INTEGRAL_LIMIT, OBS_DIMS


def fly(env, actions, seed=3):
    obs, _ = env.reset(seed=seed)
    out, errors = [obs], []
    for a in actions:
        obs, _, term, trunc, info = env.step(a)
        out.append(obs)
        errors.append(info["error"])
        assert not (term or trunc)
    return np.array(out), np.array(errors)


ACTIONS = np.random.default_rng(0).uniform(-0.3, 0.3, (120, 3)).astype(np.float32)


def test_the_first_twelve_are_the_error_layout_and_the_last_three_its_integral():
    kw = {"task": "track", "trajectory": "helix", "init_pos_std": 0.5}
    base, _ = fly(TrackingEnv(obs_mode="error", **kw), ACTIONS)
    integ, errors = fly(TrackingEnv(obs_mode="error_integral", **kw), ACTIONS)
    assert integ.shape == (121, OBS_DIMS["error_integral"])
    np.testing.assert_array_equal(integ[:, :12], base)
    np.testing.assert_array_equal(integ[0, 12:], 0.0)  # nothing integrated at reset
    expected = np.clip(np.cumsum(errors * 0.05, axis=0), -INTEGRAL_LIMIT, INTEGRAL_LIMIT)
    np.testing.assert_allclose(integ[1:, 12:], expected, rtol=0, atol=1e-6)
    assert np.abs(expected[-1]).max() > 0.1  # the test flew a real, growing integral


def test_the_integral_is_clipped_and_reset_with_the_episode():
    env = TrackingEnv(obs_mode="error_integral", task="track", trajectory="helix",
                      init_pos_std=3.0)
    env.reset(seed=1)
    for _ in range(400):  # no thrust: the error stays large until the limit holds
        obs, _, term, trunc, _ = env.step(np.zeros(3, np.float32))
        if term or trunc:
            break
    assert np.abs(obs[12:]).max() == pytest.approx(INTEGRAL_LIMIT)
    obs, _ = env.reset(seed=2)
    np.testing.assert_array_equal(obs[12:], 0.0)
    assert env.observation_space.contains(obs)
    assert env.observation_space.high[12:].tolist() == [INTEGRAL_LIMIT] * 3


def test_vector_rows_equal_single_envs_and_a_checkpoint_continues_them():
    kw = {"task": "track", "trajectory": "random_helix", "obs_mode": "error_integral"}
    venv = TrackingVectorEnv(3, **kw)
    obs, _ = venv.reset(seed=[10, 11, 12])
    singles = [TrackingEnv(**kw) for _ in range(3)]
    single_obs = [e.reset(seed=s)[0] for e, s in zip(singles, (10, 11, 12), strict=True)]
    np.testing.assert_array_equal(obs, np.array(single_obs))
    for a in ACTIONS[:40]:
        obs = venv.step(np.tile(a, (3, 1)))[0]
        single_obs = [e.step(a)[0] for e in singles]
    np.testing.assert_array_equal(obs, np.array(single_obs))
    state = venv.state_dict()
    after = [venv.step(np.tile(a, (3, 1)))[0] for a in ACTIONS[40:60]]
    venv.load_state_dict(state)
    again = [venv.step(np.tile(a, (3, 1)))[0] for a in ACTIONS[40:60]]
    np.testing.assert_array_equal(np.array(after), np.array(again))


def test_agents_and_the_cnet_target_read_the_layout():
    env = TrackingEnv(obs_mode="error_integral", task="track")
    cfg = default_agent_config("cddpg", obs_mode="error_integral", obs_norm="error_log",
                               **TINY_AGENT)
    agent = make_agent("cddpg", env.observation_space, env.action_space, cfg, seed=0)
    o = np.random.default_rng(1).uniform(-1, 1, (8, 15)).astype(np.float32)
    assert agent.act(o).shape == (8, 3)
    # The C-Net's PD target reads the first six entries as in the error layout.
    t = agent.comp.target_difference(torch.as_tensor(o))
    expected = (cfg.cnet_gain * o[:, :3] + cfg.cnet_vel_gain * o[:, 3:6]).clip(-1, 1)
    np.testing.assert_allclose(t.numpy(), expected, rtol=1e-6)
    with pytest.raises(ValueError, match="observation"):
        agent.act(o[:, :12])


def test_envs_that_stand_still_do_not_integrate():
    from uav_track.envs.core import TrackingCore

    core = TrackingCore(2, task="track", trajectory="helix", obs_mode="error_integral",
                        init_pos_std=0.5)
    for i in range(2):
        core.seed(i, 5 + i)
        core.reset_env(i)
    core.observe()
    u = np.zeros((2, 3))
    core.step(u)
    before = core.integral.copy()
    s = core.step(u, active=np.array([True, False]))
    assert not np.array_equal(core.integral[0], before[0])
    np.testing.assert_array_equal(core.integral[1], before[1])
    np.testing.assert_array_equal(s["obs"][1, 12:], before[1].astype(np.float32))
