"""EnvConfig.action_history: the observation ends with the last k normalised actions applied."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import TINY_AGENT

from uav_track.agents.networks import ErrorLog, ObsScaler
from uav_track.control import make_reference
from uav_track.envs import EnvConfig, TrackingEnv, TrackingVectorEnv
from uav_track.envs.core import TrackingCore
from uav_track.evaluation import evaluate, flight_env
from uav_track.task.observation import OBS_DIMS, action_history_of

KW = {"task": "track", "trajectory": "helix", "init_pos_std": 0.5}
# Out-of-range on purpose: the env applies (and so observes) them clipped to [-1, 1].
ACTIONS = np.random.default_rng(0).uniform(-1.5, 1.5, (30, 3))


def fly(env, actions, seed=3):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, _, term, trunc, _ = env.step(a)
        out.append(obs)
        assert not (term or trunc)
    return np.array(out)


@pytest.mark.parametrize("obs_mode", list(OBS_DIMS))
def test_each_layout_gains_three_bounded_entries_per_past_action(obs_mode):
    env = TrackingEnv(obs_mode=obs_mode, action_history=3)
    d = OBS_DIMS[obs_mode]
    assert env.observation_space.shape == (d + 9,)
    assert env.observation_space.low[d:].tolist() == [-1.0] * 9
    assert env.observation_space.high[d:].tolist() == [1.0] * 9
    assert action_history_of(obs_mode, env.observation_space.low,
                             env.observation_space.high) == 3
    base = TrackingEnv(obs_mode=obs_mode)
    assert action_history_of(obs_mode, base.observation_space.low,
                             base.observation_space.high) == 0
    obs = fly(env, ACTIONS[:5])
    np.testing.assert_array_equal(obs[:, :d], fly(base, ACTIONS[:5]))  # the layout unchanged
    assert all(env.observation_space.contains(o) for o in obs)


def test_the_extra_entries_are_the_applied_actions_newest_first_and_zero_after_reset():
    env = TrackingEnv(action_history=3, **KW)
    obs = fly(env, ACTIONS)
    applied = np.clip(ACTIONS, -1, 1).astype(np.float32)
    assert (np.abs(ACTIONS) > 1).any()  # some were clipped
    np.testing.assert_array_equal(obs[0, 12:], 0.0)
    np.testing.assert_array_equal(obs[1, 12:], np.r_[applied[0], np.zeros(6)])
    np.testing.assert_array_equal(obs[2, 12:], np.r_[applied[1], applied[0], np.zeros(3)])
    for t in range(3, len(ACTIONS) + 1):
        np.testing.assert_array_equal(obs[t, 12:], applied[t - 3:t][::-1].ravel())
    obs, _ = env.reset(seed=4)
    np.testing.assert_array_equal(obs[12:], 0.0)


def test_zero_is_the_default_and_the_observation_of_before():
    assert EnvConfig().action_history == 0
    assert "action_history" in EnvConfig().env_kwargs()
    a, b = TrackingEnv(**KW), TrackingEnv(action_history=0, **KW)
    assert a.observation_space == b.observation_space and a.observation_space.shape == (12,)
    np.testing.assert_array_equal(fly(a, ACTIONS), fly(b, ACTIONS))


@pytest.mark.parametrize("bad", [-1, 11, 2.0, True, "3", None])
def test_bad_values_are_one_line_errors(bad):
    for build in (lambda: EnvConfig(action_history=bad),
                  lambda: TrackingEnv(action_history=bad),
                  lambda: TrackingVectorEnv(2, action_history=bad)):
        with pytest.raises(ValueError, match=r"action_history must be an integer") as e:
            build()
        assert "\n" not in str(e.value)


def test_vector_rows_equal_single_envs_through_autoresets():
    kw = {"task": "track", "trajectory": "random_helix", "time_limit": 7, "action_history": 2}
    venv = TrackingVectorEnv(3, **kw)
    singles = [TrackingEnv(**kw) for _ in range(3)]
    obs, _ = venv.reset(seed=[10, 11, 12])
    for e, s in zip(singles, (10, 11, 12), strict=True):
        e.reset(seed=s)
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(20):
        u = rng.uniform(-1.2, 1.2, (3, 3))
        obs, _, term, trunc, info = venv.step(u)
        for i, e in enumerate(singles):
            o, _, t1, t2, _ = e.step(u[i])
            applied = np.clip(u[i], -1, 1).astype(np.float32)
            if t1 or t2:  # the vector env restarted it: a fresh history
                ended += 1
                np.testing.assert_array_equal(info["final_obs"][i], o)
                np.testing.assert_array_equal(info["final_obs"][i][12:15], applied)
                o, _ = e.reset()
                np.testing.assert_array_equal(obs[i, 12:], 0.0)
            else:
                np.testing.assert_array_equal(obs[i, 12:15], applied)
            np.testing.assert_array_equal(obs[i], o)
    assert ended >= 6


def test_next_step_autoreset_and_standing_envs_keep_their_history():
    venv = TrackingVectorEnv(2, autoreset_mode="NextStep", time_limit=3, action_history=1,
                             **KW)
    venv.reset(seed=0)
    u = np.full((2, 3), 0.25)
    for _ in range(3):
        obs, *_ = venv.step(u)
    np.testing.assert_array_equal(obs[:, 12:], 0.25)
    obs, reward, *_ = venv.step(np.full((2, 3), -0.5))  # both restart, the action ignored
    np.testing.assert_array_equal(obs[:, 12:], 0.0)
    core = TrackingCore(2, action_history=2, **KW)
    for i in range(2):
        core.seed(i, i)
        core.reset_env(i)
    core.step(np.full((2, 3), 0.5))
    s = core.step(np.full((2, 3), -0.5), active=np.array([True, False]))
    np.testing.assert_array_equal(s["obs"][0, 12:], [-0.5] * 3 + [0.5] * 3)
    np.testing.assert_array_equal(s["obs"][1, 12:], [0.5] * 3 + [0.0] * 3)


def test_a_saved_env_state_continues_its_history():
    venv = TrackingVectorEnv(2, action_history=2, **KW)
    venv.reset(seed=5)
    for a in ACTIONS[:4]:
        venv.step(np.tile(a, (2, 1)))
    state = venv.state_dict()
    after = [venv.step(np.tile(a, (2, 1)))[0] for a in ACTIONS[4:8]]
    venv.load_state_dict(state)
    again = [venv.step(np.tile(a, (2, 1)))[0] for a in ACTIONS[4:8]]
    np.testing.assert_array_equal(np.array(after), np.array(again))
    with pytest.raises(ValueError, match="2 past actions per env, this env observes 1"):
        TrackingVectorEnv(2, action_history=1, **KW).load_state_dict(state)


@pytest.mark.parametrize("name", ["pd", "pid"])
def test_references_fly_an_env_with_history_as_without(name):
    kw = {"trajectory": "helix", "plant": "quadrotor"}
    without = evaluate(make_reference(name, plant="quadrotor"), **kw)
    res = evaluate(make_reference(name, plant="quadrotor"), action_history=2, **kw)
    assert res.meta["action_history"] == 2 and without.meta["action_history"] == 0
    assert res.metrics["completed"] and res.metrics["pos_err_mean"] < 0.05
    assert res.metrics["pos_err_mean"] == without.metrics["pos_err_mean"]
    np.testing.assert_array_equal(res.log["action"], without.log["action"])


def test_obs_scalers_pass_the_past_actions_through_unscaled():
    env = TrackingEnv(action_history=2)
    obs = torch.as_tensor(np.random.default_rng(2).uniform(-1, 1, (5, 18)), dtype=torch.float32)
    box = ObsScaler(env.observation_space.low, env.observation_space.high)
    for scaler in (box, ErrorLog(), ObsScaler(dim=18)):
        torch.testing.assert_close(scaler(obs)[:, 12:], obs[:, 12:], rtol=0, atol=0)
    assert not torch.equal(box(obs)[:, :12], obs[:, :12])  # the layout itself is scaled


def test_a_layout_with_other_bounds_is_not_a_history():
    low, high = TrackingEnv(obs_mode="error_integral").observation_space.low, \
        TrackingEnv(obs_mode="error_integral").observation_space.high
    assert action_history_of("error", low, high) is None  # the integral is bounded by 2
    state = TrackingEnv(obs_mode="state").observation_space
    assert action_history_of("error", state.low, state.high) is None
    assert action_history_of("state", np.zeros(10), np.ones(10)) is None


def test_a_ddpg_run_with_history_trains_checkpoints_loads_and_evaluates(tmp_path):
    from uav_track.training import default_config, load_run, resume, train

    def run(name):
        return default_config("ddpg", agent=TINY_AGENT, env={"action_history": 2,
                                                             "max_episode_steps": 40},
                              total_steps=120, eval_every=0, checkpoint_every=60,
                              run_dir=str(tmp_path / name), progress=False, tensorboard=False)

    result = train(run("run"))
    assert result.agent.obs_dim == 18
    train(run("halves"), stop_after=60)  # the env's state, past actions too, resumes exactly
    resumed = resume(tmp_path / "halves")
    for a, b in zip(resumed.agent.actor.parameters(), result.agent.actor.parameters(),
                    strict=True):
        assert torch.equal(a, b)
    run = load_run(tmp_path / "run")
    assert run.env.action_history == 2 and run.agent.obs_dim == 18
    obs = np.random.default_rng(3).uniform(-1, 1, (4, 18)).astype(np.float32)
    np.testing.assert_array_equal(run.agent.act(obs), result.agent.act(obs))
    res = evaluate(run.agent, **run.env.env_kwargs())
    assert res.meta["action_history"] == 2 and np.isfinite(res.metrics["pos_err_mean"])
    assert flight_env(run.agent).action_history == 2  # the agent declares its history
    with pytest.raises(ValueError, match="reads action_history=2"):
        flight_env(run.agent, action_history=0)


def test_an_agent_still_refuses_an_observation_of_another_layout():
    import gymnasium as gym

    from uav_track.agents.base import _check_spaces
    from uav_track.agents.config import AgentConfig

    act = gym.spaces.Box(-1.0, 1.0, (3,))
    error_env = gym.spaces.Box(-np.inf, np.inf, (12,))
    with pytest.raises(ValueError, match="expects a 9-D observation"):
        _check_spaces(error_env, act, AgentConfig(obs_mode="state"))
    # 12 + 3 entries bounded by +-2 are the error integral, not one past action.
    lo, hi = np.r_[np.full(12, -50.0), np.full(3, -2.0)], np.r_[np.full(12, 50.0), np.full(3, 2.0)]
    with pytest.raises(ValueError, match="expects a 12-D observation"):
        _check_spaces(gym.spaces.Box(lo, hi), act, AgentConfig(obs_mode="error"))
    lo[12:], hi[12:] = -1.0, 1.0
    _check_spaces(gym.spaces.Box(lo, hi), act, AgentConfig(obs_mode="error"))
