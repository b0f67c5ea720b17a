"""Fly a fixed policy along a trajectory and measure how well it tracks.

Every table and figure of the project is computed from the log this module returns:
``t`` (s), ``p``/``v`` (UAV, m and m/s), ``target_p``/``target_v``, ``action`` (normalised)
and the error vectors, one row per agent step.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uav_track.atomic import atomic_path, write_json
from uav_track.envs import FLIGHT_FIELDS, FLIGHT_START, EnvConfig, TrackingEnv
from uav_track.targets.trajectories import Trajectory
from uav_track.task.observation import OBS_DIMS, action_history_of

Policy = Callable[[np.ndarray], np.ndarray]

LOG_FIELDS = ("t", "p", "v", "target_p", "target_v", "action")

FLIGHT_TASK = {"task": "track", **FLIGHT_START}
"""How a flight differs from the trained env (EnvConfig's): task "track" along the whole
target from its start point (:data:`~uav_track.envs.config.FLIGHT_START`). ``init_pos_std``
and ``time_limit`` may be given otherwise, the task may not."""

MAX_FLIGHT_STEPS = 1_200_000
"""Most agent steps one evaluation flight may take: the paper's 60 s helix at dt = 50 us, a
hundredth of the finest step the quadrotor flies (its 5 ms physics step) and a thousandth of
the default 0.05 s. Its log is then ~150 MB in memory and ~0.5 GB as log.csv; a finer dt is a
typo (--dt 1e-7 would be 6e8 steps, days of flying), refused before the flight starts."""


@dataclass
class EvalResult:
    """A flight log and its metrics; ``save`` writes log.npz, log.csv and metrics.json."""

    log: dict[str, np.ndarray]
    metrics: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)

    def save(self, out_dir: str | Path, prefix: str = "") -> Path:
        out = Path(out_dir)
        with atomic_path(out / f"{prefix}log.npz") as tmp:
            np.savez(tmp, **self.log)
        with atomic_path(out / f"{prefix}log.csv") as tmp:
            write_log_csv(self.log, tmp)
        # Strict JSON: a diverged flight's inf errors become null, named under "nonfinite".
        write_json(out / f"{prefix}metrics.json", {"metrics": self.metrics, "meta": self.meta})
        return out


def as_policy(policy: Any) -> Policy:
    """Accept a callable obs -> action, or any object with ``act(obs, explore=False)``. A
    classical reference (:mod:`uav_track.control`) reads its layout alone, so it is handed
    the observation's leading entries: it flies an env with an action history as without."""
    from uav_track.control import ReferenceController
    from uav_track.control.mpc import MPCReference

    if isinstance(policy, (ReferenceController, MPCReference)):
        width = OBS_DIMS[policy.obs_mode]
        return lambda obs: policy.act(obs[..., :width], explore=False)
    if hasattr(policy, "act"):
        return lambda obs: policy.act(obs, explore=False)
    if callable(policy):
        return policy
    raise TypeError(f"policy must be callable or have .act(obs, explore), got {type(policy)}")


def declared_action_history(policy: Any) -> int | None:
    """The past actions an agent's observations carry (read from its observation bounds),
    or None for a policy that declares none (an :class:`~uav_track.agents.pair.ActorAlone`
    declares its agent's)."""
    owner = getattr(policy, "agent", policy)
    low, high = getattr(owner, "obs_low", None), getattr(owner, "obs_high", None)
    mode = getattr(getattr(owner, "config", None), "obs_mode", None)
    if low is None or high is None or mode not in OBS_DIMS:
        return None
    return action_history_of(mode, low, high)


def flight_env(policy: Any, trajectory: str | Trajectory = "helix", **env_kwargs: Any
               ) -> TrackingEnv:
    """The env a flight of ``policy`` along ``trajectory`` flies: ``env_kwargs`` (plant, dt,
    a_max, plant_kwargs, render options, ...) over :data:`FLIGHT_TASK`. If the policy
    declares an ``obs_mode`` (the reference controller, an agent) it is used unless
    ``env_kwargs`` gives one; so is an agent's action history
    (:func:`declared_action_history`); a conflict raises ``ValueError``."""
    declared = getattr(policy, "obs_mode", None)
    if declared is None and hasattr(policy, "config"):
        declared = getattr(policy.config, "obs_mode", None)
    if declared is not None:
        if env_kwargs.setdefault("obs_mode", declared) != declared:
            raise ValueError(
                f"the policy reads obs_mode={declared!r} but obs_mode={env_kwargs['obs_mode']!r} "
                "was asked for"
            )
    history = declared_action_history(policy)
    if history is not None and env_kwargs.setdefault("action_history", history) != history:
        raise ValueError(f"the policy reads action_history={history} (its observations' past "
                         f"actions) but action_history={env_kwargs['action_history']!r} was "
                         "asked for")
    if env_kwargs.get("task", FLIGHT_TASK["task"]) != FLIGHT_TASK["task"]:
        raise ValueError("evaluation flies task 'track'; do not pass another task")
    return TrackingEnv(trajectory=trajectory, **{**FLIGHT_TASK, **env_kwargs})


ENV_ATTRIBUTE = {"plant": "plant_name", "envelope": "envelope_name"}  # config field -> env's


def evaluate(
    policy: Any,
    *,
    trajectory: str | Trajectory = "helix",
    seed: int = 0,
    settle_time: float = 5.0,
    **env_kwargs: Any,
) -> EvalResult:
    """Fly ``policy`` along ``trajectory`` (task "track") and return its log and metrics.

    The env is :func:`flight_env`'s: ``env_kwargs`` go to :class:`TrackingEnv` (plant, dt,
    a_max, plant_kwargs, ...; what they leave out takes
    :class:`~uav_track.envs.config.EnvConfig`'s default); the policy's declared ``obs_mode``
    is used unless ``env_kwargs`` gives one, and a conflict raises ``ValueError``.
    """
    env = flight_env(policy, trajectory, **env_kwargs)
    act = as_policy(policy)

    try:
        obs, info = env.reset(seed=seed)
        check_flight(env.max_steps, env.dt, env.target.duration, settle_time)
    except ValueError:
        env.close()
        raise
    if callable(getattr(policy, "reset", None)):  # a stateful controller (PID) starts afresh
        policy.reset()
    n_max = env.max_steps + 1
    rows = {
        "t": np.empty(n_max),
        "p": np.empty((n_max, 3)),
        "v": np.empty((n_max, 3)),
        "target_p": np.empty((n_max, 3)),
        "target_v": np.empty((n_max, 3)),
        "action": np.zeros((n_max, 3)),
    }

    def record(k: int) -> None:
        rows["t"][k] = env.time
        rows["p"][k] = env.plant.position
        rows["v"][k] = env.plant.velocity
        tp, tv, _ = env.target_state
        rows["target_p"][k] = tp
        rows["target_v"][k] = tv

    record(0)
    k = 0
    failure = None
    while True:
        action = np.asarray(act(obs), dtype=np.float64)
        rows["action"][k] = action
        obs, _, terminated, truncated, info = env.step(action)
        k += 1
        record(k)
        if terminated or truncated:
            failure = info["failure"]
            break
    log = {name: arr[: k + 1] for name, arr in rows.items()}
    log["action"][k] = log["action"][k - 1]  # the last state has no action; repeat for plots
    metrics = tracking_metrics(log, settle_time, env.success_radius)
    metrics.update(chatter_metrics(log, settle_time, env.envelope))
    metrics["failure"] = failure
    metrics["completed"] = failure is None
    meta = {
        "trajectory": trajectory if isinstance(trajectory, str) else repr(trajectory),
        # The env flown: the fields that define a trained policy's env.
        **{name: getattr(env, ENV_ATTRIBUTE.get(name, name)) for name in FLIGHT_FIELDS},
        "seed": seed,
        "settle_time": settle_time,
        "measured_from": measured_from(log["t"], settle_time),
    }
    env.close()
    return EvalResult(log, metrics, meta)


def check_flight(steps: int, dt: float, duration: float, settle_time: Any,
                 name: str = "settle_time") -> None:
    """Refuse a flight of ``steps`` agent steps of ``dt`` s (a ``duration`` s target) longer
    than :data:`MAX_FLIGHT_STEPS`, or whose last sample comes before ``settle_time`` (its
    error window would be empty); ``name`` is how the error names the settle time."""
    if steps > MAX_FLIGHT_STEPS:
        raise ValueError(f"a {duration:g} s flight at dt={dt:g} s is {steps:_} steps, more "
                         f"than the {MAX_FLIGHT_STEPS:_} a flight may take; choose dt >= "
                         f"{duration / MAX_FLIGHT_STEPS:.2g} s")
    end = steps * dt  # the last sample's time: duration rounded down to whole steps
    if not (isinstance(settle_time, (int, float)) and not isinstance(settle_time, bool)
            and 0 <= settle_time < end):
        raise ValueError(f"{name} must be in [0, {end:g}) s for this {end:g} s flight "
                         f"({steps} steps of dt={dt:g} s), got {settle_time!r}")


def measured_from(t: np.ndarray, settle_time: float) -> float:
    """The first time (s) the error statistics cover: ``settle_time``, or 0 when the flight
    ended before it (see :func:`tracking_metrics`)."""
    return settle_time if (t >= settle_time - 1e-9).any() else 0.0


def tracking_metrics(
    log: dict[str, np.ndarray], settle_time: float = 5.0,
    success_radius: float = EnvConfig.success_radius,
) -> dict[str, Any]:
    """Position and velocity error statistics over ``t >= settle_time`` (m, m/s); a flight
    that ended (left the box) before ``settle_time`` is measured over all of it
    (:func:`measured_from` says which)."""
    mask = log["t"] >= measured_from(log["t"], settle_time) - 1e-9
    e = (log["target_p"] - log["p"])[mask]
    ev = (log["target_v"] - log["v"])[mask]
    d = np.linalg.norm(e, axis=1)
    dv = np.linalg.norm(ev, axis=1)
    m: dict[str, Any] = {
        "pos_err_mean": float(d.mean()),
        "pos_err_rms": float(math.sqrt(np.mean(d * d))),
        "pos_err_max": float(d.max()),
        "vel_err_mean": float(dv.mean()),
        "vel_err_rms": float(math.sqrt(np.mean(dv * dv))),
        "frac_within_r": float(np.mean(d < success_radius)),
        "n_samples": int(mask.sum()),
    }
    for i, axis in enumerate("xyz"):
        a = np.abs(e[:, i])
        m[f"pos_err_mean_{axis}"] = float(a.mean())
        m[f"pos_err_rms_{axis}"] = float(math.sqrt(np.mean(a * a)))
        m[f"pos_err_max_{axis}"] = float(a.max())
    return m


def chatter_metrics(log: dict[str, np.ndarray], settle_time: float, envelope: Any
                    ) -> dict[str, float]:
    """How much the command jumps from step to step over ``t >= settle_time``: mean
    |u_k+1 - u_k| per step and axis of the normalised actions the env applied ("chatter";
    the policy's output clipped to [-1, 1]) and of the accelerations they command through
    ``envelope`` ("chatter_accel", m/s^2 per step), which compares flyers across envelopes."""
    t = log["t"][:-1]  # the last state's action is a repeat for plots
    keep = t >= measured_from(log["t"], settle_time) - 1e-9
    u = np.clip(log["action"][:-1][keep], -1.0, 1.0)
    if len(u) < 2:
        return {"chatter": 0.0, "chatter_accel": 0.0}
    return {"chatter": float(np.abs(np.diff(u, axis=0)).mean()),
            "chatter_accel": float(np.abs(np.diff(envelope.command(u), axis=0)).mean())}


def write_log_csv(log: dict[str, np.ndarray], path: str | Path) -> None:
    header = ["t"] + [f"{name}_{axis}" for name in LOG_FIELDS[1:] for axis in "xyz"]
    cols = [log["t"][:, None]] + [log[name] for name in LOG_FIELDS[1:]]
    table = np.hstack(cols)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(table.tolist())

