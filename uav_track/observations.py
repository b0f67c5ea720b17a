"""Observation layouts shared by the env, the reference controller and the agents.

``state``: the paper's 9-D state (Section 3): UAV position p (m), UAV velocity v (m/s) and
target position p* (m), unscaled.

``error``: 12-D error coordinates: (p* - p) / POS_SCALE, (v* - v) / VEL_SCALE,
v* / VEL_SCALE, a* / ACC_SCALE. The scales are SI units of 1, so values are O(1) over the
10 m workspace and a controller can read physical quantities back exactly.

``error_integral``: 15-D, ``error`` followed by the integral of the position error over the
episode, int_0^t (p* - p) dt (m s), clipped per axis to +-INTEGRAL_LIMIT (anti-windup). It is
the state a PID controller keeps; with it, a policy can cancel a steady bias it cannot see
in one frame (a wrong mass, a thrust offset). The env keeps the integral (reset to 0 at every
episode start), so the observation stays a Markov state.

Helpers here slice the last axis only, so they work on numpy arrays and torch tensors, one
observation or a batch.
"""

from __future__ import annotations

from uav_track.names import OBS_MODES, check_name

OBS_DIMS = {"state": 9, "error": 12, "error_integral": 15}
ERROR_LAYOUTS = ("error", "error_integral")  # both begin with the 12 error coordinates
assert tuple(OBS_DIMS) == OBS_MODES

POS_SCALE = 1.0  # m
VEL_SCALE = 1.0  # m/s
ACC_SCALE = 1.0  # m/s^2
INTEGRAL_LIMIT = 2.0  # m s per axis: 0.1 m of bias for 20 s


def check_obs_mode(obs_mode: str) -> str:
    """The canonical layout name ("paper" is accepted for "state"), or a ValueError."""
    return check_name("obs_mode", obs_mode)


def position_error(obs, obs_mode: str):
    """Target position minus UAV position (m), read from an observation (last axis)."""
    if check_obs_mode(obs_mode) == "state":
        return obs[..., 6:9] - obs[..., 0:3]
    return obs[..., 0:3] * POS_SCALE


def velocity_error(obs, obs_mode: str):
    """Target velocity minus UAV velocity (m/s); only the ``error`` layout carries it."""
    if check_obs_mode(obs_mode) == "state":
        raise ValueError("obs_mode 'state' does not observe the target velocity")
    return obs[..., 3:6] * VEL_SCALE
