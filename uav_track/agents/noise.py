"""Exploration noise in normalised action units, drawn from a numpy Generator.

``OUNoise`` is the paper's Ornstein-Uhlenbeck process (Section 3.1), discretised per agent
step as x <- x + theta (mu - x) + sigma N(0, 1); ``GaussianNoise`` is i.i.d. N(0, sigma^2).
Both expose ``sigma`` (the trainer anneals it), ``reset()`` at episode start, and
``state_dict()``/``load_state_dict()`` that cover the process state and the generator.
``resize(n)`` makes a draw an (n, dim) array, one independent row per parallel env;
``reset(rows)`` then restarts only the envs whose episodes ended.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np


class GaussianNoise:
    """Independent zero-mean Gaussian noise with standard deviation ``sigma``."""

    def __init__(self, dim: int, sigma: float, rng: np.random.Generator) -> None:
        self.dim, self.sigma, self.rng = dim, float(sigma), rng
        self.shape: tuple[int, ...] = (dim,)

    def resize(self, n: int | None) -> None:
        """Draw (n, dim) arrays for n parallel envs; ``None`` back to one (dim,) draw."""
        self.shape = (self.dim,) if n is None else (int(n), self.dim)
        self.reset()

    def reset(self, rows: np.ndarray | None = None) -> None:
        pass

    def __call__(self) -> np.ndarray:
        return self.sigma * self.rng.standard_normal(self.shape)

    def state_dict(self) -> dict[str, Any]:
        return {"sigma": self.sigma, "rng": copy.deepcopy(self.rng.bit_generator.state)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.sigma = float(state["sigma"])
        self.rng.bit_generator.state = copy.deepcopy(state["rng"])


class OUNoise(GaussianNoise):
    """Ornstein-Uhlenbeck process, mean ``mu`` (0), reversion ``theta`` per step."""

    def __init__(self, dim: int, sigma: float, rng: np.random.Generator, theta: float = 0.15,
                 mu: float = 0.0) -> None:
        super().__init__(dim, sigma, rng)
        self.theta, self.mu = float(theta), float(mu)
        self.x = np.full(dim, self.mu)

    def reset(self, rows: np.ndarray | None = None) -> None:
        if rows is None or len(self.shape) == 1:
            self.x = np.full(self.shape, self.mu)
        else:
            self.x[rows] = self.mu

    def __call__(self) -> np.ndarray:
        self.x = self.x + self.theta * (self.mu - self.x) + self.sigma * self.rng.standard_normal(
            self.shape
        )
        return self.x.copy()

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "x": self.x.copy()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        x = np.array(state["x"], dtype=np.float64)
        if x.shape != self.shape:
            raise ValueError(f"noise state has shape {x.shape}, this agent draws {self.shape}: "
                             "call set_num_envs with the run's num_envs before loading")
        self.x = x


class ZeroNoise(GaussianNoise):
    """No exploration noise (keeps the same interface)."""

    def __call__(self) -> np.ndarray:
        return np.zeros(self.shape)


def make_noise(kind: str, dim: int, sigma: float, theta: float,
               rng: np.random.Generator) -> GaussianNoise:
    if kind == "ou":
        return OUNoise(dim, sigma, rng, theta=theta)
    if kind == "gaussian":
        return GaussianNoise(dim, sigma, rng)
    if kind == "none":
        return ZeroNoise(dim, 0.0, rng)
    raise ValueError(f"unknown noise {kind!r}; choose 'ou', 'gaussian' or 'none'")
