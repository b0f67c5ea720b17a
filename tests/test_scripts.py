"""The benchmark scripts run end to end at tiny sizes and write the JSON the docs are built from."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def load_script(name: str):
    """scripts/<name>.py as a module (the scripts are not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPTS / script), *args], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.slow  # trains or times a script in a subprocess
def test_bench_parallel_writes_one_row_per_case(tmp_path):
    out = tmp_path / "p.json"
    res = run("bench_parallel.py", "--steps", "64", "--warmup", "64", "--algos", "ddpg",
              "--envs", "1", "8", "--batches", "16", "--out", str(out))
    assert res.returncode == 0, res.stderr
    rows = json.loads(out.read_text())["results"]
    assert [(r["num_envs"], r["update_ratio"], r["train_freq"]) for r in rows] == [
        (1, "1", 1), (8, "1", 1), (8, "1/8", 8)]
    assert all(r["ms_per_env_step"] > 0 and r["env_steps_per_s"] > 0 for r in rows)


@pytest.mark.slow  # trains or times a script in a subprocess
def test_bench_update_times_every_path(tmp_path):
    out = tmp_path / "u.json"
    res = run("bench_update.py", "--reps", "2", "--repeats", "1", "--algos", "ddpg",
              "--out", str(out))
    assert res.returncode == 0, res.stderr
    rows = json.loads(out.read_text())["results"]
    assert {(r["critic"], r["path"]) for r in rows} == {
        (c, p) for c in ("64", "default")
        for p in ("autograd", "manual+Adam.step", "manual+fused", "manual+fused, 2 threads")}
    assert all(r["ms_per_update"] > 0 for r in rows)


@pytest.mark.slow  # trains or times a script in a subprocess
def test_time_to_accuracy_with_parallel_envs_and_the_actor_alone(tmp_path):
    out = tmp_path / "t.json"
    res = run("time_to_accuracy.py", "--seeds", "0", "--eval-every", "200", "--max-steps",
              "400", "--target", "100", "--set", "num_envs=4", "--set",
              "agent.learning_starts=100", "--set", "agent.batch_size=16", "--out", str(out))
    assert res.returncode == 0, res.stderr
    (row,) = json.loads(out.read_text())["runs"]
    assert row["reached"] and row["steps"] == 200 and row["curve"][0]["steps"] == 200
    # CDDPG: the hybrid action is flown beside the actor, and they differ while beta > 0.
    first = row["curve"][0]
    assert first["err"] == first["actor_err"] != first["hybrid_err"]
    assert row["hybrid_reached"] == {"steps": 200, "wall_s": row["hybrid_reached"]["wall_s"]}
    bad = run("time_to_accuracy.py", "--seeds", "0", "--set", "num_envs=4", "--algo", "qac")
    assert bad.returncode == 2 and "online" in bad.stderr


def test_agent_sweep_refuses_a_run_folder_of_another_budget(tmp_path):
    run_dir = tmp_path / "tracking" / "ddpg-error-s0"
    run_dir.mkdir(parents=True)
    (run_dir / "config.json").write_text(json.dumps({"total_steps": 999, "eval_every": 2500}))
    res = run("agent_sweep.py", "--steps", "500", "--seeds", "0", "--algos", "ddpg",
              "--obs-modes", "error", "--out", str(tmp_path))
    assert res.returncode != 0
    assert "total_steps=999" in res.stderr and "another --out" in res.stderr


@pytest.mark.slow  # trains or times a script in a subprocess
def test_agent_sweep_reports_the_actor_alone_beside_the_agent(tmp_path):
    doc = tmp_path / "sweep.md"
    res = run("agent_sweep.py", "--steps", "400", "--seeds", "0", "--algos", "cddpg",
              "--obs-modes", "error", "--eval-every", "200", "--workers", "1", "--out",
              str(tmp_path), "--doc", str(doc))
    assert res.returncode == 0, res.stderr
    (row,) = json.loads((tmp_path / "tracking" / "summary.json").read_text())
    # CDDPG's two flights differ (the hybrid carries the C-Net's share), and both are shown.
    assert row["final_err"] != row["actor_final_err"]
    line = next(x for x in doc.read_text().splitlines() if x.startswith("| cddpg"))
    assert f"{row['actor_final_err']:.3f}" in line and line.endswith(f"{row['final_err']:.3f} |")


