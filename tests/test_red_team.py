"""Issue 17's red-team probes that must now be one clear error or correct behaviour:
custom trajectories, the quadrotor's fault causes, an unusable MUJOCO_GL, sizes beyond the
machine, and a full disk during a checkpoint write."""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY_AGENT

import uav_track.training.files as files
from uav_track.agents.config import (
    AgentConfig,
    check_sizes,
    default_agent_config,
    estimated_bytes,
)
from uav_track.cli import main
from uav_track.envs import TrackingEnv, TrackingVectorEnv
from uav_track.plants.quadrotor import TILT_MARGIN
from uav_track.targets.trajectories import AcceleratingHelix, FixedPoint, Helix, SmoothPath
from uav_track.training import default_config, load_checkpoint


# --------------------------------------------------------------- 1. custom trajectories
class Custom:
    """A target that turns bad (``mode``) from time ``when`` on (s)."""

    def __init__(self, mode: str = "ok", when: float = 0.0, duration: object = 10.0,
                 field: str = "pos") -> None:
        self.mode, self.when, self.duration, self.field = mode, when, duration, field

    def _value(self, name: str, t: float, good: np.ndarray):
        if name != self.field or t < self.when or self.mode == "ok":
            return good
        if self.mode == "raise":
            return 1 / 0
        return {"nan": np.array([np.nan, 0.0, 0.0]), "inf": np.array([0.0, np.inf, 0.0]),
                "shape": np.zeros(2), "column": np.zeros((3, 1)), "scalar": 5.0,
                "none": None}[self.mode]

    def pos(self, t):
        return self._value("pos", t, np.array([5.0, 5.0, 5.0]))

    def vel(self, t):
        return self._value("vel", t, np.zeros(3))

    def acc(self, t):
        return self._value("acc", t, np.zeros(3))

    def __repr__(self) -> str:
        return f"Custom({self.mode!r}, field={self.field!r}, when={self.when})"


BAD_VALUES = [("nan", "not finite"), ("inf", "not finite"), ("shape", r"shape \(2,\)"),
              ("column", r"shape \(3, 1\)"), ("scalar", "returned float"),
              ("none", "returned NoneType"), ("raise", "ZeroDivisionError")]


def one_line(e: BaseException) -> str:
    text = str(e)
    assert "\n" not in text, text
    return text


def fly(env, n: int = 40) -> None:
    vector = isinstance(env, TrackingVectorEnv)
    for _ in range(n):
        obs, *_ = env.step(np.zeros((env.num_envs, 3)) if vector else np.zeros(3))
        assert np.isfinite(obs).all()


def make(kind: str, traj):
    if kind == "env":
        env = TrackingEnv(plant="point_mass")
        return env, lambda: env.reset(seed=0, options={"trajectory": traj})
    env = TrackingVectorEnv(num_envs=2, plant="point_mass", trajectory=traj)
    return env, lambda: env.reset(seed=0)


@pytest.mark.parametrize("kind", ["env", "vector"])
@pytest.mark.parametrize("field", ["pos", "vel", "acc"])
@pytest.mark.parametrize(("mode", "match"), BAD_VALUES)
def test_a_bad_trajectory_is_refused_at_reset(kind, field, mode, match):
    env, reset = make(kind, Custom(mode, 0.0, field=field))
    with pytest.raises(ValueError, match=match) as e:
        reset()
    assert f"Custom('{mode}', field='{field}'" in one_line(e.value)
    assert f"{field}(" in str(e.value)


@pytest.mark.parametrize("kind", ["env", "vector"])
@pytest.mark.parametrize("field", ["pos", "vel", "acc"])
@pytest.mark.parametrize(("mode", "match"), BAD_VALUES)
def test_a_trajectory_turning_bad_is_refused_at_that_step(kind, field, mode, match):
    env, reset = make(kind, Custom(mode, 0.5, field=field))  # bad from the 10th step on
    reset()
    fly(env, 9)
    with pytest.raises(ValueError, match=match) as e:
        fly(env, 1)
    assert "t=0.5" in one_line(e.value) and "Custom(" in str(e.value)


@pytest.mark.parametrize("kind", ["env", "vector"])
@pytest.mark.parametrize("duration", [math.nan, math.inf, -1.0, 0.0, "abc", None, 1e300])
def test_a_trajectory_duration_must_be_finite_and_positive(kind, duration):
    env, reset = make(kind, Custom(duration=duration))
    with pytest.raises(ValueError, match="duration") as e:
        reset()
    assert "Custom(" in one_line(e.value)


