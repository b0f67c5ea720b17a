import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uav_track  # noqa: F401  (registers the env ids)
from uav_track.envs import TrackingEnv, TrackingVectorEnv

PM = {"plant_kwargs": {"noise_std": 0.0}}


def _compare_to_singles(venv, singles, actions, seed):
    """Step the vector env and N TrackingEnvs with the same actions; rows must be equal."""
    obs, info = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=seed + i)
        assert np.array_equal(obs[i], o)
        assert info["distance"][i] == inf["distance"]
    ended = 0
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        for i, env in enumerate(singles):
            o, ri, te, tr, inf = env.step(a[i])
            last = info["final_info"] if (te or tr) else info
            if te or tr:
                ended += 1
                assert np.array_equal(info["final_obs"][i], o)
                o, reset_info = env.reset()
                assert info["distance"][i] == reset_info["distance"]
            else:
                assert np.array_equal(obs[i], o)
            assert r[i] == ri and term[i] == te and trunc[i] == tr
            assert set(inf) <= {k for k in last if not k.startswith("_")} | {"plant_params"}
            for key in ("time", "distance", "success", "failure"):
                assert last[key][i] == inf[key], key
            for key in ("error", "velocity_error"):
                assert np.array_equal(last[key][i], inf[key]), key
            terms = last["reward_terms"]
            assert {k: terms[k][i] for k in inf["reward_terms"]} == inf["reward_terms"]
            assert sum(inf["reward_terms"].values()) == pytest.approx(ri, abs=1e-12)
    return ended


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), task=st.sampled_from(["catch", "track"]),
       trajectory=st.sampled_from(["helix", "random_helix", "mixed", "fixed", "smooth"]),
       obs_mode=st.sampled_from(["paper", "error"]), reward=st.sampled_from(["paper", "dense"]),
       noise=st.sampled_from([0.0, 0.1, 0.5]), n=st.integers(1, 6),
       time_limit=st.sampled_from([None, 7, 40]))
def test_vector_rows_equal_independent_single_envs(seed, task, trajectory, obs_mode, reward,
                                                    noise, n, time_limit):
    kw = dict(task=task, trajectory=trajectory, obs_mode=obs_mode, reward=reward,
              init_pos_std=0.3, time_limit=time_limit, max_episode_steps=60,
              plant_kwargs={"noise_std": noise})
    venv = TrackingVectorEnv(n, **kw)
    singles = [TrackingEnv(**kw) for _ in range(n)]
    rng = np.random.default_rng(seed)
    # large commands too, so episodes end by leaving the box as well as by the time limit
    actions = rng.uniform(-1, 1, size=(80, n, 3)) * rng.choice([0.2, 1.5], size=(80, 1, 1))
    _compare_to_singles(venv, singles, actions.astype(np.float32), seed)


def test_rows_end_every_way_and_stay_equal():
    """A hand-picked run in which envs succeed (catch), leave the box and time out."""
    kw = dict(task="catch", obs_mode="error", reward="dense", max_episode_steps=50, **PM)
    n = 6
    venv, singles = TrackingVectorEnv(n, **kw), [TrackingEnv(**kw) for _ in range(n)]
    rng = np.random.default_rng(3)
    acts = []
    for k in range(300):
        a = rng.uniform(-1, 1, (n, 3))
        a[:2] = 0.0 if k % 2 else a[:2]  # rows 0-1 drift slowly and time out
        a[5] = [0, 0, -1]  # row 5 dives out of the box
        acts.append(a)
    assert _compare_to_singles(venv, singles, acts, seed=11) >= 10


def test_quadrotor_vector_rows_equal_single_envs():
    kw = dict(plant="quadrotor_ideal", task="track", trajectory="random_helix",
              obs_mode="error", reward="dense", time_limit=30, init_pos_std=0.2)
    venv, singles = TrackingVectorEnv(3, **kw), [TrackingEnv(**kw) for _ in range(3)]
    rng = np.random.default_rng(0)
    _compare_to_singles(venv, singles, rng.uniform(-0.5, 0.5, (70, 3, 3)), seed=5)


def test_seed_list_and_int_seed_agree():
    a, b = TrackingVectorEnv(3, task="catch"), TrackingVectorEnv(3, task="catch")
    assert np.array_equal(a.reset(seed=4)[0], b.reset(seed=[4, 5, 6])[0])
    with pytest.raises(ValueError, match="an int or a list of 3 ints"):
        a.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        a.reset(seed=[1, -2, 3])


def test_infos_carry_masks_and_final_infos():
    venv = TrackingVectorEnv(2, task="track", trajectory="helix", reward="dense", time_limit=3,
                             **PM)
    venv.reset(seed=0)
    for _ in range(2):
        _, _, _, _, info = venv.step(np.zeros((2, 3)))
        assert "final_obs" not in info
        for key in ("time", "distance", "error", "success", "failure", "reward_terms"):
            assert info[f"_{key}"].all(), key
    _, _, term, trunc, info = venv.step(np.zeros((2, 3)))
    assert trunc.all() and not term.any()
    assert info["_final_obs"].all() and info["_final_info"].all()
    assert info["final_info"]["time"].tolist() == pytest.approx([0.15, 0.15])
    assert info["time"].tolist() == [0.0, 0.0]  # the new episodes' first infos
    assert not info["_reward_terms"].any()  # a reset row has no reward terms yet


