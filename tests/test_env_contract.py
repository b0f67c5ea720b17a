"""One env contract: EnvConfig holds every env default, and the registered v1 ids make the env
a default run trains on."""

from __future__ import annotations

import ast
import shutil
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import uav_track
from uav_track.envs import EnvConfig, TrackingEnv
from uav_track.envs.core import TASK_ATTRIBUTES
from uav_track.training import TrainConfig, default_config

PKG = Path(uav_track.__file__).parent


def _attributes(env) -> dict:
    return {name: getattr(env, name) for name in TASK_ATTRIBUTES}


def _same_space(a: gym.spaces.Box, b: gym.spaces.Box) -> None:
    assert (a.shape, a.dtype) == (b.shape, b.dtype)
    np.testing.assert_array_equal(a.low, b.low)
    np.testing.assert_array_equal(a.high, b.high)


@pytest.mark.parametrize("plant", list(uav_track.ENV_IDS))
def test_each_v1_id_is_the_env_a_default_run_trains_on(plant):
    made = gym.make(uav_track.ENV_IDS[plant]).unwrapped
    config = TrainConfig(env=EnvConfig(plant=plant))
    assert default_config("ddpg", env={"plant": plant}).env == config.env
    trained = config.make_env()  # a vector of one, as the loop trains on
    for env in (trained, TrackingEnv(plant=plant)):
        assert _attributes(env) == _attributes(made)
    _same_space(made.observation_space, trained.single_observation_space)
    _same_space(made.action_space, trained.single_action_space)
    want = {"plant_name": plant, "task": "track", "trajectory_spec": "random_helix",
            "obs_mode": "error", "reward_preset": "dense", "a_max": 2.0, "dt": 0.05,
            "success_radius": 0.3, "max_episode_steps": 400, "time_limit": 400,
            "init_pos_std": 0.5, "failure_penalty_gamma": config.agent.gamma}
    assert {k: _attributes(made)[k] for k in want} == want
    assert made.observation_space.shape == (12,)

    # The same numbers, step for step, to the 400-step cut.
    obs, _ = made.reset(seed=3)
    vobs, _ = trained.reset(seed=3)
    np.testing.assert_array_equal(obs, vobs[0])
    from uav_track.control import ReferenceController

    pd = ReferenceController.for_env(made)  # flies inside the box to the cut
    for step in range(1, 401):  # noqa: B007 - read after the loop
        u = pd(obs)
        obs, r, term, trunc, info = made.step(u)
        vobs, vr, vterm, vtrunc, vinfo = trained.step(u[None])
        assert (r, term, trunc) == (vr[0], vterm[0], vtrunc[0])
        if term or trunc:
            break
        np.testing.assert_array_equal(obs, vobs[0])
        assert info["reward_terms"] == {k: v[0] for k, v in vinfo["reward_terms"].items()
                                        if not k.startswith("_")}
    assert (step, trunc, term) == (400, True, False), info["failure"]


@pytest.mark.parametrize("env_id,plant", list(uav_track.LEGACY_ENV_IDS.items()))
def test_the_v0_ids_stay_the_0_1_mdps(env_id, plant):
    env = gym.make(env_id).unwrapped
    assert _attributes(env) == {
        "plant_name": plant, "task": "catch", "trajectory_spec": "random_helix",
        "obs_mode": "state", "reward_preset": "zero_inside", "dt": 0.05, "a_max": 2.0,
        "success_radius": 0.3, "max_episode_steps": 1000, "catch_distance": (1.0, 4.0),
        "init_pos_std": 0.0, "plant_kwargs": {}, "time_limit": None,
        "failure_penalty_gamma": None}
    assert env.observation_space.shape == (9,)
    track = gym.make(env_id, task="track").unwrapped  # 0.1's track flew the whole helix
    track.reset(seed=0)
    assert (track.trajectory_spec, track.max_steps) == ("helix", 1200)


def test_the_papers_state_is_one_argument_away():
    env = gym.make("UavTrack/Quadrotor-v1", obs_mode="state")
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs[:3], env.unwrapped.plant.position, rtol=1e-6)
    assert obs.shape == (9,) == env.observation_space.shape