def test_a_list_valued_trajectory_is_fine():
    class Listy(Custom):
        def pos(self, t):
            return [5.0, 5.0, 5.0]

    env = TrackingEnv(plant="point_mass")
    env.reset(seed=0, options={"trajectory": Listy()})
    fly(env, 5)


def test_many_helices_are_checked_on_the_stacked_path():
    # Four or more helices take the stacked path of TargetBatch; a helix that overflows to
    # inf in flight (finite parameters, huge values) is caught there as well.
    trajs = [Helix() for _ in range(3)] + [Helix(z_accel=1e308)]
    env = TrackingVectorEnv(num_envs=4, plant="point_mass", trajectory=trajs[0])
    env.reset(seed=0)
    core = env.core
    for i, t in enumerate(trajs):
        core.targets.set(i, t)
    with np.errstate(over="ignore"), pytest.raises(ValueError, match="env 3's trajectory He"
                                                                         ) as e:
        core.targets.state(np.zeros(4) + 10.0)
    one_line(e.value)


@pytest.mark.parametrize("build", [
    lambda: Helix(radius=math.nan), lambda: Helix(omega=math.inf),
    lambda: Helix(center=(math.nan, 5.0)), lambda: Helix(z_accel=-math.inf),
    lambda: Helix(phase=math.nan), lambda: Helix(center=(1.0, 2.0, 3.0)),
    lambda: Helix(omega=1e-320),  # a finite omega whose duration is inf
    lambda: Helix(radius=1e300, omega=1e10),  # finite, but the acceleration overflows
    lambda: AcceleratingHelix(climb=math.nan),
    lambda: FixedPoint([1.0, 2.0, math.nan]), lambda: FixedPoint([1.0, 2.0]),
    lambda: FixedPoint([1.0, 2.0, 3.0], duration=math.inf),
    lambda: FixedPoint([1.0, 2.0, 3.0], duration=0.0),
    lambda: SmoothPath(np.zeros(3), np.full((3, 2), np.nan), np.ones((3, 2)),
                       np.ones((3, 2)), 10.0),
    lambda: SmoothPath(np.zeros(3), np.ones((2, 2)), np.ones((2, 2)), np.ones((2, 2)), 10.0),
    lambda: SmoothPath(np.zeros(3), np.ones((3, 2)), np.ones((3, 2)), np.ones((3, 2)),
                       math.nan),
])
def test_trajectory_constructors_reject_non_finite_parameters(build):
    with pytest.raises(ValueError) as e:
        build()
    assert any(n in one_line(e.value) for n in ("Helix", "FixedPoint", "SmoothPath"))


# --------------------------------------------------------------- 2. quadrotor faults
def first_failure(env, action, max_steps: int = 600):
    rng = np.random.default_rng(1)
    a = action
    for k in range(max_steps):
        if action is None and k % 10 == 0:
            a = np.sign(rng.uniform(-1, 1, 3))
        _, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            return terminated, info
    raise AssertionError("no episode end")


def assert_sticky(env):
    with pytest.raises(RuntimeError, match="reset before stepping again"):
        env.step(np.zeros(3))
    env.reset(seed=2)
    env.step(np.zeros(3))  # a reset clears it


def test_a_tilt_far_beyond_the_controllers_limit_is_a_named_failure():
    # Motor lag on the ideal gains plus gusts: before, the body leaned to ~89 deg unflagged.
    env = TrackingEnv(plant="quadrotor_ideal", a_max=20.0,
                      plant_kwargs={"motor_tau": 0.1, "gust_std": 3.0, "drag_coeff": 0.1})
    env.reset(seed=1)
    terminated, info = first_failure(env, None)
    assert terminated and info["failure"] == "tilted"
    limit = env.plant.gains.tilt_max + TILT_MARGIN
    assert limit < info["tilt"] <= math.pi / 2
    assert_sticky(env)


def test_saturated_flight_on_the_credible_airframe_is_never_tilted():
    env = TrackingEnv(plant="quadrotor", a_max=20.0, plant_kwargs={"gust_std": 3.0})
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for k in range(300):
        if k % 10 == 0:
            a = np.sign(rng.uniform(-1, 1, 3))
        _, _, terminated, truncated, info = env.step(a)
        assert info.get("failure") != "tilted"
        assert info["tilt"] < env.plant.gains.tilt_max + math.radians(5)
        if terminated or truncated:
            env.reset()


