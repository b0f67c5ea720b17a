"""Training loop: run files, determinism, checkpoint/resume, config validation, learning."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from conftest import TINY_AGENT

from uav_track.agents import ALGOS
from uav_track.evaluation import evaluate
from uav_track.training import (
    METRIC_FIELDS,
    WALL_CLOCK_FIELDS,
    TrainConfig,
    default_config,
    load_agent,
    read_csv,
    resume,
    train,
)


def tiny(algo: str, run_dir, env: dict | None = None, **train_kw) -> TrainConfig:
    kw = {"total_steps": 300, "eval_every": 150, "checkpoint_every": 100, "progress": False,
          **train_kw}
    return default_config(algo, agent=TINY_AGENT, env=env or {"max_episode_steps": 60},
                          run_dir=str(run_dir), **kw)


def seeded_rows(path) -> list[dict[str, str]]:
    """metrics.csv rows without the wall-clock column (the only machine-dependent one)."""
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK_FIELDS} for r in read_csv(path)]


@pytest.mark.parametrize("algo", ALGOS)
def test_train_writes_the_run_files(algo, tmp_path):
    result = train(tiny(algo, tmp_path))
    rows = read_csv(tmp_path / "metrics.csv")
    assert list(rows[0]) == list(METRIC_FIELDS)
    assert len(rows) == len(result.episodes) >= 5  # 60-step cap over 300 steps
    steps = [int(r["steps"]) for r in rows]
    assert [int(r["total_steps"]) for r in rows] == list(np.cumsum(steps))
    assert all(float(r["reward"]) <= 0 for r in rows)
    assert all(float(r["ms_per_step"]) > 0 for r in rows)
    evals = read_csv(tmp_path / "eval_metrics.csv")
    assert [int(r["step"]) for r in evals] == [150, 300]
    assert all(float(r["pos_err_mean"]) > 0 for r in evals)
    saved = json.loads((tmp_path / "config.json").read_text())
    assert TrainConfig.from_dict(saved) == tiny(algo, tmp_path)
    assert (tmp_path / "checkpoints" / "last.pt").exists()
    assert not list((tmp_path / "checkpoints").glob("*.tmp"))
    beta = [float(r["beta"]) for r in rows]
    if algo in ("cqac", "cddpg"):
        assert beta[0] > beta[-1] >= 0.0
    else:
        assert set(beta) == {0.0}


@pytest.mark.parametrize("algo", ["qac", "cddpg"])
def test_same_seed_same_metrics(algo, tmp_path):
    train(tiny(algo, tmp_path / "a", seed=3))
    train(tiny(algo, tmp_path / "b", seed=3))
    train(tiny(algo, tmp_path / "c", seed=4))
    a, b = seeded_rows(tmp_path / "a/metrics.csv"), seeded_rows(tmp_path / "b/metrics.csv")
    assert a == b
    assert seeded_rows(tmp_path / "c/metrics.csv") != a
    assert read_csv(tmp_path / "a/eval_metrics.csv") == read_csv(tmp_path / "b/eval_metrics.csv")


def test_same_seed_same_metrics_and_weights_on_the_quadrotor(tmp_path):
    runs = [train(tiny("cddpg", tmp_path / name, seed=1, env={"plant": "quadrotor",
                                                              "max_episode_steps": 60}))
            for name in ("a", "b")]
    a, b = seeded_rows(tmp_path / "a/metrics.csv"), seeded_rows(tmp_path / "b/metrics.csv")
    assert a == b and len(a) >= 5
    for name, t in runs[0].agent.actor.state_dict().items():
        assert torch.equal(t, runs[1].agent.actor.state_dict()[name]), name


@pytest.mark.parametrize("algo", ALGOS)
def test_resume_matches_an_uninterrupted_run(algo, tmp_path):
    full = train(tiny(algo, tmp_path / "full"))
    # Killed after 250 steps: the last checkpoint is at an episode end after step 200.
    train(tiny(algo, tmp_path / "cut"), stop_after=250)
    cut_rows = read_csv(tmp_path / "cut/metrics.csv")
    assert int(cut_rows[-1]["total_steps"]) <= 250
    resumed = resume(tmp_path / "cut")
    assert seeded_rows(tmp_path / "cut/metrics.csv") == seeded_rows(tmp_path / "full/metrics.csv")
    assert read_csv(tmp_path / "cut/eval_metrics.csv") == read_csv(
        tmp_path / "full/eval_metrics.csv")
    o = np.linspace(-1, 1, full.agent.obs_dim).astype(np.float32)
    np.testing.assert_array_equal(full.agent.act(o), resumed.agent.act(o))
    assert resumed.agent.steps == full.agent.steps == 300
    # Resuming a finished run changes nothing.
    again = resume(tmp_path / "cut")
    assert len(again.episodes) == len(full.episodes)


def test_load_agent_reproduces_the_trained_policy(tmp_path):
    result = train(tiny("cddpg", tmp_path))
    agent = load_agent(tmp_path / "checkpoints" / "last.pt")
    assert agent.config == result.agent.config and agent.steps == 300
    m1 = evaluate(agent, settle_time=0.0).metrics
    m2 = evaluate(result.agent, settle_time=0.0).metrics
    assert m1["pos_err_mean"] == m2["pos_err_mean"]
    assert float(read_csv(tmp_path / "eval_metrics.csv")[-1]["pos_err_mean"]) == pytest.approx(
        evaluate(agent, settle_time=5.0).metrics["pos_err_mean"])
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        load_agent(tmp_path / "nowhere.pt")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"total_steps": 0}, "total_steps must be a positive int"),
        ({"eval_every": -1}, "eval_every must be an int >= 0"),
        ({"torch_threads": 0}, "torch_threads"),
        ({"preset": "atari"}, "unknown preset"),
        ({"env": {"obs_mode": "paper"}, "agent": {"obs_mode": "error"}}, "must match"),
        ({"env": {"wind": 3}}, "unknown EnvConfig fields"),
        ({"agent": {"gamma": 2.0}}, "gamma"),
        ({"n_steps": 5}, "unknown TrainConfig fields"),
    ],
)
def test_bad_train_config_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        default_config("ddpg", **kwargs)


def test_paper_preset_is_the_catch_task():
    cfg = default_config("cqac", preset="paper")
    assert (cfg.env.task, cfg.env.reward, cfg.env.obs_mode) == ("catch", "zero_inside", "state")
    assert cfg.agent.obs_mode == "state"
    # Section 3.1's OU noise, read as DDPG's parameters; an override still wins.
    assert (cfg.agent.noise, cfg.agent.noise_theta, cfg.agent.noise_sigma,
            cfg.agent.noise_sigma_end) == ("ou", 0.15, 0.2, 0.2)
    assert default_config("ddpg", preset="paper", agent={"noise": "gaussian"}).agent.noise == \
        "gaussian"
    assert default_config("ddpg").agent.noise == "gaussian"


def test_paper_catch_episodes_end_with_their_target_not_at_a_cap():
    """Fig. 7's long early episodes: an agent that never catches the 60 s target flies it to
    its end (1200 steps), not to the former 1000-step cap."""
    cfg = default_config("ddpg", preset="paper")
    env = cfg.make_env()
    obs, _ = env.reset(seed=0)
    p0, steps = obs[0, :3].copy(), 0
    while True:  # hold the start point against the plant's noise: never catch, never leave
        p, v = obs[0, :3], obs[0, 3:6]
        obs, _, term, trunc, info = env.step(np.clip(((p0 - p) - 2 * v) / cfg.env.a_max,
                                                     -1, 1)[None])
        steps += 1
        if term[0] or trunc[0]:
            break
    assert steps == 1200 and trunc[0] and not term[0]
    assert info["final_info"]["failure"][0] is None


# ------------------------------------------------------------------------------ learning
# Seed 0 with the defaults gives 1.42 m (DDPG) and 0.19 m (CDDPG) after 10k steps, against
# 5.3 m untrained (scripts/agent_sweep.py reproduces the curve); the bounds leave margin for
# float differences between machines, which change a chaotic training run.
LEARN_STEPS = 10_000


@pytest.mark.slow
@pytest.mark.parametrize(("algo", "bound"), [("ddpg", 2.0), ("cddpg", 0.3)])
def test_short_training_learns_to_track_the_helix(algo, bound, tmp_path):
    untrained = default_config(algo, total_steps=1, run_dir=str(tmp_path / "u"),
                               progress=False)
    from uav_track.agents import make_agent
    from uav_track.envs import TrackingEnv

    env = TrackingEnv(obs_mode="error")
    base = evaluate(make_agent(algo, env.observation_space, env.action_space,
                               untrained.agent, seed=0)).metrics["pos_err_mean"]
    result = train(default_config(algo, total_steps=LEARN_STEPS, eval_every=0, seed=0,
                                  run_dir=str(tmp_path / algo), progress=False))
    err = result.final_eval["pos_err_mean"]
    assert base > 2.0  # the untrained policy loses the target
    assert err < bound, f"{algo}: helix error {err:.3f} m after {LEARN_STEPS} steps"


# ------------------------------------------------------------------ one loop, any plant
@pytest.mark.slow  # nine seeded trainings; CI runs it
def test_seeded_results_match_hashes_stored_before_the_task_core(tmp_path):
    """Every configuration the two 0.1 loops supported gives the same metrics and weights
    (the parallel-env cases were re-stored once: their envs now draw from one generator
    each, as N independent TrackingEnvs do)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parents[1] / "scripts" / "seed_hashes.py"
    spec = importlib.util.spec_from_file_location("seed_hashes", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    stored, build = json.loads(mod.STORE.read_text()), mod.build()
    if {k: stored.get(k) for k in build} != build:
        # Bits pinned for other library builds cannot be checked here; what holds on any
        # build is that a seed gives one result.
        name = "cddpg-track"
        assert mod.run_case(name, tmp_path / "a") == mod.run_case(name, tmp_path / "b")
        return
    for name in mod.CASES:
        assert mod.run_case(name, tmp_path) == stored["cases"][name], name


@pytest.mark.parametrize("plant", ["quadrotor", "quadrotor_mismatch"])
def test_parallel_quadrotor_resume_matches_an_uninterrupted_run(plant, tmp_path):
    kw = dict(env={"plant": plant, "max_episode_steps": 40}, num_envs=2, total_steps=160,
              eval_every=0, checkpoint_every=60)
    whole = train(tiny("cddpg", tmp_path / "a", **kw))
    train(tiny("cddpg", tmp_path / "b", **kw), stop_after=100)
    resumed = resume(tmp_path / "b")
    assert seeded_rows(tmp_path / "a" / "metrics.csv") == seeded_rows(
        tmp_path / "b" / "metrics.csv")
    assert len(whole.episodes) >= 4
    for a, b in zip(whole.agent.actor.parameters(), resumed.agent.actor.parameters(),
                    strict=True):
        assert torch.equal(a, b)


def test_resume_refuses_an_edited_config(tmp_path):
    train(tiny("ddpg", tmp_path), stop_after=150)
    cfg = json.loads((tmp_path / "config.json").read_text())
    cfg["env"]["a_max"] = 3.0
    cfg["agent"]["actor_lr"] = 0.1
    (tmp_path / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match=r"differs .* in agent\.actor_lr, env\.a_max"):
        resume(tmp_path)


def test_a_checkpoint_from_before_a_new_config_field_still_resumes(tmp_path):
    # A field added since (at its default) is not a change of the run's config.
    train(tiny("ddpg", tmp_path), stop_after=150)
    path = tmp_path / "checkpoints" / "last.pt"
    payload = torch.load(path, weights_only=False)
    del payload["config"]["agent"]["twin_critics"]
    torch.save(payload, path)
    assert resume(tmp_path).agent.steps == 300
    # A real difference is still named.
    train(tiny("ddpg", tmp_path / "b"), stop_after=150)
    path = tmp_path / "b" / "checkpoints" / "last.pt"
    payload = torch.load(path, weights_only=False)
    payload["config"]["agent"]["twin_critics"] = True
    torch.save(payload, path)
    with pytest.raises(ValueError, match=r"differs .* in agent\.twin_critics"):
        resume(tmp_path / "b")


def test_an_older_checkpoint_format_names_its_version(tmp_path):
    from uav_track.training import load_checkpoint

    torch.save({"format": 1, "agent": {}}, tmp_path / "old.pt")
    with pytest.raises(ValueError, match="format 1, written by uav-track before 0.2"):
        load_checkpoint(tmp_path / "old.pt")


def test_the_failure_penalty_is_the_envs_reward_term(tmp_path):
    cfg = tiny("ddpg", tmp_path)
    env = cfg.make_env()
    assert env.failure_penalty_gamma == cfg.agent.gamma
    off = TrainConfig.from_dict({**cfg.to_dict(), "failure_penalty": False}).make_env()
    assert off.failure_penalty_gamma is None
    env.reset(seed=0)
    env.core.plants.v[0] = [0.0, 0.0, -500.0]
    _, reward, term, _, info = env.step(np.zeros((1, 3)))
    d = info["final_info"]["distance"][0]
    assert term[0] and info["final_info"]["failure"][0] == "out_of_bounds"
    assert info["final_info"]["reward_terms"]["failure"][0] == pytest.approx(
        -d / (1 - cfg.agent.gamma))
    assert reward[0] == pytest.approx(sum(
        v[0] for k, v in info["final_info"]["reward_terms"].items() if not k.startswith("_")))


def _hold_lock(run_dir, ready, release):
    from uav_track.training import RunLock

    with RunLock(run_dir):
        ready.set()
        release.wait(30)


def test_a_run_folder_has_one_writer(tmp_path):
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    ready, release = ctx.Event(), ctx.Event()
    holder = ctx.Process(target=_hold_lock, args=(tmp_path, ready, release))
    holder.start()
    try:
        assert ready.wait(60)
        with pytest.raises(RuntimeError, match=f"in use by pid {holder.pid}"):
            train(tiny("ddpg", tmp_path))
    finally:
        release.set()
        holder.join(30)
    # the holder is gone: its lock file stays, with its pid, and is simply taken over
    assert (tmp_path / ".lock").read_text() == str(holder.pid)
    assert len(train(tiny("ddpg", tmp_path, total_steps=120)).episodes) >= 1


def test_a_killed_writers_lock_is_taken_over(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    code = ("import sys, time; from uav_track.training import RunLock; "
            f"RunLock({str(tmp_path)!r}).acquire(); print('locked', flush=True); "
            "time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    with pytest.raises(RuntimeError, match=f"pid {proc.pid}"):
        train(tiny("ddpg", tmp_path))
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(30)
    assert len(train(tiny("ddpg", tmp_path, total_steps=120)).episodes) >= 1


def test_tensorboard_holds_the_csv_scalars(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    train(tiny("cddpg", tmp_path), stop_after=200)
    resume(tmp_path)  # the events past the checkpoint are purged, not doubled
    acc = EventAccumulator(str(tmp_path / "tensorboard"))
    acc.Reload()
    rows = read_csv(tmp_path / "metrics.csv")
    events = acc.Scalars("train/final_distance")
    assert [e.step for e in events] == [int(r["total_steps"]) for r in rows]
    assert [e.value for e in events] == pytest.approx(
        [float(r["final_distance"]) for r in rows], rel=1e-6)
    evals = read_csv(tmp_path / "eval_metrics.csv")
    assert [e.value for e in acc.Scalars("eval/actor_pos_err_mean")] == pytest.approx(
        [float(r["actor_pos_err_mean"]) for r in evals], rel=1e-6)
