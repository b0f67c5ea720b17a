"""Grid safety: `compare` and `reproduce` never delete or write what is not theirs.

1. A run folder another process holds is left untouched (run.py clears it only under its lock).
2. Every output path is checked before any run starts: a bad one is one line and no change.
3. One command per grid folder: a second on the same --out fails at once naming the holder.
4. Records are validated on read (a tampered one is a one-line error naming the file) and
   written as strict JSON.
5. Ctrl-C stops the workers at once; the rerun resumes to the uninterrupted grid's records.
6. SIGKILL of the driver after the first record and while runs are in flight: the same.

Data-loss cases compare a snapshot (every file's hash, every folder) before and after.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import TINY_AGENT
from test_crash_safety import CLI, group_alive, run_and_kill, run_record
from test_scripts import load_script

from uav_track import experiments as ex
from uav_track.cli import main

# 2 DDPG seeds + the 2 reference controllers, tiny (as test_crash_safety's compare grid).
SETS = ["checkpoint_every=50", "eval_every=0", "env.max_episode_steps=50", "env.dt=0.1",
        *(f"agent.{k}={json.dumps(list(v) if isinstance(v, tuple) else v)}"
          for k, v in {**TINY_AGENT, "learning_starts": 100}.items())]
STEPS = 300
GRID = ["compare", "--algos", "ddpg", "--seeds", "0-1", "--workers", "2",
        *(a for kv in SETS for a in ("--set", kv))]
# A reproduction small enough that, if a check let it start, it ends in seconds.
REPRODUCE = ["reproduce", "--budget", "10", "--plants", "point_mass", "--seeds", "1",
             "--workers", "0"]


def snapshot(root: Path) -> dict[str, str]:
    """Every file's sha256 and every folder below ``root`` (hidden ones too), by path."""
    return {str(p.relative_to(root)): "folder" if p.is_dir() else
            hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*"))}


@contextlib.contextmanager
def held(folder: Path):
    """Another process holding ``folder``'s lock (uav_track.training.RunLock, as a training
    run does) for the block; yields its pid."""
    code = ("import sys, time; from uav_track.training import RunLock; "
            "RunLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(600)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(folder)], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        yield proc.pid
    finally:
        proc.kill()
        proc.wait()


def one_error_line(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"uav-track {command}: error: "), err
    return err[0]


def grid_specs(out: Path) -> list[ex.RunSpec]:
    return ex.make_grid(out, ["ddpg"], ["point_mass"], [0, 1], STEPS,
                        overrides=ex.parse_overrides(SETS))


def assert_same_records(out: Path, ref: Path) -> None:
    """Every run of the grid in ``out`` finished with the record of the grid in ``ref``
    (seeded fields; not the wall clock, not the folder's place)."""
    for spec in grid_specs(out):
        twin = ref / Path(spec.run_dir).relative_to(out)
        assert run_record(spec.run_dir) == run_record(twin), spec.name


@pytest.fixture(scope="module")
def reference_grid(tmp_path_factory) -> Path:
    """The tiny grid, uninterrupted."""
    out = tmp_path_factory.mktemp("uninterrupted") / "grid"
    done = subprocess.run([*CLI, *GRID, "--steps", str(STEPS), "--out", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return out


# ---------------------------------------------------------------------------- 1: the run lock
def test_a_held_run_folder_is_left_untouched(tmp_path):
    from uav_track import training
    from uav_track.experiments.run import save_record

    (spec,) = ex.make_grid(tmp_path / "grid", ["ddpg"], ["point_mass"], [0], 50,
                           overrides={"checkpoint_every": [20]}, eval_every=0,
                           reference=False, cross_eval=False)
    run_dir = Path(spec.run_dir)
    # Another writer's run of another config (the probe: --steps 80 beside --steps 50), cut.
    training.train(ex.build_config(dataclasses.replace(spec, total_steps=80)), stop_after=60)
    assert (run_dir / "checkpoints" / "last.pt").exists()
    with held(run_dir) as pid:
        before = snapshot(tmp_path)
        (record,) = ex.run_grid([spec], workers=0).records
        assert record.status == "failed" and f"in use by pid {pid}" in record.error
        # A driver recording a crashed worker's run (crash_record) leaves it alone too.
        assert save_record(ex.RunRecord(spec, "ok")).status == "failed"
        assert snapshot(tmp_path) == before  # nothing removed, no error.json written
    # Free again: the run takes the folder, clears the other config's checkpoint, trains.
    (record,) = ex.run_grid([spec], workers=0).records
    assert record.ok and training.load_checkpoint(run_dir)["loop"]["step"] == 50


def test_a_grid_run_holds_its_folder_from_the_decision_to_the_record(tmp_path, monkeypatch):
    # One lock from deciding whether to resume, through training, to the saved record: no
    # other writer can take the folder in between (train and resume use the lock given).
    from uav_track.experiments import run
    from uav_track.training import RunLock

    (spec,) = ex.make_grid(tmp_path, ["ddpg"], ["point_mass"], [0], 50, eval_every=0,
                           reference=False, cross_eval=False)
    real, refused = run._fit, []

    def another_writer_tries(spec, resume, lock):
        for stage in ("before", "after"):
            if stage == "after":
                result = real(spec, resume, lock)
            with pytest.raises(RuntimeError, match="is in use by pid"):
                RunLock(Path(spec.run_dir)).acquire()
            refused.append(stage)
        return result

    monkeypatch.setattr(run, "_fit", another_writer_tries)
    (record,) = ex.run_grid([spec], workers=0).records
    assert record.ok and refused == ["before", "after"]
    assert (Path(spec.run_dir) / ex.RESULT_FILE).exists()


# ---------------------------------------------------------------------------- 2: output paths
def _layout(root: Path) -> None:
    """A working folder with a file, a folder and a training run in it."""
    (root / "a_file").write_text("not a folder")
    (root / "pages").mkdir()
    (root / "pages" / "old.md").write_text("someone's page")
    run = root / "train-run"
    run.mkdir()
    (run / ".lock").write_text("123")
    (run / "config.json").write_text("{}")


@pytest.mark.parametrize("argv, match", [
    (["reproduce", "--docs", "pages"], "pages is a folder, not a file"),
    (["reproduce", "--docs", "a_file/r.md"], "a_file is a file, not a folder"),
    (["reproduce", "--docs", "pages/r.csv"], "must be a .md file"),
    (["reproduce", "--docs", "train-run/r.md"], "inside the run folder"),
    (["reproduce", "--docs", "out/point_mass/ddpg/seed0/r.md"], "inside the grid's run folder"),
    (["reproduce", "--out", "a_file"], "output folder .*a_file is a file"),
    (["reproduce", "--out", "a_file/out"], "a_file is a file"),
    (["compare", "--out", "train-run/grid"], "inside the run folder"),
    (["compare", "--out", "train-run"], "train-run is a run's folder"),
    (["compare", "--out", "pages/old.md"], "is a file, not a folder"),
])
def test_a_bad_output_path_is_one_line_before_anything_is_written(argv, match, tmp_path,
                                                                 monkeypatch, capsys):
    _layout(tmp_path)
    monkeypatch.chdir(tmp_path)
    base = REPRODUCE if argv[0] == "reproduce" else ["compare", "--algos", "ddpg", "--steps",
                                                     "10", "--workers", "0"]
    if "--out" not in argv:
        argv = [*argv, "--out", "out"]
    before = snapshot(tmp_path)
    assert main([*base, *argv[1:]]) == 2
    line = one_error_line(capsys, argv[0])
    assert re.search(match, line), line
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("inside, what", [("results.csv", "folder"), ("figures", "file"),
                                          ("reproduce.json", "folder")])
def test_a_report_file_that_cannot_be_written_stops_the_grid_first(inside, what, tmp_path,
                                                                   capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / inside).mkdir() if what == "folder" else (out / inside).write_text("x")
    command = "reproduce" if inside == "reproduce.json" else "compare"
    base = REPRODUCE if command == "reproduce" else ["compare", "--algos", "ddpg", "--steps",
                                                    "10", "--workers", "0"]
    before = snapshot(tmp_path)
    assert main([*base, "--out", str(out)]) == 2
    assert f"{out / inside} is a {what}" in one_error_line(capsys, command)
    assert snapshot(tmp_path) == before


def test_a_page_in_a_folder_another_grid_holds_is_refused(tmp_path, capsys):
    other = tmp_path / "other-grid"
    with held(other) as pid:
        before = snapshot(tmp_path)
        assert main([*REPRODUCE, "--out", str(tmp_path / "out"),
                     "--docs", str(other / "results.md")]) == 2
        assert f"in use by pid {pid}" in one_error_line(capsys, "reproduce")
        assert snapshot(tmp_path) == before


def test_the_reproduce_script_checks_its_outputs_first(tmp_path, capsys):
    (tmp_path / "verdicts.json").mkdir()
    (tmp_path / "pages").mkdir()
    script = load_script("reproduce")
    base = ["--budget", "10", "--plants", "point_mass", "--seeds", "1", "--workers", "0",
            "--out", str(tmp_path / "out")]
    before = snapshot(tmp_path)
    for extra, match in ((["--docs", str(tmp_path / "pages"), "--json", str(tmp_path / "v.json")],
                          "pages is a folder, not a file"),
                         (["--docs", str(tmp_path / "r.md"), "--json",
                           str(tmp_path / "verdicts.json")], "verdicts.json is a folder")):
        assert script.main(base + extra) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("reproduce: error: ") and match in err[0]
    assert snapshot(tmp_path) == before


# ---------------------------------------------------------------------------- 3: the grid lock
@pytest.mark.parametrize("command", ["compare", "reproduce"])
def test_a_second_grid_on_a_held_out_fails_at_once(command, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.md").write_text("the first grid's page")
    base = REPRODUCE if command == "reproduce" else ["compare", "--algos", "ddpg", "--steps",
                                                    "10", "--workers", "0"]
    with held(out) as pid:  # the first compare or reproduce: its driver holds --out
        before = snapshot(tmp_path)
        t0 = time.monotonic()
        assert main([*base, "--out", str(out)]) == 2
        assert time.monotonic() - t0 < 5
        line = one_error_line(capsys, command)
        assert f"{out} is in use by pid {pid}" in line
        assert snapshot(tmp_path) == before


@pytest.mark.slow
def test_two_compares_on_one_out(tmp_path, reference_grid):
    """The probe: `compare --steps 200` started beside a running `compare --steps 300` on the
    same --out. The second fails at once naming the first's pid; the first finishes with
    every run ok and the records of a grid that ran alone."""
    out = tmp_path / "grid"
    first = subprocess.Popen([*CLI, *GRID, "--steps", str(STEPS), "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        trained = [Path(s.run_dir) for s in grid_specs(out) if s.trained]
        deadline = time.monotonic() + 300
        while not any((d / "checkpoints" / "last.pt").exists() for d in trained):
            assert first.poll() is None and time.monotonic() < deadline, "never trained"
            time.sleep(0.05)
        second = subprocess.run([*CLI, *GRID, "--steps", "200", "--out", str(out)],
                                capture_output=True, text=True, timeout=120)
        assert first.poll() is None, "the first grid ended before the second was refused"
        assert second.returncode == 2, second.stderr
        assert second.stderr.strip().splitlines() == [
            f"uav-track compare: error: {out} is in use by pid {first.pid} (another compare or "
            "reproduce on this output folder?); wait for it to finish or stop it, or give "
            "another --out"]
        assert first.wait(300) == 0, first.stderr.read()
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert "failed" not in (out / "results.md").read_text().lower()
    assert_same_records(out, reference_grid)


# ---------------------------------------------------------------------------- 4: the records
def _flights(plant: str, other: str) -> dict:
    helix = {"pos_err_mean": 0.2, "pos_err_max": 0.5, "pos_err_mean_x": 0.1,
             "pos_err_mean_y": 0.1, "pos_err_mean_z": 0.1, "vel_err_mean": 0.3,
             "frac_within_r": 0.6, "n_samples": 100, "failure": None, "completed": True}
    return {plant: {"helix": ex.Flight(helix), "accelerating_helix": ex.Flight(helix)},
            other: {"helix": ex.Flight(error="ValueError: no such plant option")}}


TRAIN = ex.TrainSummary(episodes=3, episode_steps=50.0, train_wall_s=0.1, ms_per_step=2.0,
                        steps_to_first_success=None, wall_to_first_success_s=None,
                        steps_to_criterion=40.0, wall_to_criterion_s=0.08, n_evals=2,
                        actor_measured=True, episode_bins=((1, 20.0),) * 20,
                        longest_episode=20.0)


def finished_grid(out: Path) -> list[ex.RunSpec]:
    """The records of `compare --algos ddpg --steps 50 --out out`, written without training."""
    specs = ex.make_grid(out, ["ddpg"], ["point_mass"], [0], 50)
    for spec in specs:
        Path(spec.run_dir).mkdir(parents=True)
        ex.RunRecord(spec, "ok", train=TRAIN if spec.trained else None,
                     flights=_flights("point_mass", "quadrotor")).save()
    return specs


COMPARE_FINISHED = ["compare", "--algos", "ddpg", "--steps", "50", "--workers", "0"]


def _drop_eval(d):
    del d["eval"]


def _set(*path):
    *keys, value = path

    def edit(d):
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return edit


@pytest.mark.parametrize("tamper, match", [
    (_drop_eval, "eval is missing"),
    (_set("train", "episodes", "many"), 'train.episodes is "many", not an int'),
    ([], "holds a JSON array, not an object"),
    ("{not json", "not a readable run record (JSONDecodeError"),
    (_set("eval", "point_mass", "helix", "completed", "yes"),
     'eval.point_mass.helix.completed is "yes", not true or false'),
    (_set("eval", "point_mass", "helix", "pos_err_mean", "0.1"),
     'eval.point_mass.helix.pos_err_mean is "0.1", not a number or null'),
    (_set("train", "episode_bins", [[1]]), "train.episode_bins is [[1]], not a list of"),
    (_set("status", "failed"), "status is 'failed', not 'ok'"),
    (_set("nonfinite", {"train.episodes": "inf"}), "nonfinite names train.episodes"),
])
def test_a_tampered_record_is_one_line_naming_the_file(tamper, match, tmp_path, capsys):
    out = tmp_path / "out"
    specs = finished_grid(out)
    assert main([*COMPARE_FINISHED, "--out", str(out)]) == 0  # the untouched records read
    capsys.readouterr()
    page = (out / "results.md").read_text()
    assert "0.2 (n=1)" in page and "40 (n=1) (1/1 reached)" in page
    path = Path(specs[-1].run_dir) / ex.RESULT_FILE
    if callable(tamper):
        data = json.loads(path.read_text())
        tamper(data)
        path.write_text(json.dumps(data))
    else:
        path.write_text(tamper if isinstance(tamper, str) else json.dumps(tamper))
    assert main([*COMPARE_FINISHED, "--out", str(out)]) == 2
    line = one_error_line(capsys, "compare")
    assert f"{path} is not " in line and match in line, line
    assert line.endswith("; delete it to run the run again")
    assert (out / "results.md").read_text() == page  # no table made of it


def test_a_tampered_error_record_is_one_line_too(tmp_path, capsys):
    out = tmp_path / "out"
    specs = finished_grid(out)
    run_dir = Path(specs[-1].run_dir)
    (run_dir / ex.RESULT_FILE).unlink()
    failed = ex.RunRecord.failed(specs[-1], ValueError("boom")).to_json() | {"error": 5}
    (run_dir / ex.ERROR_FILE).write_text(json.dumps(failed))
    assert main([*COMPARE_FINISHED, "--out", str(out)]) == 2
    assert "error is 5, not a string or null" in one_error_line(capsys, "compare")


def _strict(text: str):
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def test_records_are_strict_json_and_read_back_as_written(tmp_path):
    (spec,) = ex.make_grid(tmp_path, ["ddpg"], ["point_mass"], [0], 50, reference=False,
                           cross_eval=False)
    Path(spec.run_dir).mkdir(parents=True)
    flights = _flights("point_mass", "quadrotor")
    diverged = {**flights["point_mass"]["helix"].metrics, "pos_err_max": math.inf,
                "vel_err_mean": math.nan, "completed": False, "failure": "out_of_bounds"}
    flights["point_mass"]["helix"] = ex.Flight(diverged)
    record = ex.RunRecord(spec, "ok", train=TRAIN, flights=flights, wall_time_s=1.5)
    record.save()
    data = _strict((Path(spec.run_dir) / ex.RESULT_FILE).read_text())  # no Infinity, no NaN
    assert data["eval"]["point_mass"]["helix"]["pos_err_max"] is None
    assert data["nonfinite"] == {"eval.point_mass.helix.pos_err_max": "inf",
                                 "eval.point_mass.helix.vel_err_mean": "nan"}
    back = ex.load_record(spec)
    metrics = back.flight("point_mass", "helix").metrics
    assert metrics["pos_err_max"] == math.inf and math.isnan(metrics["vel_err_mean"])
    assert json.dumps(back.to_json()) == json.dumps(record.to_json())
    failed = ex.RunRecord.failed(spec, ValueError("x"), wall_time_s=math.inf)
    failed.save()
    assert _strict((Path(spec.run_dir) / ex.ERROR_FILE).read_text())["wall_time_s"] is None


# ---------------------------------------------------------------------------- 5: Ctrl-C
def _as_at_a_terminal() -> None:
    # A shell's background job (as CI may run the suite) starts with SIGINT ignored, and a
    # child inherits that: Ctrl-C then never reaches Python. At a terminal it is the default.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(argv, out: Path) -> subprocess.Popen:
    return subprocess.Popen([*CLI, *argv, "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_as_at_a_terminal)


def _wait_for(proc: subprocess.Popen, ready, timeout: float = 300) -> None:
    deadline = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, "the grid never got there"
        time.sleep(0.02)


def _interrupt(proc: subprocess.Popen, group: bool) -> float:
    """Ctrl-C: SIGINT to the driver, or to its process group as a terminal sends it. Returns
    the seconds until the driver and every worker are gone (the group is killed after 15)."""
    t0 = time.monotonic()
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        os.kill(proc.pid, signal.SIGINT)
    try:
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(15)
        while group_alive(proc.pid) and time.monotonic() - t0 < 15:
            time.sleep(0.02)
        return time.monotonic() - t0
    finally:
        if group_alive(proc.pid) or proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.slow
@pytest.mark.parametrize("group", [False, True], ids=["driver", "process-group"])
def test_ctrl_c_stops_the_workers_at_once(group, tmp_path):
    out = tmp_path / "grid"
    proc = _start([*GRID, "--steps", "20000"], out)  # minutes of training per run
    trained = [Path(s.run_dir) for s in ex.make_grid(
        out, ["ddpg"], ["point_mass"], [0, 1], 20000, overrides=ex.parse_overrides(SETS))
        if s.trained]
    _wait_for(proc, lambda: any((d / "metrics.csv").exists() for d in trained))
    took = _interrupt(proc, group)
    assert took < 5, f"the grid took {took:.1f} s to stop"
    assert proc.returncode == 130
    assert proc.stderr.read().strip().splitlines()[-1] == "interrupted"
    assert not any((d / ex.RESULT_FILE).exists() for d in trained)


@pytest.mark.slow
def test_ctrl_c_mid_grid_then_rerun_is_the_uninterrupted_grid(tmp_path, reference_grid):
    out = tmp_path / "grid"
    trained = [Path(s.run_dir) for s in grid_specs(out) if s.trained]
    proc = _start([*GRID, "--steps", str(STEPS)], out)
    # In flight: a run has checkpointed and none has finished.
    _wait_for(proc, lambda: any((d / "checkpoints" / "last.pt").exists() for d in trained))
    assert _interrupt(proc, group=True) < 5
    assert proc.returncode == 130
    assert not all((d / ex.RESULT_FILE).exists() for d in trained)
    done = subprocess.run([*CLI, *GRID, "--steps", str(STEPS), "--out", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert_same_records(out, reference_grid)


# ---------------------------------------------------------------------------- 6: SIGKILL
@pytest.mark.slow
def test_sigkill_compare_mid_grid_then_rerun_is_the_uninterrupted_grid(tmp_path,
                                                                      reference_grid):
    """Two kill points of the driver of `compare --workers 2`: just after the first run's
    record, and while trained runs are in flight (checkpointed, unfinished). Its workers die
    with it; the rerun ends with the uninterrupted grid's records."""
    out = tmp_path / "grid"
    specs = grid_specs(out)
    runs = [Path(s.run_dir) for s in specs]
    trained = [Path(s.run_dir) for s in specs if s.trained]

    def first_record() -> bool:
        return any((d / ex.RESULT_FILE).exists() for d in runs)

    def in_flight() -> bool:
        return any((d / "checkpoints" / "last.pt").exists() and not (d / ex.RESULT_FILE).exists()
                   for d in trained)

    argv = [*GRID, "--steps", str(STEPS)]
    assert run_and_kill([*argv, "--out", str(out)], first_record, 0.0)
    assert sum((d / ex.RESULT_FILE).exists() for d in runs) < len(runs)
    assert run_and_kill([*argv, "--out", str(out)], in_flight, 0.0)
    assert not all((d / ex.RESULT_FILE).exists() for d in trained)
    done = subprocess.run([*CLI, *argv, "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert_same_records(out, reference_grid)
