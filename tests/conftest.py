import warnings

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


def strict_check_env(env: gym.Env) -> None:
    """Gymnasium's checker with every warning turned into a failure."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=env.render_mode is None)


@pytest.fixture
def strict_checker():
    return strict_check_env


# Digests and hashes pinned in tests hold for one build: torch's CPU kernels reduce in
# another order on another instruction set (AVX2 vs AVX-512), and numpy and mujoco versions
# move bits too. On any other build a pinned test checks that two runs agree instead.
GOLDEN_BUILD = "torch 2.13.0+cpu AVX2, numpy 2.4.6, mujoco 4.1.0"


def golden_build() -> str:
    """This machine's build, spelled as :data:`GOLDEN_BUILD`."""
    import mujoco
    import numpy
    import torch

    return (f"torch {torch.__version__} {torch.backends.cpu.get_cpu_capability()}, "
            f"numpy {numpy.__version__}, mujoco {mujoco.__version__}")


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
