"""N point-mass tracking envs stepped in one numpy call.

:class:`PointMassVectorEnv` is a Gymnasium ``VectorEnv`` with the semantics of N
:class:`~uav_track.env.TrackingEnv` (plant "point_mass"): the same observation layouts,
rewards, tasks, termination and truncation, with helix-family targets (the paper helix, the
accelerating helix, random helices, fixed points) held as arrays of parameters. Episodes
reset automatically in the same step (``AutoresetMode.SAME_STEP``): where an env ended, the
returned observation is the new episode's first one and ``info["final_obs"]`` holds the
last observation of the finished episode (for the replay buffer). ``time_limit`` plays the
role of gymnasium's ``TimeLimit`` wrapper, and :meth:`~PointMassVectorEnv.state_dict` /
:meth:`~PointMassVectorEnv.load_state_dict` save and restore the running episodes for resuming
training.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from uav_track.env import DEFAULT_TRAJECTORY, REWARDS, TASKS, TrackingEnv
from uav_track.observations import ACC_SCALE, POS_SCALE, VEL_SCALE, check_obs_mode
from uav_track.plants.point_mass import DEFAULT_NOISE_STD
from uav_track.trajectories import (
    PAPER_CLIMB,
    PAPER_OMEGA,
    TRAINING_DURATION,
    WORKSPACE_HIGH,
    WORKSPACE_LOW,
    WORKSPACE_MARGIN,
    AcceleratingHelix,
    Helix,
)

VECTOR_TRAJECTORIES = ("helix", "accelerating_helix", "random_helix", "fixed")


class PointMassVectorEnv(VectorEnv):
    """``num_envs`` point-mass tracking envs in lock-step; see :class:`TrackingEnv` for the
    MDP. Arguments are TrackingEnv's (point mass only) plus ``num_envs``; ``noise_std`` is the
    plant's process noise (m/s^2); ``time_limit`` (steps, or None) also truncates every episode,
    "track" included, like ``TimeLimit(env, max_episode_steps=time_limit)``."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int,
        task: str = "catch",
        trajectory: str | None = None,
        obs_mode: str = "paper",
        reward: str = "paper",
        dt: float = 0.05,
        a_max: float = 2.0,
        success_radius: float = 0.3,
        max_episode_steps: int = 1000,
        catch_distance: tuple[float, float] = (1.0, 4.0),
        init_pos_std: float = 0.0,
        noise_std: float = DEFAULT_NOISE_STD,
        time_limit: int | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if time_limit is not None and (
            isinstance(time_limit, bool)
            or not isinstance(time_limit, (int, np.integer))
            or time_limit < 1
        ):
            raise ValueError(f"time_limit must be a positive integer or None, got {time_limit!r}")
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
        if reward not in REWARDS:
            raise ValueError(
                f"unknown reward preset {reward!r}; choose one of {', '.join(REWARDS)}"
            )
        check_obs_mode(obs_mode)
        trajectory = trajectory or DEFAULT_TRAJECTORY[task]
        if trajectory not in VECTOR_TRAJECTORIES:
            raise ValueError(
                f"trajectory {trajectory!r} is not vectorised; choose one of "
                f"{', '.join(VECTOR_TRAJECTORIES)} (or use TrackingEnv)"
            )
        # One single env validates every other argument and provides the spaces.
        single = TrackingEnv(
            task=task,
            trajectory=trajectory,
            obs_mode=obs_mode,
            reward=reward,
            dt=dt,
            a_max=a_max,
            success_radius=success_radius,
            max_episode_steps=max_episode_steps,
            catch_distance=catch_distance,
            init_pos_std=init_pos_std,
            plant_kwargs={"noise_std": noise_std},
        )
        self.num_envs = num_envs
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._obs_low, self._obs_high = single._obs_low, single._obs_high
        self.task, self.trajectory, self.obs_mode, self.reward_preset = (
            task,
            trajectory,
            obs_mode,
            reward,
        )
        self.dt, self.a_max, self.success_radius = float(dt), float(a_max), float(success_radius)
        self.max_episode_steps = int(max_episode_steps)
        self.catch_distance = single.catch_distance
        self.init_pos_std = float(init_pos_std)
        self.noise_std = float(noise_std)
        self.time_limit = None if time_limit is None else int(time_limit)

        n = num_envs
        self.p = np.zeros((n, 3))
        self.v = np.zeros((n, 3))
        self.steps = np.zeros(n, dtype=np.int64)
        self.max_steps = np.zeros(n, dtype=np.int64)
        # helix parameters per env: centre (n, 2), radius, omega, climb, z0, phase, z_accel
        self._center = np.zeros((n, 2))
        self._radius = np.zeros(n)
        self._omega = np.ones(n)
        self._climb = np.zeros(n)
        self._z0 = np.zeros(n)
        self._phase = np.zeros(n)
        self._z_accel = np.zeros(n)
        self._duration = np.zeros(n)
        self._rng = np.random.default_rng()

    # ------------------------------------------------------------------ targets
    def _target(self, idx: np.ndarray | slice, t: np.ndarray):
        th = self._omega[idx] * t + self._phase[idx]
        c, s = np.cos(th), np.sin(th)
        r, w = self._radius[idx], self._omega[idx]
        za = self._z_accel[idx]
        cen = self._center[idx]
        pos = np.stack(
            (
                cen[:, 0] + r * c,
                cen[:, 1] + r * s,
                self._z0[idx] + self._climb[idx] * t + 0.5 * za * t * t,
            ),
            axis=-1,
        )
        vel = np.stack((-r * w * s, r * w * c, self._climb[idx] + za * t), axis=-1)
        acc = np.stack((-r * w * w * c, -r * w * w * s, za), axis=-1)
        return pos, vel, acc

    def _draw_targets(self, idx: np.ndarray) -> None:
        rng, k = self._rng, len(idx)
        name = self.trajectory
        if name in ("helix", "accelerating_helix"):
            h = Helix() if name == "helix" else AcceleratingHelix()
            self._center[idx] = h.center
            self._radius[idx], self._omega[idx], self._climb[idx] = h.radius, h.omega, h.climb
            self._z0[idx], self._phase[idx], self._z_accel[idx] = h.z0, h.phase, h.z_accel
            self._duration[idx] = h.duration
            return
        lo, hi = WORKSPACE_LOW + WORKSPACE_MARGIN, WORKSPACE_HIGH - WORKSPACE_MARGIN
        self._z_accel[idx] = 0.0
        self._duration[idx] = TRAINING_DURATION
        if name == "fixed":  # a helix of radius 0 and no climb is a fixed point
            self._center[idx] = rng.uniform(lo, hi, size=(k, 2))
            self._z0[idx] = rng.uniform(lo, hi, size=k)
            self._radius[idx], self._climb[idx], self._omega[idx], self._phase[idx] = 0, 0, 1, 0
            return
        # random_helix: the distribution of uav_track.trajectories.random_helix
        radius = rng.uniform(1.0, 3.5, size=k)
        self._radius[idx] = radius
        self._center[idx] = rng.uniform(lo + radius[:, None], hi - radius[:, None], size=(k, 2))
        self._z0[idx] = rng.uniform(lo, hi - PAPER_CLIMB * TRAINING_DURATION, size=k)
        self._omega[idx] = PAPER_OMEGA * rng.choice([-1.0, 1.0], size=k)
        self._climb[idx] = PAPER_CLIMB
        self._phase[idx] = rng.uniform(0, 2 * math.pi, size=k)

    def _reset_envs(self, idx: np.ndarray) -> None:
        self._draw_targets(idx)
        k = len(idx)
        self.steps[idx] = 0
        horizon = np.floor(self._duration[idx] / self.dt + 1e-9).astype(np.int64)
        if self.task == "track":
            self.max_steps[idx] = np.maximum(horizon, 1)
        else:
            self.max_steps[idx] = np.maximum(np.minimum(self.max_episode_steps, horizon), 1)
        if self.time_limit is not None:  # time_limit >= 1, so max_steps stays >= 1
            self.max_steps[idx] = np.minimum(self.max_steps[idx], self.time_limit)
        tp, _, _ = self._target(idx, np.zeros(k))
        if self.task == "catch":
            lo, hi = WORKSPACE_LOW + WORKSPACE_MARGIN, WORKSPACE_HIGH - WORKSPACE_MARGIN
            p0 = np.empty((k, 3))
            todo = np.arange(k)
            for _ in range(100):  # rejection sampling, vectorised over the envs still to place
                u = self._rng.standard_normal((len(todo), 3))
                u /= np.linalg.norm(u, axis=1, keepdims=True) + 1e-12
                d = self._rng.uniform(*self.catch_distance, size=len(todo))
                cand = tp[todo] + d[:, None] * u
                ok = np.all((cand >= lo) & (cand <= hi), axis=1)
                p0[todo] = cand
                todo = todo[~ok]
                if len(todo) == 0:
                    break
            p0[todo] = np.clip(p0[todo], lo, hi)
        else:
            p0 = tp + self.init_pos_std * self._rng.standard_normal((k, 3))
            p0 = np.clip(p0, WORKSPACE_LOW + 1e-3, WORKSPACE_HIGH - 1e-3)
        self.p[idx] = p0
        self.v[idx] = 0.0

    def _observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = self.steps * self.dt
        tp, tv, ta = self._target(slice(None), t)
        err, ev = tp - self.p, tv - self.v
        if self.obs_mode == "paper":
            raw = np.concatenate((self.p, self.v, tp), axis=1)
        else:
            raw = np.concatenate(
                (err / POS_SCALE, ev / VEL_SCALE, tv / VEL_SCALE, ta / ACC_SCALE), axis=1
            )
        obs = np.clip(raw, self._obs_low, self._obs_high).astype(np.float32)
        return obs, err, ev

    # ------------------------------------------------------------------ checkpointing
    # Everything step() reads or writes besides the constructor arguments; SAME_STEP autoreset
    # leaves no pending-reset flags to save.
    _STATE_ARRAYS = (
        "p", "v", "steps", "max_steps",
        "_center", "_radius", "_omega", "_climb", "_z0", "_phase", "_z_accel", "_duration",
    )

    def state_dict(self) -> dict[str, Any]:
        """The running episodes and RNG, as copies: a fresh env built with the same arguments
        continues bit-identically after :meth:`load_state_dict`."""
        state: dict[str, Any] = {"num_envs": self.num_envs}
        state.update({k: getattr(self, k).copy() for k in self._STATE_ARRAYS})
        state["rng"] = copy.deepcopy(self._rng.bit_generator.state)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (copied, so ``state`` is not aliased)."""
        if state.get("num_envs") != self.num_envs:
            raise ValueError(
                f"state is for {state.get('num_envs')} envs, this env has {self.num_envs}"
            )
        missing = [k for k in (*self._STATE_ARRAYS, "rng") if k not in state]
        if missing:
            raise ValueError(f"state is missing {', '.join(missing)}")
        arrays = {}
        for k in self._STATE_ARRAYS:  # check all before assigning anything
            cur, new = getattr(self, k), np.asarray(state[k])
            if new.shape != cur.shape:
                raise ValueError(f"state[{k!r}] has shape {new.shape}, expected {cur.shape}")
            arrays[k] = new.astype(cur.dtype, copy=True)
        rng_state = copy.deepcopy(state["rng"])
        # A bit generator of the saved kind (PCG64 from default_rng), so its state setter fits.
        rng = np.random.Generator(getattr(np.random, rng_state["bit_generator"])())
        rng.bit_generator.state = rng_state
        for k, a in arrays.items():
            setattr(self, k, a)
        self._rng = rng

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
            self._rng = np.random.default_rng(seed)
        self._reset_envs(np.arange(self.num_envs))
        obs, err, _ = self._observe()
        d = np.linalg.norm(err, axis=1)
        return obs, {"distance": d, "success": d < self.success_radius}

    def step(self, actions: np.ndarray):
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 3):
            raise ValueError(f"actions must have shape ({self.num_envs}, 3), got {a.shape}")
        if not np.isfinite(a).all():
            bad = np.argwhere(~np.isfinite(a)).tolist()
            raise ValueError(f"actions have non-finite values at [env, axis] {bad}")
        u = np.clip(a, -1.0, 1.0)
        acc = u * self.a_max
        if self.noise_std > 0:
            acc = acc + self._rng.normal(0.0, self.noise_std, size=acc.shape)
        dt = self.dt
        self.p += self.v * dt + (0.5 * dt * dt) * acc
        self.v += acc * dt
        self.steps += 1

        obs, err, ev = self._observe()
        d = np.linalg.norm(err, axis=1)
        success = d < self.success_radius
        out = np.any((self.p < WORKSPACE_LOW) | (self.p > WORKSPACE_HIGH), axis=1)
        if self.reward_preset == "paper":
            reward = np.where(success, 0.0, -d)
        else:
            reward = -d - 0.1 * np.linalg.norm(ev, axis=1) - 0.01 * np.sum(u * u, axis=1)
        terminated = out | (success if self.task == "catch" else False)
        truncated = ~terminated & (self.steps >= self.max_steps)
        infos: dict[str, Any] = {"distance": d, "success": success, "out_of_bounds": out}
        done = terminated | truncated
        if done.any():
            infos["final_obs"] = obs.copy()
            infos["_final_obs"] = done
            idx = np.flatnonzero(done)
            self._reset_envs(idx)
            obs, _, _ = self._observe()
        return obs, reward, terminated, truncated, infos
