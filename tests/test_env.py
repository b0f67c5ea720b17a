import pickle

import gymnasium as gym
import numpy as np
import pytest

import uav_track  # noqa: F401 - registers the env ids
from uav_track.envs import TrackingEnv
from uav_track.targets.trajectories import FixedPoint, Helix

MODES = [(task, obs) for task in ("catch", "track") for obs in ("paper", "error")]


@pytest.mark.parametrize("task,obs_mode", MODES)
def test_check_env_point_mass(task, obs_mode, strict_checker):
    env = gym.make("UavTrack/PointMass-v1", task=task, obs_mode=obs_mode)
    strict_checker(env.unwrapped)


@pytest.mark.parametrize("obs_mode,dim", [("paper", 9), ("error", 12)])
def test_spaces(obs_mode, dim):
    env = TrackingEnv(obs_mode=obs_mode)
    assert env.observation_space.shape == (dim,)
    assert env.action_space.shape == (3,)
    np.testing.assert_array_equal(env.action_space.low, -1)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs in env.observation_space


def test_paper_observation_layout():
    env = TrackingEnv(task="track", trajectory="helix", obs_mode="paper", init_pos_std=0.0)
    obs, _ = env.reset(seed=0)
    tp, _, _ = env.target_state
    np.testing.assert_allclose(obs[0:3], env.plant.position, rtol=1e-6)
    np.testing.assert_allclose(obs[3:6], 0.0)
    np.testing.assert_allclose(obs[6:9], tp, rtol=1e-6)
    np.testing.assert_allclose(tp, Helix().pos(0.0))


def test_error_observation_layout():
    env = TrackingEnv(task="catch", obs_mode="error", trajectory="random_helix")
    obs, info = env.reset(seed=1)
    obs, *_, info = env.step(np.array([0.5, -0.5, 0.1]))
    tp, tv, ta = env.target_state
    np.testing.assert_allclose(obs[0:3], tp - env.plant.position, atol=1e-5)
    np.testing.assert_allclose(obs[3:6], tv - env.plant.velocity, atol=1e-5)
    np.testing.assert_allclose(obs[6:9], tv, atol=1e-6)
    np.testing.assert_allclose(obs[9:12], ta, atol=1e-6)
    np.testing.assert_allclose(info["error"], tp - env.plant.position)


def _rollout(env, seed, n=300):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        out.append(np.append(obs, r))
        if term or trunc:
            out.append(env.reset()[0])
    return np.concatenate(out)


@pytest.mark.parametrize("task", ["catch", "track"])
def test_same_seed_same_rollout(task):
    a = _rollout(TrackingEnv(task=task), 7)
    b = _rollout(TrackingEnv(task=task), 7)
    c = _rollout(TrackingEnv(task=task), 8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_env_pickles_mid_episode():
    env = TrackingEnv(task="track")
    env.reset(seed=3)
    for _ in range(10):
        env.step(np.array([0.1, 0.2, 0.3]))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        a = env.step(np.array([0.3, -0.2, 0.1]))
        b = clone.step(np.array([0.3, -0.2, 0.1]))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]


@pytest.mark.parametrize("reward", ["paper", "dense"])
def test_reward_terms_sum_exactly(reward):
    env = TrackingEnv(task="catch", reward=reward)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    seen_nonzero = 0
    for _ in range(500):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 3))
        total = 0.0
        for v in info["reward_terms"].values():
            total += v
        assert total == r
        assert r <= 0
        seen_nonzero += r < 0
        if term or trunc:
            env.reset()
    assert seen_nonzero > 100


def test_paper_reward_values():
    env = TrackingEnv(
        task="track",
        reward="zero_inside",
        trajectory=FixedPoint(np.array([5.0, 5.0, 5.0])),
        plant_kwargs={"noise_std": 0.0},
    )
    env.reset(seed=0)
    env.plant.reset(np.array([5.0, 5.0, 6.0]), np.zeros(3), env.np_random)
    _, r, *_, info = env.step(np.zeros(3))
    assert info["distance"] == pytest.approx(1.0)
    assert r == pytest.approx(-1.0)
    env.plant.reset(np.array([5.0, 5.0, 5.2]), np.zeros(3), env.np_random)
    _, r, *_, info = env.step(np.zeros(3))
    assert r == 0.0 and info["success"]


def test_dense_reward_keeps_paying_inside_radius():
    env = TrackingEnv(
        task="track",
        reward="dense",
        trajectory=FixedPoint(np.full(3, 5.0)),
        plant_kwargs={"noise_std": 0.0},
    )
    env.reset(seed=0)
    rewards = []
    for dz in (0.25, 0.1, 0.0):
        env.plant.reset(np.array([5.0, 5.0, 5.0 + dz]), np.zeros(3), env.np_random)
        rewards.append(env.step(np.zeros(3))[1])
    assert rewards[0] < rewards[1] < rewards[2] == 0.0


