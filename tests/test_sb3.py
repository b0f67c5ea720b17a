"""Stable-Baselines3 drives the env unchanged, and through uav_track.sb3 the vector env.

Skipped whole when SB3 is absent (pip install 'uav-track[sb3]')."""

import importlib
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch

import uav_track
from uav_track.envs import TrackingEnv, TrackingVectorEnv

sb3 = pytest.importorskip("stable_baselines3", reason="needs the sb3 extra: "
                          "pip install 'uav-track[sb3]'")
from stable_baselines3.common.vec_env import VecEnvWrapper  # noqa: E402

from uav_track.sb3 import SB3VecEnv  # noqa: E402


@pytest.fixture(autouse=True)
def one_torch_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.mark.parametrize("env_id", sorted(uav_track.ENV_IDS.values()))
def test_sb3_env_checker_accepts_every_plant(env_id):
    from stable_baselines3.common.env_checker import check_env

    check_env(gym.make(env_id, task="track", obs_mode="error").unwrapped, warn=True)


def test_sb3_td3_trains_and_is_evaluated_by_uav_track():
    env = gym.make("UavTrack/PointMass-v1", task="track", obs_mode="error",
                   max_episode_steps=200)
    model = sb3.TD3("MlpPolicy", env, learning_starts=100, seed=0, device="cpu",
                    policy_kwargs={"net_arch": [32, 32]}).learn(400)
    res = uav_track.evaluate(lambda o: model.predict(o, deterministic=True)[0],
                             obs_mode="error")
    # A 400-step policy may leave the box: then the log stops there and names the cause.
    assert len(res.log["t"]) == 1201 or res.metrics["failure"] == "out_of_bounds"
    assert np.isfinite(res.metrics["pos_err_mean"]) and res.metrics["pos_err_mean"] > 0


# ---------------------------------------------------------------- the incentive

@pytest.mark.parametrize("algo", ["TD3", "SAC", "DDPG", "PPO", "A2C"])
def test_leaving_never_pays_an_agent_whose_discount_the_term_is_given(algo):
    """With ``failure_penalty_gamma`` at the algorithm's default gamma (read from SB3, not
    copied), leaving costs at least staying at that distance forever; at the env's default
    (the project's agents' 0.95) a failure costs a 0.99 learner a fifth of that."""
    import inspect

    from uav_track.training import default_config

    gamma = inspect.signature(getattr(sb3, algo)).parameters["gamma"].default

    def failure(**kw):
        env = gym.make("UavTrack/PointMass-v1", task="track", obs_mode="error", **kw)
        env.reset(seed=0)
        for _ in range(400):  # full thrust along +x: out of the box within seconds
            *_, terminated, truncated, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
            if terminated or truncated:
                break
        assert info["failure"] == "out_of_bounds" and terminated
        return info["reward_terms"]["failure"], info["distance"]

    term, d = failure(failure_penalty_gamma=gamma)
    assert term <= -d / (1.0 - gamma) * (1 - 1e-12) < 0  # "dense": the cost is d
    term, d = failure()
    assert term == pytest.approx(-d / (1.0 - default_config("ddpg").agent.gamma), rel=1e-12)
    if gamma > 0.95:
        assert term > -d / (1.0 - gamma)


TARGETS = (("helix", 0), ("accelerating_helix", 0), ("random_helix", 1), ("random_helix", 2),
           ("random_helix", 3))  # as scripts/sb3_on_env.py flies them


def _flights_out_of_bounds(steps: int, seed: int, **make_single) -> list[tuple[str, int]]:
    """Train SB3 TD3 (library defaults) on the project's training env; the targets its
    deterministic policy leaves the box on."""
    from uav_track.training import default_config

    cfg = default_config("ddpg")
    env = cfg.env.make_single(**make_single)
    model = sb3.TD3("MlpPolicy", env, seed=seed, device="cpu").learn(steps)
    left = []
    for trajectory, eval_seed in TARGETS:
        res = uav_track.evaluate(lambda o: model.predict(o, deterministic=True)[0],
                                 trajectory=trajectory, seed=eval_seed, **cfg.env.env_kwargs())
        if res.metrics["failure"] == "out_of_bounds":
            left.append((trajectory, eval_seed))
    return left


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured (scripts/sb3_on_env.py): TD3 with SB3's defaults leaves the box on 5 of 5 "
    "targets at 3k and 10k steps (seeds 0, 1) with the env's failure term at 0.95 or at "
    "SB3's own 0.99, and at 3k-10k also with the worst case term, -1732 wherever it leaves; "
    "at 30k on 25 of 25 flights (17 of 25 at 0.99; seeds 3-7). Not an incentive: a policy "
    "that has not learnt to track at a budget CI can afford (the error observation holds no "
    "absolute position). Remove the mark when this passes (strict: an XPASS fails)."))
