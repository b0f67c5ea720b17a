"""uav-track: learn UAV trajectory-tracking controllers with deep reinforcement learning."""

from __future__ import annotations

from uav_track.viz.gl import select_gl_backend

select_gl_backend()  # before anything imports mujoco: it reads MUJOCO_GL once, at import

from gymnasium.envs.registration import register, registry  # noqa: E402

from uav_track.envs import TrackingEnv, TrackingVectorEnv  # noqa: E402
from uav_track.evaluation import evaluate  # noqa: E402
from uav_track.targets.trajectories import (  # noqa: E402
    AcceleratingHelix,
    Helix,
    Trajectory,
    make_trajectory,
)

__version__ = "0.1.0"

# One id per rung of the plant ladder; each also has a vector entry point, so
# gym.make_vec(id, num_envs=N) gives a TrackingVectorEnv.
ENV_IDS = {
    "point_mass": "UavTrack/PointMass-v1",
    "quadrotor_ideal": "UavTrack/QuadrotorIdeal-v1",
    "quadrotor": "UavTrack/Quadrotor-v1",
    "quadrotor_mismatch": "UavTrack/QuadrotorMismatch-v1",
}
# The 0.1 MDPs (no failure term; "quadrotor" was then the ideal rigid body), for one release.
LEGACY_ENV_IDS = {"UavTrack/PointMass-v0": "point_mass",
                  "UavTrack/Quadrotor-v0": "quadrotor_ideal"}

for _plant, _id in ENV_IDS.items():
    if _id not in registry:
        register(id=_id, entry_point="uav_track.envs:TrackingEnv",
                 vector_entry_point="uav_track.envs:TrackingVectorEnv", kwargs={"plant": _plant})
for _id, _plant in LEGACY_ENV_IDS.items():
    if _id not in registry:
        register(id=_id, entry_point="uav_track.envs:TrackingEnv",
                 vector_entry_point="uav_track.envs:TrackingVectorEnv",
                 kwargs={"plant": _plant, "failure_penalty_gamma": None})

__all__ = [
    "ENV_IDS",
    "LEGACY_ENV_IDS",
    "AcceleratingHelix",
    "Helix",
    "TrackingEnv",
    "TrackingVectorEnv",
    "Trajectory",
    "evaluate",
    "make_trajectory",
]
