"""Observation layouts shared by the env, the reference controller and the agents, and the
observations of N envs at once.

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

Action history (``action_history`` = k, 0 by default: off): any layout followed by the last k
normalised actions the env applied, newest first (3k entries in [-1, 1], unscaled; zeros
before the episode's first k steps). With delayed sensing (the realistic rung's latency) the
commands still in flight are part of the state; these entries let a policy see them.

Helpers here slice the last axis only, so they work on numpy arrays and torch tensors, one
observation or a batch.
"""

from __future__ import annotations

import numpy as np

from uav_track.names import OBS_MODES, check_name
from uav_track.targets.trajectories import WORKSPACE_HIGH, WORKSPACE_LOW

OBS_DIMS = {"state": 9, "error": 12, "error_integral": 15}
ERROR_LAYOUTS = ("error", "error_integral")  # both begin with the 12 error coordinates
assert tuple(OBS_DIMS) == OBS_MODES

POS_SCALE = 1.0  # m
VEL_SCALE = 1.0  # m/s
ACC_SCALE = 1.0  # m/s^2
INTEGRAL_LIMIT = 2.0  # m s per axis: 0.1 m of bias for 20 s
MAX_ACTION_HISTORY = 10  # past actions an observation may carry: 0.5 s at dt = 0.05 s


def check_obs_mode(obs_mode: str) -> str:
    """The canonical layout name ("paper" is accepted for "state"), or a ValueError."""
    return check_name("obs_mode", obs_mode)


def check_action_history(value, name: str = "action_history") -> int:
    """``value`` as an int in [0, MAX_ACTION_HISTORY], or a one-line ValueError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
            or not 0 <= value <= MAX_ACTION_HISTORY:
        raise ValueError(f"{name} must be an integer in [0, {MAX_ACTION_HISTORY}] (the past "
                         f"actions observed; 0: none), got {value!r}")
    return int(value)


def observation_dim(obs_mode: str, action_history: int = 0) -> int:
    """Entries of one observation: the layout's and 3 per past action."""
    return OBS_DIMS[check_obs_mode(obs_mode)] + 3 * check_action_history(action_history)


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


# Wide enough that only a step that already ends the episode (leaving the box, a crash) can
# reach them; observations are clipped to them so they stay in the space.
POS_BOUND = 20.0  # m around the box
VEL_BOUND = 50.0  # m/s
ACC_BOUND = 50.0  # m/s^2


_UNIT_SCALES = POS_SCALE == VEL_SCALE == ACC_SCALE == 1.0


def observation_bounds(obs_mode: str, action_history: int = 0
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of one observation, float64 (the past actions' bounds are +-1)."""
    if check_obs_mode(obs_mode) == "state":
        pos_lo, pos_hi = [WORKSPACE_LOW - POS_BOUND] * 3, [WORKSPACE_HIGH + POS_BOUND] * 3
        low = np.array(pos_lo + [-VEL_BOUND] * 3 + pos_lo)
        high = np.array(pos_hi + [VEL_BOUND] * 3 + pos_hi)
    else:
        span = WORKSPACE_HIGH - WORKSPACE_LOW + POS_BOUND
        high = np.array([span / POS_SCALE] * 3 + [2 * VEL_BOUND / VEL_SCALE] * 3
                        + [VEL_BOUND / VEL_SCALE] * 3 + [ACC_BOUND / ACC_SCALE] * 3)
        if obs_mode == "error_integral":
            high = np.concatenate((high, [INTEGRAL_LIMIT] * 3))
        low = -high
    assert low.shape == (OBS_DIMS[obs_mode],)
    if action_history:
        ones = np.ones(3 * check_action_history(action_history))
        low, high = np.concatenate((low, -ones)), np.concatenate((high, ones))
    return low, high


def action_history_of(obs_mode: str, low: np.ndarray, high: np.ndarray) -> int | None:
    """The past actions an observation space of bounds (``low``, ``high``) carries after
    layout ``obs_mode``, or None when it is not that layout with or without them (its
    size does not fit, or the extra entries are not bounded by +-1)."""
    low, high = np.asarray(low, np.float64), np.asarray(high, np.float64)
    d = OBS_DIMS[check_obs_mode(obs_mode)]
    extra, rest = divmod(low.shape[-1] - d, 3)
    if low.shape != high.shape or low.ndim != 1 or rest or not 0 <= extra <= MAX_ACTION_HISTORY:
        return None
    if extra and not (np.all(low[d:] == -1.0) and np.all(high[d:] == 1.0)):
        return None
    return extra


def observe(obs_mode: str, p: np.ndarray, v: np.ndarray, tp: np.ndarray, tv: np.ndarray,
            ta: np.ndarray, low: np.ndarray, high: np.ndarray,
            integral: np.ndarray | None = None, past_actions: np.ndarray | None = None
            ) -> np.ndarray:
    """(N, obs_dim) float32 observations from (N, 3) UAV and target states (and, for
    ``error_integral``, the (N, 3) integral of the position error; with an action history,
    the (N, 3k) past actions, newest first)."""
    if obs_mode == "state":
        raw = np.concatenate((p, v, tp), axis=1)
    elif _UNIT_SCALES:  # x / 1.0 is x: skip the divisions
        raw = np.concatenate((tp - p, tv - v, tv, ta), axis=1)
    else:
        raw = np.concatenate(((tp - p) / POS_SCALE, (tv - v) / VEL_SCALE, tv / VEL_SCALE,
                              ta / ACC_SCALE), axis=1)
    if obs_mode == "error_integral":
        raw = np.concatenate((raw, integral), axis=1)
    if past_actions is not None:
        raw = np.concatenate((raw, past_actions), axis=1)
    return np.clip(raw, low, high).astype(np.float32)


def row_dot(x: np.ndarray) -> np.ndarray:
    """Each row's squared norm, (N, k) -> (N,), with the bits of ``x[i] @ x[i]`` (a BLAS dot;
    ``np.linalg.norm`` rounds differently), so one env and N envs agree exactly."""
    return (x[:, None, :] @ x[:, :, None])[:, 0, 0]
