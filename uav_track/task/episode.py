"""Episode starts and failure causes, one env per call (starts) or N at once (failures)."""

from __future__ import annotations

import numpy as np

from uav_track.targets.trajectories import WORKSPACE_HIGH, WORKSPACE_LOW, WORKSPACE_MARGIN


def catch_start(p_target: np.ndarray, rng: np.random.Generator,
                catch_distance: tuple[float, float]) -> np.ndarray:
    """A start at rest 1-4 m (``catch_distance``) from the target, in a random direction,
    inside the box (rejection sampling from ``rng``)."""
    lo, hi = WORKSPACE_LOW + WORKSPACE_MARGIN, WORKSPACE_HIGH - WORKSPACE_MARGIN
    for _ in range(100):
        u = rng.standard_normal(3)
        u /= np.linalg.norm(u) + 1e-12
        p0 = p_target + rng.uniform(*catch_distance) * u
        if np.all(p0 >= lo) and np.all(p0 <= hi):
            return p0
    return np.clip(p0, lo, hi)  # target hugging a corner: start as far as the box allows


def track_start(p_target: np.ndarray, rng: np.random.Generator,
                init_pos_std: float) -> np.ndarray:
    """The trajectory's start plus Gaussian noise of ``init_pos_std`` m per axis."""
    p0 = p_target + init_pos_std * rng.standard_normal(3)
    return np.clip(p0, WORKSPACE_LOW + 1e-3, WORKSPACE_HIGH - 1e-3)


def classify_failures(p: np.ndarray, v: np.ndarray,
                      plant_failures: list[str | None]) -> list[str | None]:
    """Each env's failure cause after a step: the plant's own fault first, then
    "unstable" (a non-finite state) or "out_of_bounds" (outside [0, 10]^3 m)."""
    out = list(plant_failures)
    # Every env inside and finite (NaN fails the comparisons): the common case, in 3 calls.
    if WORKSPACE_LOW <= p.min() and p.max() <= WORKSPACE_HIGH and np.isfinite(v).all():
        return out
    inside = (p.min(axis=1) >= WORKSPACE_LOW) & (p.max(axis=1) <= WORKSPACE_HIGH)
    finite = np.isfinite(p).all(axis=1) & np.isfinite(v).all(axis=1)
    for i in np.flatnonzero(~(finite & inside)):
        if not finite[i]:
            out[i] = out[i] or "unstable"
        elif out[i] is None:
            out[i] = "out_of_bounds"
    return out