def test_track_episodes_truncate_at_1200_and_autoreset():
    venv = TrackingVectorEnv(3, task="track", trajectory="helix", obs_mode="state",
                             time_limit=None, **PM)
    venv.reset(seed=1)
    for k in range(1, 1201):
        obs, r, term, trunc, info = venv.step(np.zeros((3, 3)))
        assert not term.any()
        assert trunc.any() == (k == 1200)
    assert trunc.all() and info["_final_obs"].all()
    final = np.stack(info["final_obs"])
    np.testing.assert_allclose(final[:, 6:9], np.tile([8.0, 5.0, 1.0 + 2 * np.pi], (3, 1)),
                               atol=1e-5)
    np.testing.assert_allclose(obs[:, 6:9], np.tile([8.0, 5.0, 1.0], (3, 1)), atol=1e-5)
    assert (venv.core.steps == 0).all()


def test_time_limit_keeps_terminal_steps_terminated():
    # out of the box at the step the time limit hits: terminated, not truncated
    venv = TrackingVectorEnv(2, task="track", trajectory="helix", time_limit=1, **PM)
    venv.reset(seed=0)
    venv.core.plants.v[0] = [0.0, 0.0, -1000.0]
    _, _, term, trunc, info = venv.step(np.zeros((2, 3)))
    assert term.tolist() == [True, False] and trunc.tolist() == [False, True]
    assert info["final_info"]["failure"][0] == "out_of_bounds"
    assert info["final_info"]["reward_terms"]["failure"][0] < -100  # the env's own penalty


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "5"])
def test_bad_time_limit(bad):
    with pytest.raises(ValueError, match="time_limit must be a positive integer or None"):
        TrackingVectorEnv(2, time_limit=bad)


def test_bad_input():
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        TrackingVectorEnv(0)
    with pytest.raises(ValueError, match="unknown obs_mode"):
        TrackingVectorEnv(2, obs_mode="x")
    venv = TrackingVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 3)))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        venv.step(np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        venv.step(np.array([[0, 0, np.nan], [0, 0, 0]]))


def _rollout(venv, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        out.append((obs, r, term, trunc, info["distance"].copy()))
    return out


@pytest.mark.parametrize("plant", ["point_mass", "quadrotor_ideal"])
def test_state_dict_round_trip_is_bit_identical(plant):
    n = 3
    kw = dict(plant=plant, task="track", trajectory="random_helix", reward="dense",
              obs_mode="error", init_pos_std=0.2, time_limit=20)
    rng = np.random.default_rng(123)
    venv = TrackingVectorEnv(n, **kw)
    venv.reset(seed=1)
    _rollout(venv, rng.uniform(-1, 1, size=(30, n, 3)))
    state = venv.state_dict()
    actions = rng.uniform(-1, 1, size=(50, n, 3))
    ref = _rollout(venv, actions)
    for _ in range(2):  # loading does not alias the dict: twice gives the same run
        fresh = TrackingVectorEnv(n, **kw)
        fresh.load_state_dict(state)
        for a, b in zip(ref, _rollout(fresh, actions), strict=True):
            assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_load_state_dict_checks_num_envs():
    state = TrackingVectorEnv(8).state_dict()
    with pytest.raises(ValueError, match="env state is for 8 envs, this env has 4"):
        TrackingVectorEnv(4).load_state_dict(state)


@pytest.mark.parametrize("env_id", ["UavTrack/PointMass-v1", "UavTrack/QuadrotorIdeal-v1"])
def test_make_vec_uses_the_vector_entry_point(env_id):
    venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, TrackingVectorEnv) and venv.num_envs == 3
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, _ = venv.reset(seed=0)
    assert obs in venv.observation_space and obs.shape[0] == 3
    venv.step(np.zeros((3, 3), np.float32))


def test_works_under_gymnasium_vector_wrappers():
    venv = gym.make_vec("UavTrack/PointMass-v1", num_envs=4, time_limit=20,
                        vectorization_mode="vector_entry_point", autoreset_mode="NextStep")
    venv = gym.wrappers.vector.NormalizeObservation(
        gym.wrappers.vector.RecordEpisodeStatistics(venv))
    venv.reset(seed=0)
    episodes = 0
    for _ in range(45):
        _, _, term, trunc, info = venv.step(np.zeros((4, 3), np.float32))
        if "episode" in info:
            episodes += int(info["_episode"].sum())
            assert (info["episode"]["l"][info["_episode"]] == 20).all()
    assert episodes == 8


def test_next_step_autoreset_rows_equal_single_envs():
    kw = dict(task="track", trajectory="random_helix", time_limit=6, **PM)
    venv = TrackingVectorEnv(2, autoreset_mode="NextStep", **kw)
    singles = [TrackingEnv(**kw) for _ in range(2)]
    obs, _ = venv.reset(seed=2)
    single_obs = [e.reset(seed=2 + i)[0] for i, e in enumerate(singles)]
    rng = np.random.default_rng(0)
    for k in range(20):
        a = rng.uniform(-1, 1, (2, 3))
        obs, r, term, trunc, info = venv.step(a)
        if k % 7 == 6:  # the step after the time limit: a fresh start, reward 0
            for i, e in enumerate(singles):
                single_obs[i] = e.reset()[0]
            assert (r == 0).all() and not (term | trunc).any()
            assert not info["_reward_terms"].any()
        else:
            for i, e in enumerate(singles):
                single_obs[i], ri, te, tr, _ = e.step(a[i])
                assert r[i] == ri and trunc[i] == tr == (k % 7 == 5)
        assert np.array_equal(obs, np.array(single_obs))
