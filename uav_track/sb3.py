"""Hand a :class:`~uav_track.envs.TrackingVectorEnv` to Stable-Baselines3.

SB3 trains on its own ``VecEnv`` interface, not on gymnasium's ``VectorEnv``: ``reset()``
returns the observations only, ``step_wait()`` returns ``(obs, rewards, dones, infos)`` with one
info dict per env, and an env that ended carries ``"terminal_observation"`` (its episode's last
observation; the returned one is already the next episode's first) and
``"TimeLimit.truncated"`` (cut by the time limit, not terminated: SB3 bootstraps from it).
:class:`SB3VecEnv` converts one into the other, as SB3's own ``DummyVecEnv`` does for a list
of single envs, while the N envs still step as one batch::

    from stable_baselines3 import TD3
    from stable_baselines3.common.vec_env import VecMonitor

    from uav_track import TrackingVectorEnv
    from uav_track.sb3 import SB3VecEnv

    venv = TrackingVectorEnv(8, task="track", trajectory="random_helix", obs_mode="error",
                             reward="dense", time_limit=400, init_pos_std=0.5)
    model = TD3("MlpPolicy", VecMonitor(SB3VecEnv(venv)), seed=0).learn(30_000)

``VecMonitor`` is optional: it adds the episode returns and lengths SB3 logs
(``rollout/ep_rew_mean``), which SB3 adds by itself only around a single gymnasium env.
``model.set_random_seed(seed)`` (called by ``seed=``) seeds env i with ``seed + i`` at the next
reset, as it does for ``DummyVecEnv``: the rows then equal ``TrackingEnv`` runs seeded
``seed + i``.

The vector env must use same-step autoreset (its default): with next-step autoreset the last
observation of an episode and the first of the next arrive in different calls, which SB3's
interface cannot express. All envs share one batched env, so :meth:`SB3VecEnv.get_attr`
returns its attribute once per env, and ``set_attr`` / ``env_method`` act on every env at once
(a subset of envs is refused).

Small networks train fastest on one torch thread: call :func:`small_net_threads` once before
``learn()``. A batch-256 update of a 64-wide MLP is too small to split across threads, and on a
machine with few cores and other work the threads only wait for each other (OpenMP spins at
every layer's barrier while a descheduled thread holds it up). SB3's TD3 ``"MlpPolicy"`` is
not small by default: actor and both critics are [400, 300], about 0.8 GFLOP per update at
batch 256, so 5,000 steps cost minutes on a CPU core whatever the thread count;
``policy_kwargs={"net_arch": [64, 64]}`` makes it one::

    from uav_track.sb3 import small_net_threads

    small_net_threads()  # torch on one thread for this process
    model = TD3("MlpPolicy", env, policy_kwargs={"net_arch": [64, 64]}).learn(5_000)

:class:`WorstCaseFailure` wraps a :class:`~uav_track.envs.TrackingEnv` so that every failure
costs the same worst case wherever it happens (``scripts/sb3_on_env.py``'s probe of why TD3
leaves the box).

Stable-Baselines3 is an optional dependency: ``pip install 'uav-track[sb3]'``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from uav_track.targets.trajectories import WORKSPACE_HIGH, WORKSPACE_LOW

try:
    from stable_baselines3.common.vec_env import VecEnv
    from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn
except ImportError as e:  # pragma: no cover - exercised by tests/test_sb3.py with SB3 hidden
    raise ImportError("uav_track.sb3 needs Stable-Baselines3: "
                      "pip install 'uav-track[sb3]'") from e

__all__ = ["SB3VecEnv", "WorstCaseFailure", "small_net_threads"]

BOX_DIAGONAL = math.sqrt(3 * (WORKSPACE_HIGH - WORKSPACE_LOW) ** 2)
"""The box's diagonal (m; sqrt(300) for the 10 m box): about the largest distance from a
target at which a plant can leave the box."""


def small_net_threads(threads: int = 1) -> int:
    """Run torch's CPU ops on ``threads`` threads (default one) in this process, the fastest
    setting for small networks (see the module docstring); returns the previous count, so
    ``small_net_threads(previous)`` undoes it. The same as ``OMP_NUM_THREADS=1`` set before
    Python starts, but callable from a script or notebook that already imported torch."""
    import torch

    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    return previous


class SB3VecEnv(VecEnv):
    """A gymnasium ``VectorEnv`` with same-step autoreset (``TrackingVectorEnv``) as an SB3
    ``VecEnv``: ``SB3VecEnv(venv)``; ``venv`` stays reachable as ``.venv``."""

    def __init__(self, venv: VectorEnv) -> None:
        mode = venv.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if AutoresetMode(mode) != AutoresetMode.SAME_STEP:
            raise ValueError("SB3VecEnv needs a vector env with autoreset_mode='SameStep' "
                             f"(SB3 reads the final observation in the step that ends an "
                             f"episode), got {AutoresetMode(mode).value!r}")
        self.venv = venv
        self.actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space,
                         venv.single_action_space)

    # ------------------------------------------------------------------ reset / step
    def reset(self) -> np.ndarray:
        seed = _one_or_all(self._seeds, "seeds")
        options = _one_or_all(self._options, "options")
        obs, info = self.venv.reset(seed=seed, options=options)
        self.reset_infos = [_row(info, i) for i in range(self.num_envs)]
        self._reset_seeds()  # seeds and options hold for one reset, as in DummyVecEnv
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self.actions is None:
            raise RuntimeError("step_wait() called without a pending step_async(actions)")
        obs, rewards, terminated, truncated, info = self.venv.step(self.actions)
        self.actions = None
        dones = np.asarray(terminated) | np.asarray(truncated)
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            if dones[i]:  # the finished episode's last step; the reset's info goes aside
                row = _row(info["final_info"], i)
                row["terminal_observation"] = info["final_obs"][i]
                self.reset_infos[i] = _row(info, i)
            else:
                row = _row(info, i)
            row["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            infos.append(row)
        return obs, np.asarray(rewards, dtype=np.float32).copy(), dones, infos

    def close(self) -> None:
        self.venv.close()

    # ------------------------------------------------------------------ attributes
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The batched env's attribute, once per env asked for."""
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._all_envs(indices, "set_attr")
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        """Calls the batched env's method once; its result is returned for every env."""
        self._all_envs(indices, "env_method")
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result] * self.num_envs

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))  # a vector env has no per-env wrappers

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs  # TrackingVectorEnv does not render

    def _all_envs(self, indices: VecEnvIndices, what: str) -> None:
        if sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError(f"{what}: the envs share one batched env; it acts on all of them "
                             f"(indices=None), got indices={indices!r}")


