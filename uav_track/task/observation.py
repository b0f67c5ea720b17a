"""Observations of N envs at once (layouts: :mod:`uav_track.observations`)."""

from __future__ import annotations

import numpy as np

from uav_track.observations import (
    ACC_SCALE,
    INTEGRAL_LIMIT,
    OBS_DIMS,
    POS_SCALE,
    VEL_SCALE,
    check_obs_mode,
)
from uav_track.trajectories import WORKSPACE_HIGH, WORKSPACE_LOW

# Wide enough that only a step that already ends the episode (leaving the box, a crash) can
# reach them; observations are clipped to them so they stay in the space.
POS_BOUND = 20.0  # m around the box
VEL_BOUND = 50.0  # m/s
ACC_BOUND = 50.0  # m/s^2


_UNIT_SCALES = POS_SCALE == VEL_SCALE == ACC_SCALE == 1.0


def observation_bounds(obs_mode: str) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of one observation, float64."""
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
    return low, high


def observe(obs_mode: str, p: np.ndarray, v: np.ndarray, tp: np.ndarray, tv: np.ndarray,
            ta: np.ndarray, low: np.ndarray, high: np.ndarray,
            integral: np.ndarray | None = None) -> np.ndarray:
    """(N, obs_dim) float32 observations from (N, 3) UAV and target states (and, for
    ``error_integral``, the (N, 3) integral of the position error)."""
    if obs_mode == "state":
        raw = np.concatenate((p, v, tp), axis=1)
    elif _UNIT_SCALES:  # x / 1.0 is x: skip the divisions
        raw = np.concatenate((tp - p, tv - v, tv, ta), axis=1)
    else:
        raw = np.concatenate(((tp - p) / POS_SCALE, (tv - v) / VEL_SCALE, tv / VEL_SCALE,
                              ta / ACC_SCALE), axis=1)
    if obs_mode == "error_integral":
        raw = np.concatenate((raw, integral), axis=1)
    return np.clip(raw, low, high).astype(np.float32)


def row_dot(x: np.ndarray) -> np.ndarray:
    """Each row's squared norm, (N, k) -> (N,), with the bits of ``x[i] @ x[i]`` (a BLAS dot;
    ``np.linalg.norm`` rounds differently), so one env and N envs agree exactly."""
    return (x[:, None, :] @ x[:, :, None])[:, 0, 0]
