"""The run's configuration: how the env is built (EnvConfig), the whole run (TrainConfig),
the presets and :func:`default_config`."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from gymnasium.utils import seeding

from uav_track.agents.config import AgentConfig, default_agent_config
from uav_track.config_checks import (
    check_field_types,
    check_known_fields,
    machine_cores,
    machine_memory,
)
from uav_track.envs.core import DEFAULT_FAILURE_GAMMA, episode_horizon
from uav_track.envs.sizes import check_env_sizes
from uav_track.evaluation import check_flight
from uav_track.names import OBS_MODES, PLANTS, REWARDS, TASKS, canonical, check_name
from uav_track.targets.trajectories import TRAJECTORIES, make_trajectory
from uav_track.training.presets import PRESET_TABLE, preset_env


@dataclass(frozen=True)
class EnvConfig:
    """How the training env is built (keyword arguments of TrackingEnv)."""

    plant: str = "point_mass"
    """Plant: a rung of the ladder (uav_track.names.PLANTS): "point_mass" (the paper's Eq. 1),
    "quadrotor_ideal", "quadrotor" (the credible airframe) or "quadrotor_mismatch"."""
    task: str = "track"
    """"catch" (the paper's training episode, ends on success) or "track" (fly a path)."""
    trajectory: str = "random_helix"
    """Training target trajectory name (uav_track.targets.trajectories.TRAJECTORIES)."""
    obs_mode: str = "error"
    """Observation layout "state" (p, v, p*) or "error" (p*-p, v*-v, v*, a*)."""
    reward: str = "dense"
    """Reward: "zero_inside" (the paper's: 0 inside r, else -distance) or "dense"
    (-distance - ...)."""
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
        for name in ("obs_mode", "reward"):  # the 0.1 spellings
            object.__setattr__(self, name, canonical(name, getattr(self, name)))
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

    def make(self, num_envs: int = 1, failure_penalty_gamma: float | None = None) -> Any:
        """The training env: a TrackingVectorEnv of ``num_envs`` (one env is a vector of one)
        whose episodes are cut at ``max_episode_steps``, "track" included, for more varied
        starts per env step."""
        from uav_track.envs import TrackingVectorEnv

        return TrackingVectorEnv(num_envs, time_limit=self.max_episode_steps,
                                 failure_penalty_gamma=failure_penalty_gamma, **self._env_args())

    def make_single(self, failure_penalty_gamma: float | None = DEFAULT_FAILURE_GAMMA) -> Any:
        """One :class:`~uav_track.envs.TrackingEnv` like :meth:`make`'s envs (a gymnasium.Env
        for outside agents such as Stable-Baselines3)."""
        from uav_track.envs import TrackingEnv

        return TrackingEnv(time_limit=self.max_episode_steps,
                           failure_penalty_gamma=failure_penalty_gamma, **self._env_args())

    def _env_args(self) -> dict[str, Any]:
        return {**self.env_kwargs(), "task": self.task, "trajectory": self.trajectory,
                "reward": self.reward, "max_episode_steps": self.max_episode_steps,
                "catch_distance": tuple(self.catch_distance), "init_pos_std": self.init_pos_std}

    def env_kwargs(self, plant: str | None = None) -> dict[str, Any]:
        """What flying a policy trained here needs of the env (plant, obs_mode, dt, a_max,
        success_radius, plant_kwargs), for :func:`uav_track.evaluation.evaluate`; with
        ``plant`` another rung, only the plant_kwargs that rung takes."""
        kwargs = dict(self.plant_kwargs)
        if plant is not None and plant != self.plant:
            from uav_track.plants import plant_arguments

            takes = plant_arguments(plant)
            kwargs = {k: v for k, v in kwargs.items() if k in takes}
        return {"plant": plant or self.plant, "obs_mode": self.obs_mode, "dt": self.dt,
                "a_max": self.a_max, "success_radius": self.success_radius,
                "plant_kwargs": kwargs}


MAX_TOTAL_STEPS = 10**9
"""Ceiling of TrainConfig.total_steps: the paper's runs take 3e4 steps, and 1e9 is already
days of CPU at the fastest rate measured here (~1e4 steps/s, parallel envs) and a metrics.csv
of millions of rows; a larger value is a typo, refused before a run that never ends."""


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
    """Seeds the env (first reset; env i of N gets seed + i) and the agent."""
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
    """The env's failure term: on a failure (leaving the box) the reward gets -distance /
    (1 - agent.gamma), the return of staying at that distance forever, so with rewards <= 0
    escaping never pays. False turns the term off."""
    checkpoint_every: int = 10_000
    """Checkpoint after every this many env steps (and at the end)."""
    torch_threads: int = 1
    """torch.set_num_threads for the run (small nets: 1 thread is fastest); at most the
    machine's cores (more segfaults torch's thread pool, or only oversubscribes it)."""
    progress: bool = True
    """Show a progress bar over env steps (on stderr; every 15 s when not a terminal)."""
    tensorboard: bool = True
    """Also write the episode and evaluation scalars as TensorBoard event files in
    run_dir/tensorboard (when the tensorboard package is installed: the "tensorboard" extra)."""
    num_envs: int = 1
    """Parallel envs (TrackingVectorEnv); the agent acts on all of them with one forward
    pass. The update ratio stays gradient_steps / train_freq per env step, so raise
    train_freq to update less often. A run ends at the first multiple of num_envs at or
    after total_steps (:attr:`effective_steps`), so total_steps must be >= num_envs.
    DDPG/CDDPG only (QAC learns online from one stream)."""

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("seed", "eval_seed"):
            if getattr(self, name) < 0:
                raise ValueError(f"TrainConfig.{name} must be >= 0, got {getattr(self, name)}")
        if self.eval_trajectory not in TRAJECTORIES:
            raise ValueError(f"TrainConfig.eval_trajectory={self.eval_trajectory!r}; choose one "
                             f"of {', '.join(TRAJECTORIES)}")
        for name in ("total_steps", "torch_threads", "num_envs"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value > 0):
                raise ValueError(f"TrainConfig.{name} must be a positive int, got {value!r}")
        if self.total_steps > MAX_TOTAL_STEPS:
            raise ValueError(f"TrainConfig.total_steps={self.total_steps} is more than "
                             f"{MAX_TOTAL_STEPS:_} env steps; choose a smaller value")
        cores = machine_cores()
        if self.torch_threads > cores:
            raise ValueError(f"TrainConfig.torch_threads={self.torch_threads} is more than "
                             f"this machine's {cores} cores; choose at most {cores}")
        # machine_memory looked up here, so a test can stand in for another machine
        check_env_sizes(self.num_envs, self.env.plant, memory=machine_memory(),
                        name="TrainConfig.num_envs")
        if self.total_steps < self.num_envs:
            raise ValueError(f"TrainConfig.total_steps={self.total_steps} is fewer than "
                             f"num_envs={self.num_envs}: every vector step takes one step in "
                             f"each env, so the run would take {self.num_envs} steps; choose "
                             f"total_steps >= {self.num_envs} (a multiple of {self.num_envs} "
                             "runs exactly that many)")
        for name in ("eval_every", "checkpoint_every"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 0):
                raise ValueError(f"TrainConfig.{name} must be an int >= 0, got {value!r}")
        if not (math.isfinite(self.eval_settle_time) and self.eval_settle_time >= 0):
            raise ValueError(f"TrainConfig.eval_settle_time must be >= 0 s, got "
                             f"{self.eval_settle_time!r}")
        self._check_eval_flight()
        if self.num_envs > 1 and self.agent.algo in ("qac", "cqac"):
            raise ValueError(f"num_envs={self.num_envs}: {self.agent.algo.upper()} is an online "
                             "learner from one stream of transitions (no replay); train it "
                             "with num_envs=1")
        if self.agent.obs_mode != self.env.obs_mode:
            raise ValueError(
                f"agent.obs_mode={self.agent.obs_mode!r} but env.obs_mode="
                f"{self.env.obs_mode!r}; they must match"
            )

    def _check_eval_flight(self) -> None:
        """Refuse now what would fail every evaluation flight, only after training: a dt not
        below the evaluation target's duration, a flight beyond MAX_FLIGHT_STEPS, a settle
        time at or after its last sample (the target drawn as its seeded reset draws it)."""
        dt = self.env.dt
        if not dt > 0:  # the env refuses it, naming it, when the run builds it
            return
        target = make_trajectory(self.eval_trajectory, seeding.np_random(self.eval_seed)[0])
        steps = episode_horizon(target.duration, dt,
                                f"{self.eval_trajectory} (TrainConfig.eval_trajectory)",
                                "EnvConfig.dt")
        check_flight(steps, dt, target.duration, self.eval_settle_time,
                     "TrainConfig.eval_settle_time")

    @property
    def effective_steps(self) -> int:
        """The env steps the run really takes: the first multiple of num_envs at or after
        total_steps (every vector step takes one env step in each of the num_envs envs)."""
        return -(-self.total_steps // self.num_envs) * self.num_envs

    def make_env(self) -> Any:
        """The training env (see :meth:`EnvConfig.make`) with this run's failure term."""
        gamma = self.agent.gamma if self.failure_penalty else None
        return self.env.make(self.num_envs, failure_penalty_gamma=gamma)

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


PRESET_ENV: dict[str, dict[str, Any]] = {name: preset_env(name) for name in PRESET_TABLE}
"""Each preset's EnvConfig fields (what a reference controller's grid run needs)."""


def default_config(algo: str = "cddpg", preset: str = "tracking", *,
                   agent: dict[str, Any] | None = None, env: dict[str, Any] | None = None,
                   **train: Any) -> TrainConfig:
    """A validated TrainConfig: preset ``preset``'s env, agent and loop fields
    (:mod:`uav_track.training.presets`) over the tuned agent defaults, then the overrides.

    The agent's obs_mode follows the env's unless ``agent`` sets it. ``uav-track train``
    without ``--preset`` uses :func:`~uav_track.training.presets.default_preset` instead of
    this function's "tracking".
    """
    preset = check_name("preset", preset)
    p = PRESET_TABLE[preset]
    env_cfg = EnvConfig(**check_known_fields(EnvConfig, {**p.env, **(env or {})}))
    agent_kw = {"obs_mode": env_cfg.obs_mode, **p.agent_fields(algo), **(agent or {})}
    return TrainConfig(agent=default_agent_config(algo, **agent_kw), env=env_cfg,
                       **check_known_fields(TrainConfig, {**p.train_fields(algo), **train}))