def test_a_crash_ends_the_episode_and_the_next_step_raises():
    env = TrackingEnv(plant="quadrotor")
    env.reset(seed=0)
    terminated, info = first_failure(env, np.array([0.0, 0.0, -1.0]))
    assert terminated and info["failure"] == "crash"
    assert_sticky(env)


def test_instability_ends_the_episode_and_the_next_step_raises(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to ./MUJOCO_LOG.TXT
    env = TrackingEnv(plant="quadrotor")
    env.reset(seed=0)
    env.plant.data.qvel[0] = np.nan
    _, _, terminated, _, info = env.step(np.zeros(3))
    assert terminated and info["failure"] == "unstable"
    assert_sticky(env)


def test_a_flip_is_still_flipped():
    env = TrackingEnv(plant="quadrotor")
    env.reset(seed=0)
    env.plant.data.qvel[3] = 60.0  # rad/s of roll: past 90 deg within the step
    _, _, terminated, _, info = env.step(np.zeros(3))
    assert terminated and info["failure"] == "flipped"
    assert_sticky(env)


# --------------------------------------------------------------- 3. MUJOCO_GL
def run_cli(args: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess:
    # PyOpenGL's platform choice (set in this process by an earlier mujoco import) must not
    # leak into the child: it would pick EGL behind MUJOCO_GL=osmesa.
    base = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    return subprocess.run([sys.executable, "-m", "uav_track.cli", *args], cwd=cwd,
                          env={**base, **env}, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("args", [
    ["eval", "reference", "--plant", "quadrotor"],  # never renders
    ["video", "reference", "--plant", "point_mass", "--out", "v.mp4"],
])
def test_an_unknown_mujoco_gl_is_one_line_with_the_hint(tmp_path, args):
    out = run_cli(args, tmp_path, MUJOCO_GL="bogus")
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()  # the error alone: no progress bar before it
    assert len(lines) == 1, out.stderr
    assert "MUJOCO_GL='bogus'" in lines[0]
    assert "set MUJOCO_GL to one of egl, osmesa" in lines[0]
    assert not (tmp_path / "v.mp4").exists()


@pytest.mark.parametrize(("value", "said"), [
    ("bogus", "is not an OpenGL backend MuJoCo knows; set MUJOCO_GL to one of egl, osmesa"),
    ("disable", "turns MuJoCo's rendering off"),
])
def test_video_checks_the_gl_backend_before_any_output(tmp_path, capsys, monkeypatch,
                                                       value, said):
    # mujoco is imported in this process already (with a working backend), so only the
    # video's own check can notice the bad value: without it the video would render.
    monkeypatch.setenv("MUJOCO_GL", value)
    assert main(["video", "reference", "--out", str(tmp_path / "v.mp4")]) == 2
    out, err = capsys.readouterr()
    assert out == ""  # not even the "flying ..." line: nothing is flown
    assert err.count("\n") == 1 and err.startswith("uav-track video: error: MUJOCO_GL=")
    assert f"MUJOCO_GL={value!r}" in err and said in err
    assert list(tmp_path.iterdir()) == []


# A missing GL library is simulated, so these hold whichever libraries this machine has.
OSMESA_MISSING = AttributeError("'NoneType' object has no attribute 'OSMesaCreateContextExt'")


def test_a_missing_backend_library_is_one_line_with_the_install_hint(tmp_path, capsys,
                                                                     monkeypatch):
    import mujoco

    def no_context(*args):
        raise OSMESA_MISSING  # what PyOpenGL raises when libOSMesa is not there

    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setattr(mujoco, "GLContext", no_context)
    assert main(["video", "reference", "--out", str(tmp_path / "v.mp4")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1, err
    assert "MUJOCO_GL='osmesa'" in err and "apt-get install libosmesa6" in err
    assert list(tmp_path.iterdir()) == []
    # A command that never renders needs no GL library at all.
    assert main(["eval", "reference", "--out", str(tmp_path / "ev")]) == 0
    assert (tmp_path / "ev" / "metrics.json").exists()


def test_mujoco_failing_to_import_is_one_line_with_the_install_hint(monkeypatch):
    from uav_track.viz.gl import import_mujoco

    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` raises ImportError
    with pytest.raises(RuntimeError) as e:
        import_mujoco()
    assert "\n" not in str(e.value)
    assert "MUJOCO_GL='osmesa'" in str(e.value) and "apt-get install libosmesa6" in str(e.value)


# --------------------------------------------------------------- 4. sizes
@pytest.mark.parametrize(("field", "value", "shown"), [
    ("buffer_size", "10000000000000", "AgentConfig.buffer_size=10000000000000"),
    ("actor_hidden", "[100000000]", "AgentConfig.actor_hidden=(100000000,)"),
    ("critic_state_hidden", "[100000, 100000]", "AgentConfig.critic_state_hidden="),
    ("critic_joint_hidden", "1000000000", "AgentConfig.critic_joint_hidden=1000000000"),
    ("cnet_hidden", "[100000, 100000, 64]", "AgentConfig.cnet_hidden="),
    ("batch_size", "1000000000", "AgentConfig.batch_size=1000000000"),
])
def test_sizes_beyond_the_machine_are_refused_before_anything_allocates(
        tmp_path, capsys, field, value, shown):
    out = tmp_path / "run"
    code = main(["train", "--steps", "10", "--no-progress", "--out", str(out),
                 "--set", f"agent.{field}={value}"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert shown in err and "of RAM" in err and "needs about" in err
    assert not out.exists()


def test_qac_sizes_come_from_its_window():
    default_agent_config("qac", buffer_size=10**13)  # QAC allocates qac_window, not this
    with pytest.raises(ValueError, match="AgentConfig.qac_window=1000000000000"):
        default_agent_config("qac", qac_window=10**12)


def test_the_size_estimate_and_its_limit():
    c = default_agent_config("cddpg")
    parts = estimated_bytes(c)
    assert parts["replay buffer"] == 200_000 * (2 * 12 + 3 + 3) * 4
    check_sizes(c)  # the defaults fit any machine that runs the tests
    big = default_agent_config("ddpg", buffer_size=10**6)  # 120 MB of buffer
    check_sizes(big, memory=10**9)
    with pytest.raises(ValueError, match=r"AgentConfig.buffer_size=1000000 needs about 12\d MB"):
        check_sizes(big, memory=10**8)
    with pytest.raises(ValueError, match="this AgentConfig needs"):  # defaults, tiny machine
        check_sizes(AgentConfig(), memory=10**6)


ALL_ALGOS = ["--algos", "qac", "ddpg", "cqac", "cddpg"]


@pytest.mark.parametrize(("argv", "shown"), [
    (["train", "--num-envs", "10000000"], "TrainConfig.num_envs=10000000 is more than 10000"),
    (["train", "--set", "num_envs=20000"], "TrainConfig.num_envs=20000 is more than 10000"),
    (["train", "--steps", "1000000000000000"],
     "TrainConfig.total_steps=1000000000000000 is more than 1_000_000_000 env steps"),
    (["compare", "--seeds", "0-100000000"], "--seeds 0-100000000 gives 100000001 seeds"),
    (["compare", "--seeds", "0-3,5", "9-10009"], "--seeds 0-3,5 9-10009 gives 10006 seeds"),
    (["compare", "--seeds", "0-2999", *ALL_ALGOS],
     "the grid has 12000 runs (1 plants x 4 algos x 3000 seeds x 1 override combinations)"),
    (["compare", "--steps", "1000000000000000"], "--steps must be in [1, 1_000_000_000]"),
    (["reproduce", "--seeds-quadrotor", "100000000"], "--seeds-quadrotor 100000000 is more"),
    (["reproduce", "--budget", "10000000000"], "--budget must be in [1, 1_000_000_000]"),
])
def test_run_and_grid_sizes_have_a_ceiling_checked_before_anything_allocates(
        tmp_path, capsys, argv, shown):
    import tracemalloc

    out = tmp_path / "out"
    tracemalloc.start()
    try:
        code = main([*argv, "--out", str(out)])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert shown in err, err
    assert peak < 20 * 2**20  # MB: a list of 10^8 seeds alone would be ~4 GB
    assert not out.exists()


def test_parallel_quadrotors_are_checked_against_the_machines_memory(
        tmp_path, capsys, monkeypatch):
    import uav_track.training.config as train_config
    from uav_track.experiments.grid import MAX_STEPS

    assert MAX_STEPS == train_config.MAX_TOTAL_STEPS  # the grid's copy of the ceiling
    train_config.check_env_sizes(250, "quadrotor", memory=4 << 30)  # 2 GB: half of 4 GB
    train_config.check_env_sizes(10_000, "point_mass", memory=4 << 30)  # 40 MB
    with pytest.raises(ValueError, match=r"num_envs=257: 257 quadrotor_ideal envs need about "
                       r"2\.0 GB of memory, more than 50% of this machine's 4\.0 GB"):
        train_config.check_env_sizes(257, "quadrotor_ideal", memory=4 << 30)
    monkeypatch.setattr(train_config, "machine_memory", lambda: 4 << 30)
    out = tmp_path / "run"
    assert main(["train", "--plant", "quadrotor", "--num-envs", "400", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("400 quadrotor envs need about 3.1 GB of memory, more than 50% of "
                        "this machine's 4.0 GB of RAM; choose fewer envs"), err
    assert not out.exists()


# --------------------------------------------------------------- 5. a full disk
def tiny_train_args(out: Path, steps: int = 600) -> list[str]:
    args = ["train", "--plant", "point_mass", "--preset",
            "tracking", "--steps", str(steps), "--out", str(out),
            "--no-progress",
            "--set", "checkpoint_every=150", "--set", "eval_every=0",
            "--set", "env.max_episode_steps=40"]
    for k, v in TINY_AGENT.items():
        args += ["--set", f"agent.{k}={json.dumps(list(v) if isinstance(v, tuple) else v)}"]
    return args


def tiny_config(out: Path) -> dict:
    return default_config("cddpg", agent=TINY_AGENT, env={"max_episode_steps": 40},
                          total_steps=600, eval_every=0, checkpoint_every=150,
                          run_dir=str(out), progress=False).to_dict()


def assert_last_good_checkpoint(out: Path, step: int) -> None:
    ckpt = load_checkpoint(out)
    assert ckpt["loop"]["step"] == step
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["last.pt"]


def test_disk_full_during_a_checkpoint_is_one_line_and_keeps_the_last_one(
        tmp_path, capsys, monkeypatch):
    real_save = torch.save
    calls = []

    def save(obj, path, *args, **kwargs):
        calls.append(path)
        if len(calls) < 3:
            return real_save(obj, path, *args, **kwargs)
        Path(path).write_bytes(b"PK\x03\x04 half a checkpoint")  # torn, as on a full disk
        raise RuntimeError("[enforce fail at inline_container.cc:626] . unexpected pos 64 "
                           "vs 0\nframe #0: c10::ThrowEnforceNotMet(...)\n" + "frame\n" * 30)

    monkeypatch.setattr(files.torch, "save", save)
    out = tmp_path / "run"
    assert main(tiny_train_args(out)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "disk is full" in err and "previous checkpoint is kept" in err
    monkeypatch.setattr(files.torch, "save", real_save)
    assert_last_good_checkpoint(out, 300)


def test_enospc_on_the_rename_is_one_line_and_keeps_the_last_one(tmp_path, capsys,
                                                                 monkeypatch):
    import uav_track.atomic as atomic

    real_replace, calls = os.replace, []

    def replace(src, dst):
        if str(dst).endswith("last.pt"):
            calls.append(dst)
            if len(calls) >= 2:
                raise OSError(errno.ENOSPC, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    out = tmp_path / "run"
    assert main(tiny_train_args(out)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "disk is full" in err, err
    monkeypatch.setattr(atomic.os, "replace", real_replace)
    assert_last_good_checkpoint(out, 150)


@contextlib.contextmanager
def small_tmpfs(folder: Path, size: str):
    folder.mkdir(parents=True)
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs",
                               str(folder)], capture_output=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        done = None
    if done is None or done.returncode != 0:
        pytest.skip("mounting a tmpfs is not permitted here")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True, timeout=20)


def test_a_real_full_disk_keeps_the_last_checkpoint_and_no_temp_file(tmp_path, capsys):
    # checkpoints/ is a 256 kB tmpfs: the tiny run's checkpoints grow from ~104 kB by ~26 kB
    # every 150 steps and a write needs the old file and the new one at once, so the
    # checkpoint at step 450 (130 + 156 kB) finds the disk full.
    out = tmp_path / "run"
    with small_tmpfs(out / "checkpoints", "256k"):
        # A folder with only config.json is started by --resume (train refuses a non-empty
        # --out, and the mount point is in it).
        (out / "config.json").write_text(json.dumps(tiny_config(out)))
        assert main(["train", "--resume", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "disk is full" in err, err
        assert_last_good_checkpoint(out, 300)
