"""Crash safety: SIGKILL `train`, `train` with parallel envs, `demo` and `compare` at random
points (26 kill points in all: 8 + 8 + 4 + 6), then resume them.

Each kill must leave a loadable checkpoint (or none yet), keep every metrics row the
checkpoint had seen, and the resumed run must end with exactly the uninterrupted run's
metrics and weights (and for `demo` and `compare` its evaluations and tables).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY_AGENT

from uav_track.cli.demo import demo_references
from uav_track.training import (
    WALL_CLOCK_FIELDS,
    TrainConfig,
    default_config,
    load_checkpoint,
    read_csv,
    resume,
    train,
)

AGENT = {**TINY_AGENT, "actor_starts": 50, "comp_decay_steps": 600, "noise_decay_steps": 600}


def config(run_dir) -> TrainConfig:
    return default_config("cddpg", agent=AGENT, env={"max_episode_steps": 40},
                          total_steps=1600, eval_every=500, checkpoint_every=150,
                          run_dir=str(run_dir), progress=False, seed=5)


def seeded(rows):
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK_FIELDS} for r in rows]


CLI = [sys.executable, "-m", "uav_track.cli"]


def n_rows(path) -> int:
    try:
        return max(path.read_text().count("\n") - 1, 0)
    except FileNotFoundError:
        return 0


def group_alive(pgid: int) -> bool:
    """Whether a live (not zombie) process of group ``pgid`` is left (Linux /proc)."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # it ended while we looked
            continue
        state, _ppid, pgrp = text[text.rindex(")") + 2:].split()[:3]
        if int(pgrp) == pgid and state != "Z":
            return True
    return False


def run_and_kill(argv, ready, delay: float) -> bool:
    """Start ``uav-track argv``; SIGKILL it ``delay`` s after ``ready()`` first holds.

    Only the command's own process is killed, as a user's ``kill -9`` would; its workers
    (compare's pool) must die with it, checked before the next command starts. Returns
    False if the child finished first (then there was nothing to kill).
    """
    proc = subprocess.Popen([*CLI, *argv], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)  # its group: the command and its workers
    try:
        while proc.poll() is None:
            if ready():
                time.sleep(delay)
                if proc.poll() is not None:
                    break
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait()
                gone = time.monotonic() + 10
                while group_alive(proc.pid) and time.monotonic() < gone:
                    time.sleep(0.01)
                assert not group_alive(proc.pid), "a worker outlived its killed driver"
                return True
            time.sleep(0.002)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, proc.stderr.read().decode()
    return False


def check_after_kill(run_dir, ref_rows=None) -> None:
    """A killed run holds a loadable checkpoint (or none yet) and every row it had seen
    (equal to ``ref_rows``, the unkilled run's, when they are known already)."""
    if (run_dir / "checkpoints" / "last.pt").exists():
        ckpt = load_checkpoint(run_dir)  # never torn: loads or raises
        seen = ckpt["loop"]["episode"]
        rows = seeded(read_csv(run_dir / "metrics.csv"))
        assert len(rows) >= seen, "metrics rows before the checkpoint were lost"
        if ref_rows is not None:
            assert rows[:seen] == ref_rows[:seen]


def assert_same_run(run_dir, ref_dir) -> None:
    """Bit-identical results: metrics (without wall-clock columns), evaluations, weights."""
    assert seeded(read_csv(run_dir / "metrics.csv")) == seeded(read_csv(ref_dir / "metrics.csv"))
    assert read_csv(run_dir / "eval_metrics.csv") == read_csv(ref_dir / "eval_metrics.csv")
    mine, ref = load_checkpoint(run_dir), load_checkpoint(ref_dir)
    assert mine["loop"] == ref["loop"]
    for net in ("actor", "critic"):
        for name, t in ref["agent"][net].items():
            assert torch.equal(t, mine["agent"][net][name]), f"{net}.{name}"


def kill_points(seed: int, n: int, rows: int, spread: float) -> list[tuple[int, float]]:
    """``n`` kills: after strictly increasing metrics rows in [1, rows), each with a random
    extra delay up to ``spread`` s (lands inside episodes, evaluations and saves)."""
    rng = np.random.default_rng(seed)
    at = sorted(int(k) for k in rng.choice(np.arange(1, rows), size=n, replace=False))
    return [(k, float(rng.uniform(0, spread))) for k in at]


