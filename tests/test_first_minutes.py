"""What a newcomer meets first: the demo's verdict and summary, a rerun that skips unchanged
work, grid counts that tell runs from references, an absent extra said once."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from conftest import TINY_AGENT

import uav_track.cli.demo as demo
from uav_track.experiments.cli import ran_text
from uav_track.training import callbacks as cb
from uav_track.training import default_config, train


def _metrics(err: float, failure: str | None = None) -> dict:
    return {"pos_err_mean": err, **({"failure": failure} if failure else {})}


def _agent(beta: float, steps: int = 150_000) -> SimpleNamespace:
    return SimpleNamespace(comp=object(), beta=beta, steps=steps,
                           config=SimpleNamespace(comp_decay_steps=50_000))


def test_the_verdict_judges_the_actor_alone_against_every_reference():
    m = {("CDDPG actor alone", "helix"): _metrics(0.0157),
         ("PD+FF reference", "helix"): _metrics(0.0243),
         ("PID+FF reference", "helix"): _metrics(0.0112),
         ("PID+FF+drag/lag reference", "helix"): _metrics(0.0003),
         ("CDDPG actor alone", "accelerating_helix"): _metrics(3.2, "out_of_bounds"),
         ("PD+FF reference", "accelerating_helix"): _metrics(0.03),
         ("PID+FF reference", "accelerating_helix"): _metrics(0.02),
         ("PID+FF+drag/lag reference", "accelerating_helix"): _metrics(0.001)}
    text = " ".join(demo.summary(m, "CDDPG actor alone", _agent(0.0),
                                 {Path("runs/demo/x"): "what"}).split())  # unwrapped
    assert "beta reached 0 by step 150000 (decay over 50000 steps)" in text
    assert ("on the paper helix: the actor alone, 0.0157 m mean error, beats PD+FF (0.0243 m), "
            "does not beat PID+FF (0.0112 m) and does not beat PID+FF+drag/lag (0.0003 m)"
            ) in text
    assert "ended early (out_of_bounds), mean error 3.2000 m: it beats no reference" in text
    assert "runs/demo/x: what" in text


def test_the_summary_says_when_the_hybrid_still_leans_on_the_cnet():
    m = {(who, traj): _metrics(0.05) for traj in ("helix", "accelerating_helix")
         for who in ("CDDPG actor alone", "PD+FF reference", "PID+FF reference",
                     "PID+FF+drag/lag reference")}
    m[("CDDPG actor + C-Net", "helix")] = _metrics(0.0333)
    text = " ".join(demo.summary(m, "CDDPG actor alone", _agent(0.42, 3000), {}).split())
    assert "beta is 0.42 after 3000 steps" in text
    assert "(the hybrid, as it trains: 0.0333 m)" in text
    assert "does not beat PD+FF (0.0500 m)" in text  # a tie is not a win


def test_a_rerun_renders_the_video_again_only_when_its_inputs_changed(tmp_path, monkeypatch):
    rendered = []
    import uav_track.viz.video as video_mod

    monkeypatch.setattr(video_mod, "record_video",
                        lambda policy, path, **kw: (rendered.append(path),
                                                    Path(path).write_bytes(b"mp4")))
    cfg = default_config("ddpg", agent=TINY_AGENT, env={"max_episode_steps": 30},
                         total_steps=60, eval_every=0, run_dir=str(tmp_path / "run"),
                         progress=False)
    agent = train(cfg).agent
    args = argparse.Namespace(fps=20.0, plant="point_mass", seed=0, steps=60)
    video = tmp_path / "v.mp4"
    for _ in range(2):
        demo._video(agent, video, cfg, args, "DDPG", demo._stamp(tmp_path / "run", args))
    assert rendered == [str(video)]  # the second call found it up to date
    args.fps = 10.0  # another option: drawn again
    demo._video(agent, video, cfg, args, "DDPG", demo._stamp(tmp_path / "run", args))
    assert len(rendered) == 2
    video.unlink()  # a deleted video is drawn again though its inputs are the same
    demo._video(agent, video, cfg, args, "DDPG", demo._stamp(tmp_path / "run", args))
    assert len(rendered) == 3


def test_a_grid_counts_trained_runs_and_references_apart():
    specs = [SimpleNamespace(name=n, trained=t) for n, t in
             (("ddpg-0", True), ("ddpg-1", True), ("reference", False), ("pid", False))]
    grid = SimpleNamespace(specs=specs, executed=["ddpg-0", "reference", "pid"],
                           skipped=["ddpg-1"])
    assert ran_text(grid) == "1 run trained and 2 references flown; 1 was already finished"
    grid.executed, grid.skipped = ["ddpg-0", "ddpg-1"], []
    assert ran_text(grid) == "2 runs trained and 0 references flown; 0 were already finished"


def test_a_grid_page_counts_trained_runs_and_references_apart():
    from uav_track.experiments.reports import runs_text

    specs = [SimpleNamespace(trained=t) for t in (True, True, True, False)]
    assert runs_text(specs) == "3 trained runs and 1 reference (flown, not trained)"
    assert runs_text(specs[:1]) == "1 trained run"


def test_a_missing_tensorboard_is_said_once(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # import fails
    monkeypatch.setattr(cb, "_TENSORBOARD_MISSING_SAID", False)
    for name in ("a", "b"):
        train(default_config("ddpg", agent=TINY_AGENT, env={"max_episode_steps": 30},
                             total_steps=40, eval_every=0, run_dir=str(tmp_path / name),
                             progress=False))
    err = capsys.readouterr().err
    assert err.count("no tensorboard/ is written") == 1, err
    assert "pip install 'uav-track[tensorboard]'" in err
    assert not (tmp_path / "a" / "tensorboard").exists()


@pytest.mark.parametrize("algo, preset", [("cddpg", "quick"), ("ddpg", "quick"),
                                          ("qac", "tracking")])
def test_the_demo_trains_the_best_preset_at_its_budget(tmp_path, algo, preset):
    assert demo.demo_preset(algo) == preset
    assert demo.DEMO_STEPS == default_config(algo, preset).total_steps or preset == "tracking"
    args = argparse.Namespace(algo=algo, plant="quadrotor", steps=30_000, seed=0)
    cfg = demo.demo_config(args, tmp_path)
    ref = default_config(algo, preset, env={"plant": "quadrotor"})
    assert cfg.env == ref.env and cfg.agent == ref.agent and cfg.num_envs == ref.num_envs
    assert cfg.total_steps == 30_000 and cfg.eval_every == 6_000


def test_a_results_page_states_the_whole_preset():
    from uav_track.experiments.reports import preset_settings_text

    text = preset_settings_text("paper")
    for field in ("task=catch", "reward=zero_inside", "obs_mode=state",
                  "max_episode_steps=50000", "noise=ou", "noise_theta=0.15"):
        assert field in text, field
    assert "num_envs=16" in preset_settings_text("log_reward")
    assert "no field over the defaults" in preset_settings_text("tracking")


def test_the_verdict_names_the_mpc_where_it_flew(monkeypatch):
    m = {(who, traj): _metrics(e) for traj in ("helix", "accelerating_helix")
         for who, e in (("CDDPG actor alone", 0.03), ("PD+FF reference", 0.06),
                        ("PID+FF reference", 0.04), ("PID+FF+drag/lag reference", 0.035),
                        ("MPC reference", 0.012))}
    text = " ".join(demo.summary(m, "CDDPG actor alone", _agent(0.0), {}).split())
    assert "beats PID+FF+drag/lag (0.0350 m) and does not beat MPC (0.0120 m)" in text
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "casadi" else real(name, *a))
    assert list(demo.demo_references()) == ["pd", "pid", "pid_drag_lag"]
    assert 'pip install -e ".[mpc]"' in demo.MPC_MISSING
