"""Malformed input to agents, configs, checkpoints and the CLI: a clear error, never a deep
traceback nor training on garbage. (Env actions and constructor values: test_env.py and the
hypothesis fuzz in test_env_fuzz.py.)"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from conftest import TINY_AGENT

from uav_track.agents import default_agent_config, make_agent
from uav_track.cli import main
from uav_track.envs import TrackingEnv
from uav_track.training import (
    TrainConfig,
    default_config,
    load_agent,
    load_checkpoint,
    resume,
    train,
)


@pytest.fixture(scope="module")
def agent():
    env = TrackingEnv(obs_mode="error")
    return make_agent("cddpg", env.observation_space, env.action_space,
                      default_agent_config("cddpg", **TINY_AGENT), seed=0)


# ------------------------------------------------------------------------------ agents
@pytest.mark.parametrize(("obs", "match"), [
    (np.full(12, np.nan), "non-finite"),
    (np.r_[np.zeros(11), np.inf], "non-finite"),
    (np.zeros(9), r"shape \(12,\)"),
    (np.zeros((2, 3, 12)), r"shape \(12,\)"),
    (["a"] * 12, "must be numeric"),
    (None, "non-finite|shape"),
])
def test_agent_act_rejects_bad_observations(agent, obs, match):
    with pytest.raises(ValueError, match=match):
        agent.act(obs)


def test_agent_observe_never_stores_garbage(agent):
    o, a = np.zeros(12, np.float32), np.zeros(3, np.float32)
    before = len(agent.buffer)
    for args, match in [
        ((o, a, float("nan"), o), "reward must be a finite number"),
        ((o, a, "1", o), "reward must be a finite number"),
        ((o, np.array([np.nan, 0, 0]), -1.0, o), "action contains non-finite"),
        ((o, np.zeros(4), -1.0, o), r"action must have shape \(3,\)"),
        ((o, a, -1.0, np.full(12, np.inf)), "next_obs contains non-finite"),
    ]:
        with pytest.raises(ValueError, match=match):
            agent.observe(*args, terminated=False, truncated=False)
    assert len(agent.buffer) == before


def test_agent_on_a_mismatched_env_is_refused():
    env = TrackingEnv(obs_mode="paper")
    with pytest.raises(ValueError, match="expects a 12-D observation but the observation "
                                         "space is 9-D"):
        make_agent("ddpg", env.observation_space, env.action_space,
                   default_agent_config("ddpg", obs_mode="error"))
    with pytest.raises(ValueError, match="unknown algo 'ppo'"):
        default_agent_config("ppo")


# ------------------------------------------------------------------------------ configs
@pytest.mark.parametrize(("kwargs", "match"), [
    ({"agent": {"gamma": "0.9"}}, "AgentConfig.gamma must be a finite number"),
    ({"agent": {"tau": None}}, "AgentConfig.tau must be a finite number"),
    ({"agent": {"actor_lr": float("inf")}}, "AgentConfig.actor_lr must be a finite number"),
    ({"agent": {"batch_size": 2.5}}, "AgentConfig.batch_size must be an integer"),
    ({"agent": {"batch_size": True}}, "AgentConfig.batch_size must be an integer"),
    ({"agent": {"actor_hidden": 64}}, "AgentConfig.actor_hidden must be a list of numbers"),
    ({"agent": {"actor_hidden": (64, 0)}}, "actor_hidden must be positive ints"),
    ({"agent": {"actor_through_comp": "no"}}, "actor_through_comp must be true/false"),
    ({"agent": {"noise": "pink"}}, "AgentConfig.noise='pink'"),
    ({"agent": {"lr": 1e-3}}, r"unknown AgentConfig fields: \['lr'\]"),
    ({"total_steps": "10"}, "TrainConfig.total_steps must be an integer"),
    ({"total_steps": -5}, "total_steps must be a positive int"),
    ({"seed": -1}, "TrainConfig.seed must be >= 0"),
    ({"seed": "a"}, "TrainConfig.seed must be an integer"),
    ({"progress": "yes"}, "TrainConfig.progress must be true/false"),
    ({"eval_trajectory": "circle"}, "eval_trajectory='circle'"),
    ({"env": {"plant": "blimp"}}, "EnvConfig.plant='blimp'"),
    ({"env": {"trajectory": "spiral"}}, "EnvConfig.trajectory='spiral'"),
    ({"env": {"dt": "0.05"}}, "EnvConfig.dt must be a finite number"),
    ({"env": {"max_episode_steps": "x"}}, "EnvConfig.max_episode_steps must be an integer"),
    ({"env": {"catch_distance": (4.0, 1.0)}}, "catch_distance must be"),
    ({"env": {"plant_kwargs": [1]}}, "EnvConfig.plant_kwargs must be a mapping"),
])
def test_bad_config_values_are_one_clear_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        default_config("cddpg", **kwargs)


def test_env_values_the_dataclass_cannot_judge_fail_before_any_file_is_written(tmp_path):
    cfg = default_config("ddpg", env={"dt": -1.0}, run_dir=str(tmp_path / "run"))
    with pytest.raises(ValueError, match="dt must be a positive"):
        train(cfg)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("text", "match"), [
    ("{", "not a valid run config"),
    ("[]", "TrainConfig must be a mapping"),
    ("{}", "TrainConfig needs an 'agent' section"),
    ('{"agent": {}, "env": {}, "steps": 3}', r"unknown TrainConfig fields: \['steps'\]"),
    ('{"agent": {"gamma": "x"}, "env": {}}', "AgentConfig.gamma must be a finite number"),
])
def test_corrupt_run_config_is_a_clear_error(tmp_path, text, match):
    (tmp_path / "config.json").write_text(text)
    with pytest.raises(ValueError, match=match):
        resume(tmp_path)


# ------------------------------------------------------------------------------ checkpoints
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("ckpt")
    runs = {}
    for algo, obs in (("ddpg", "error"), ("cddpg", "error"), ("ddpg", "paper")):
        d = root / f"{algo}-{obs}"
        train(default_config(algo, agent=TINY_AGENT, env={"obs_mode": obs}, total_steps=80,
                             eval_every=0, run_dir=str(d), progress=False))
        runs[algo, obs] = d
    return runs


def test_missing_truncated_and_foreign_checkpoints(trained, tmp_path):
    with pytest.raises(FileNotFoundError, match="no checkpoint at"):
        load_agent(tmp_path / "none.pt")
    data = (trained["ddpg", "error"] / "checkpoints/last.pt").read_bytes()
    for name, blob in (("torn.pt", data[:1000]), ("empty.pt", b""),
                       ("random.pt", np.random.default_rng(0).bytes(4096))):
        (tmp_path / name).write_bytes(blob)
        with pytest.raises(ValueError, match="truncated or corrupt"):
            load_agent(tmp_path / name)
    torch.save([1, 2, 3], tmp_path / "list.pt")
    with pytest.raises(ValueError, match="not a uav-track checkpoint of format 2"):
        load_agent(tmp_path / "list.pt")


def test_checkpoint_of_another_agent_or_observation_size(trained, tmp_path):
    import shutil

    ddpg_ckpt = trained["ddpg", "error"] / "checkpoints/last.pt"
    # Another algorithm's checkpoint dropped into a run folder.
    victim = tmp_path / "cddpg"
    shutil.copytree(trained["cddpg", "error"], victim)
    shutil.copy(ddpg_ckpt, victim / "checkpoints/last.pt")
    cfg = json.loads((victim / "config.json").read_text())
    cfg["total_steps"] = 200
    (victim / "config.json").write_text(json.dumps(cfg))
    # The run's config.json and the dropped-in checkpoint disagree: refused, naming the fields.
    with pytest.raises(ValueError, match=r"differs from the run's checkpoint in agent\.algo"):
        resume(victim)
    # And an agent of another algorithm refuses the state outright.
    cddpg = load_agent(trained["cddpg", "error"] / "checkpoints/last.pt")
    with pytest.raises(ValueError, match="checkpoint is for algo 'ddpg', agent is 'cddpg'"):
        cddpg.load_state_dict(load_checkpoint(ddpg_ckpt)["agent"])
    # Same algorithm, other observation layout.
    paper = load_agent(trained["ddpg", "paper"] / "checkpoints/last.pt")
    state = load_checkpoint(ddpg_ckpt)["agent"]
    with pytest.raises(ValueError, match=r"\(obs_dim, act_dim, obs_mode\) = \(12, 3, 'error'\)"):
        paper.load_state_dict(state)


# ------------------------------------------------------------------------------ output folder
def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    cfg = default_config("qac", agent=TINY_AGENT, total_steps=10, eval_every=0,
                         run_dir=str(blocker / "run"), progress=False)
    with pytest.raises(OSError, match="cannot write the run folder"):
        train(cfg)


# ------------------------------------------------------------------------------ CLI
def one_line_error(capsys, argv, match) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and "\n" not in err, err
    assert match in err, err


@pytest.mark.parametrize(("argv", "match"), [
    (["train", "--steps", "0"], "--steps must be >= 1"),
    (["train", "--set", "agent.gamma=high"], "AgentConfig.gamma must be a finite number"),
    (["train", "--set", "agent.nope=1"], "unknown AgentConfig fields"),
    (["train", "--set", "gamma"], "--set takes FIELD=VALUE"),
    (["train", "--set", "wrong.scope=1"], "prefix must be agent. or env."),
    (["train", "--set", "seed=-3"], "TrainConfig.seed must be >= 0"),
    (["train", "--seed", "-3"], "TrainConfig.seed must be >= 0"),
    (["eval", "no/such.pt"], "neither 'reference' nor an existing checkpoint"),
    (["video", "reference", "--fps", "500"], "fps must be in [1, 120]"),
])
def test_cli_bad_arguments_are_one_line(capsys, tmp_path, argv, match):
    one_line_error(capsys, [*argv, *(["--out", str(tmp_path / "o")] if argv[0] != "eval" else [])],
                   match)


def test_cli_corrupt_checkpoint_and_unwritable_folder(capsys, tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00" * 64)
    one_line_error(capsys, ["eval", str(bad)], "truncated or corrupt")
    blocker = tmp_path / "f"
    blocker.write_text("")
    one_line_error(capsys, ["train", "--algo", "qac", "--steps", "10", "--out",
                            str(blocker / "x")], "cannot write the run folder")
    one_line_error(capsys, ["train", "--resume", str(tmp_path)], "is not a run folder")


@pytest.mark.parametrize("argv", [["train", "--algo", "ppo"], ["eval", "reference",
                                                                "--trajectory", "circle"],
                                  ["train", "--plant", "blimp"], ["train", "--seed", "x"]])
def test_cli_unknown_names_are_usage_errors(capsys, argv):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice" in err or "invalid int value" in err


def test_train_config_round_trips_through_json():
    cfg = default_config("cqac", agent=TINY_AGENT)
    assert TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
