import json
import subprocess
import sys
from pathlib import Path

import pytest

from uav_track.cli import main


def test_eval_reference_writes_results(tmp_path, capsys):
    assert main(["eval", "reference", "--trajectory", "accelerating_helix",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "mean composite position error" in out
    m = json.loads((tmp_path / "metrics.json").read_text())["metrics"]
    assert m["pos_err_mean"] < 0.05
    assert (tmp_path / "log.npz").exists() and (tmp_path / "log.csv").exists()


def test_missing_checkpoint_is_one_line_error(tmp_path, capsys):
    assert main(["eval", str(tmp_path / "nope.pt")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("uav-track eval: error:") and "\n" not in err


def test_bad_value_is_one_line_error(capsys):
    assert main(["eval", "reference", "--noise-std", "-1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "noise_std must be >= 0" in err and "Traceback" not in err


def test_console_script_help():
    out = subprocess.run([sys.executable, "-m", "uav_track.cli", "eval", "--help"],
                         capture_output=True, text=True, check=True).stdout
    assert "reference" in out and "--trajectory" in out


# ------------------------------------------------------------------ the run travels
def _tiny_run(tmp_path, *extra):
    out = tmp_path / "run"
    args = ["train", "--algo", "cddpg", "--plant", "point_mass", "--preset", "tracking",
            "--steps", "120", "--out", str(out), "--no-progress",
            "--set", "eval_every=0", "--set", "agent.learning_starts=50",
            "--set", "agent.batch_size=16", "--set", "env.max_episode_steps=40", *extra]
    assert main(args) == 0
    return out


def test_eval_flies_a_checkpoint_on_its_training_env(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = _tiny_run(tmp_path, "--plant", "quadrotor", "--set", "env.a_max=3")
    capsys.readouterr()
    assert main(["eval", str(run / "checkpoints" / "last.pt"), "--trajectory",
                 "accelerating_helix", "--settle-time", "1"]) == 0
    out = capsys.readouterr().out
    assert "flying run-last on plant=quadrotor, a_max=3 m/s^2" in out
    assert "actor alone" in out  # beta > 0 after 120 steps: both are reported
    # the default output is named after the run and holds the env it flew
    meta = json.loads((Path("runs") / "eval-run-last-accelerating_helix-quadrotor"
                       / "metrics.json").read_text())["meta"]
    assert (meta["plant"], meta["a_max"]) == ("quadrotor", 3.0)


def test_eval_refuses_options_that_contradict_the_run(tmp_path, capsys):
    run = _tiny_run(tmp_path)
    capsys.readouterr()
    assert main(["eval", str(run), "--plant", "quadrotor", "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert "trained with plant=point_mass; --plant quadrotor contradicts it" in err
    assert main(["eval", str(run), "--plant", "quadrotor_ideal", "--override",
                 "--out", str(tmp_path / "e"), "--settle-time", "2"]) == 0
    out = capsys.readouterr().out
    assert "override: plant point_mass -> quadrotor_ideal" in out
    meta = json.loads((tmp_path / "e" / "metrics.json").read_text())["meta"]
    assert meta["plant"] == "quadrotor_ideal" and meta["plant_kwargs"] == {}


def test_train_refuses_a_used_folder_unless_asked(tmp_path, capsys):
    run = _tiny_run(tmp_path)
    before = (run / "metrics.csv").read_text()
    capsys.readouterr()
    assert main(["train", "--steps", "60", "--out", str(run), "--no-progress"]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert (run / "metrics.csv").read_text() == before
    assert main(["train", "--plant", "point_mass", "--preset",
                 "tracking", "--steps", "60", "--out", str(run),
                 "--no-progress", "--overwrite", "--set", "eval_every=0"]) == 0


def test_resume_takes_no_other_options(tmp_path, capsys):
    run = _tiny_run(tmp_path)
    capsys.readouterr()
    assert main(["train", "--resume", str(run), "--steps", "3000", "--plant", "quadrotor"]) == 2
    err = capsys.readouterr().err
    assert "drop --plant, --steps" in err


def test_flag_and_set_of_one_field_conflict(tmp_path, capsys):
    for args, key in ((["--seed", "3", "--set", "seed=5"], "seed"),
                      (["--steps", "10", "--set", "total_steps=abc"], "total_steps")):
        assert main(["train", "--out", str(tmp_path / "x"), *args]) == 2
        assert f"both set {key}" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "x"), "--set", "total_steps=abc"]) == 2
    assert "total_steps must be an integer" in capsys.readouterr().err


def test_unknown_field_suggests_the_closest(capsys):
    assert main(["train", "--set", "agent.actor_hiden=[8]"]) == 2
    assert "did you mean 'agent.actor_hidden'" in capsys.readouterr().err


def test_config_file_and_config_list(tmp_path, capsys):
    run = _tiny_run(tmp_path)
    assert main(["train", "--config", str(run / "config.json"), "--out",
                 str(tmp_path / "again"), "--no-progress"]) == 0
    assert (json.loads((tmp_path / "again" / "config.json").read_text())["agent"]
            == json.loads((run / "config.json").read_text())["agent"])
    capsys.readouterr()
    assert main(["config", "--list"]) == 0
    out = capsys.readouterr().out
    line = next(r for r in out.splitlines() if r.startswith("agent.actor_lr "))
    assert "float" in line and "0.0003" in line and "learning rate" in line.lower()
    assert main(["config", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["key"] for r in rows} >= {"env.a_max", "total_steps", "agent.gamma"}


def test_bad_settle_times_are_refused(capsys):
    for bad in ("nan", "-1"):  # argparse's usage error
        with pytest.raises(SystemExit) as e:
            main(["eval", "reference", "--settle-time", bad])
        assert e.value.code == 2 and "settle-time" in capsys.readouterr().err
    assert main(["eval", "reference", "--settle-time", "1e9"]) == 2
    assert "settle_time must be in [0, 60)" in capsys.readouterr().err


def test_video_path_and_fps_are_checked_before_flying(tmp_path, capsys):
    assert main(["video", "reference", "--out", str(tmp_path / "name")]) == 2
    assert "must end in .mp4" in capsys.readouterr().err
    assert main(["demo", "--fps", "500", "--out", str(tmp_path / "d")]) == 2
    assert "fps must be in [1, 120]" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()  # refused before any training


def test_plot_on_a_torn_log_is_one_line(tmp_path, capsys):
    import numpy as np

    np.savez(tmp_path / "log.npz", t=np.zeros(5))
    data = (tmp_path / "log.npz").read_bytes()
    (tmp_path / "log.npz").write_bytes(data[: len(data) // 2])
    assert main(["plot", "--eval", f"x={tmp_path}", "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err.strip()
    assert "not a readable flight log" in err and "\n" not in err