class WorstCaseFailure(gym.Wrapper):
    """A TrackingEnv whose failure term is the worst case on every failure step:
    -BOX_DIAGONAL / (1 - ``gamma``), the box's diagonal as the distance forever at discount
    ``gamma`` (about -1732 at SB3's 0.99), so leaving costs as much wherever it happens.

    The env's own term (``info["reward_terms"]["failure"]``, which needs the env's failure
    term on) is replaced, and the reward is the sum of the terms again, in the env's order,
    so it is bit for bit the env's reward with that one term changed."""

    def __init__(self, env: gym.Env, gamma: float = 0.99) -> None:
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {gamma!r}")
        super().__init__(env)
        self.worst = -BOX_DIAGONAL / (1.0 - gamma)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, _, terminated, truncated, info = self.env.step(action)
        terms = info.get("reward_terms", {})
        if "failure" not in terms:
            raise ValueError("WorstCaseFailure replaces the env's failure term: make the env "
                             "with it on (failure_penalty_gamma not None)")
        terms = info["reward_terms"] = {
            **terms, "failure": self.worst if info["failure"] is not None else 0.0}
        reward = 0.0
        for value in terms.values():
            reward += value
        return obs, reward, terminated, truncated, info


def _one_or_all(values: list[Any], what: str) -> Any:
    """What a batched reset takes from SB3's per-env seeds or options: None if no env has one;
    every env's seed as a list; the one options dict all envs share. A mix is refused."""
    if what == "seeds":
        if all(v is None for v in values):
            return None
        if any(v is None for v in values):
            raise ValueError(f"a batched reset seeds every env or none, got seeds {values}")
        return [int(v) for v in values]
    if all(not v for v in values):
        return None
    if any(v != values[0] for v in values):
        raise ValueError(f"a batched reset takes one options dict for all envs, got {values}")
    return values[0]


def _row(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Env ``i``'s entries of a batched gymnasium info dict (keys whose ``_key`` mask is off
    for ``i`` are left out; nested dicts such as ``reward_terms`` likewise)."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        mask = info.get(f"_{key}")
        if mask is not None and not mask[i]:
            continue
        out[key] = _row(value, i) if isinstance(value, dict) else value[i]
    return out
