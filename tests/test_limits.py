"""Limits that must be one clear error or a correct result, never a silent wrong one, a hang
or a crash: dt against the target's duration, steps per flight, the settle window, strict
metrics.json, a noise option judged against the run's effective noise, torch_threads,
env counts in the env library, total_steps against num_envs, and a plant's own refusals."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tracemalloc

import gymnasium as gym
import numpy as np
import pytest
from conftest import TINY_AGENT

import uav_track.envs.sizes as sizes
import uav_track.training.config as train_config
from uav_track.cli import main
from uav_track.cli.common import plant_noise_std
from uav_track.config_checks import machine_cores
from uav_track.control import ReferenceController
from uav_track.envs import TrackingEnv, TrackingVectorEnv
from uav_track.evaluation import MAX_FLIGHT_STEPS, EvalResult, evaluate
from uav_track.training import default_config, read_csv, train
from uav_track.viz.plots import read_log


def one_line_error(capsys, argv: list[str]) -> str:
    """Run the CLI: exit status 2 and one line on stderr, returned."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


def strict_loads(text: str):
    def refuse(name: str):
        raise AssertionError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


# ------------------------------------------------------------------- 1. dt and flight length
@pytest.mark.parametrize(("argv", "dt"), [
    (["--dt", "1e99"], "1e+99"),
    (["--plant", "quadrotor", "--dt", "500"], "500"),
])
def test_a_dt_not_smaller_than_the_trajectory_is_refused(capsys, tmp_path, argv, dt):
    out = tmp_path / "e"
    err = one_line_error(capsys, ["eval", "reference", *argv, "--out", str(out)])
    assert err == (f"uav-track eval: error: dt={dt} s is not smaller than the 60 s of "
                   "trajectory helix; choose dt < 60 s")
    assert not out.exists()


def test_the_env_refuses_a_dt_that_leaves_no_step():
    env = TrackingEnv(task="track", trajectory="accelerating_helix", dt=15.0)
    with pytest.raises(ValueError, match=r"^dt=15 s is not smaller than the 15 s of trajectory "
                                         r"accelerating_helix; choose dt < 15 s$"):
        env.reset(seed=0)
    env = TrackingEnv(task="track", trajectory="accelerating_helix", dt=14.9)
    env.reset(seed=0)
    assert env.max_steps == 1  # one whole step fits: flown


def test_a_flight_beyond_the_step_ceiling_is_refused_before_flying(capsys, tmp_path):
    assert MAX_FLIGHT_STEPS == 1_200_000  # the 60 s helix at dt = 50 us
    out = tmp_path / "e"
    tracemalloc.start()
    try:
        err = one_line_error(capsys, ["eval", "reference", "--dt", "1e-7", "--out", str(out)])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert err == ("uav-track eval: error: a 60 s flight at dt=1e-07 s is 600_000_000 steps, "
                   "more than the 1_200_000 a flight may take; choose dt >= 5e-05 s")
    assert peak < 20 * 2**20 and not out.exists()
    with pytest.raises(ValueError, match="1_200_001 steps, more than the 1_200_000"):
        evaluate(ReferenceController(), dt=60 / 1_200_001)


def test_a_video_beyond_the_step_ceiling_is_refused_before_rendering(capsys, tmp_path):
    out = tmp_path / "v.mp4"
    err = one_line_error(capsys, ["video", "reference", "--dt", "1e-7", "--out", str(out)])
    assert err == ("uav-track video: error: a 60 s flight at dt=1e-07 s is 600_000_000 steps, "
                   "more than the 1_200_000 a flight may take; choose dt >= 5e-05 s")
    assert list(tmp_path.iterdir()) == []


def test_the_settle_time_must_leave_samples_in_the_flight():
    # dt = 7 s: 8 steps, the last sample at 56 s of the 60 s helix; 57 s leaves none
    with pytest.raises(ValueError, match=r"^settle_time must be in \[0, 56\) s for this 56 s "
                                         r"flight \(8 steps of dt=7 s\), got 57$"):
        evaluate(ReferenceController(), dt=7.0, settle_time=57)
    with pytest.raises(ValueError, match=r"TrainConfig.eval_settle_time must be in \[0, 60\) "
                                         r"s for this 60 s flight"):
        default_config("ddpg", eval_settle_time=60.0)
    with pytest.raises(ValueError, match=r"^EnvConfig.dt=20 s is not smaller than the 15 s of "
                                         r"trajectory accelerating_helix \(TrainConfig"):
        default_config("ddpg", env={"dt": 20.0}, eval_trajectory="accelerating_helix")
    with pytest.raises(ValueError, match="600_000_000 steps, more than the 1_200_000"):
        default_config("ddpg", env={"dt": 1e-7})


