"""Train an agent on a :class:`~uav_track.env.TrackingEnv` and write its run directory.

``train(config)`` runs episodes until ``config.total_steps`` env steps and writes to
``config.run_dir``:

- ``config.json``: the full :class:`TrainConfig` (env, agent and training fields);
- ``metrics.csv``: one row per episode (the data of the paper's Figs. 6-9): episode, reward,
  steps, ms_per_step (wall time per env step including updates), total_steps, success,
  final_distance, mean_distance, beta (compensation weight), noise_sigma;
- ``eval_metrics.csv``: every ``eval_every`` steps and at the end, the deterministic policy
  flown on ``eval_trajectory`` (the paper helix) with :func:`uav_track.evaluation.evaluate`;
- ``checkpoints/last.pt``: everything needed to continue identically (agent networks,
  optimisers, noise, RNGs, counters, the replay buffer, the env's ``np_random``), written
  atomically at the first episode end after every ``checkpoint_every`` steps and at the end.

Checkpoints are taken at episode boundaries, so the env's state is just its RNG: the next
``reset()`` draws everything from it. ``resume(run_dir)`` reloads ``last.pt``, cuts the CSVs
back to what the checkpoint had seen and carries on; the result equals an uninterrupted run
(except the wall-clock column).
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium.wrappers import TimeLimit

from uav_track.agents import AgentConfig, agent_from_state_dict, default_agent_config, make_agent
from uav_track.agents.base import ActorCriticAgent
from uav_track.config_checks import check_field_types, check_known_fields
from uav_track.env import REWARDS, TASKS, TrackingEnv
from uav_track.evaluation import evaluate
from uav_track.observations import OBS_MODES
from uav_track.plants import PLANTS
from uav_track.progress import progress_bar
from uav_track.trajectories import TRAJECTORIES
from uav_track.vector_env import PointMassVectorEnv

CHECKPOINT_FORMAT = 1
METRIC_FIELDS = ("episode", "reward", "steps", "ms_per_step", "total_steps", "success",
                 "final_distance", "mean_distance", "beta", "noise_sigma")
EVAL_FIELDS = ("step", "pos_err_mean", "pos_err_rms", "pos_err_max", "pos_err_mean_x",
               "pos_err_mean_y", "pos_err_mean_z", "vel_err_mean", "frac_within_r",
               "completed")
# Columns that depend on the machine, not the seed; excluded when comparing runs.
WALL_CLOCK_FIELDS = ("ms_per_step",)


@dataclass(frozen=True)
class EnvConfig:
    """How the training env is built (keyword arguments of TrackingEnv)."""

    plant: str = "point_mass"
    """Plant: "point_mass" (the paper's Eq. 1) or "quadrotor" (MuJoCo)."""
    task: str = "track"
    """"catch" (the paper's training episode, ends on success) or "track" (fly a path)."""
    trajectory: str = "random_helix"
    """Training target trajectory name (uav_track.trajectories.TRAJECTORIES)."""
    obs_mode: str = "error"
    """Observation layout "paper" (p, v, p*) or "error" (p*-p, v*-v, v*, a*)."""
    reward: str = "dense"
    """Reward preset: "paper" (0 inside r, else -distance) or "dense" (-distance - ...)."""
    dt: float = 0.05
    """Agent step (s)."""
    a_max: float = 2.0
    """Action scale (m/s^2 per unit of normalised action)."""
    success_radius: float = 0.3
    """Tracking accuracy r (m)."""
    max_episode_steps: int = 400
    """Episode time limit in steps (a truncation, so the critic still bootstraps)."""
    init_pos_std: float = 0.5
    """Task "track": std of the start offset from the trajectory (m per axis)."""
    catch_distance: tuple[float, float] = (1.0, 4.0)
    """Task "catch": range of start distances from the target (m)."""
    plant_kwargs: dict[str, Any] = field(default_factory=dict)
    """Extra plant arguments (e.g. {"noise_std": 0.05} for the point mass)."""

    def __post_init__(self) -> None:
        check_field_types(self)
        for name, options in (("plant", PLANTS), ("task", TASKS), ("obs_mode", OBS_MODES),
                              ("reward", REWARDS), ("trajectory", tuple(TRAJECTORIES))):
            if getattr(self, name) not in options:
                raise ValueError(f"EnvConfig.{name}={getattr(self, name)!r}; choose one of "
                                 f"{', '.join(options)}")
        if self.max_episode_steps < 1:
            raise ValueError("EnvConfig.max_episode_steps must be >= 1, got "
                             f"{self.max_episode_steps!r}")
        lo_hi = self.catch_distance
        if len(lo_hi) != 2 or not 0 < lo_hi[0] <= lo_hi[1]:
            raise ValueError(f"EnvConfig.catch_distance must be (low, high) with 0 < low <= "
                             f"high, got {lo_hi!r}")

    def make(self) -> TimeLimit:
        """The env (TrackingEnv) under a TimeLimit of ``max_episode_steps``."""
        env = TrackingEnv(
            plant=self.plant, task=self.task, trajectory=self.trajectory,
            obs_mode=self.obs_mode, reward=self.reward, dt=self.dt, a_max=self.a_max,
            success_radius=self.success_radius, max_episode_steps=self.max_episode_steps,
            catch_distance=tuple(self.catch_distance), init_pos_std=self.init_pos_std,
            plant_kwargs=dict(self.plant_kwargs),
        )
        # TrackingEnv cuts "catch" itself; TimeLimit also cuts "track" episodes (the paper
        # helix lasts 1200 steps), giving more varied starts per env step.
        return TimeLimit(env, max_episode_steps=self.max_episode_steps)

    def make_vector(self, num_envs: int) -> PointMassVectorEnv:
        """``num_envs`` copies of :meth:`make`'s env stepped in one numpy call (point mass,
        helix-family trajectories only)."""
        if self.plant != "point_mass":
            raise ValueError(f"num_envs > 1 needs plant 'point_mass' (the vectorised env); "
                             f"train plant {self.plant!r} with num_envs=1")
        extra = set(self.plant_kwargs) - {"noise_std"}
        if extra:
            raise ValueError(f"the vectorised point mass takes plant_kwargs noise_std only, got "
                             f"{sorted(extra)}")
        return PointMassVectorEnv(
            num_envs, task=self.task, trajectory=self.trajectory, obs_mode=self.obs_mode,
            reward=self.reward, dt=self.dt, a_max=self.a_max,
            success_radius=self.success_radius, max_episode_steps=self.max_episode_steps,
            catch_distance=tuple(self.catch_distance), init_pos_std=self.init_pos_std,
            time_limit=self.max_episode_steps, **self.plant_kwargs)


@dataclass(frozen=True)
class TrainConfig:
    """One training run: env, agent and the loop's own settings."""

    agent: AgentConfig = field(default_factory=AgentConfig)
    """Agent hyperparameters (its obs_mode must equal env.obs_mode)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Training env."""
    total_steps: int = 30_000
    """Env steps to train for."""
    seed: int = 0
    """Seeds the env (first reset) and the agent (networks, noise, sampling)."""
    run_dir: str = "runs/train"
    """Output folder (created)."""
    eval_every: int = 5_000
    """Evaluate the deterministic policy every this many env steps (0: only at the end)."""
    eval_trajectory: str = "helix"
    """Trajectory flown by the periodic evaluation (the paper's 60 s helix)."""
    eval_settle_time: float = 5.0
    """Seconds excluded from the evaluation error statistics."""
    eval_seed: int = 0
    """Env seed of the evaluation flights."""
    failure_penalty: bool = True
    """On a failure (leaving the box) add -distance / (1 - gamma) to the reward: the return of
    staying at that distance forever, so with rewards <= 0 escaping never pays."""
    checkpoint_every: int = 10_000
    """Checkpoint at the first episode end after every this many steps (and at the end)."""
    torch_threads: int = 1
    """torch.set_num_threads for the run (small nets: 1 thread is fastest)."""
    progress: bool = True
    """Show a progress bar over env steps (on stderr; every 15 s when not a terminal)."""
    num_envs: int = 1
    """Parallel point-mass envs stepped in one numpy call (PointMassVectorEnv); the agent acts
    on all of them with one forward pass. The update ratio stays gradient_steps / train_freq
    per env step, so raise train_freq to update less often. A run ends at the first multiple
    of num_envs at or after total_steps. DDPG/CDDPG only (QAC learns online from one
    stream)."""

    def __post_init__(self) -> None:
        check_field_types(self)
        if self.seed < 0:
            raise ValueError(f"TrainConfig.seed must be >= 0, got {self.seed}")
        if self.eval_trajectory not in TRAJECTORIES:
            raise ValueError(f"TrainConfig.eval_trajectory={self.eval_trajectory!r}; choose one "
                             f"of {', '.join(TRAJECTORIES)}")
        for name in ("total_steps", "torch_threads", "num_envs"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value > 0):
                raise ValueError(f"TrainConfig.{name} must be a positive int, got {value!r}")
        for name in ("eval_every", "checkpoint_every"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 0):
                raise ValueError(f"TrainConfig.{name} must be an int >= 0, got {value!r}")
        if not (math.isfinite(self.eval_settle_time) and self.eval_settle_time >= 0):
            raise ValueError(f"TrainConfig.eval_settle_time must be >= 0 s, got "
                             f"{self.eval_settle_time!r}")
        if self.num_envs > 1 and self.agent.algo in ("qac", "cqac"):
            raise ValueError(f"num_envs={self.num_envs}: {self.agent.algo.upper()} is an online "
                             "learner from one stream of transitions (no replay); train it "
                             "with num_envs=1")
        if self.agent.obs_mode != self.env.obs_mode:
            raise ValueError(
                f"agent.obs_mode={self.agent.obs_mode!r} but env.obs_mode="
                f"{self.env.obs_mode!r}; they must match"
            )

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        data = check_known_fields(cls, data)
        for part in ("agent", "env"):
            if part not in data:
                raise ValueError(f"TrainConfig needs an {part!r} section")
        agent = AgentConfig.from_dict(data.pop("agent"))
        return cls(agent=agent, env=EnvConfig(**check_known_fields(EnvConfig, data.pop("env"))),
                   **data)


PRESETS: dict[str, dict[str, Any]] = {
    # Tracking-oriented training: what reaches helix errors of a few centimetres.
    "track": {},
    # The paper's protocol (Section 3.1): catch a moving target, 0 reward inside r, paper
    # state; episodes end on success, so steps per episode measure learning speed.
    "paper": {"task": "catch", "reward": "paper", "obs_mode": "paper",
              "max_episode_steps": 1000},
}


def default_config(algo: str = "cddpg", preset: str = "track", *,
                   agent: dict[str, Any] | None = None, env: dict[str, Any] | None = None,
                   **train: Any) -> TrainConfig:
    """A validated TrainConfig: ``preset`` env, tuned agent defaults, then the overrides.

    The agent's obs_mode follows the env's unless ``agent`` sets it.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    env_cfg = EnvConfig(**check_known_fields(EnvConfig, {**PRESETS[preset], **(env or {})}))
    agent_kw = {"obs_mode": env_cfg.obs_mode, **(agent or {})}
    return TrainConfig(agent=default_agent_config(algo, **agent_kw), env=env_cfg,
                       **check_known_fields(TrainConfig, train))


@dataclass
class TrainResult:
    """What a run produced: the agent, per-episode rows, evaluation rows, the run folder."""

    run_dir: Path
    agent: ActorCriticAgent
    episodes: list[dict[str, Any]]
    evals: list[dict[str, Any]]

    @property
    def final_eval(self) -> dict[str, Any]:
        return self.evals[-1] if self.evals else {}


# ------------------------------------------------------------------------------ files
def _append_csv(path: Path, fields: tuple[str, ...], row: dict[str, Any]) -> None:
    new = not path.exists()
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        if new:
            w.writeheader()
        w.writerow(row)


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """Rows of a metrics CSV as dicts of strings (empty list if the file is missing)."""
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _truncate_csv(path: Path, fields: tuple[str, ...], n_rows: int) -> None:
    rows = read_csv(path)[:n_rows]
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


def _atomic_torch_save(obj: Any, path: Path) -> None:
    """Temp file, fsync, rename, fsync the folder: a kill at any point leaves either the old
    or the new checkpoint, never a torn one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        torch.save(obj, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:  # platforms without directory handles
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _load_checkpoint(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoints" / "last.pt"
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        # Our own file with numpy RNG states and arrays inside, so not weights_only.
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # torch raises many types for a torn or foreign file
        raise ValueError(f"{path} is not a readable uav-track checkpoint (truncated or "
                         f"corrupt?): {type(e).__name__}: {e}") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        found = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise ValueError(f"{path} is not a uav-track checkpoint of format {CHECKPOINT_FORMAT} "
                         f"(found {found!r})")
    return ckpt


def load_agent(checkpoint_path: str | Path) -> ActorCriticAgent:
    """The agent stored in a checkpoint file (or a run dir's checkpoints/last.pt)."""
    return agent_from_state_dict(_load_checkpoint(checkpoint_path)["agent"])


# ------------------------------------------------------------------------------ loop
@dataclass
class _LoopState:
    step: int = 0
    episode: int = 0
    n_evals: int = 0
    next_eval: int = 0
    next_checkpoint: int = 0


def evaluate_on_schedule(agent: ActorCriticAgent, config: TrainConfig,
                         step: int) -> dict[str, Any]:
    """One row of eval_metrics.csv: the deterministic policy on ``config.eval_trajectory``."""
    e = config.env
    res = evaluate(agent, trajectory=config.eval_trajectory, seed=config.eval_seed,
                   settle_time=config.eval_settle_time, plant=e.plant, obs_mode=e.obs_mode,
                   dt=e.dt, a_max=e.a_max, success_radius=e.success_radius,
                   plant_kwargs=dict(e.plant_kwargs))
    row = {k: res.metrics[k] for k in EVAL_FIELDS if k in res.metrics}
    row["step"] = step
    row["completed"] = int(bool(res.metrics.get("completed", True)))
    return row


def train(config: TrainConfig, stop_after: int | None = None) -> TrainResult:
    """Run ``config`` from scratch in ``config.run_dir`` (its old metrics are replaced).

    ``stop_after`` stops after that many env steps as if the process had been killed (no
    final checkpoint): for time-sliced jobs and the resume tests.
    """
    run_dir = Path(config.run_dir)
    env = make_env(config)  # bad env values fail here, before any file is touched
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        # A stale checkpoint from an earlier run here must never be resumed against new CSVs.
        for name in ("metrics.csv", "eval_metrics.csv", "checkpoints/last.pt"):
            (run_dir / name).unlink(missing_ok=True)
        (run_dir / "config.json").write_text(json.dumps(config.to_dict(), indent=2) + "\n")
    except OSError as e:
        env.close()
        raise OSError(f"cannot write the run folder {run_dir}: {e.strerror or e}") from e
    return _run(config, run_dir, env, checkpoint=None, stop_after=stop_after)


def resume(run_dir: str | Path, stop_after: int | None = None) -> TrainResult:
    """Continue the run in ``run_dir`` from ``checkpoints/last.pt`` to its total_steps.

    A run killed before its first checkpoint starts again from scratch (same seed, same
    numbers).
    """
    run_dir = Path(run_dir)
    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        raise FileNotFoundError(f"{run_dir} is not a run folder (no config.json)")
    try:
        data = json.loads(cfg_path.read_text())
        config = TrainConfig.from_dict(data)
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ValueError(f"{cfg_path} is not a valid run config: {type(e).__name__}: {e}") from e
    config = dataclasses.replace(config, run_dir=str(run_dir))
    if not (run_dir / "checkpoints" / "last.pt").exists():
        return train(config, stop_after=stop_after)
    checkpoint = _load_checkpoint(run_dir)
    return _run(config, run_dir, make_env(config), checkpoint, stop_after=stop_after)


def make_env(config: TrainConfig) -> Any:
    """The training env: ``config.env.make()``, or its vector twin for ``num_envs`` > 1."""
    if config.num_envs > 1:
        return config.env.make_vector(config.num_envs)
    return config.env.make()


def make_training_agent(config: TrainConfig, env: Any) -> ActorCriticAgent:
    """``config``'s agent for ``env`` (from :func:`make_env`), seeded with ``config.seed``,
    its exploration noise drawing one row per parallel env."""
    vector = config.num_envs > 1
    agent = make_agent(config.agent.algo,
                       env.single_observation_space if vector else env.observation_space,
                       env.single_action_space if vector else env.action_space,
                       config.agent, seed=config.seed)
    if vector:
        agent.set_num_envs(config.num_envs)
    return agent


def train_step(agent: ActorCriticAgent, env: Any, obs: Any, config: TrainConfig) -> tuple:
    """Act with exploration, step ``env``, penalise a failure, store and update.

    Returns ``(next_obs, reward, terminated, truncated, info)``, the reward with the penalty.
    """
    action = agent.act(obs, explore=True)
    next_obs, reward, terminated, truncated, info = env.step(action)
    if config.failure_penalty and info.get("failure") is not None:
        reward -= _failure_penalty(info["distance"], config)
    agent.observe(obs, action, reward, next_obs, terminated, truncated)
    return next_obs, reward, terminated, truncated, info


def _failure_penalty(distance: Any, config: TrainConfig) -> Any:
    """The return of staying at ``distance`` forever (see TrainConfig.failure_penalty)."""
    return distance / max(1.0 - config.agent.gamma, 1e-3)


def train_and_reset(agent: ActorCriticAgent, env: Any, obs: Any, config: TrainConfig) -> Any:
    """One training step (:func:`train_step`, or :func:`vector_train_step` for N envs), then a
    new episode wherever one ended (env reset, noise restart); returns the observation to act
    on next. For loops that train without writing a run folder (benchmarks, scripts)."""
    if config.num_envs > 1:  # the vector env has already reset the finished envs
        obs, _, terminated, truncated, _ = vector_train_step(agent, env, obs, config)
        done = terminated | truncated
        if done.any():
            agent.episode_start(np.flatnonzero(done))
        return obs
    obs, _, terminated, truncated, _ = train_step(agent, env, obs, config)
    if terminated or truncated:
        obs, _ = env.reset()
        agent.episode_start()
    return obs


def _start(config: TrainConfig, run_dir: Path, agent: ActorCriticAgent,
           checkpoint: dict[str, Any] | None) -> _LoopState:
    """The loop's counters: fresh, or the checkpoint's (agent loaded, CSVs cut back to it)."""
    if checkpoint is None:
        return _LoopState(next_eval=config.eval_every or config.total_steps,
                          next_checkpoint=config.checkpoint_every or config.total_steps)
    agent.load_state_dict(checkpoint["agent"])
    ls = _LoopState(**checkpoint["loop"])
    _truncate_csv(run_dir / "metrics.csv", METRIC_FIELDS, ls.episode)
    _truncate_csv(run_dir / "eval_metrics.csv", EVAL_FIELDS, ls.n_evals)
    return ls


def _log_eval(config: TrainConfig, run_dir: Path, agent: ActorCriticAgent,
              ls: _LoopState) -> float:
    """Append one evaluation row; returns its wall time (kept out of ms_per_step)."""
    t0 = time.perf_counter()
    _append_csv(run_dir / "eval_metrics.csv", EVAL_FIELDS,
                evaluate_on_schedule(agent, config, ls.step))
    ls.n_evals += 1
    return time.perf_counter() - t0


def vector_train_step(agent: ActorCriticAgent, venv: PointMassVectorEnv, obs: np.ndarray,
                      config: TrainConfig) -> tuple:
    """:func:`train_step` for n parallel envs: one batched act, one env step, n stores.

    The buffer gets each finished episode's true last observation (``final_obs``), not the
    next episode's first one.
    """
    actions = agent.act(obs, explore=True)
    next_obs, reward, terminated, truncated, info = venv.step(actions)
    if config.failure_penalty:
        reward = reward - info["out_of_bounds"] * _failure_penalty(info["distance"], config)
    stored_next = next_obs
    if "final_obs" in info:
        done = info["_final_obs"]
        stored_next = next_obs.copy()
        stored_next[done] = info["final_obs"][done]
    agent.observe_batch(obs, actions, reward, stored_next, terminated, truncated)
    return next_obs, reward, terminated, truncated, info


def _run(config: TrainConfig, run_dir: Path, env: Any,
         checkpoint: dict[str, Any] | None, stop_after: int | None = None) -> TrainResult:
    if config.num_envs > 1:
        return _run_vector(config, run_dir, env, checkpoint, stop_after)
    torch.set_num_threads(config.torch_threads)
    agent = make_training_agent(config, env)
    ls = _start(config, run_dir, agent, checkpoint)
    if checkpoint is None:
        obs, _ = env.reset(seed=config.seed)
    else:
        if checkpoint["complete"]:
            env.close()
            return _result(run_dir, agent)
        # Seed once so the wrapper stack is initialised, then put the RNG state back.
        env.reset(seed=config.seed)
        env.unwrapped.np_random.bit_generator.state = copy.deepcopy(checkpoint["env_rng"])
        obs, _ = env.reset()

    def save(complete: bool) -> None:
        _atomic_torch_save({
            "format": CHECKPOINT_FORMAT, "config": config.to_dict(),
            "agent": agent.state_dict(include_buffer=True),
            "env_rng": copy.deepcopy(env.unwrapped.np_random.bit_generator.state),
            "loop": dataclasses.asdict(ls), "complete": complete,
        }, run_dir / "checkpoints" / "last.pt")

    bar = progress_bar(config.total_steps, f"train {config.agent.algo}", "step",
                       disable=not config.progress, initial=ls.step)
    agent.episode_start()
    ep_reward, ep_steps, ep_dist = 0.0, 0, 0.0
    t0 = time.perf_counter()
    end = config.total_steps if stop_after is None else min(config.total_steps, stop_after)
    while ls.step < end:
        obs, reward, terminated, truncated, info = train_step(agent, env, obs, config)
        ls.step += 1
        ep_reward += reward
        ep_steps += 1
        ep_dist += info["distance"]
        bar.update(1)
        if ls.step >= ls.next_eval and ls.step < config.total_steps:
            ls.next_eval += config.eval_every
            t0 += _log_eval(config, run_dir, agent, ls)  # ms_per_step counts training only
        if terminated or truncated:
            ls.episode += 1
            wall = time.perf_counter() - t0
            success = bool(info["success"]) and info.get("failure") is None
            _append_csv(run_dir / "metrics.csv", METRIC_FIELDS, {
                "episode": ls.episode, "reward": ep_reward, "steps": ep_steps,
                "ms_per_step": 1e3 * wall / ep_steps, "total_steps": ls.step,
                "success": int(success), "final_distance": info["distance"],
                "mean_distance": ep_dist / ep_steps, "beta": agent.beta,
                "noise_sigma": agent.noise.sigma,
            })
            bar.set_postfix(ep=ls.episode, R=f"{ep_reward:.1f}", d=f"{info['distance']:.2f}")
            if ls.step >= ls.next_checkpoint and ls.step < config.total_steps:
                while ls.next_checkpoint <= ls.step:
                    ls.next_checkpoint += config.checkpoint_every or config.total_steps
                save(complete=False)  # before reset: the env's RNG has not drawn the start
            obs, _ = env.reset()
            agent.episode_start()
            ep_reward, ep_steps, ep_dist = 0.0, 0, 0.0
            t0 = time.perf_counter()
    bar.close()
    if ls.step >= config.total_steps:
        _log_eval(config, run_dir, agent, ls)
        save(complete=True)
    env.close()
    return _result(run_dir, agent)


def _run_vector(config: TrainConfig, run_dir: Path, venv: PointMassVectorEnv,
                checkpoint: dict[str, Any] | None, stop_after: int | None) -> TrainResult:
    """:func:`_run` for ``config.num_envs`` > 1. Checkpoints fall between vector steps (the
    envs' episodes do not end together), so they hold the vector env's whole state."""
    torch.set_num_threads(config.torch_threads)
    n = config.num_envs
    agent = make_training_agent(config, venv)
    ls = _start(config, run_dir, agent, checkpoint)
    ep_reward, ep_steps, ep_dist = np.zeros(n), np.zeros(n, np.int64), np.zeros(n)
    if checkpoint is None:
        obs, _ = venv.reset(seed=config.seed)
    else:
        if checkpoint["complete"]:
            return _result(run_dir, agent)
        venv.load_state_dict(checkpoint["venv"])
        obs = checkpoint["obs"].copy()
        ep_reward, ep_steps, ep_dist = (checkpoint[k].copy() for k in
                                        ("ep_reward", "ep_steps", "ep_dist"))

    def save(complete: bool) -> None:
        _atomic_torch_save({
            "format": CHECKPOINT_FORMAT, "config": config.to_dict(),
            "agent": agent.state_dict(include_buffer=True), "venv": venv.state_dict(),
            "obs": obs, "ep_reward": ep_reward, "ep_steps": ep_steps, "ep_dist": ep_dist,
            "loop": dataclasses.asdict(ls), "complete": complete,
        }, run_dir / "checkpoints" / "last.pt")

    bar = progress_bar(config.total_steps, f"train {config.agent.algo} x{n}", "step",
                       disable=not config.progress, initial=ls.step)
    t_start = np.full(n, time.perf_counter())  # wall clock at each env's episode start
    end = config.total_steps if stop_after is None else min(config.total_steps, stop_after)
    while ls.step < end:
        obs, reward, terminated, truncated, info = vector_train_step(agent, venv, obs, config)
        ls.step += n
        ep_reward += reward
        ep_steps += 1
        ep_dist += info["distance"]
        bar.update(n)
        done = np.flatnonzero(terminated | truncated)
        now = time.perf_counter()
        for i in done:
            ls.episode += 1
            success = bool(info["success"][i]) and not info["out_of_bounds"][i]
            _append_csv(run_dir / "metrics.csv", METRIC_FIELDS, {
                # n env steps pass per vector step: wall per env step is elapsed / (steps n).
                "episode": ls.episode, "reward": ep_reward[i], "steps": int(ep_steps[i]),
                "ms_per_step": 1e3 * (now - t_start[i]) / (ep_steps[i] * n),
                "total_steps": ls.step, "success": int(success),
                "final_distance": info["distance"][i],
                "mean_distance": ep_dist[i] / ep_steps[i], "beta": agent.beta,
                "noise_sigma": agent.noise.sigma,
            })
        if len(done):
            bar.set_postfix(ep=ls.episode, R=f"{ep_reward[done[-1]]:.1f}",
                            d=f"{info['distance'][done[-1]]:.2f}")
            ep_reward[done], ep_steps[done], ep_dist[done], t_start[done] = 0.0, 0, 0.0, now
            agent.episode_start(done)
        if ls.step >= ls.next_eval and ls.step < config.total_steps:
            while ls.next_eval <= ls.step:
                ls.next_eval += config.eval_every or config.total_steps
            t_start += _log_eval(config, run_dir, agent, ls)  # ms_per_step: training only
        if ls.step >= ls.next_checkpoint and ls.step < config.total_steps:
            while ls.next_checkpoint <= ls.step:
                ls.next_checkpoint += config.checkpoint_every or config.total_steps
            t_save = time.perf_counter()
            save(complete=False)
            t_start += time.perf_counter() - t_save  # as in the one-env loop: not training
    bar.close()
    if ls.step >= config.total_steps:
        _log_eval(config, run_dir, agent, ls)
        save(complete=True)
    return _result(run_dir, agent)


def _result(run_dir: Path, agent: ActorCriticAgent) -> TrainResult:
    def parse(rows: list[dict[str, str]]) -> list[dict[str, Any]]:
        return [{k: float(v) for k, v in r.items()} for r in rows]

    return TrainResult(run_dir, agent, parse(read_csv(run_dir / "metrics.csv")),
                       parse(read_csv(run_dir / "eval_metrics.csv")))


__all__ = ["EnvConfig", "TrainConfig", "TrainResult", "default_config",
           "evaluate_on_schedule", "load_agent", "make_env", "make_training_agent", "read_csv",
           "resume", "train", "train_and_reset", "train_step", "vector_train_step"]