def test_catch_ends_on_success_and_track_runs_full_length():
    from uav_track.control import ReferenceController

    env = TrackingEnv(task="catch", obs_mode="error")
    ctrl = ReferenceController.for_env(env)
    obs, info = env.reset(seed=0)
    assert info["distance"] >= 1.0 - 1e-9
    for steps in range(1, 1001):  # noqa: B007 - read after the loop
        obs, r, term, trunc, info = env.step(ctrl(obs))
        if term or trunc:
            break
    assert term and not trunc and info["success"] and info["failure"] is None
    assert steps < 200

    env = TrackingEnv(task="track", trajectory="helix", init_pos_std=0.0, time_limit=None,
                      plant_kwargs={"noise_std": 0.0})
    env.reset(seed=0)
    for steps in range(1, 2000):  # noqa: B007 - read after the loop
        *_, term, trunc, info = env.step(np.zeros(3))
        if term or trunc:
            break
    # a UAV at rest inside the box: only the end of the helix ends the episode
    assert trunc and not term and steps == 1200
    assert info["time"] == pytest.approx(60.0)


def test_catch_truncates_at_time_limit():
    env = TrackingEnv(task="catch", max_episode_steps=25, trajectory="fixed")
    env.reset(seed=0)
    for steps in range(1, 100):  # noqa: B007 - read after the loop
        *_, term, trunc, _ = env.step(np.zeros(3))
        if term or trunc:
            break
    assert trunc and steps == 25


def test_leaving_the_box_terminates_with_a_cause():
    env = TrackingEnv(task="track", plant_kwargs={"noise_std": 0.0})
    env.reset(seed=0)
    for _ in range(400):
        obs, r, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0]))
        if term or trunc:
            break
    assert term and info["failure"] == "out_of_bounds"
    assert env.plant.position[0] > 10.0
    assert obs in env.observation_space
    env.reset()  # the next episode works


def test_out_of_range_actions_are_clipped():
    a = TrackingEnv(task="track", plant_kwargs={"noise_std": 0.0})
    b = TrackingEnv(task="track", plant_kwargs={"noise_std": 0.0})
    a.reset(seed=0)
    b.reset(seed=0)
    oa = a.step(np.array([5.0, -7.0, 0.5]))[0]
    ob = b.step(np.array([1.0, -1.0, 0.5]))[0]
    np.testing.assert_array_equal(oa, ob)


@pytest.mark.parametrize(
    "action,match",
    [
        (np.array([np.nan, 0.0, 0.0]), r"non-finite values .*\{0: nan\}"),
        (np.array([0.0, np.inf, -np.inf]), r"\{1: inf, 2: -inf\}"),
        (np.zeros(2), r"shape \(3,\), got shape \(2,\)"),
        (np.zeros((1, 3)), r"shape \(3,\), got shape \(1, 3\)"),
        (["a", "b", "c"], "action must be 3 real numbers"),
        (np.array([1j, 0, 0]), "action must be 3 real numbers"),
        (np.array([True, False, True]), "int or float dtype"),
        ([[1, 2], [3]], "action must be 3 real numbers"),
        (None, "action must"),
    ],
)
def test_bad_actions_raise(action, match):
    env = TrackingEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_step_before_reset_is_a_clear_error():
    with pytest.raises(RuntimeError, match="reset"):
        TrackingEnv().step(np.zeros(3))


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"dt": 0}, "dt must be a positive"),
        ({"dt": -0.1}, "dt must be a positive"),
        ({"dt": float("nan")}, "dt must be a positive"),
        ({"success_radius": 0}, "success_radius must be a positive"),
        ({"a_max": -1}, "a_max must be a positive"),
        ({"a_max": "2"}, "a_max must be a positive"),
        ({"obs_mode": "pixels"}, "unknown obs_mode 'pixels'"),
        ({"task": "hover"}, "unknown task 'hover'"),
        ({"reward": "sparse"}, "unknown reward preset 'sparse'"),
        ({"trajectory": "spiral"}, "unknown trajectory 'spiral'"),
        ({"trajectory": 42}, "trajectory must be a name or a Trajectory"),
        ({"plant": "blimp"}, "unknown plant 'blimp'"),
        ({"max_episode_steps": 0}, "max_episode_steps must be >= 1"),
        ({"max_episode_steps": 2.5}, "max_episode_steps must be an integer"),
        ({"catch_distance": (3, 1)}, "catch_distance"),
        ({"plant_kwargs": {"noise_std": -1}}, "noise_std must be >= 0"),
        ({"plant_kwargs": {"wind": 3}}, "bad plant_kwargs"),
        ({"render_mode": "window"}, "render_mode 'window' is not supported"),
        ({"render_size": (0, 480)}, "render_size must be"),
        ({"render_camera": "drone"}, "unknown render_camera"),
    ],
)
def test_bad_constructor_values_raise_before_running(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TrackingEnv(**kwargs)


def test_metadata_fps_matches_dt():
    assert TrackingEnv(dt=0.05).metadata["render_fps"] == pytest.approx(20.0)
    assert TrackingEnv(dt=0.02).metadata["render_fps"] == pytest.approx(50.0)


def test_the_0_1_spellings_are_accepted_aliases():
    """0.1 called the 9-D layout, the paper's reward and a preset all "paper", and a preset
    and a camera "track"; those spellings map to today's names for one release."""
    from uav_track.training import default_config

    env = TrackingEnv(obs_mode="paper", reward="paper", render_camera="track")
    assert (env.obs_mode, env.reward_preset, env.render_camera) == ("state", "zero_inside",
                                                                    "chase")
    assert default_config("ddpg", "track").env == default_config("ddpg", "tracking").env
    assert default_config("ddpg", env={"obs_mode": "paper"}).agent.obs_mode == "state"
    with pytest.raises(ValueError, match="unknown obs_mode 'paperz'"):
        TrackingEnv(obs_mode="paperz")
