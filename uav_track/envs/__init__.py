"""The tracking envs: :class:`TrackingEnv` (one, ``gymnasium.Env``) and
:class:`TrackingVectorEnv` (N, ``gymnasium.vector.VectorEnv``), both thin adaptors over
:class:`~uav_track.envs.core.TrackingCore`, whose defaults are :class:`EnvConfig`'s."""

from uav_track.envs.config import DEFAULT_FAILURE_GAMMA, FLIGHT_FIELDS, FLIGHT_START, EnvConfig
from uav_track.envs.core import DEFAULT_TRAJECTORY, TrackingCore
from uav_track.envs.sizes import MAX_NUM_ENVS, check_env_sizes
from uav_track.envs.tracking import TrackingEnv
from uav_track.envs.vector import TrackingVectorEnv

__all__ = ["DEFAULT_FAILURE_GAMMA", "DEFAULT_TRAJECTORY", "FLIGHT_FIELDS", "FLIGHT_START",
           "MAX_NUM_ENVS", "EnvConfig", "TrackingCore", "TrackingEnv", "TrackingVectorEnv",
           "check_env_sizes"]
