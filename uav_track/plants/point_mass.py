"""The paper's plant (Eq. 1): a point mass driven by the commanded acceleration."""

from __future__ import annotations

from typing import Any

import numpy as np

from uav_track.plants.base import Plant
from uav_track.plants.bounds import MAX_PROCESS_NOISE_STD, check_bounded

DEFAULT_NOISE_STD = 0.1  # m/s^2


class PointMassPlant(Plant):
    """Exact zero-order-hold double integrator plus Gaussian process noise.

    Over one step of ``dt`` the acceleration ``a + o_t`` is held constant, so
    ``p' = p + v dt + (a + o_t) dt^2 / 2`` and ``v' = v + (a + o_t) dt`` hold exactly: no
    integration error at any ``dt``. ``o_t ~ N(0, noise_std^2 I)`` (m/s^2) is the paper's noise
    term; it enters as an acceleration disturbance (a gust) so it perturbs position and
    velocity consistently. ``noise_std=0`` gives a deterministic plant; at most
    :data:`~uav_track.plants.bounds.MAX_PROCESS_NOISE_STD`.
    """

    def __init__(self, dt: float = 0.05, noise_std: float = DEFAULT_NOISE_STD) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.noise_std = check_bounded(
            "noise_std", noise_std, MAX_PROCESS_NOISE_STD, "m/s^2", "MAX_PROCESS_NOISE_STD"
        )
        self.dt = float(dt)
        self._p = np.zeros(3)
        self._v = np.zeros(3)
        self._rng = np.random.default_rng(0)

    def reset(self, position: np.ndarray, velocity: np.ndarray, rng: np.random.Generator) -> None:
        """Place the point mass; nothing is drawn per episode, so this returns None."""
        self._p = np.array(position, dtype=np.float64).reshape(3)
        self._v = np.array(velocity, dtype=np.float64).reshape(3)
        self._rng = rng

    def step(self, accel_cmd: np.ndarray) -> dict[str, Any]:
        a = accel_cmd
        if self.noise_std > 0:
            a = a + self._rng.normal(0.0, self.noise_std, 3)
        dt = self.dt
        self._p += self._v * dt + (0.5 * dt * dt) * a
        self._v += a * dt
        return {}

    @property
    def position(self) -> np.ndarray:
        return self._p.copy()

    @property
    def velocity(self) -> np.ndarray:
        return self._v.copy()