def test_a_flight_that_ends_before_settling_says_what_it_measured(capsys, tmp_path):
    # dt = 7 s: the reference overshoots out of the box on its first step
    assert main(["eval", "reference", "--dt", "7", "--settle-time", "50",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert ("reference-pd on helix (point_mass), over all 7 s it flew (it ended before the "
            "50 s settle time)") in out and "after 50 s" not in out
    saved = strict_loads((tmp_path / "metrics.json").read_text())
    assert saved["meta"]["measured_from"] == 0.0 and saved["meta"]["settle_time"] == 50.0
    assert saved["metrics"]["n_samples"] == 2 and saved["metrics"]["failure"] == "out_of_bounds"
    full = evaluate(ReferenceController(), trajectory="accelerating_helix", settle_time=5.0)
    assert full.meta["measured_from"] == 5.0 and full.metrics["n_samples"] == 201


# ------------------------------------------------------------------- 2. strict metrics.json
def test_metrics_json_is_strict_and_names_what_was_not_finite(tmp_path):
    res = evaluate(ReferenceController(), trajectory="accelerating_helix")
    res.metrics.update(pos_err_max=math.inf, vel_err_mean=math.nan, failure="out_of_bounds")
    res.save(tmp_path)
    saved = strict_loads((tmp_path / "metrics.json").read_text())
    assert saved["metrics"]["pos_err_max"] is None and saved["metrics"]["vel_err_mean"] is None
    assert saved["nonfinite"] == {"metrics.pos_err_max": "inf", "metrics.vel_err_mean": "nan"}
    assert saved["metrics"]["pos_err_mean"] == res.metrics["pos_err_mean"]
    assert read_log(tmp_path)["failure"] == "out_of_bounds"  # the reader takes the nulls
    EvalResult(res.log, dict(res.metrics, failure=None), res.meta).save(tmp_path, "ok-")
    assert "nonfinite" in strict_loads((tmp_path / "ok-metrics.json").read_text())
    assert read_log(tmp_path / "ok-log.npz")["failure"] == ""


# ------------------------------------------------------------------- 3. effective noise
@pytest.fixture(scope="module")
def default_noise_run(tmp_path_factory):
    """A point-mass run trained at the plant's default noise (its config sets none)."""
    run = tmp_path_factory.mktemp("run") / "run"
    train(default_config("ddpg", agent=TINY_AGENT, env={"max_episode_steps": 40},
                         total_steps=100, eval_every=0, checkpoint_every=0, progress=False,
                         run_dir=str(run)))
    return run


def test_the_plants_own_noise_is_the_runs_noise(default_noise_run, capsys, tmp_path):
    assert "noise_std" not in json.loads((default_noise_run / "config.json").read_text()
                                         )["env"]["plant_kwargs"]
    assert main(["eval", str(default_noise_run), "--noise-std", "0.1", "--settle-time", "1",
                 "--out", str(tmp_path / "same")]) == 0
    assert "override" not in capsys.readouterr().out
    assert plant_noise_std("point_mass", 0.05, {}) == 0.1
    assert plant_noise_std("quadrotor", 0.05, {}) == 0.0
    assert plant_noise_std("point_mass", 0.05, {"noise_std": 0.02}) == 0.02
    err = one_line_error(capsys, ["eval", str(default_noise_run), "--noise-std", "0.05",
                                  "--out", str(tmp_path / "other")])
    assert err.endswith("was trained with noise_std=0.1; --noise-std 0.05 contradicts it (add "
                        "--override to fly it there anyway)"), err


def test_a_noise_restated_for_another_plant_is_flown(default_noise_run, capsys, tmp_path):
    # 0.1 is the run's own noise, not the quadrotor's default (0): it must reach the plant
    assert main(["eval", str(default_noise_run), "--plant", "quadrotor_ideal", "--override",
                 "--noise-std", "0.1", "--trajectory", "accelerating_helix",
                 "--settle-time", "1", "--out", str(tmp_path)]) == 0
    assert "override: plant point_mass -> quadrotor_ideal" in capsys.readouterr().out
    meta = strict_loads((tmp_path / "metrics.json").read_text())["meta"]
    assert meta["plant"] == "quadrotor_ideal" and meta["plant_kwargs"] == {"noise_std": 0.1}


# ------------------------------------------------------------------- 4. torch_threads
def test_torch_threads_above_the_cores_is_refused_not_a_segfault(tmp_path):
    cores = machine_cores()
    assert cores == len(os.sched_getaffinity(0))
    default_config("ddpg", torch_threads=cores)
    refusal = (f"TrainConfig.torch_threads=100000 is more than this machine's {cores} cores; "
               f"choose at most {cores}")
    with pytest.raises(ValueError, match=f"^{refusal}$"):
        default_config("ddpg", torch_threads=100000)
    # A folder written before the limit: resume rebuilds its TrainConfig from config.json.
    old = tmp_path / "old"
    old.mkdir()
    config = default_config("ddpg", agent=TINY_AGENT, run_dir=str(old)).to_dict()
    (old / "config.json").write_text(json.dumps({**config, "torch_threads": 100000}))
    new = tmp_path / "new"
    # One child for both commands (a segfault there fails this test, not the session).
    code = ("import sys\nfrom uav_track.cli import main\n"
            "codes = [main(a) for a in (sys.argv[1:6], sys.argv[6:])]\nprint(codes)")
    done = subprocess.run([sys.executable, "-c", code, "train", "--set",
                           "torch_threads=100000", "--out", str(new), "train", "--resume",
                           str(old)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout == "[2, 2]\n", (done.returncode, done.stderr)
    assert done.stderr.splitlines() == [f"uav-track train: error: {refusal}"] * 2
    assert not new.exists() and sorted(p.name for p in old.iterdir()) == ["config.json"]


# ------------------------------------------------------------------- 5. env counts
# One past the ceiling: a build without the check takes seconds here, not the minute and the
# MemoryError of 10**9 envs.
@pytest.mark.parametrize("make", [
    lambda: TrackingVectorEnv(10_001),
    lambda: gym.make_vec("UavTrack/PointMass-v1", num_envs=10_001),
])
def test_the_env_library_refuses_too_many_envs_before_allocating(make):
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=r"^num_envs=10001 is more than 10000 parallel "
                                             r"envs; choose a smaller value$"):
            make()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 2**20  # bytes: nothing was built


def test_the_env_library_checks_the_machines_memory(monkeypatch):
    monkeypatch.setattr(sizes, "machine_memory", lambda: 4 << 30)
    with pytest.raises(ValueError, match=r"^num_envs=300: 300 quadrotor envs need about 2\.3 GB "
                                         r"of memory, more than 50% of this machine's 4\.0 GB"):
        TrackingVectorEnv(300, plant="quadrotor")
    assert TrackingVectorEnv(10_000).num_envs == 10_000  # 40 MB of point masses fit
    assert train_config.check_env_sizes is sizes.check_env_sizes  # one copy, the library's
    with pytest.raises(ValueError, match=r"^TrainConfig.num_envs=20000 is more than 10000"):
        default_config("ddpg", num_envs=20_000, total_steps=20_000)


# ------------------------------------------------------------------- 6. total_steps vs envs
def test_total_steps_below_num_envs_is_refused(capsys, tmp_path):
    out = tmp_path / "run"
    err = one_line_error(capsys, ["train", "--num-envs", "1500", "--steps", "200",
                                  "--out", str(out)])
    assert err == ("uav-track train: error: TrainConfig.total_steps=200 is fewer than "
                   "num_envs=1500: every vector step takes one step in each env, so the run "
                   "would take 1500 steps; choose total_steps >= 1500 (a multiple of 1500 runs "
                   "exactly that many)")
    assert not out.exists()


def test_effective_steps_is_where_the_loop_stops(tmp_path):
    assert default_config("ddpg", total_steps=300).effective_steps == 300
    assert default_config("ddpg", num_envs=4, total_steps=200).effective_steps == 200
    cfg = default_config("ddpg", agent=TINY_AGENT, env={"max_episode_steps": 40}, num_envs=4,
                         total_steps=202, eval_every=0, checkpoint_every=0, progress=False,
                         run_dir=str(tmp_path))
    assert cfg.effective_steps == 204
    with pytest.raises(AttributeError):
        cfg.effective_steps = 1  # read-only
    train(cfg)
    assert int(read_csv(tmp_path / "eval_metrics.csv")[-1]["step"]) == cfg.effective_steps


# ------------------------------------------------------------------- 7. a plant's refusals
def test_a_plant_constructors_refusal_is_one_line(capsys, tmp_path):
    # The bound is the plants' (uav_track.plants.bounds); the env, eval and CLI pass it on.
    out = tmp_path / "e"
    err = one_line_error(capsys, ["eval", "reference", "--noise-std", "1e300",
                                  "--out", str(out)])
    assert err.startswith("uav-track eval: error: noise_std must be") and "1e+300" in err, err
    assert not out.exists()
    with pytest.raises(ValueError, match="noise_std"):
        TrackingVectorEnv(2, plant_kwargs={"noise_std": 1e300})
    with pytest.raises(ValueError, match="noise_std"):
        gym.make("UavTrack/PointMass-v1", plant_kwargs={"noise_std": 1e300})
    assert np.isfinite(evaluate(ReferenceController(), trajectory="accelerating_helix",
                                plant_kwargs={"noise_std": 1.0}).metrics["pos_err_mean"])
