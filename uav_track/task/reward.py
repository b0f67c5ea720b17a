"""Reward terms of N envs at once; each term is <= 0 and the reward is their sum."""

from __future__ import annotations

import numpy as np

REWARD_TERMS = {"zero_inside": ("distance",), "dense": ("distance", "velocity", "action"),
                "precise": ("distance", "velocity", "action", "precision")}
DENSE_VEL_WEIGHT = 0.1  # s: velocity error costs like 0.1 s of lag
DENSE_ACTION_WEIGHT = 0.01  # effort on the normalised action
PRECISION_WEIGHT = 0.05  # m
PRECISION_SCALE = 0.02  # m: below this the log term's slope (weight / scale = 2.5) dominates


def reward_terms(preset: str, distance: np.ndarray, vel_error_sq: np.ndarray,
                 action_sq: np.ndarray, success_radius: float) -> dict[str, np.ndarray]:
    """``"zero_inside"`` (the paper's): 0 inside the success radius, else minus the distance
    (m). ``"dense"``: minus the distance everywhere (so accuracy inside r still pays), minus
    a small velocity-error term and a small effort term. ``"precise"``: ``"dense"`` plus
    ``-0.05 log(1 + d / 0.02 m)``, which keeps paying for the last centimetres."""
    if preset == "zero_inside":
        return {"distance": np.where(distance < success_radius, 0.0, -distance)}
    terms = {
        "distance": -distance,
        "velocity": -DENSE_VEL_WEIGHT * np.sqrt(vel_error_sq),
        "action": -DENSE_ACTION_WEIGHT * action_sq,
    }
    if preset == "precise":
        # A cone -d has the same slope at 1 cm as at 1 m, and a critic fitted to it rounds
        # the tip off; the log term sharpens the tip (slope 3.5 in all at d = 0, 1.05 at 1 m).
        terms["precision"] = -PRECISION_WEIGHT * np.log1p(distance / PRECISION_SCALE)
    return terms


def failure_penalty(distance: np.ndarray, failed: np.ndarray,
                    gamma: float | None) -> np.ndarray | None:
    """On a failure step, minus the return of staying at that distance forever,
    ``-d / (1 - gamma)``: with rewards <= 0, ending the episode early never pays. None when
    ``gamma`` is None (the term is off)."""
    if gamma is None:
        return None
    return np.where(failed, -(distance / max(1.0 - gamma, 1e-3)), 0.0)
