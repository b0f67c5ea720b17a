"""Presets are the product: named, complete deltas on TrainConfig, the default of `train`."""

from __future__ import annotations

import json

import pytest

from uav_track.cli import build_parser, main
from uav_track.cli.train import build_config
from uav_track.names import ALGORITHMS, PRESETS
from uav_track.training import PRESET_TABLE, TrainConfig, default_config, default_preset


def cli_config(*argv: str) -> TrainConfig:
    return build_config(build_parser().parse_args(["train", *argv]))


def test_train_without_a_preset_gets_the_best_measured_one():
    cfg = cli_config("--algo", "cddpg", "--plant", "point_mass", "--seed", "7")
    assert default_preset("cddpg") == default_preset("ddpg") == "log_reward"
    assert cfg.to_dict() == default_config("cddpg", "log_reward", seed=7,
                                           run_dir=cfg.run_dir).to_dict()
    # What the learning report's winning recipe set by hand, now by name.
    assert (cfg.num_envs, cfg.total_steps) == (16, 200_000)
    assert (cfg.env.trajectory, cfg.env.reward) == ("train_family", "log")
    assert (cfg.agent.train_freq, cfg.agent.obs_norm, cfg.agent.action_smoothness) == (
        4, "error_log", 0.3)


def test_online_learners_keep_one_env():
    for algo in ("qac", "cqac"):
        cfg = cli_config("--algo", algo)
        assert cfg.num_envs == 1
        assert default_preset(algo) == "tracking"
        # Under a replay preset they take its env and agent fields on one env.
        cfg = default_config(algo, "log_reward")
        assert (cfg.num_envs, cfg.env.reward, cfg.agent.obs_norm) == (1, "log", "error_log")


def test_flags_and_set_apply_on_top_of_the_preset():
    cfg = cli_config("--algo", "ddpg", "--steps", "5000", "--set", "agent.action_smoothness=1")
    assert (cfg.total_steps, cfg.num_envs, cfg.agent.action_smoothness) == (5000, 16, 1.0)
    cfg = cli_config("--algo", "cddpg", "--preset", "paper")
    assert (cfg.env.task, cfg.env.obs_mode, cfg.num_envs) == ("catch", "state", 1)


def test_every_preset_is_named_documented_and_builds_for_every_algo():
    assert tuple(PRESET_TABLE) == PRESETS
    for name, preset in PRESET_TABLE.items():
        assert preset.doc and preset.measured, name
        for algo in ALGORITHMS:
            cfg = default_config(algo, name)
            for key, value in preset.env.items():
                assert getattr(cfg.env, key) == value, (name, algo, key)


def test_config_presets_lists_them(capsys):
    assert main(["config", "--presets"]) == 0
    out = capsys.readouterr().out
    for name in PRESETS:
        assert f"\n{name}" in f"\n{out}"
    assert "log_reward (the default for ddpg, cddpg)" in out
    assert "env.reward=\"log\"" in out and "num_envs=16" in out
    assert main(["config", "--presets", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == list(PRESETS)


def test_the_learning_report_reads_its_goal_recipes_from_the_package():
    from uav_track.experiments import learning as report

    assert list(report.GOAL_RECIPES) == ["log_reward", "log_smooth1"]
    assert report.HEADLINE == default_preset("cddpg") == default_preset("ddpg")
    for recipe in ("log_reward", "log_smooth1"):
        assert report.RECIPES[recipe] == {"preset": recipe}
        cfg = report.config_for(recipe, "quadrotor_mismatch", "cddpg", 3, 200_000)
        assert cfg.to_dict() == default_config(
            "cddpg", recipe, seed=3, total_steps=200_000, progress=False,
            env={"plant": "quadrotor_mismatch"}).to_dict()


@pytest.mark.parametrize(("recipe", "smooth"), [("log_reward", 0.3), ("log_smooth1", 1.0)])
def test_the_presets_are_the_recipes_the_report_measured(recipe, smooth):
    """The runs in docs/learning_runs were trained with these exact configs: the presets
    must build them unchanged, or the page's numbers would not be the preset's."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "docs" / "learning_runs" / recipe
    records = sorted(root.glob("*/cddpg/seed*.json"))
    if not records:
        pytest.skip("no stored records")
    for path in records[:2]:
        run = json.loads(path.read_text())
        stored = TrainConfig.from_dict(run["config"])
        cfg = default_config("cddpg", recipe, seed=run["seed"], total_steps=run["steps"],
                             progress=False, env={"plant": run["plant"]})
        assert cfg.to_dict() == stored.to_dict(), path
        assert cfg.agent.action_smoothness == smooth


def test_train_states_when_steps_round_up_to_the_envs(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--plant", "point_mass", "--preset",
                 "tracking", "--num-envs", "4", "--steps", "130",
                 "--out", str(out), "--no-progress", "--set", "eval_every=0",
                 "--set", "agent.learning_starts=50", "--set", "agent.batch_size=16"]) == 0
    text = capsys.readouterr().out
    assert "note: 130 steps over 4 envs run to 132" in text
    assert "the actor alone, the learned policy" in text
    from uav_track.training import load_checkpoint

    assert load_checkpoint(out)["loop"]["step"] == 132
    # Fewer steps than envs would silently become one step per env: refused.
    assert main(["train", "--plant", "point_mass", "--preset",
                 "tracking", "--num-envs", "16", "--steps", "10",
                 "--out", str(tmp_path / "x")]) == 2
    assert "total_steps=10 is fewer than num_envs=16" in capsys.readouterr().err