@pytest.mark.slow  # trains or times a script in a subprocess
def test_learning_report_judges_the_actor_alone_beside_the_hybrid_and_the_references(tmp_path):
    out, doc = tmp_path / "runs", tmp_path / "docs" / "learning.md"
    res = run("learning_report.py", "--agents", "cddpg", "--seeds", "3", "--steps", "400",
              "--eval-every", "200", "--out", str(out), "--doc", str(doc))
    assert res.returncode == 0, res.stderr
    (path,) = out.glob("log_reward/point_mass/cddpg/seed3.json")
    record = json.loads(path.read_text())
    assert [c["steps"] for c in record["curve"]] == [208, 400]  # 16 envs per vector step
    assert set(record["flights"]) == {"actor", "hybrid"}
    families = {f["family"] for f in record["flights"]["actor"].values()}
    assert families == {"helix", "accelerating_helix", "training", "heldout", "steps"}
    text = doc.read_text()
    assert "| cddpg | 1 |" in text and "| cddpg *hybrid* | 1 |" in text
    assert "| PD + FF |" in text and "| PID + FF |" in text
    assert (doc.parent / "figures" / "learning_point_mass_log_reward.png").stat().st_size > 0
    # The page names the preset its tables and figure come from, as the package defines it.
    from uav_track.experiments.learning import config_for
    from uav_track.experiments.reports import preset_settings_text
    from uav_track.training import PRESET_TABLE

    assert (f"Preset `log_reward` (`uav_track.training.presets.PRESET_TABLE`): "
            f"{PRESET_TABLE['log_reward'].doc}.") in text  # the goals
    assert preset_settings_text("log_reward") in text  # the section of the figure
    # The run trained through the package's loop in a run folder of its own; the record
    # keeps the recipe's config (the folder's config.json has the loop's fields).
    folder = out / "runs" / "log_reward-point_mass-cddpg-3"
    loop_config = json.loads((folder / "config.json").read_text())
    assert (loop_config["eval_every"], loop_config["tensorboard"]) == (0, False)
    assert loop_config["run_dir"] == str(folder)
    assert (folder / "checkpoints" / "last.pt").exists()  # the final agent, to fly again
    recipe = config_for("log_reward", "point_mass", "cddpg", 3, 400).to_dict()
    assert record["config"] == json.loads(json.dumps(recipe))
    # Tuning seeds never reach the report.
    again = run("learning_report.py", "--agents", "cddpg", "--seeds", "0", "--steps", "200",
                "--eval-every", "200", "--out", str(out), "--doc", str(doc))
    assert again.returncode == 0, again.stderr
    assert "| cddpg | 1 |" in doc.read_text() and (out / "log_reward/point_mass/cddpg/seed0.json"
                                                  ).exists()


@pytest.mark.slow  # trains or times a script in a subprocess
def test_learning_report_selects_a_snapshot_on_validation_targets_only(tmp_path):
    out = tmp_path / "runs"
    res = run("learning_report.py", "--recipes", "smooth_int_sel", "--agents", "ddpg",
              "--seeds", "3", "--steps", "600", "--eval-every", "200", "--out", str(out))
    assert res.returncode == 0, res.stderr
    (path,) = out.glob("smooth_int_sel/point_mass/ddpg/seed3.json")
    record = json.loads(path.read_text())
    vals = {c["steps"]: c["validation"] for c in record["curve"]}
    assert record["selected_steps"] == min(vals, key=vals.get)
    assert set(record["flights"]) == {"actor", "actor_last"}
    assert record["config"]["env"]["obs_mode"] == "error_integral"
    # The earliest of equal scores is kept: before actor_starts every snapshot is the same.
    assert record["selected_steps"] == min(s for s in vals if vals[s] == min(vals.values()))
    # The last snapshot is flown too; where another policy was chosen, the flights differ.
    if vals[record["selected_steps"]] != vals[max(vals)]:
        assert (record["flights"]["actor"]["helix"]["mean"]
                != record["flights"]["actor_last"]["helix"]["mean"])


