"""Reward terms of N envs at once; each term is <= 0 and the reward is their sum."""

from __future__ import annotations

import numpy as np

REWARD_TERMS = {"zero_inside": ("distance",), "dense": ("distance", "velocity", "action"),
                "precise": ("distance", "velocity", "action", "precision"),
                "log": ("log_distance", "velocity", "action")}
DENSE_VEL_WEIGHT = 0.1  # s: velocity error costs like 0.1 s of lag
DENSE_ACTION_WEIGHT = 0.01  # effort on the normalised action
PRECISION_WEIGHT = 0.05  # m
PRECISION_SCALE = 0.02  # m: below this the log term's slope (weight / scale = 2.5) dominates
LOG_SCALE = 0.05  # m: "log" preset's distance scale (slope 20 per m at zero, 0.2 at 5 m)


def reward_terms(preset: str, distance: np.ndarray, vel_error_sq: np.ndarray,
                 action_sq: np.ndarray, success_radius: float) -> dict[str, np.ndarray]:
    """``"zero_inside"`` (the paper's): 0 inside the success radius, else minus the distance
    (m). ``"dense"``: minus the distance everywhere (so accuracy inside r still pays), minus
    a small velocity-error term and a small effort term. ``"precise"``: ``"dense"`` plus
    ``-0.05 log(1 + d / 0.02 m)``, which keeps paying for the last centimetres. ``"log"``:
    ``"dense"`` with ``-log(1 + d / 0.05 m)`` for ``-d``: a 1 cm and a 5 cm error differ by
    0.5 per step, as 0.6 m and 1 m do, where ``-d`` separates them by 0.04. A critic
    resolves the return to a share of its range; this range puts centimetres inside it."""
    if preset == "zero_inside":
        return {"distance": np.where(distance < success_radius, 0.0, -distance)}
    terms = ({"log_distance": -np.log1p(distance / LOG_SCALE)} if preset == "log"
             else {"distance": -distance})
    terms["velocity"] = -DENSE_VEL_WEIGHT * np.sqrt(vel_error_sq)
    terms["action"] = -DENSE_ACTION_WEIGHT * action_sq
    if preset == "precise":
        # A cone -d has the same slope at 1 cm as at 1 m, and a critic fitted to it rounds
        # the tip off; the log term sharpens the tip (slope 3.5 in all at d = 0, 1.05 at 1 m).
        terms["precision"] = -PRECISION_WEIGHT * np.log1p(distance / PRECISION_SCALE)
    return terms


def distance_cost(terms: dict[str, np.ndarray], distance: np.ndarray) -> np.ndarray:
    """What a step at this distance costs: d ("zero_inside", "dense"; the former's 0 inside
    r does not apply, a failure is outside), d plus the precision term ("precise"), the log
    term ("log")."""
    cost = -terms["log_distance"] if "log_distance" in terms else distance
    if "precision" in terms:
        cost = cost - terms["precision"]
    return cost


def failure_penalty(cost: np.ndarray, failed: np.ndarray,
                    gamma: float | None) -> np.ndarray | None:
    """On a failure step, minus the return of staying at that distance forever,
    ``-cost / (1 - gamma)`` with ``cost`` the step's :func:`distance_cost`: with rewards
    <= 0, ending the episode early never pays. None when ``gamma`` is None (the term is
    off)."""
    if gamma is None:
        return None
    return np.where(failed, -(cost / max(1.0 - gamma, 1e-3)), 0.0)
