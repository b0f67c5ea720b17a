import numpy as np
import pytest

from uav_track.env import TrackingEnv
from uav_track.vector_env import PointMassVectorEnv


@pytest.mark.parametrize("obs_mode", ["paper", "error"])
@pytest.mark.parametrize("reward", ["paper", "dense"])
def test_matches_single_envs_on_the_helix(obs_mode, reward):
    n = 4
    venv = PointMassVectorEnv(n, task="track", trajectory="helix", obs_mode=obs_mode,
                              reward=reward, noise_std=0.0)
    singles = [TrackingEnv(task="track", trajectory="helix", obs_mode=obs_mode, reward=reward,
                           plant_kwargs={"noise_std": 0.0}) for _ in range(n)]
    obs, _ = venv.reset(seed=0)
    for i, env in enumerate(singles):
        np.testing.assert_allclose(obs[i], env.reset(seed=i)[0], atol=1e-6)
    rng = np.random.default_rng(0)
    for k in range(200):
        # small random commands keep every UAV in the box; the first step also tests clipping
        a = rng.uniform(-0.1, 0.1, size=(n, 3))
        if k == 0:
            a[:] = [-1.5, 1.5, 2.0]
        obs, r, term, trunc, info = venv.step(a)
        for i, env in enumerate(singles):
            o, ri, te, tr, inf = env.step(a[i])
            np.testing.assert_allclose(obs[i], o, atol=1e-5)
            assert r[i] == pytest.approx(ri, abs=1e-9)
            assert (term[i], trunc[i]) == (te, tr)
            assert info["distance"][i] == pytest.approx(inf["distance"], abs=1e-9)


def test_track_episodes_truncate_at_1200_and_autoreset():
    venv = PointMassVectorEnv(3, task="track", trajectory="helix", noise_std=0.0)
    venv.reset(seed=1)
    for k in range(1, 1201):
        obs, r, term, trunc, info = venv.step(np.zeros((3, 3)))
        assert not term.any()
        if k < 1200:
            assert not trunc.any()
    assert trunc.all() and info["_final_obs"].all()
    # the final observation is the end of the helix; the returned one is a fresh start
    np.testing.assert_allclose(info["final_obs"][:, 6:9],
                               np.tile([8.0, 5.0, 1.0 + 2 * np.pi], (3, 1)), atol=1e-5)
    np.testing.assert_allclose(obs[:, 6:9], np.tile([8.0, 5.0, 1.0], (3, 1)), atol=1e-5)
    assert (venv.steps == 0).all()


def test_catch_starts_and_ends_like_the_paper():
    venv = PointMassVectorEnv(64, task="catch", obs_mode="error")
    obs, info = venv.reset(seed=0)
    assert obs.shape == (64, 12) and obs in venv.observation_space
    assert (info["distance"] >= 1.0 - 1e-9).all() and (info["distance"] <= 4.0 + 1e-9).all()
    # fly straight at the target: every env succeeds and resets within 200 steps
    done = np.zeros(64, bool)
    for _ in range(200):
        e = obs[:, 0:3] - 0.8 * obs[:, 3:6] * -1  # p* - p plus damping on v* - v
        obs, r, term, trunc, info = venv.step(np.clip(2.0 * e, -1, 1))
        done |= term & info["success"]
        assert (r <= 0).all()
    assert done.all()


