"""``train --seeds``: K seeds trained in one process (uav_track.training.many), each writing
the run folder its solo run writes: the same rows, checkpoints that load and resume alone."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from conftest import TINY_AGENT
from test_seeds_batched import differences

from uav_track.cli import main
from uav_track.cli.train import seed_spec
from uav_track.training import (
    WALL_CLOCK_FIELDS,
    RunLock,
    default_config,
    load_agent,
    load_checkpoint,
    read_csv,
    resume,
    train,
)
from uav_track.training.many import seed_run_dirs, train_many

SEEDS = [0, 1]


def tiny(algo="cddpg", plant="point_mass", **train_kw):
    """A few hundred steps on which the evaluations (every 150) and checkpoints (every 100)
    fire and episodes end (60 steps)."""
    kw = {"total_steps": 300, "eval_every": 150, "checkpoint_every": 100, "progress": False,
          "tensorboard": False, **train_kw}
    return default_config(algo, agent=TINY_AGENT,
                          env={"plant": plant, "max_episode_steps": 60}, **kw)


def seeded_rows(path):
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK_FIELDS} for r in read_csv(path)]


def assert_same_run(batched, solo):
    """Two run folders hold one run: rows (the wall clock aside), evaluations to the byte,
    config (but its folder), every checkpoint section."""
    assert seeded_rows(batched / "metrics.csv") == seeded_rows(solo / "metrics.csv") != []
    assert all(float(r["ms_per_step"]) > 0 for r in read_csv(batched / "metrics.csv"))
    evals = (batched / "eval_metrics.csv").read_bytes()
    assert evals == (solo / "eval_metrics.csv").read_bytes() and evals.count(b"\n") >= 3
    configs = [json.loads((d / "config.json").read_text()) for d in (batched, solo)]
    assert [{k: v for k, v in c.items() if k != "run_dir"} for c in configs] \
        == [{k: v for k, v in configs[1].items() if k != "run_dir"}] * 2
    a, b = (load_checkpoint(d) for d in (batched, solo))
    assert differences(a["agent"], b["agent"]) == []
    for key in ("obs", "ep_reward", "ep_steps", "ep_dist", "loop", "complete"):
        assert differences(a[key], b[key]) == [], key
    assert {k: v for k, v in a["config"].items() if k != "run_dir"} \
        == {k: v for k, v in b["config"].items() if k != "run_dir"}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """tiny() for SEEDS batched (batched/seed<k>) and each seed solo (solo<k>)."""
    root = tmp_path_factory.mktemp("seeds")
    cfg = tiny()
    results = train_many(cfg, SEEDS, seed_run_dirs(root / "batched", SEEDS))
    for s in SEEDS:
        train(dataclasses.replace(cfg, seed=s, run_dir=str(root / f"solo{s}")))
    return root, cfg, results


@pytest.mark.parametrize("seed", SEEDS)
def test_every_seed_writes_its_solo_runs_folder(runs, seed):
    root, _, results = runs
    batched = root / "batched" / f"seed{seed}"
    assert results[SEEDS.index(seed)].run_dir == batched
    assert json.loads((batched / "config.json").read_text())["seed"] == seed
    assert_same_run(batched, root / f"solo{seed}")


def test_the_seeds_differ_and_their_checkpoints_fly_alone_as_the_solo_ones(runs):
    root, _, results = runs
    obs = np.random.default_rng(0).uniform(-1, 1, (7, results[0].agent.obs_dim))
    acts = []
    for s in SEEDS:
        batched = load_agent(root / "batched" / f"seed{s}" / "checkpoints" / "last.pt")
        solo = load_agent(root / f"solo{s}" / "checkpoints" / "last.pt")
        for compensate in (False, True):
            a = batched.act(obs, compensate=compensate)
            assert np.array_equal(a, solo.act(obs, compensate=compensate))
        assert np.array_equal(results[SEEDS.index(s)].agent.act(obs), batched.act(obs))
        acts.append(a)
    assert not np.array_equal(*acts)


def test_a_cut_batch_resumes_seed_by_seed_to_the_solo_numbers(runs, tmp_path):
    root, cfg, _ = runs
    dirs = seed_run_dirs(tmp_path, SEEDS)
    # Killed at 250: the last checkpoint is at 200, the CSVs hold rows past it.
    cut = train_many(cfg, SEEDS, dirs, stop_after=250)
    assert cut[1].final_eval["step"] == 150
    assert load_checkpoint(dirs[1])["loop"]["step"] == 200
    result = resume(dirs[1])
    assert_same_run(dirs[1], root / "solo1")
    assert result.final_eval == train_result_final(root / "solo1")


def train_result_final(run_dir):
    return {k: float(v) for k, v in read_csv(run_dir / "eval_metrics.csv")[-1].items()}


def test_existing_runs_are_refused_unless_overwrite_and_every_lock_comes_first(runs, tmp_path):
    root, cfg, _ = runs
    short = dataclasses.replace(cfg, total_steps=60, eval_every=0, checkpoint_every=0)
    dirs = seed_run_dirs(tmp_path, SEEDS)
    train(dataclasses.replace(short, seed=0, run_dir=str(dirs[0])))
    before = (dirs[0] / "metrics.csv").read_bytes()
    with pytest.raises(ValueError, match="already holds a run"):
        train_many(short, SEEDS, dirs)
    # The second folder is another process's: nothing in the first is touched either.
    with RunLock(dirs[1]), pytest.raises(RuntimeError, match="in use by pid"):
        train_many(short, SEEDS, dirs, overwrite=True)
    assert (dirs[0] / "metrics.csv").read_bytes() == before
    assert not (dirs[1] / "config.json").exists()
    train_many(short, SEEDS, dirs, overwrite=True)
    assert json.loads((dirs[1] / "config.json").read_text())["seed"] == 1
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "metrics.csv").write_text("my own file\n")
    with pytest.raises(ValueError, match="not a uav-track run folder"):
        train_many(short, [0], [tmp_path / "mine"], overwrite=True)
    with pytest.raises(ValueError, match="a run folder of its own"):
        train_many(short, SEEDS, [tmp_path / "x", tmp_path / "x"])
    with pytest.raises(ValueError, match="one run folder per seed"):
        train_many(short, SEEDS, [tmp_path / "x"])
    with pytest.raises(ValueError, match="seeds must differ"):
        train_many(short, [2, 2], seed_run_dirs(tmp_path / "y", [2, 3]))


@pytest.mark.parametrize("algo", ["qac", "cqac"])
def test_the_online_learners_batch_too(algo, tmp_path):
    cfg = tiny(algo, total_steps=200, eval_every=100)
    train_many(cfg, SEEDS, seed_run_dirs(tmp_path / "b", SEEDS))
    train(dataclasses.replace(cfg, seed=1, run_dir=str(tmp_path / "solo")))
    assert_same_run(tmp_path / "b" / "seed1", tmp_path / "solo")


@pytest.mark.slow
def test_quadrotor_seeds_write_their_solo_runs_folders(tmp_path):
    cfg = tiny(plant="quadrotor", total_steps=160, eval_every=80, checkpoint_every=80,
               num_envs=2)
    train_many(cfg, SEEDS, seed_run_dirs(tmp_path / "b", SEEDS))
    for s in SEEDS:
        train(dataclasses.replace(cfg, seed=s, run_dir=str(tmp_path / f"solo{s}")))
        assert_same_run(tmp_path / "b" / f"seed{s}", tmp_path / f"solo{s}")


# -- the command line ----------------------------------------------------------------------
def test_seed_specs():
    assert seed_spec("0-4") == [0, 1, 2, 3, 4]
    assert seed_spec("3") == [3] and seed_spec("3-3") == [3]
    assert seed_spec("0,2,5") == [0, 2, 5] and seed_spec(" 7, 1 ") == [7, 1]


@pytest.mark.parametrize("spec, says", [
    ("3-1", "the range 3-1 is empty"), ("a", "give seeds as A-B"), ("", "give seeds as A-B"),
    ("0,2,0", "repeats seed 0"), ("1-", "give seeds as A-B"), ("-1", "give seeds as A-B"),
    ("1,,2", "give seeds as A-B")])
def test_bad_seed_specs_are_one_line(spec, says, capsys):
    with pytest.raises(SystemExit) as e:
        main(["train", f"--seeds={spec}"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and says in err and err.count("\n") == 1


@pytest.mark.parametrize("extra, says", [
    (["--seed", "2"], "--seeds and --seed both choose the seed"),
    (["--set", "seed=2"], "--seeds and --set seed both choose the seed"),
    (["--resume", "runs/x"], "--seeds starts new runs and --resume continues one")])
def test_seeds_exclude_seed_and_resume(extra, says, capsys):
    assert main(["train", "--seeds", "0-1", *extra]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1


def test_the_command_writes_a_folder_per_seed(tmp_path, monkeypatch, capsys):
    cfg = tiny(total_steps=120, eval_every=0, checkpoint_every=0)
    (tmp_path / "tiny.json").write_text(json.dumps(cfg.to_dict()))
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--config", "tiny.json", "--seeds", "0,2", "--out", "many"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == ["seed 0", "seed 2"]
    assert "run folder many/seed2/" in lines[1] and "helix, the actor alone: mean error" in lines[1]
    assert json.loads((tmp_path / "many" / "seed2" / "config.json").read_text())["seed"] == 2
    assert main(["train", "--config", "tiny.json", "--seeds", "0,2", "--out", "many"]) == 2
    assert "many/seed0 already holds a run" in capsys.readouterr().err
    # One seed, the default folders.
    assert main(["train", "--config", "tiny.json", "--seeds", "3"]) == 0
    assert capsys.readouterr().out.startswith("seed 3: trained")
    assert (tmp_path / "runs" / "cddpg-point_mass-seed3" / "checkpoints" / "last.pt").is_file()
