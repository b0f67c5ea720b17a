"""Checkpoints are data: loading one never runs code from the file, and what a resume or a
read-back reads is checked against what the loop wrote."""

from __future__ import annotations

import csv
import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY_AGENT

import uav_track.training.files as files
from uav_track.cli import main
from uav_track.targets.trajectories import TRAJECTORIES
from uav_track.training import default_config, load_checkpoint, resume, train
from uav_track.training.files import CHECKPOINT_GLOBALS


class Payload:
    """Pickles as a call of ``os.system`` that creates ``marker``: what a malicious
    checkpoint does the moment an unrestricted unpickler reads it."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def tiny(out: Path, steps: int = 120, **kw) -> object:
    return default_config("cddpg", agent=TINY_AGENT, env={"max_episode_steps": 40, **kw.pop(
        "env", {})}, total_steps=steps, eval_every=0, checkpoint_every=40, run_dir=str(out),
        progress=False, tensorboard=False, **kw)


def write_payload(path: Path, marker: Path, zipped: bool) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"format": files.CHECKPOINT_FORMAT, "agent": Payload(marker)}
    if zipped:
        torch.save(data, path)  # a real torch zip, as a checkpoint is
    else:
        path.write_bytes(pickle.dumps(data, protocol=2))


@pytest.mark.parametrize("zipped", [True, False], ids=["torch-zip", "bare-pickle"])
@pytest.mark.parametrize("command", ["eval", "video", "resume"])
def test_a_malicious_checkpoint_runs_nothing_and_is_one_line(tmp_path, capsys, command,
                                                             zipped):
    marker = tmp_path / "PWNED"
    # The payload works: an unrestricted load creates the file.
    probe = tmp_path / "probe.pt"
    write_payload(probe, tmp_path / "proof", zipped)
    torch.load(probe, weights_only=False) if zipped else pickle.loads(probe.read_bytes())
    assert (tmp_path / "proof").exists()

    if command == "resume":
        run = tmp_path / "run"
        run.mkdir()
        (run / "config.json").write_text(json.dumps(tiny(run).to_dict()))
        write_payload(run / "checkpoints" / "last.pt", marker, zipped)
        argv = ["train", "--resume", str(run)]
    else:
        ckpt = tmp_path / "evil.pt"
        write_payload(ckpt, marker, zipped)
        out = tmp_path / ("out.mp4" if command == "video" else "out")
        argv = [command, str(ckpt), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert not marker.exists()
    said = "asks to call posix.system" if zipped else "not a torch zip file"
    assert said in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["probe.pt", "proof", "run" if command == "resume" else "evil.pt"])


def _globals_of(obj: object, tmp_path: Path) -> set[str]:
    path = tmp_path / "probe.pt"
    torch.save(obj, path)
    return set(torch.serialization.get_unsafe_globals_in_checkpoint(path))


@pytest.mark.parametrize(("plant", "kw"), [
    ("point_mass", {}),
    ("quadrotor_ideal", {}),
    ("quadrotor", {"position_noise_std": 0.01, "velocity_noise_std": 0.02,
                   "latency_steps": 1}),
    ("quadrotor_mismatch", {}),
])
def test_every_rungs_checkpoint_loads_weights_only(tmp_path, plant, kw):
    out = tmp_path / "run"
    train(tiny(out, env={"plant": plant, "plant_kwargs": kw}), stop_after=80)
    found = set(torch.serialization.get_unsafe_globals_in_checkpoint(
        out / "checkpoints" / "last.pt"))
    assert found <= set(CHECKPOINT_GLOBALS), found - set(CHECKPOINT_GLOBALS)
    assert load_checkpoint(out)["loop"]["step"] == 80
    assert resume(out).agent.steps == 120  # and it goes on from there


def test_the_allow_list_is_exactly_what_checkpoints_hold(tmp_path):
    """Every class a training target generator draws is allowed, and every allowed name is
    one some checkpoint holds (no stale entry widens the list)."""
    rng = np.random.default_rng(0)
    seen = set()
    for make in TRAJECTORIES.values():
        seen |= _globals_of([make(rng) for _ in range(300)], tmp_path)
    assert seen <= set(CHECKPOINT_GLOBALS), seen - set(CHECKPOINT_GLOBALS)
    for plant, kw in (("point_mass", {}), ("quadrotor_mismatch", {"latency_steps": 1})):
        out = tmp_path / plant
        train(tiny(out, env={"plant": plant, "plant_kwargs": kw}), stop_after=40)
        seen |= set(torch.serialization.get_unsafe_globals_in_checkpoint(
            out / "checkpoints" / "last.pt"))
    # The scan names numpy.dtype for an array's dtype; loading builds its class as well.
    dtypes = {name for name in CHECKPOINT_GLOBALS if name.startswith("numpy.dtypes.")}
    assert set(CHECKPOINT_GLOBALS) - seen - dtypes == set()
    assert len(set(CHECKPOINT_GLOBALS)) == len(CHECKPOINT_GLOBALS)


# ---------------------------------------------------------------- the checkpoint's layout
@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("good") / "run"
    train(tiny(out), stop_after=80)
    return out


def _tampered(good_run: Path, tmp_path: Path, edit) -> Path:
    ckpt = torch.load(good_run / "checkpoints" / "last.pt", weights_only=False)
    edit(ckpt)
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    for name in ("config.json", "metrics.csv"):
        (run / name).write_bytes((good_run / name).read_bytes())
    torch.save(ckpt, run / "checkpoints" / "last.pt")
    return run


@pytest.mark.parametrize(("edit", "said"), [
    (lambda c: c.pop("agent"), "no 'agent' section"),
    (lambda c: c.pop("loop"), "no 'loop' section"),
    (lambda c: c["loop"].update(surprise=1), "unknown fields ['surprise']"),
    (lambda c: c["loop"].pop("episode"), "lacks ['episode']"),
    (lambda c: c["loop"].update(step=-3), "must be ints >= 0"),
    (lambda c: c.update(obs=[1, 2]), "section 'obs' is a list"),
    (lambda c: c.update(agent={}), "its 'agent' section is not what uav-track writes"),
    (lambda c: c["agent"].pop("obs_low"), "its 'agent' section is not what uav-track writes"),
])
def test_a_checkpoint_missing_its_parts_is_one_line(good_run, tmp_path, capsys, edit, said):
    run = _tampered(good_run, tmp_path, edit)
    for argv in (["train", "--resume", str(run)], ["eval", str(run), "--out",
                                                   str(tmp_path / "ev")]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and said in err, err


def test_checkpoints_load_from_many_threads_at_once(good_run):
    # torch's allow-list is process-wide: unguarded, a thread leaving it cut another's load
    # short ("unrecognized function"), 38 of 80 loads in 4 threads here.
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(4) as pool:
        loaded = list(pool.map(lambda _: load_checkpoint(good_run)["loop"]["step"], range(40)))
    assert loaded == [load_checkpoint(good_run)["loop"]["step"]] * 40


def test_a_damaged_env_section_is_one_line_on_resume(good_run, tmp_path, capsys):
    run = _tampered(good_run, tmp_path, lambda c: c.update(env={"num_envs": 1}))
    assert main(["train", "--resume", str(run)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "its 'env' section is not what" in err, err


def test_a_run_from_a_bigger_machine_still_flies_here(good_run, tmp_path, capsys):
    """Its torch_threads exceeds this machine's cores: flying needs no training threads, so
    eval takes it; resuming would train with other threads, so it is refused in one line."""
    def more_threads(c):
        c["config"]["torch_threads"] = 4096

    run = _tampered(good_run, tmp_path, more_threads)
    cfg = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**cfg, "torch_threads": 4096}))
    assert main(["eval", str(run), "--out", str(tmp_path / "ev")]) == 0
    assert (tmp_path / "ev" / "metrics.json").exists()
    assert main(["train", "--resume", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "torch_threads=4096 is more than this machine's" in err, err


# ---------------------------------------------------------------- resume reads the CSVs back
@pytest.fixture
def cut_run(tmp_path):
    """A run killed at step 80 of 120 (episodes of 40 steps: 2 rows in metrics.csv)."""
    out = tmp_path / "run"
    train(tiny(out), stop_after=80)
    assert len(files.read_csv(out / "metrics.csv")) == 2
    return out


def _rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def _write(path: Path, rows: list[list[str]]) -> None:
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)


@pytest.mark.parametrize(("edit", "said"), [
    ("delete", "metrics.csv is missing, but the checkpoint has seen 2 rows"),
    ("drop_row", "has 1 rows, but the checkpoint has seen 2"),
    ("repeat_row", "row 2 has episode '1'"),
    ("extra_column", "has the columns episode,reward"),
    ("short_row", "row 2 has 9 values for 10 columns"),
])
def test_resume_refuses_a_metrics_csv_that_does_not_match_the_checkpoint(cut_run, capsys,
                                                                        edit, said):
    path = cut_run / "metrics.csv"
    rows = _rows(path)
    if edit == "delete":
        path.unlink()
    elif edit == "drop_row":
        _write(path, rows[:2])
    elif edit == "repeat_row":
        _write(path, [rows[0], rows[1], rows[1]])
    elif edit == "extra_column":
        _write(path, [rows[0] + ["mine"], *(r + ["1"] for r in rows[1:])])
    elif edit == "short_row":
        _write(path, [rows[0], rows[1], rows[2][:-1]])
    before = path.read_bytes() if path.exists() else None
    assert main(["train", "--resume", str(cut_run)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and said in err, err
    assert (path.read_bytes() if path.exists() else None) == before  # left as it was
    assert load_checkpoint(cut_run)["loop"]["step"] == 80


def test_resume_refuses_an_eval_csv_that_does_not_match(tmp_path, capsys):
    out = tmp_path / "run"
    cfg = tiny(out).to_dict() | {"eval_every": 40}
    from uav_track.training import TrainConfig

    train(TrainConfig.from_dict(cfg), stop_after=80)
    path = out / "eval_metrics.csv"
    assert len(_rows(path)) == 3  # header, the evaluations at steps 40 and 80
    rows = _rows(path)
    _write(path, rows[:2])
    assert main(["train", "--resume", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "eval_metrics.csv has 1 rows, but the checkpoint has seen 2" in err, err


def test_resume_after_a_kill_past_the_checkpoint_still_cuts_back(cut_run):
    """Rows written after the checkpoint (a kill between a row and the next checkpoint)
    are the loop's own: they are cut, not refused."""
    path = cut_run / "metrics.csv"
    rows = _rows(path)
    _write(path, [*rows, [str(3), *rows[2][1:]]])
    result = resume(cut_run)
    assert [int(r["episode"]) for r in result.episodes] == [1, 2, 3]