@pytest.mark.slow  # trains or times a script in a subprocess
def test_bench_loop_times_the_loop_without_updates(tmp_path):
    out = tmp_path / "loop.json"
    res = run("bench_loop.py", "--steps", "50", "--repeats", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert len(data["runs_us"]) == 2 and data["us_per_env_step"] > 0
    assert "us per env step" in res.stdout


@pytest.mark.slow  # trains or times a script in a subprocess
def test_actor_bias_probes_bias_and_gain_per_axis(tmp_path):
    out = tmp_path / "bias.json"
    res = run("actor_bias.py", "--steps", "200", "--out", str(out))
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert len(data["bias_abs"]) == len(data["gain_per_m"]) == 3
    assert all(b >= 0 for b in data["bias_abs"]) and data["helix"]["mean"] > 0


def test_learning_report_time_to_accuracy_skips_helix_flights_that_left_the_box():
    from uav_track.experiments import learning_report as lr

    # A flight that left the box after a few good seconds has a small error over those
    # seconds: it must not count as reaching the threshold.
    curve = [{"steps": 10, "wall_s": 1.0, "actor_helix": 0.01,
              "actor_helix_failure": "out_of_bounds"},
             {"steps": 20, "wall_s": 2.0, "actor_helix": 0.04, "actor_helix_failure": None}]
    assert lr.first_reach({"curve": curve}, 0.05)["steps"] == 20
    assert lr.first_reach({"curve": curve[:1]}, 0.05) is None
    # A family mean leaves out flights that left the box; a run with none completed has none.
    fl = {"a": {"family": "heldout", "mean": 0.1, "failure": None},
          "b": {"family": "heldout", "mean": 0.01, "failure": "out_of_bounds"}}
    runs = [{"flights": {"actor": fl}},
            {"flights": {"actor": {"b": fl["b"]}}}]
    st, failed = lr.family_stat(runs, "actor", "heldout", "mean")
    assert (st.n, st.mean, failed) == (1, 0.1, 2)


def _write_runs(folder: Path, plants: list[str], err: float = 0.2) -> None:
    from uav_track import experiments as ex

    for spec in ex.make_grid(folder, ["ddpg"], plants, [0, 1], 100, preset="paper"):
        flights = {p: {"helix": {"pos_err_mean": err + spec.seed, "completed": True}}
                   for p in (spec.plant, *spec.cross_plants)}
        train = {"episodes": 3, "episode_steps": 33.0, "train_wall_s": 1.0 + len(plants),
                 "ms_per_step": 1.0 + len(plants), "steps_to_first_success": 50.0,
                 "wall_to_first_success_s": 0.5 * len(plants), "steps_to_criterion": None,
                 "wall_to_criterion_s": None, "n_evals": 2} if spec.trained else None
        Path(spec.run_dir).mkdir(parents=True)
        (Path(spec.run_dir) / ex.RESULT_FILE).write_text(json.dumps(
            {"status": "ok", "spec": spec.to_dict(), "train": train, "eval": flights}))


def test_compare_backends_tells_clock_differences_from_seeded_ones(tmp_path):
    # The same runs, one folder with a second plant (other cross flights, other clock
    # readings): nothing seeded differs. Then one helix error moves by 1e-9 m, below the
    # tables' rounding: the run is named and the exit status says so; by 0.05 m: its table too.
    a, b = tmp_path / "local", tmp_path / "ray"
    _write_runs(a, ["point_mass"])
    _write_runs(b, ["point_mass", "quadrotor"])
    out = tmp_path / "c.json"
    res = run("compare_backends.py", str(a), str(b), "--json", str(out))
    assert res.returncode == 0, res.stdout + res.stderr
    r = json.loads(out.read_text())
    assert r["matched_runs"] == 4 and r["plants"] == ["point_mass"]  # 2 seeds + 2 references
    assert not r["runs_with_different_seeded_numbers"] and not r["tables_different"]
    assert "Time per training step (ms)" in r["wall_clock_tables"]
    path = b / "point_mass" / "ddpg" / "seed1" / "result.json"
    data = json.loads(path.read_text())
    data["eval"]["point_mass"]["helix"]["pos_err_mean"] += 1e-9
    path.write_text(json.dumps(data))
    res = run("compare_backends.py", str(a), str(b), "--json", str(out))
    r = json.loads(out.read_text())
    assert res.returncode == 1 and r["runs_with_different_seeded_numbers"] == [
        "point_mass/ddpg/1"]
    assert not r["tables_different"]
    data["eval"]["point_mass"]["helix"]["pos_err_mean"] += 0.05
    path.write_text(json.dumps(data))
    res = run("compare_backends.py", str(a), str(b), "--json", str(out))
    r = json.loads(out.read_text())
    assert res.returncode == 1 and "Helix composite position error (m)" in r["tables_different"]


@pytest.mark.parametrize("reward", ["dense", "log"])
def test_the_worst_case_wrapper_pays_what_the_replaced_term_did(monkeypatch, reward):
    # sb3_on_env's "worst" env once swapped the env core's failure_penalty process-wide; the
    # wrapper must give the same rewards, bit for bit, on steps that leave the box.
    pytest.importorskip("stable_baselines3")
    import math

    import numpy as np

    from uav_track.envs import TrackingEnv, core
    from uav_track.sb3 import WorstCaseFailure

    worst = -math.sqrt(300.0) / (1.0 - 0.99)
    kinds = {"reward": reward, "task": "track", "obs_mode": "error"}  # the helix starts 1 m up

    def flights(env) -> list[tuple[float, dict, object]]:
        out = []
        for seed, action in ((0, [0.0, 0.0, -1.0]), (1, [1.0, 0.3, 0.0])):
            env.reset(seed=seed)
            for _ in range(400):
                _, r, terminated, truncated, info = env.step(np.array(action))
                out.append((r, info["reward_terms"], info["failure"]))
                if terminated or truncated:
                    break
        return out

    wrapped = flights(WorstCaseFailure(TrackingEnv(**kinds)))
    own = flights(TrackingEnv(**kinds))
    with monkeypatch.context() as m:
        m.setattr(core, "failure_penalty",
                  lambda cost, failed, gamma: np.where(failed, worst, 0.0))
        patched = flights(TrackingEnv(**kinds))
    assert wrapped == patched  # every reward and term, exactly
    failed = [k for k, (_, _, f) in enumerate(wrapped) if f is not None]
    assert len(failed) == 2 and all(wrapped[k][0] <= worst for k in failed)
    # Only the failure steps change, and the wrapper changes no other env in the process.
    assert [x for k, x in enumerate(own) if k not in failed] == [
        x for k, x in enumerate(wrapped) if k not in failed]
    for k in failed:
        d_term = own[k][1]["failure"]
        assert worst / 2 < d_term < 0 and wrapped[k][1]["failure"] == worst
    env = WorstCaseFailure(TrackingEnv(**kinds, failure_penalty_gamma=None))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="failure term"):
        env.step(np.zeros(3))


def test_sb3_on_env_names_each_record_by_its_failure_discount():
    from uav_track.experiments import learning_sb3 as mod

    old = {"algo": "td3", "env": "v1", "seed": 0, "steps": 3000, "flights": []}
    assert mod.upgrade(old)["env"] == "v1" and mod.upgrade(old)["failure_gamma"] == 0.95
    assert mod.upgrade({**old, "env": "v0"})["failure_gamma"] is None
    assert mod.upgrade({**old, "env": "g95", "failure_gamma": 0.95})["env"] == "v1"
    g99 = mod.upgrade({**old, "failure_gamma": 0.99})
    assert g99["env"] == "g99" and mod.ENVS["g99"] == 0.99
    assert mod.cell_key(g99) != mod.cell_key(mod.upgrade(old))
