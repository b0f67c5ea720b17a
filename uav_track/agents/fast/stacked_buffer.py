"""K replay buffers of one capacity in one array: the buffers of an
:class:`~uav_track.agents.fast.batched.AgentBatch`, sampled all at once with each seed's own
generator."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from uav_track.agents.buffer import _FIELDS, Batch


class StackedBuffer:
    """K :class:`~uav_track.agents.buffer.ReplayBuffer` s of one capacity in (K, capacity,
    dim) arrays; every seed stores one step of its N envs at a time, so the K share their
    fill level and write position."""

    def __init__(self, k: int, capacity: int, obs_dim: int, act_dim: int) -> None:
        self.k, self.capacity = k, capacity
        dims = {"obs": obs_dim, "act": act_dim, "next_obs": obs_dim}
        self.arrays = {f: np.zeros((k, capacity, dims[f]) if f in dims else (k, capacity),
                                   np.float32) for f in _FIELDS}
        self.ptr = self.size = 0
        self._base = (np.arange(k) * capacity)[:, None]  # row offsets in the flat view
        self._flat = {f: a.reshape(k * capacity, *a.shape[2:]) for f, a in self.arrays.items()}

    def add_batch(self, values: Sequence[np.ndarray]) -> None:
        """Store (K, n, ...) fields in ``_FIELDS`` order, as n ``ReplayBuffer.add`` s per seed."""
        n = values[0].shape[1]
        idx = (self.ptr + np.arange(n)) % self.capacity
        keep = slice(max(0, n - self.capacity), n)
        for f, v in zip(_FIELDS, values, strict=True):
            self.arrays[f][:, idx[keep]] = v[:, keep]
        self.ptr = (self.ptr + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, rngs: Sequence[np.random.Generator]) -> Batch:
        """Seed k's ``ReplayBuffer.sample`` with its generator, all K at once: (K, B, ...)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = np.stack([rng.integers(0, self.size, size=batch_size) for rng in rngs])
        flat = idx + self._base
        return Batch(*(torch.from_numpy(self._flat[f][flat]) for f in _FIELDS))

    def latest(self, n: int) -> Batch:
        """Every seed's ``ReplayBuffer.latest(n)``: (K, n, ...)."""
        n = min(n, self.size)
        if n == 0:
            raise ValueError("the buffer holds no transitions yet")
        idx = (self.ptr - n + np.arange(n)) % self.capacity
        return Batch(*(torch.from_numpy(self.arrays[f][:, idx]) for f in _FIELDS))

    def state_dict(self, i: int) -> dict[str, Any]:
        """Seed ``i``'s ``ReplayBuffer.state_dict()``."""
        return {"capacity": self.capacity, "ptr": self.ptr, "size": self.size,
                **{f: self.arrays[f][i, : self.size].copy() for f in _FIELDS}}

    def load(self, i: int, state: dict[str, Any]) -> None:
        self.ptr, self.size = int(state["ptr"]), int(state["size"])
        for f in _FIELDS:
            self.arrays[f][i, : self.size] = state[f]