def kill_chain(run_dir, points, ref_rows) -> int:
    """Kill ``train --resume run_dir`` at each point in turn (each child resumes the
    previous kill), check what every kill left, then finish the run. Returns the kills."""
    metrics = run_dir / "metrics.csv"
    killed = 0
    for k, delay in points:
        if run_and_kill(["train", "--resume", str(run_dir)], lambda k=k: n_rows(metrics) >= k,
                        delay):
            killed += 1
            check_after_kill(run_dir, ref_rows)
    return killed


def start_run(run_dir, cfg: TrainConfig) -> None:
    # `train --resume` on a folder with only config.json starts the run, as a user would.
    run_dir.mkdir()
    (run_dir / "config.json").write_text(json.dumps(cfg.to_dict()))


def train_chain(tmp_path, num_envs: int, seed: int) -> int:
    """Eight kills in a row of one training run, each resumed by the next; the reference
    run trains beside them. Returns the kills that landed."""
    cfg = config(tmp_path / "ref")
    if num_envs > 1:
        cfg = TrainConfig.from_dict({**cfg.to_dict(), "num_envs": num_envs})
    start_run(tmp_path / "ref", cfg)
    ref = subprocess.Popen([*CLI, "train", "--resume", str(tmp_path / "ref")],
                           stdout=subprocess.DEVNULL)
    run_dir = tmp_path / "killed"
    start_run(run_dir, TrainConfig.from_dict({**cfg.to_dict(), "run_dir": str(run_dir)}))
    assert ref.wait() == 0
    ref_rows = seeded(read_csv(tmp_path / "ref/metrics.csv"))
    assert len(ref_rows) >= 40  # 1600 steps in episodes of at most 40
    killed = kill_chain(run_dir, kill_points(seed, 8, len(ref_rows) - 2, 0.03), ref_rows)
    resumed = resume(run_dir)
    assert resumed.agent.steps == load_checkpoint(tmp_path / "ref")["loop"]["step"]
    assert_same_run(run_dir, tmp_path / "ref")
    return killed


DEMO = ["demo", "--no-video", "--plant", "point_mass", "--steps", "1200", "--seed", "3"]