def test_bad_input():
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        PointMassVectorEnv(0)
    with pytest.raises(ValueError, match="not vectorised"):
        PointMassVectorEnv(2, trajectory="smooth")
    with pytest.raises(ValueError, match="unknown obs_mode"):
        PointMassVectorEnv(2, obs_mode="x")
    venv = PointMassVectorEnv(2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        venv.step(np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        venv.step(np.array([[0, 0, np.nan], [0, 0, 0]]))


def test_time_limit_truncates_track_and_catch_and_autoresets():
    venv = PointMassVectorEnv(3, task="track", trajectory="helix", noise_std=0.0,
                              init_pos_std=0.0, time_limit=5)
    venv.reset(seed=0)
    assert (venv.max_steps == 5).all()
    for _ in range(2):  # the autoreset episode is cut at 5 steps too
        for k in range(1, 6):
            obs, r, term, trunc, info = venv.step(np.zeros((3, 3)))
            assert not term.any()
            assert trunc.all() == (k == 5) and trunc.any() == (k == 5)
        assert "final_obs" in info and info["_final_obs"].all()
        assert (venv.steps == 0).all()
        # the fresh episode starts back at the helix's t=0 point, on the target
        np.testing.assert_allclose(obs[:, 6:9], np.tile([8.0, 5.0, 1.0], (3, 1)), atol=1e-5)
        np.testing.assert_allclose(obs[:, 0:3], obs[:, 6:9], atol=1e-5)
    # default None is today's behaviour: track episodes last the full 1200-step helix
    venv = PointMassVectorEnv(3, task="track", trajectory="helix")
    venv.reset(seed=0)
    assert (venv.max_steps == 1200).all()
    # catch: the smaller of max_episode_steps and time_limit wins
    for max_episode_steps, time_limit, expected in [(7, 4, 4), (3, 9, 3), (1000, None, 1000)]:
        venv = PointMassVectorEnv(2, task="catch", noise_std=0.0,
                                  max_episode_steps=max_episode_steps, time_limit=time_limit)
        venv.reset(seed=0)
        assert (venv.max_steps == expected).all()
        if expected < 10:
            for k in range(1, expected + 1):
                _, _, term, trunc, _ = venv.step(np.zeros((2, 3)))
                assert not term.any()  # catch starts >= 1 m away and the UAVs stay still
                assert trunc.all() == (k == expected) and trunc.any() == (k == expected)
            assert (venv.steps == 0).all()


def test_time_limit_keeps_terminal_steps_terminated():
    # full thrust out of the box at the same step the time limit hits: terminated, not truncated
    venv = PointMassVectorEnv(2, task="track", trajectory="helix", noise_std=0.0, time_limit=1)
    venv.reset(seed=0)
    venv.v[0] = [0.0, 0.0, -1000.0]
    _, _, term, trunc, _ = venv.step(np.zeros((2, 3)))
    assert term.tolist() == [True, False] and trunc.tolist() == [False, True]


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "5"])
def test_bad_time_limit(bad):
    with pytest.raises(ValueError, match="time_limit must be a positive integer or None"):
        PointMassVectorEnv(2, time_limit=bad)


def _rollout(venv, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        out.append((obs, r, term, trunc, {k: np.copy(v) for k, v in info.items()}))
    return out


def test_state_dict_round_trip_is_bit_identical():
    n = 4
    kw = dict(task="track", trajectory="random_helix", reward="dense", obs_mode="error",
              init_pos_std=0.2, time_limit=20)
    rng = np.random.default_rng(123)
    venv = PointMassVectorEnv(n, **kw)
    venv.reset(seed=1)
    _rollout(venv, rng.uniform(-1, 1, size=(30, n, 3)))
    state = venv.state_dict()
    saved = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in state.items()}
    actions = rng.uniform(-1, 1, size=(50, n, 3))
    ref = _rollout(venv, actions)
    # stepping the original did not reach into the saved dict
    for k, v in saved.items():
        if isinstance(v, np.ndarray):
            assert np.array_equal(state[k], v), k
    assert state["rng"] == saved["rng"] and state["rng"] != venv.state_dict()["rng"]
    assert not np.array_equal(state["p"], venv.p)

    fresh = PointMassVectorEnv(n, **kw)
    fresh.load_state_dict(state)
    got = _rollout(fresh, actions)
    assert sum(int(o[4].get("_final_obs", np.zeros(n, bool)).sum()) for o in ref) >= n * 2
    for (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) in zip(ref, got, strict=True):
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
        assert np.array_equal(te1, te2) and np.array_equal(tr1, tr2)
        assert i1.keys() == i2.keys()
        for k in i1:
            assert np.array_equal(i1[k], i2[k]), k
    # the loaded env does not alias the dict either: loading it again replays the same run
    again = PointMassVectorEnv(n, **kw)
    again.load_state_dict(state)
    assert np.array_equal(_rollout(again, actions)[-1][0], ref[-1][0])
    # the state is complete: after the 50 steps the two envs agree on every array
    a, b = venv.state_dict(), fresh.state_dict()
    assert all(np.array_equal(a[k], b[k]) for k in a if k != "rng") and a["rng"] == b["rng"]


def test_load_state_dict_checks_num_envs():
    state = PointMassVectorEnv(8).state_dict()
    with pytest.raises(ValueError, match="state is for 8 envs, this env has 4"):
        PointMassVectorEnv(4).load_state_dict(state)