# ---------------------------------------------------------------- --overwrite
def test_overwrite_replaces_only_a_uav_track_run(tmp_path, capsys):
    mine = tmp_path / "mine"
    (mine / "tensorboard").mkdir(parents=True)
    (mine / "tensorboard" / "events").write_text("my own")
    (mine / "metrics.csv").write_text("my,own\n1,2\n")
    (mine / "config.json").write_text('{"lr": 3}')
    before = {p: p.read_bytes() for p in mine.rglob("*") if p.is_file()}
    argv = ["train", "--steps", "40", "--out", str(mine), "--overwrite", "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is not a uav-track run folder" in err, err
    assert "--overwrite replaces only a run" in err
    assert {p: p.read_bytes() for p in mine.rglob("*") if p.is_file()} == before
    # The library refuses as well, not only the command line.
    with pytest.raises(ValueError, match="refusing to replace"):
        train(tiny(mine))
    assert {p: p.read_bytes() for p in mine.rglob("*") if p.is_file()} == before


def test_overwrite_replaces_a_run(tmp_path):
    out = tmp_path / "run"
    train(tiny(out, steps=40))
    first = (out / "metrics.csv").read_bytes()
    assert main(["train", "--plant", "point_mass", "--preset",
                 "tracking", "--steps", "80", "--out", str(out),
                 "--overwrite", "--no-progress",
                 "--set", "eval_every=0", "--set", "env.max_episode_steps=40",
                 *[f"--set=agent.{k}={json.dumps(list(v) if isinstance(v, tuple) else v)}"
                   for k, v in TINY_AGENT.items()]]) == 0
    assert (out / "metrics.csv").read_bytes() != first
    assert len(files.read_csv(out / "metrics.csv")) == 2


# ---------------------------------------------------------------- the cause of a failed save
@pytest.mark.parametrize(("raised", "said"), [
    (RuntimeError("[enforce fail at inline_container.cc:747] . open file failed with "
                  "strerror: Read-only file system"), "(Read-only file system)"),
    (RuntimeError("[enforce fail at inline_container.cc:747] . open file failed with "
                  "strerror: Permission denied"), "(Permission denied)"),
    (PermissionError(13, "Permission denied"), "(Permission denied)"),
    (OSError(28, "No space left on device"), "(the disk is full)"),
    # What torch's zip writer says when a write comes up short on a full disk (seen on a
    # full tmpfs): no OS error, only a position mismatch.
    (RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 704 vs 598"),
     "(the disk is full)"),
])
def test_a_failed_save_names_its_real_cause(tmp_path, monkeypatch, raised, said):
    def save(*args, **kwargs):
        raise raised

    monkeypatch.setattr(files.torch, "save", save)
    with pytest.raises(OSError) as e:
        files.atomic_torch_save({}, tmp_path / "checkpoints" / "last.pt")
    assert said in str(e.value) and "\n" not in str(e.value)
    assert ("disk is full" in str(e.value)) == (said == "(the disk is full)")