def test_td3_with_library_defaults_does_not_learn_to_leave_the_box():
    assert _flights_out_of_bounds(3000, seed=0) == []


# ---------------------------------------------------------------- SB3VecEnv

KW = dict(task="track", trajectory="random_helix", obs_mode="error", reward="dense",
          init_pos_std=0.5, time_limit=40, max_episode_steps=400)


class Recorder(VecEnvWrapper):
    """Keeps every action SB3 sent and everything the adapter returned."""

    def __init__(self, venv):
        super().__init__(venv)
        self.first_obs, self.steps = None, []

    def reset(self):
        obs = self.venv.reset()
        if self.first_obs is None:
            self.first_obs = obs.copy()
        return obs

    def step_async(self, actions):
        self.actions = np.array(actions)
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.steps.append((self.actions, obs.copy(), rewards.copy(), dones.copy(), infos))
        return obs, rewards, dones, infos


def _replay(rec: Recorder, n: int, seed: int, **kw) -> int:
    """Fly N TrackingEnvs (seeds seed + i) with the recorded actions; every step SB3 saw must
    be theirs, terminal observations included. Returns the number of episodes that ended."""
    singles = [TrackingEnv(**kw) for _ in range(n)]
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=seed + i)
        assert np.array_equal(rec.first_obs[i], o)
    ended = 0
    for actions, obs, rewards, dones, infos in rec.steps:
        for i, env in enumerate(singles):
            o, r, term, trunc, info = env.step(actions[i])
            assert rewards[i] == np.float32(r) and dones[i] == (term or trunc)
            assert infos[i]["TimeLimit.truncated"] == (trunc and not term)
            assert infos[i]["distance"] == info["distance"]
            assert infos[i]["failure"] == info["failure"]
            assert infos[i]["reward_terms"] == info["reward_terms"]
            if dones[i]:
                ended += 1
                assert np.array_equal(infos[i]["terminal_observation"], o)
                o, _ = env.reset()
            else:
                assert "terminal_observation" not in infos[i]
            assert np.array_equal(obs[i], o)
    return ended


def test_td3_trains_on_the_vector_env_and_sees_true_terminal_observations():
    n = 4
    rec = Recorder(SB3VecEnv(TrackingVectorEnv(n, **KW)))
    model = sb3.TD3("MlpPolicy", rec, learning_starts=100, seed=3, device="cpu",
                    policy_kwargs={"net_arch": [32, 32]})
    model.learn(400)  # 100 vector steps: every env ends at least twice (40-step limit)
    assert model.num_timesteps == 400 and len(rec.steps) == 100
    assert _replay(rec, n, seed=3, **KW) >= 2 * n


def test_terminated_episodes_are_not_marked_truncated():
    n = 3
    venv = SB3VecEnv(TrackingVectorEnv(n, **KW))
    rec = Recorder(venv)
    rec.seed(7)
    rec.reset()
    for _ in range(80):  # full thrust: envs leave the box, or reach the 40-step limit first
        rec.step(np.ones((n, 3), np.float32))
    assert _replay(rec, n, seed=7, **KW) >= n
    ends = [info for *_, infos in rec.steps for info in infos if "terminal_observation" in info]
    left = [e for e in ends if e["failure"] == "out_of_bounds"]
    cut = [e for e in ends if e["failure"] is None]
    assert left and cut and len(left) + len(cut) == len(ends)
    assert not any(e["TimeLimit.truncated"] for e in left)
    assert all(e["TimeLimit.truncated"] for e in cut)
    assert venv.get_attr("obs_mode") == ["error"] * n
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * n


def test_adapter_refuses_what_a_batch_cannot_do():
    with pytest.raises(ValueError, match="SameStep"):
        SB3VecEnv(TrackingVectorEnv(2, autoreset_mode="NextStep", **KW))
    venv = SB3VecEnv(TrackingVectorEnv(2, **KW))
    venv._seeds = [1, None]
    with pytest.raises(ValueError, match="every env or none"):
        venv.reset()
    with pytest.raises(ValueError, match="all of them"):
        venv.set_attr("a_max", 1.0, indices=[0])


def test_missing_sb3_names_the_extra(monkeypatch):
    for name in [m for m in sys.modules if m.split(".")[0] == "stable_baselines3"]:
        monkeypatch.setitem(sys.modules, name, None)  # None: "import halted"
    monkeypatch.delitem(sys.modules, "uav_track.sb3")
    with pytest.raises(ImportError, match=r"uav-track\[sb3\]"):
        importlib.import_module("uav_track.sb3")