def _literal_bindings(name: str, value: float) -> list[str]:
    """Where the package writes the number ``value`` as the value of ``name``: a parameter's
    or a field's default, an assignment, a keyword argument, a dict entry (its whole
    expression, so ``args.a_max or 2.0`` counts). Another number is a choice, not a
    restated default (the v0 ids' 1000-step episodes)."""
    found = []
    for path in sorted(PKG.rglob("*.py")):
        tree = ast.parse(path.read_text())
        values = []
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                args = node.args
                positional = args.posonlyargs + args.args
                pairs = list(zip(positional[len(positional) - len(args.defaults):],
                                 args.defaults, strict=True))
                pairs += [(a, d) for a, d in zip(args.kwonlyargs, args.kw_defaults,
                                                 strict=True) if d is not None]
                values += [d for a, d in pairs if a.arg == name]
            elif isinstance(node, ast.AnnAssign) and node.value is not None:
                target = node.target
                if getattr(target, "id", getattr(target, "attr", None)) == name:
                    values.append(node.value)
            elif isinstance(node, ast.Assign):
                if any(getattr(t, "id", getattr(t, "attr", None)) == name for t in node.targets):
                    values.append(node.value)
            elif isinstance(node, ast.keyword) and node.arg == name:
                values.append(node.value)
            elif isinstance(node, ast.Dict):
                values += [v for k, v in zip(node.keys, node.values, strict=True)
                           if isinstance(k, ast.Constant) and k.value == name]
        for expr in values:
            for leaf in ast.walk(expr):
                if (isinstance(leaf, ast.Constant) and type(leaf.value) in (int, float)
                        and leaf.value == value):
                    found.append(f"{path.relative_to(PKG.parent)}:{leaf.lineno}")
    return found


@pytest.mark.parametrize("name", ["a_max", "success_radius", "max_episode_steps"])
def test_an_env_default_is_written_once(name):
    default = getattr(EnvConfig, name)
    assert _literal_bindings(name, default) == [f"uav_track/envs/config.py:{_field_line(name)}"]


def _field_line(name: str) -> int:
    tree = ast.parse((PKG / "envs" / "config.py").read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "EnvConfig")
    return next(n.lineno for n in cls.body
                if isinstance(n, ast.AnnAssign) and n.target.id == name)


def test_the_scan_sees_a_restated_default(tmp_path, monkeypatch):
    # The scan is not vacuous: the restatements this contract removed would be found.
    fake = tmp_path / "uav_track"
    (fake / "envs").mkdir(parents=True)
    shutil.copy(PKG / "envs" / "config.py", fake / "envs" / "config.py")
    (fake / "old.py").write_text(
        "def f(a_max: float = 2.0): pass\n"
        "env = {'a_max': args.a_max or 2.0}\n"
        "g(a_max=2.0)\n")
    monkeypatch.setattr(sys.modules[__name__], "PKG", fake)
    assert _literal_bindings("a_max", 2.0) == [f"uav_track/envs/config.py:{_field_line('a_max')}",
                                          "uav_track/old.py:1", "uav_track/old.py:2",
                                          "uav_track/old.py:3"]


def test_the_reference_controllers_and_evaluate_take_the_envs_defaults():
    from uav_track.control import PIDReferenceController, ReferenceController, make_reference
    from uav_track.evaluation import evaluate

    env = TrackingEnv()
    assert ReferenceController().a_max == env.a_max == EnvConfig().a_max
    pid = make_reference("pid")
    assert (pid.a_max, pid.dt) == (env.a_max, env.dt)
    assert isinstance(pid, PIDReferenceController)
    meta = evaluate(ReferenceController(), trajectory="accelerating_helix").meta
    assert {k: meta[k] for k in ("plant", "obs_mode", "dt", "a_max", "success_radius")} == {
        "plant": env.plant_name, "obs_mode": "error", "dt": env.dt, "a_max": env.a_max,
        "success_radius": env.success_radius}
