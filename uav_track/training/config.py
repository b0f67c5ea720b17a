"""The run's configuration: the whole run (TrainConfig), the presets and
:func:`default_config`; how the env is built is :class:`~uav_track.envs.config.EnvConfig`
(re-exported here), the home of every env default."""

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
from uav_track.envs.config import EnvConfig
from uav_track.envs.core import episode_horizon
from uav_track.envs.sizes import check_env_sizes
from uav_track.evaluation import check_flight
from uav_track.names import check_name
from uav_track.targets.trajectories import TRAJECTORIES, make_trajectory
from uav_track.training.presets import PRESET_TABLE, preset_env

DERIVED_AGENT_FIELDS = ("obs_mode",)
"""AgentConfig fields a TrainConfig takes from its env (env.obs_mode): stored there only."""

MAX_TOTAL_STEPS = 10**9
"""Ceiling of TrainConfig.total_steps: the paper's runs take 3e4 steps, and 1e9 is already
days of CPU at the fastest rate measured here (~1e4 steps/s, parallel envs) and a metrics.csv
of millions of rows; a larger value is a typo, refused before a run that never ends."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run: env, agent and the loop's own settings."""

    agent: AgentConfig = field(default_factory=AgentConfig)
    """Agent hyperparameters. Its obs_mode is the env's (env.obs_mode, the one stored: to_dict
    leaves the agent's out and from_dict takes it from the env; DERIVED_AGENT_FIELDS)."""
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
                f"{self.env.obs_mode!r}; they must match (the agent reads the env's "
                "observations: set env.obs_mode, train --obs-mode, only)"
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
        """The fields as plain data (config.json, checkpoints), each once: the agent's
        obs_mode is the env's, stored as env.obs_mode only."""
        data = dataclasses.asdict(self)
        for name in DERIVED_AGENT_FIELDS:
            del data["agent"][name]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """The config :meth:`to_dict` wrote; also a dict from before it left out
        agent.obs_mode (which must then equal env.obs_mode)."""
        data = check_known_fields(cls, data)
        for part in ("agent", "env"):
            if part not in data:
                raise ValueError(f"TrainConfig needs an {part!r} section")
        env = EnvConfig(**check_known_fields(EnvConfig, data.pop("env")))
        agent_data = check_known_fields(AgentConfig, data.pop("agent"))
        derived = {name: getattr(env, name) for name in DERIVED_AGENT_FIELDS}
        agent = AgentConfig.from_dict({**derived, **agent_data})
        return cls(agent=agent, env=env, **data)


PRESET_ENV: dict[str, dict[str, Any]] = {name: preset_env(name) for name in PRESET_TABLE}
"""Each preset's EnvConfig fields (what a reference controller's grid run needs)."""


def default_config(algo: str = "cddpg", preset: str = "tracking", *,
                   agent: dict[str, Any] | None = None, env: dict[str, Any] | None = None,
                   **train: Any) -> TrainConfig:
    """A validated TrainConfig: preset ``preset``'s env, agent and loop fields
    (:mod:`uav_track.training.presets`) over the tuned agent defaults, then the overrides.

    The agent's obs_mode is the env's (one ``agent`` sets must equal it). ``uav-track train``
    without ``--preset`` uses :func:`~uav_track.training.presets.default_preset` instead of
    this function's "tracking".
    """
    preset = check_name("preset", preset)
    p = PRESET_TABLE[preset]
    env_cfg = EnvConfig(**check_known_fields(EnvConfig, {**p.env, **(env or {})}))
    agent_kw = {"obs_mode": env_cfg.obs_mode, **p.agent_fields(algo), **(agent or {})}
    return TrainConfig(agent=default_agent_config(algo, **agent_kw), env=env_cfg,
                       **check_known_fields(TrainConfig, {**p.train_fields(algo), **train}))
