import json
import warnings
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import settings

# Before any test module imports mujoco: uav_track picks MUJOCO_GL (egl, else osmesa), which
# mujoco reads once at import; otherwise a test that imports mujoco first leaves it on glfw.
import uav_track  # noqa: F401, E402

# Property tests draw the same examples on every run: CI must not pass or fail by luck.
settings.register_profile("deterministic", derandomize=True, print_blob=True)
settings.load_profile("deterministic")


@pytest.fixture(scope="session", autouse=True)
def one_torch_thread():
    """Every test starts on one torch thread, as every training run sets (TrainConfig's
    torch_threads = 1, process-wide): otherwise the tests before the suite's first train()
    ran on one thread per core, their tiny nets many times slower whenever another process
    holds a core (the threads spin waiting for each other). A test that needs another count
    sets it and puts it back."""
    import torch

    torch.set_num_threads(1)
    yield


def strict_check_env(env: gym.Env) -> None:
    """Gymnasium's checker with every warning turned into a failure."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=env.render_mode is None)


@pytest.fixture
def strict_checker():
    return strict_check_env


# Digests pinned for seeded numbers hold for one build: torch's CPU kernels reduce in another
# order on another instruction set (AVX2 vs AVX-512), and numpy and mujoco versions move bits
# too. Every pinned digest lives in GOLDEN_FILE, keyed by the build it holds for, and is read
# through golden(); on a build the file holds none for, a pinned test checks that two runs
# agree instead (assert_golden). Tests that pin bits carry the `golden` marker.
GOLDEN_FILE = Path(__file__).resolve().parent / "data" / "golden.json"


def golden_build() -> str:
    """This machine's build, as the keys of GOLDEN_FILE spell it: torch's version and the CPU
    kernels it picks, numpy's and mujoco's versions."""
    import mujoco
    import numpy
    import torch

    return (f"torch {torch.__version__} {torch.backends.cpu.get_cpu_capability()}, "
            f"numpy {numpy.__version__}, mujoco {mujoco.__version__}")


def golden(section: str, build: str | None = None) -> dict | None:
    """The digests of ``section`` stored for ``build`` (default: this machine's), or None if
    GOLDEN_FILE holds none for that build."""
    builds = json.loads(GOLDEN_FILE.read_text())["builds"]
    return builds.get(build or golden_build(), {}).get(section)


def golden_builds() -> list[str]:
    """The builds GOLDEN_FILE holds digests for."""
    return list(json.loads(GOLDEN_FILE.read_text())["builds"])


def store_golden(section: str, digests: dict, build: str | None = None) -> None:
    """Store ``digests`` as ``section`` of ``build`` (default: this machine's), replacing
    that section only (scripts/seed_hashes.py --write)."""
    data = json.loads(GOLDEN_FILE.read_text())
    data["builds"].setdefault(build or golden_build(), {})[section] = digests
    GOLDEN_FILE.write_text(json.dumps(data, indent=2) + "\n")


def assert_golden(section: str, key: str, run: Callable[[], str]) -> None:
    """``run()``'s digest is the one stored under ``section``/``key`` for this build; on a
    build GOLDEN_FILE holds no ``section`` for, a second ``run()`` gives the first's digest
    (a seed gives one result), since the stored bits cannot be checked there."""
    stored = golden(section)
    got = run()
    if stored is None:
        assert run() == got, f"{section}/{key}: two runs of one seed differ"
        return
    assert got == stored[key], f"{section}/{key}: {got} != {stored[key]} stored for this build"


# Networks small enough that a few hundred training steps take a second.
TINY_AGENT = {"actor_hidden": (16, 16, 16), "critic_state_hidden": (16, 16),
              "critic_joint_hidden": 16, "cnet_hidden": (16, 16, 16), "batch_size": 16,
              "learning_starts": 50, "comp_decay_steps": 200, "noise_decay_steps": 200}


SMALL_AGENT = {"actor_hidden": (16, 16), "critic_state_hidden": (16,), "critic_joint_hidden": 16,
               "cnet_hidden": (16,), "batch_size": 32, "actor_starts": 3, "learning_starts": 1,
               "comp_decay_steps": 420}
"""Agents small enough for bit tests of many updates (beta fades to 0 at step 420)."""


def agent_with_data(algo: str, backend: str = "fast", *, seed: int, transitions: int,
                    data_seed: int, **overrides):
    """A SMALL_AGENT over ``transitions`` random transitions drawn with ``data_seed``."""
    import numpy as np

    from uav_track.agents import default_agent_config, make_agent
    from uav_track.envs import TrackingEnv

    env = TrackingEnv(obs_mode="error")
    cfg = default_agent_config(algo, update_backend=backend, **{**SMALL_AGENT, **overrides})
    agent = make_agent(algo, env.observation_space, env.action_space, cfg, seed=seed)
    rng = np.random.default_rng(data_seed)
    for _ in range(transitions):
        o, o2 = rng.uniform(-2, 2, (2, 12)).astype(np.float32)
        agent.buffer.add(o, rng.uniform(-1, 1, 3).astype(np.float32), -float(rng.uniform(0, 3)),
                         o2, bool(rng.random() < 0.05), False)
    return agent
