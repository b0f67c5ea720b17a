"""The env's configuration and the one home of its defaults: :class:`EnvConfig`.

Every default of the tracking env lives in EnvConfig's fields: TrackingCore (so TrackingEnv,
TrackingVectorEnv and the registered ids), the reference controllers, evaluate and the CLI
read them here, so ``TrackingEnv(plant=p)`` is the env a default run on ``p`` trains on.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

from uav_track.config_checks import check_field_types
from uav_track.names import OBS_MODES, PLANTS, REWARDS, TASKS, canonical
from uav_track.targets.trajectories import TRAJECTORIES
from uav_track.task.envelope import ENVELOPES, auto_envelope
from uav_track.task.observation import check_action_history

# The failure term is the return of staying at the failure's distance forever at this
# discount: leaving never pays an agent whose own discount is at most it. 0.95 is the
# project's agents' discount, so theirs and an outside agent's term are one. At 0.99, SB3's
# default, leaving never pays SB3's agents either, but the five-times-larger term costs SAC
# most of its accuracy and keeps TD3 inside only a little more often (docs/learning.md, rows
# sb3_*_g99; chosen on tuning seeds 0-1), so it is an option, not the default.
DEFAULT_FAILURE_GAMMA = 0.95

FLIGHT_FIELDS = ("plant", "obs_mode", "dt", "a_max", "success_radius", "plant_kwargs",
                 "envelope", "action_history")
"""The fields that define the env a trained policy flies (:meth:`EnvConfig.env_kwargs`):
what evaluate, eval, video and the grids take from a run's config."""
FLIGHT_START = {"init_pos_std": 0.0, "time_limit": None}
"""How a flight (task "track") differs from the trained env besides: it flies the whole
target from its start point; a random start offset and an episode cut are training's."""


@dataclass(frozen=True)
class EnvConfig:
    """How the training env is built (keyword arguments of TrackingEnv)."""

    plant: str = "point_mass"
    """Plant: a rung of the ladder (uav_track.names.PLANTS): "point_mass" (the paper's Eq. 1),
    "quadrotor_ideal", "quadrotor" (the credible airframe), "quadrotor_mismatch" or
    "quadrotor_realistic" (sensing noise and latency, gusts, the Blackbird's every effect)."""
    task: str = "track"
    """"catch" (the paper's training episode, ends on success) or "track" (fly a path)."""
    trajectory: str = "random_helix"
    """Training target trajectory name (uav_track.targets.trajectories.TRAJECTORIES)."""
    obs_mode: str = "error"
    """Observation layout "state" (p, v, p*: the paper's 9-D state), "error" (p*-p, v*-v, v*,
    a*) or "error_integral" ("error" and the integral of p*-p)."""
    reward: str = "dense"
    """Reward: "zero_inside" (the paper's: 0 inside r, else -distance) or "dense"
    (-distance - ...)."""
    dt: float = 0.05
    """Agent step (s)."""
    a_max: float = 2.0
    """Action scale (m/s^2 per unit of normalised action) of the "box" envelope."""
    envelope: str = "auto"
    """Actuator envelope (uav_track.task.envelope): "box" (a_max per axis, the paper's) or
    "airframe" (the quadrotor's thrust and tilt limits, the same bound for every
    reference). "auto", the default, is "airframe" on ``quadrotor_realistic`` (realistic
    flight uses the whole envelope) and "box" on every other rung; a config holds the
    resolved name."""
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
    action_history: int = 0
    """Past actions the observation ends with (0-10; 0: none): the last k normalised
    actions applied, newest first, which sensing latency makes informative
    (uav_track.task.observation)."""

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("obs_mode", "reward"):  # the 0.1 spellings
            object.__setattr__(self, name, canonical(name, getattr(self, name)))
        if self.envelope == "auto":
            object.__setattr__(self, "envelope", auto_envelope(self.plant))
        for name, options in (("plant", PLANTS), ("task", TASKS), ("obs_mode", OBS_MODES),
                              ("reward", REWARDS), ("trajectory", tuple(TRAJECTORIES)),
                              ("envelope", ENVELOPES)):
            if getattr(self, name) not in options:
                raise ValueError(f"EnvConfig.{name}={getattr(self, name)!r}; choose one of "
                                 f"{', '.join(options)}")
        check_action_history(self.action_history, "EnvConfig.action_history")
        if self.max_episode_steps < 1:
            raise ValueError("EnvConfig.max_episode_steps must be >= 1, got "
                             f"{self.max_episode_steps!r}")
        lo_hi = self.catch_distance
        if len(lo_hi) != 2 or not 0 < lo_hi[0] <= lo_hi[1]:
            raise ValueError(f"EnvConfig.catch_distance must be (low, high) with 0 < low <= "
                             f"high, got {lo_hi!r}")

    def env_args(self, failure_penalty_gamma: float | None = DEFAULT_FAILURE_GAMMA
                 ) -> dict[str, Any]:
        """Every keyword argument of the env this config describes: its episodes are cut at
        ``max_episode_steps`` ("track" included, for more varied starts per env step), with
        the failure term at ``failure_penalty_gamma`` (None: off)."""
        args = {f.name: getattr(self, f.name) for f in fields(self)}
        args.update(plant_kwargs=dict(self.plant_kwargs),
                    catch_distance=tuple(self.catch_distance),
                    time_limit=self.max_episode_steps, failure_penalty_gamma=failure_penalty_gamma)
        return args

    def make(self, num_envs: int = 1,
             failure_penalty_gamma: float | None = DEFAULT_FAILURE_GAMMA) -> Any:
        """The training env: a TrackingVectorEnv of ``num_envs`` (one env is a vector of
        one), see :meth:`env_args`."""
        from uav_track.envs import TrackingVectorEnv

        return TrackingVectorEnv(num_envs, **self.env_args(failure_penalty_gamma))

    def make_single(self, failure_penalty_gamma: float | None = DEFAULT_FAILURE_GAMMA) -> Any:
        """One :class:`~uav_track.envs.TrackingEnv` like :meth:`make`'s envs (a gymnasium.Env
        for outside agents such as Stable-Baselines3)."""
        from uav_track.envs import TrackingEnv

        return TrackingEnv(**self.env_args(failure_penalty_gamma))

    def env_kwargs(self, plant: str | None = None) -> dict[str, Any]:
        """The env arguments a flight of a policy trained here takes, for
        :func:`uav_track.evaluation.evaluate` and videos: :data:`FLIGHT_FIELDS` and
        :data:`FLIGHT_START`; with ``plant`` another rung, only the plant_kwargs that rung
        takes."""
        kwargs = dict(self.plant_kwargs)
        if plant is not None and plant != self.plant:
            from uav_track.plants import plant_arguments

            takes = plant_arguments(plant)
            kwargs = {k: v for k, v in kwargs.items() if k in takes}
        out = {name: getattr(self, name) for name in FLIGHT_FIELDS}
        out.update(plant=plant or self.plant, plant_kwargs=kwargs, **FLIGHT_START)
        return out