def demo_chain(tmp_path) -> int:
    """Four kills of `uav-track demo` at random moments after its run starts (training,
    evaluation or figures), each rerun resuming the previous one; the last rerun ends with
    the uninterrupted demo's training metrics, weights and evaluations."""
    ref = subprocess.Popen([*CLI, *DEMO, "--out", str(tmp_path / "ref")],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    out = tmp_path / "killed"
    run_dir = out / "train-cddpg"
    rng = np.random.default_rng(11)
    killed = 0
    for delay in sorted(rng.uniform(0.2, 3.0, size=4)):
        if run_and_kill([*DEMO, "--out", str(out)], (run_dir / "config.json").exists,
                        float(delay)):
            killed += 1
            check_after_kill(run_dir)
    done = subprocess.run([*CLI, *DEMO, "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert ref.wait() == 0, ref.stderr.read().decode()
    assert_same_run(run_dir, tmp_path / "ref" / "train-cddpg")
    evals = sorted(p.name for p in (tmp_path / "ref").glob("eval-*"))
    # actor alone, hybrid and every reference this install flies (the MPC with CasADi), on
    # two helices
    assert len(evals) == 2 * (2 + len(demo_references()))
    assert evals == sorted(p.name for p in out.glob("eval-*"))
    assert "eval-pidffdrag-lag-reference-helix" in evals
    for name in evals:
        for f in sorted((tmp_path / "ref" / name).iterdir()):
            if f.suffix in (".json", ".csv"):
                assert (out / name / f.name).read_text() == f.read_text(), f"{name}/{f.name}"
    return killed


# 2 agents x 2 seeds + the 2 reference controllers, tiny (dt 0.1: half the flights' steps):
# ~15 s unkilled on 2 cores.
COMPARE_SETS = ["checkpoint_every=50", "eval_every=0", "env.max_episode_steps=50", "env.dt=0.1",
                *(f"agent.{k}={json.dumps(list(v) if isinstance(v, tuple) else v)}"
                  for k, v in {**TINY_AGENT, "learning_starts": 100}.items())]
COMPARE = ["compare", "--algos", "ddpg", "cddpg", "--seeds", "0-1", "--steps", "300",
           "--workers", "2", *(a for kv in COMPARE_SETS for a in ("--set", kv))]


def compare_specs(out):
    from uav_track.experiments import make_grid, parse_overrides

    return make_grid(out, ["ddpg", "cddpg"], ["point_mass"], [0, 1], 300,
                     overrides=parse_overrides(COMPARE_SETS))


def run_record(run_dir) -> dict:
    """A run's result.json without what the wall clock or the folder's place decides."""
    rec = json.loads((Path(run_dir) / "result.json").read_text())
    assert rec["status"] == "ok", rec
    rec.pop("wall_time_s")
    rec["spec"].pop("run_dir")
    if rec.get("config"):
        rec["config"].pop("run_dir")
    rec["train"] = {k: v for k, v in (rec.get("train") or {}).items()
                    if "wall" not in k and k != "ms_per_step"}
    return rec


def results_table(out) -> list[dict]:
    from uav_track.experiments import WALL_CLOCK_METRICS

    return [{k: v for k, v in row.items() if not k.startswith(tuple(WALL_CLOCK_METRICS))}
            for row in read_csv(out / "results.csv")]


def stale_temps(run_dirs) -> list[str]:
    """Temp files of killed writers left where the training loop writes (a run folder and
    its checkpoints/); RunLock removes them when the rerun takes the run over."""
    from uav_track.atomic import temp_writer

    return [str(p) for d in run_dirs for folder in (d, d / "checkpoints")
            for p in folder.glob(".*") if temp_writer(p) is not None]


def compare_chain(tmp_path, n_kills: int = 6) -> int:
    """``n_kills`` SIGKILLs of `uav-track compare` (two workers), each rerun resuming the
    grid: once its progress (checkpoints + finished runs, 0..10) reaches k, k strictly
    increasing and the last 10, plus a random delay: during training, checkpoint saves,
    evaluation flights, between runs, or in the figures and tables. Every kill leaves
    loadable checkpoints and whole result files; the last rerun's tables, records, metrics,
    weights and flights equal the unkilled grid's."""
    ref = subprocess.Popen([*CLI, *COMPARE, "--out", str(tmp_path / "ref")],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    out = tmp_path / "killed"
    specs = compare_specs(out)
    assert len(specs) == 6
    runs = [Path(s.run_dir) for s in specs]
    trained = [Path(s.run_dir) for s in specs if s.trained]

    def ready(k: int) -> bool:
        started = any((d / "metrics.csv").exists() for d in trained)
        progress = sum((d / "checkpoints" / "last.pt").exists() for d in trained) \
            + sum((d / "result.json").exists() for d in runs)
        return started and progress >= k

    rng = np.random.default_rng(17)
    full = len(runs) + len(trained)  # the last kill lands in the figures and tables
    at = sorted(int(k) for k in rng.choice(full, size=n_kills - 1, replace=False)) + [full]
    killed = 0
    for k in at:
        if run_and_kill([*COMPARE, "--out", str(out)], lambda k=k: ready(k),
                        float(rng.uniform(0, 1.5))):
            killed += 1
            for d in trained:
                check_after_kill(d)  # a checkpoint loads, or there is none yet
            for d in runs:
                if (d / "result.json").exists():
                    run_record(d)  # whole JSON, status ok
    done = subprocess.run([*CLI, *COMPARE, "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert ref.wait() == 0, ref.stderr.read().decode()
    ref_out = tmp_path / "ref"
    assert results_table(out) == results_table(ref_out) and len(results_table(out)) == 4
    for d in runs:
        twin = ref_out / d.relative_to(out)
        assert run_record(d) == run_record(twin), d
        for f in sorted(twin.glob("eval/*/*/metrics.json")):
            assert (d / f.relative_to(twin)).read_text() == f.read_text(), f
    for d in trained:
        assert_same_run(d, ref_out / d.relative_to(out))
    figures = sorted(p.name for p in (ref_out / "figures").rglob("*.png"))
    assert len(figures) >= 10 and sorted(p.name for p in (out / "figures").rglob("*.png")) \
        == figures
    assert stale_temps(trained) == []
    return killed


@pytest.mark.slow
def test_sigkill_compare_then_rerun_is_identical(tmp_path):
    """6 kill points of `compare --workers 2`; with the 20 of the train and demo chains (next
    test) 26 in all."""
    assert compare_chain(tmp_path) >= 5


@pytest.mark.slow
def test_sigkill_train_parallel_envs_and_demo_then_resume_is_identical(tmp_path):
    """20 kill points: 8 of `train`, 8 of `train` with two parallel envs, 4 of `demo` (and 6
    of `compare` in test_sigkill_compare_then_rerun_is_identical). The three chains run
    side by side (their children are separate processes), so the test costs about the
    longest chain."""
    chains = {"train": lambda: train_chain(tmp_path / "one", 1, 2024),
              "train --num-envs 2": lambda: train_chain(tmp_path / "two", 2, 7),
              "demo": lambda: demo_chain(tmp_path / "demo")}
    for name in chains:
        (tmp_path / {"train": "one", "train --num-envs 2": "two", "demo": "demo"}[name]).mkdir()
    with ThreadPoolExecutor(len(chains)) as pool:
        futures = {name: pool.submit(run) for name, run in chains.items()}
        killed = {name: f.result() for name, f in futures.items()}
    assert killed["train"] >= 6 and killed["train --num-envs 2"] >= 6, killed
    assert killed["demo"] >= 3, killed
    assert sum(killed.values()) >= 18, killed


def test_a_torn_checkpoint_is_a_clear_error(tmp_path):
    cfg = default_config("ddpg", agent=AGENT, total_steps=100, eval_every=0,
                         run_dir=str(tmp_path), progress=False)
    train(cfg)
    path = tmp_path / "checkpoints" / "last.pt"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        resume(tmp_path)
    path.write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="truncated or corrupt"):
        resume(tmp_path)
    torch.save({"format": 99}, path)
    with pytest.raises(ValueError, match="format 2"):
        resume(tmp_path)


def test_resume_before_the_first_checkpoint_starts_over(tmp_path):
    cfg = default_config("qac", agent=AGENT, total_steps=200, eval_every=0,
                         checkpoint_every=0, run_dir=str(tmp_path / "a"), progress=False)
    full = train(cfg)
    cut = tmp_path / "b"
    train(TrainConfig.from_dict({**cfg.to_dict(), "run_dir": str(cut)}), stop_after=120)
    assert not (cut / "checkpoints" / "last.pt").exists()
    again = resume(cut)
    assert seeded(read_csv(cut / "metrics.csv")) == seeded(read_csv(tmp_path / "a/metrics.csv"))
    assert again.agent.steps == full.agent.steps == 200


# A writer SIGKILLed inside atomic_path (after writing, before the rename): its temp file.
_KILLED_WRITER = """
import sys, time
from pathlib import Path
from uav_track.atomic import atomic_path
with atomic_path(Path(sys.argv[1])) as tmp:
    tmp.write_bytes(b"half a checkpoint" * 1000)
    print(tmp, flush=True)
    time.sleep(60)
"""


def killed_writer_temp(target) -> tuple[str, int]:
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(target)],
                            stdout=subprocess.PIPE, text=True)
    tmp = proc.stdout.readline().strip()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return tmp, proc.pid


def test_temp_files_of_a_killed_save_are_removed_when_the_run_is_taken_over(tmp_path):
    from uav_track.cli import main

    cfg = default_config("ddpg", agent=AGENT, total_steps=200, eval_every=0,
                         checkpoint_every=100, run_dir=str(tmp_path / "run"), progress=False)
    train(cfg, stop_after=150)
    ckpt_dir = tmp_path / "run" / "checkpoints"
    stale = [killed_writer_temp(ckpt_dir / "last.pt"),
             killed_writer_temp(tmp_path / "run" / "metrics.csv")]
    for tmp, pid in stale:
        assert os.path.basename(tmp).startswith(".") and f".{pid}.tmp" in tmp
        assert os.path.getsize(tmp) == 17_000  # what a SIGKILL mid-save leaves behind
    # A temp whose writer is alive (this test process's parent) is someone's save in flight.
    live = ckpt_dir / f".last.{os.getppid()}.tmp.pt"
    live.write_bytes(b"in flight")
    assert main(["train", "--resume", str(tmp_path / "run"), "--no-progress"]) == 0
    assert [os.path.exists(tmp) for tmp, _ in stale] == [False, False]
    assert live.exists()
    assert load_checkpoint(tmp_path / "run")["loop"]["step"] == 200
    # A fresh lock on a folder (a new run, or a grid's run before it trains) cleans up too.
    fresh = tmp_path / "fresh"
    tmp, _ = killed_writer_temp(fresh / "checkpoints" / "last.pt")
    from uav_track.training import RunLock

    with RunLock(fresh):
        assert not os.path.exists(tmp) and live.exists()
