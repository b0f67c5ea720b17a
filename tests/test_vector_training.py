"""Training with N parallel point-mass envs (TrainConfig.num_envs, observe_batch)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import TINY_AGENT
from test_training import seeded_rows

from uav_track.agents import default_agent_config, make_agent
from uav_track.envs import TrackingEnv
from uav_track.training import default_config, read_csv, resume, train


def vec(run_dir, algo="cddpg", **train_kw):
    kw = {"total_steps": 800, "eval_every": 400, "checkpoint_every": 200, "progress": False,
          "num_envs": 4, **train_kw}
    return default_config(algo, agent=TINY_AGENT, env={"max_episode_steps": 60},
                          run_dir=str(run_dir), **kw)


def agent_pair(**overrides):
    env = TrackingEnv(obs_mode="error")
    cfg = default_agent_config("cddpg", **{**TINY_AGENT, **overrides})
    return [make_agent("cddpg", env.observation_space, env.action_space, cfg, seed=2)
            for _ in range(2)]


def transitions(n, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-1, 1, (n, 12)).astype(np.float32),
            rng.uniform(-1, 1, (n, 3)).astype(np.float32), -rng.uniform(0, 2, n),
            rng.uniform(-1, 1, (n, 12)).astype(np.float32), rng.random(n) < 0.1,
            rng.random(n) < 0.1)


def test_observe_batch_equals_one_observe_per_transition():
    one, batch = agent_pair(learning_starts=5)
    for k in range(30):
        o, a, r, o2, te, tr = transitions(1, seed=k)
        one.observe(o[0], a[0], float(r[0]), o2[0], bool(te[0]), bool(tr[0]))
        batch.observe_batch(o, a, r, o2, te, tr)
    assert one.steps == batch.steps == 30 and one.updates == batch.updates == 26
    for f in ("obs", "act", "rew", "next_obs", "terminated", "truncated"):
        np.testing.assert_array_equal(getattr(one.buffer, f), getattr(batch.buffer, f))
    for name, t in one.actor.state_dict().items():
        assert torch.equal(t, batch.actor.state_dict()[name]), name



@pytest.mark.parametrize("n", [1, 3])
def test_the_loops_trusted_path_equals_act_and_observe_batch(n):
    # explore_env/observe_env skip the input checks for the env's own arrays: same actions,
    # same buffer rows, same updates as the checked public methods.
    checked, trusted = agent_pair(learning_starts=5)
    for a in (checked, trusted):
        a.set_num_envs(n)
    for k in range(20):
        o, _, r, o2, te, tr = transitions(n, seed=k)
        obs64 = o.astype(np.float64)  # the env hands out float64
        a1, a2 = checked.act(obs64, explore=True), trusted.explore_env(obs64)
        np.testing.assert_array_equal(a1, a2)
        checked.observe_batch(obs64, a1, r, o2, te, tr)
        trusted.observe_env(obs64, a2, r, o2, te, tr)
    assert checked.updates == trusted.updates > 0
    for f in ("obs", "act", "rew", "next_obs", "terminated", "truncated"):
        np.testing.assert_array_equal(getattr(checked.buffer, f), getattr(trusted.buffer, f))
    for name, t in checked.actor.state_dict().items():
        assert torch.equal(t, trusted.actor.state_dict()[name]), name

@pytest.mark.parametrize(("n", "train_freq"), [(4, 1), (4, 2), (8, 8), (3, 5)])
def test_update_ratio_counts_env_steps(n, train_freq):
    # 10 vector steps of n envs, learning from env step 10 on: one update per train_freq steps.
    agent = agent_pair(learning_starts=10, train_freq=train_freq)[0]
    for k in range(10):
        agent.observe_batch(*transitions(n, seed=k))
    expected = sum(1 for s in range(1, 10 * n + 1) if s >= 10 and s % train_freq == 0)
    assert agent.steps == 10 * n
    assert agent.updates == expected > 0
    assert len(agent.buffer) == 10 * n


def test_qac_refuses_parallel_transitions():
    env = TrackingEnv(obs_mode="error")
    agent = make_agent("qac", env.observation_space, env.action_space,
                       default_agent_config("qac", **TINY_AGENT), seed=0)
    with pytest.raises(ValueError, match="online learner"):
        agent.observe_batch(*transitions(8))
    agent.observe_batch(*transitions(1))  # one env is fine
    assert agent.steps == 1


def test_parallel_exploration_draws_one_noise_row_per_env():
    agent = agent_pair(noise="ou")[0]
    obs = np.zeros((5, 12), np.float32)
    with pytest.raises(ValueError, match=r"set_num_envs\(5\)"):
        agent.act(obs, explore=True)
    agent.set_num_envs(5)
    acts = agent.act(obs, explore=True)
    assert acts.shape == (5, 3) and len({tuple(a) for a in acts}) == 5
    agent.episode_start(np.array([1, 3]))  # only those envs' OU states restart
    assert np.all(agent.noise.x[[1, 3]] == 0) and np.all(agent.noise.x[[0, 2, 4]] != 0)
    with pytest.raises(ValueError, match="positive int"):
        agent.set_num_envs(0)


@pytest.mark.slow  # two 4-env runs; the lane keeps the CLI's parallel run
def test_parallel_training_writes_runs_and_is_deterministic(tmp_path):
    a = train(vec(tmp_path / "a", seed=3))
    train(vec(tmp_path / "b", seed=3))
    rows = read_csv(tmp_path / "a/metrics.csv")
    assert len(rows) >= 12  # 4 envs x 200 steps each, cut every 60 steps
    assert all(int(r["steps"]) <= 60 for r in rows)
    assert [int(r["step"]) for r in read_csv(tmp_path / "a/eval_metrics.csv")] == [400, 800]
    assert a.agent.steps == 800
    assert seeded_rows(tmp_path / "a/metrics.csv") == seeded_rows(tmp_path / "b/metrics.csv")
    assert read_csv(tmp_path / "a/eval_metrics.csv") == read_csv(tmp_path / "b/eval_metrics.csv")


@pytest.mark.slow  # the development lane keeps test_training's parallel quadrotor resume
def test_parallel_resume_matches_an_uninterrupted_run(tmp_path):
    full = train(vec(tmp_path / "full"))
    train(vec(tmp_path / "cut"), stop_after=500)  # last checkpoint at step 400
    resumed = resume(tmp_path / "cut")
    assert seeded_rows(tmp_path / "cut/metrics.csv") == seeded_rows(tmp_path / "full/metrics.csv")
    assert read_csv(tmp_path / "cut/eval_metrics.csv") == read_csv(
        tmp_path / "full/eval_metrics.csv")
    for name, t in full.agent.actor.state_dict().items():
        assert torch.equal(t, resumed.agent.actor.state_dict()[name]), name


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"algo": "qac"}, "online"),
    ({"num_envs": 0}, "num_envs must be a positive int"),
])
def test_bad_parallel_configs_raise(kwargs, match, tmp_path):
    kw = {"num_envs": 4, **kwargs}
    algo, env = kw.pop("algo", "cddpg"), kw.pop("env", {})
    with pytest.raises(ValueError, match=match):
        train(default_config(algo, env=env, run_dir=str(tmp_path), progress=False, **kw))


def test_cli_trains_with_parallel_envs(tmp_path, capsys):
    from uav_track.cli import main

    out = tmp_path / "run"
    assert main(["train", "--plant", "point_mass", "--preset",
                 "tracking", "--num-envs", "4", "--steps", "400", "--out",
                 str(out), "--no-progress", "--set", "eval_every=0", "--set", "agent.batch_size=16",
                 "--set", "agent.learning_starts=100"]) == 0
    assert "final helix evaluation" in capsys.readouterr().out
    assert read_csv(out / "eval_metrics.csv")[-1]["step"] == "400"
    assert main(["train", "--num-envs", "0", "--out", str(tmp_path / "bad")]) == 2
    assert "num_envs must be a positive int" in capsys.readouterr().err
