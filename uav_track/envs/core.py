"""The tracking task's state for N envs, stepped together: the one implementation behind
:class:`~uav_track.envs.TrackingEnv` (N = 1) and :class:`~uav_track.envs.TrackingVectorEnv`.

Every env has its own random generator; env i's draws (target, start, plant noise) come in
the order a one-env run makes them, so row i of N envs equals a one-env run seeded alike.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from uav_track.envs.config import DEFAULT_FAILURE_GAMMA, EnvConfig
from uav_track.envs.plant_batch import make_plant_batch
from uav_track.envs.sizes import check_env_sizes
from uav_track.names import check_name
from uav_track.targets.trajectories import Trajectory, check_trajectory_name, make_trajectory
from uav_track.task import (
    TargetBatch,
    catch_start,
    classify_failures,
    distance_cost,
    failure_penalty,
    observation_bounds,
    observe,
    reward_terms,
    row_dot,
    track_start,
)
from uav_track.task.envelope import auto_envelope, make_envelope
from uav_track.task.observation import INTEGRAL_LIMIT, check_action_history, observation_dim

# trajectory=None: the task's own target (the 0.1 default the v0 ids keep).
DEFAULT_TRAJECTORY = {"catch": "random_helix", "track": "helix"}
# time_limit's default: the same limit as max_episode_steps, for every task (EnvConfig's
# episodes); None leaves a "track" episode its whole target.
SAME_AS_MAX_STEPS = "max_episode_steps"
_D = EnvConfig  # its class attributes are the field defaults


def _positive_int_or_none(name: str, value: Any) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer or None (or "
                         f"{SAME_AS_MAX_STEPS!r}, the default), got {value!r}")
    return int(value)


def episode_horizon(duration: float, dt: float, trajectory: str, name: str = "dt") -> int:
    """Agent steps of ``dt`` s that fit in the ``duration`` s of target ``trajectory`` (a
    "track" episode's length: its last sample is at horizon x dt). A dt not smaller than the
    duration is refused: the episode would hold no whole step (``name`` names it)."""
    if not dt < duration:
        raise ValueError(f"{name}={dt:g} s is not smaller than the {duration:g} s of "
                         f"trajectory {trajectory}; choose {name} < {duration:g} s")
    return int(math.floor(duration / dt + 1e-9))


def _name(spec: str | Trajectory) -> str:
    if isinstance(spec, str):
        return spec
    from uav_track.targets.trajectories import describe

    return describe(spec)


# What the adaptors show of their core as plain attributes.
TASK_ATTRIBUTES = ("plant_name", "task", "trajectory_spec", "obs_mode", "reward_preset", "dt",
                   "a_max", "success_radius", "max_episode_steps", "catch_distance",
                   "init_pos_std", "plant_kwargs", "time_limit", "failure_penalty_gamma",
                   "envelope_name", "envelope")


class TrackingCore:
    """N tracking envs' arrays and the step that advances them all.

    Arguments are :class:`~uav_track.envs.TrackingEnv`'s (validated here, once) plus
    ``num_envs`` and ``batched`` (False keeps real Plant objects even for the point mass);
    their defaults are :class:`~uav_track.envs.config.EnvConfig`'s, so a core built with
    only a plant is the env a default run on that plant trains on.
    """

    def __init__(
        self,
        num_envs: int = 1,
        plant: str = _D.plant,
        task: str = _D.task,
        trajectory: str | Trajectory | None = _D.trajectory,
        obs_mode: str = _D.obs_mode,
        reward: str = _D.reward,
        dt: float = _D.dt,
        a_max: float = _D.a_max,
        success_radius: float = _D.success_radius,
        max_episode_steps: int = _D.max_episode_steps,
        catch_distance: tuple[float, float] = _D.catch_distance,
        init_pos_std: float = _D.init_pos_std,
        plant_kwargs: dict[str, Any] | None = None,
        time_limit: int | str | None = SAME_AS_MAX_STEPS,
        failure_penalty_gamma: float | None = DEFAULT_FAILURE_GAMMA,
        envelope: str = _D.envelope,
        action_history: int = _D.action_history,
        batched: bool = True,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        check_name("plant", plant)
        check_env_sizes(int(num_envs), plant)  # before anything is allocated
        check_name("task", task)
        obs_mode = check_name("obs_mode", obs_mode)
        action_history = check_action_history(action_history)
        reward = check_name("reward", reward, "reward preset")
        for name, value in (("dt", dt), ("a_max", a_max), ("success_radius", success_radius)):
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and 0 < value < 1e100):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps,
                                                                 (int, np.integer)):
            raise ValueError(f"max_episode_steps must be an integer, got {max_episode_steps!r}")
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        try:
            lo, hi = (float(x) for x in catch_distance)
        except (TypeError, ValueError):
            lo = hi = math.nan
        if not (0 <= lo <= hi and math.isfinite(hi)):
            raise ValueError(
                f"catch_distance must be (min, max) with 0 <= min <= max, got {catch_distance!r}"
            )
        if not (isinstance(init_pos_std, (int, float)) and math.isfinite(init_pos_std)
                and init_pos_std >= 0):
            raise ValueError(f"init_pos_std must be >= 0 m, got {init_pos_std!r}")
        if failure_penalty_gamma is not None and not (
                isinstance(failure_penalty_gamma, (int, float))
                and 0 <= failure_penalty_gamma < 1):
            raise ValueError(f"failure_penalty_gamma must be in [0, 1) or None, got "
                             f"{failure_penalty_gamma!r}")
        if plant_kwargs is not None and not isinstance(plant_kwargs, dict):
            raise ValueError(f"plant_kwargs must be a mapping of plant arguments, got "
                             f"{type(plant_kwargs).__name__}")
        if trajectory is None:
            trajectory = DEFAULT_TRAJECTORY[task]
        if isinstance(trajectory, str):
            check_trajectory_name(trajectory)
        elif not isinstance(trajectory, Trajectory):
            raise ValueError("trajectory must be a name or a Trajectory (pos/vel/acc/duration), "
                             f"got {trajectory!r}")

        self.num_envs = n = int(num_envs)
        self.plant_name, self.task, self.trajectory_spec = plant, task, trajectory
        self.obs_mode, self.reward_preset = obs_mode, reward
        self.dt, self.a_max = float(dt), float(a_max)
        self.envelope_name = auto_envelope(plant) if envelope == "auto" else envelope
        self.envelope = make_envelope(self.envelope_name, self.a_max)
        self.success_radius = float(success_radius)
        self.max_episode_steps = int(max_episode_steps)
        self.catch_distance = (lo, hi)
        self.init_pos_std = float(init_pos_std)
        self.plant_kwargs = dict(plant_kwargs or {})
        if isinstance(time_limit, str) and time_limit == SAME_AS_MAX_STEPS:
            time_limit = self.max_episode_steps
        self.time_limit = _positive_int_or_none("time_limit", time_limit)
        self.failure_penalty_gamma = (None if failure_penalty_gamma is None
                                      else float(failure_penalty_gamma))
        self.plants = make_plant_batch(plant, n, self.dt, self.plant_kwargs, batched)
        self.action_history = action_history
        self.obs_low, self.obs_high = observation_bounds(obs_mode, action_history)
        self.obs_dim = observation_dim(obs_mode, action_history)

        self.targets = TargetBatch(n)
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.steps = np.zeros(n, dtype=np.int64)
        self.max_steps = np.zeros(n, dtype=np.int64)
        self.started = np.zeros(n, dtype=bool)
        self.ended = np.zeros(n, dtype=bool)  # terminated or truncated, not reset since
        # The last finite state's view, reused when a step ends in a non-finite state.
        self.last_obs = np.zeros((n, self.obs_dim), dtype=np.float32)
        self.last_err = np.zeros((n, 3))
        self.last_ev = np.zeros((n, 3))
        self.last_d = np.zeros(n)
        # obs_mode "error_integral": int (p* - p) dt of the observed error, per env.
        self.integral = np.zeros((n, 3))
        # action_history k: the last k applied actions per env, newest first, (n, 3k).
        self.past_actions = np.zeros((n, 3 * action_history))

    # ------------------------------------------------------------------ episodes
    def seed(self, i: int, seed: int | None) -> None:
        """Give env i a fresh generator (gymnasium's seeding, as ``Env.reset`` uses)."""
        self.rngs[i], _ = seeding.np_random(seed)

    def reset_env(self, i: int, trajectory: str | Trajectory | None = None) -> dict[str, Any]:
        """Start a new episode in env i; returns the plant's per-episode draws (may be {})."""
        rng = self.rngs[i]
        if rng is None:
            self.seed(i, None)
            rng = self.rngs[i]
        spec = self.trajectory_spec if trajectory is None else trajectory
        if isinstance(spec, str):
            target = make_trajectory(check_trajectory_name(spec), rng)
            duration = target.duration
        elif isinstance(spec, Trajectory):
            from uav_track.targets.trajectories import MAX_EPISODE_STEPS, check_trajectory, describe

            target = spec
            # A custom target is checked before it is flown (finite, shape (3,), a finite
            # positive duration); the named ones are checked by their constructors.
            duration = check_trajectory(target)
            steps = duration / self.dt
            if steps > MAX_EPISODE_STEPS:
                raise ValueError(f"trajectory {describe(target)}: duration {duration:g} s "
                                 f"is {steps:.3g} steps of dt={self.dt:g} s, more than "
                                 f"{MAX_EPISODE_STEPS:.0e}")
        else:
            raise ValueError(f"options['trajectory'] must be a name or a Trajectory, got {spec!r}")
        horizon = episode_horizon(duration, self.dt, _name(spec))
        self.targets.set(i, target)
        self.steps[i] = 0
        limit = horizon if self.task == "track" else min(self.max_episode_steps, horizon)
        if self.time_limit is not None:
            limit = min(limit, self.time_limit)
        self.max_steps[i] = max(limit, 1)
        p_target = target.pos(0.0)
        if self.task == "catch":
            p0 = catch_start(p_target, rng, self.catch_distance)
        else:
            p0 = track_start(p_target, rng, self.init_pos_std)
        draws = self.plants.reset(i, p0, np.zeros(3), rng)
        self.integral = self.integral.copy()  # step() may have handed the old one out
        self.integral[i] = 0.0
        self.past_actions[i] = 0.0  # never handed out: observe() concatenates a copy
        self.started[i], self.ended[i] = True, False
        return draws

    def observe(self, rows: np.ndarray | None = None) -> dict[str, Any]:
        """The observation and error terms of every env now; refreshes the last-state
        copies of ``rows`` (None: all)."""
        s = self._measure(*self.plants.state())
        keep = slice(None) if rows is None else rows
        # Copies first: step() keeps references to arrays it has handed out.
        self.last_obs, self.last_err = self.last_obs.copy(), self.last_err.copy()
        self.last_ev, self.last_d = self.last_ev.copy(), self.last_d.copy()
        self.last_obs[keep], self.last_err[keep] = s["obs"][keep], s["error"][keep]
        self.last_ev[keep], self.last_d[keep] = s["velocity_error"][keep], s["distance"][keep]
        s["success"] = s["distance"] < self.success_radius
        s["failure"] = [None] * self.num_envs
        return s

    def _measure(self, p: np.ndarray, v: np.ndarray, p_obs: np.ndarray, v_obs: np.ndarray,
                 integrate: bool = False, active: np.ndarray | None = None) -> dict[str, Any]:
        """The observation and error terms now; with ``integrate``, the observed error x dt
        of every env (or the ``active`` ones) is first added to the integral."""
        t = self.steps * self.dt
        tp, tv, ta = self.targets.state(t)
        if integrate and self.obs_mode == "error_integral":
            e = (tp - p_obs) * self.dt
            if active is not None:
                e = np.where(active[:, None], e, 0.0)
            # A non-finite state ends the episode; it must not poison the integral first.
            e = np.where(np.isfinite(e), e, 0.0)
            self.integral = np.clip(self.integral + e, -INTEGRAL_LIMIT, INTEGRAL_LIMIT)
        obs = observe(self.obs_mode, p_obs, v_obs, tp, tv, ta, self.obs_low, self.obs_high,
                      self.integral, self.past_actions if self.action_history else None)
        err = tp - p
        return {"obs": obs, "time": t, "error": err, "distance": np.sqrt(row_dot(err)),
                "velocity_error": tv - v}

    # ------------------------------------------------------------------ step
    def step(self, u: np.ndarray, active: np.ndarray | None = None) -> dict[str, Any]:
        """Advance every env (or the ``active`` ones: the others stand still, with reward 0
        and no episode end) by one agent step under normalised, clipped actions ``u``
        (N, 3). Returns arrays: obs, reward, terms, terminated, truncated, time, error,
        distance, velocity_error, success, failure (list), plant_infos (list of dicts)."""
        started, ended = ((self.started, self.ended) if active is None
                          else (self.started[active], self.ended & active))
        if not started.all():
            raise RuntimeError("call reset() before step()")
        if ended.any():
            raise RuntimeError(f"env(s) {np.flatnonzero(ended).tolist()} ended "
                               "(terminated or truncated): reset before stepping again")
        plant_infos = self.plants.step(self.envelope.command(u), active)
        if self.action_history:
            shifted = np.concatenate((u, self.past_actions[:, :-3]), axis=1)
            self.past_actions = (shifted if active is None
                                 else np.where(active[:, None], shifted, self.past_actions))
        if active is None:
            self.steps += 1
        else:
            self.steps[active] += 1
        p, v, p_obs, v_obs = self.plants.state()
        s = self._measure(p, v, p_obs, v_obs, integrate=True, active=active)
        failures = classify_failures(p, v, [info.pop("failure", None) for info in plant_infos])
        if active is not None:
            failures = [f if a else None for f, a in zip(failures, active, strict=True)]
        failed = np.fromiter((f is not None for f in failures), bool, self.num_envs)
        any_failed = failed.any()
        if any_failed:
            broken = failed & ~(np.isfinite(p).all(axis=1) & np.isfinite(v).all(axis=1))
            for key, last in (("obs", self.last_obs), ("error", self.last_err),
                              ("velocity_error", self.last_ev), ("distance", self.last_d)):
                s[key][broken] = last[broken]  # a NaN state is not observed: the last one is
        d = s["distance"]
        self.last_obs, self.last_err = s["obs"], s["error"]
        self.last_ev, self.last_d = s["velocity_error"], d
        terms = reward_terms(self.reward_preset, d, row_dot(s["velocity_error"]),
                             row_dot(u), self.success_radius)
        if self.failure_penalty_gamma is not None:
            terms["failure"] = (failure_penalty(distance_cost(terms, d), failed,
                                                self.failure_penalty_gamma)
                                if any_failed else np.zeros(self.num_envs))
        if active is not None:
            for value in terms.values():
                value[~active] = 0.0
        reward = np.zeros(self.num_envs)
        for value in terms.values():
            reward += value
        success = d < self.success_radius
        terminated = failed | (success if self.task == "catch" else False)
        truncated = ~terminated & (self.steps >= self.max_steps)
        if active is not None:
            terminated &= active
            truncated &= active
        self.ended = terminated | truncated
        s.update(reward=reward, terms=terms, terminated=terminated, truncated=truncated,
                 success=success, failure=failures, plant_infos=plant_infos)
        return s

    # ------------------------------------------------------------------ checkpointing
    def state_dict(self) -> dict[str, Any]:
        """Copies of everything a step reads: restoring it into a core built with the same
        arguments continues bit-identically (the plants are pickled whole)."""
        state = {
            "num_envs": self.num_envs, "rngs": self.rngs, "targets": self.targets,
            "steps": self.steps, "max_steps": self.max_steps, "started": self.started,
            "ended": self.ended, "integral": self.integral,
            "plants": self.plants, "last": (self.last_obs, self.last_err, self.last_ev,
                                            self.last_d)}
        if self.action_history:  # only then: an env without one saves what it always did
            state["past_actions"] = self.past_actions
        return copy.deepcopy(state)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not isinstance(state, dict) or state.get("num_envs") != self.num_envs:
            found = state.get("num_envs") if isinstance(state, dict) else type(state).__name__
            raise ValueError(f"env state is for {found} envs, this env has {self.num_envs}")
        # A state without past actions is of an env that observed none.
        past = state.get("past_actions", np.zeros((self.num_envs, 0)))
        if np.shape(past) != self.past_actions.shape:
            raise ValueError(f"env state holds {np.shape(past)[-1] // 3} past actions per env, "
                             f"this env observes {self.action_history} (action_history)")
        state = copy.deepcopy(state)
        self.rngs, self.targets, self.plants = state["rngs"], state["targets"], state["plants"]
        self.steps, self.max_steps = state["steps"], state["max_steps"]
        self.started, self.ended = state["started"], state["ended"]
        # States saved before the integral existed carry none: they never used it.
        self.integral = state.get("integral", np.zeros((self.num_envs, 3)))
        self.past_actions = state.get("past_actions", self.past_actions)
        self.last_obs, self.last_err, self.last_ev, self.last_d = state["last"]
