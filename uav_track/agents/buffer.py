"""Preallocated replay buffer (numpy storage, torch mini-batches).

``terminated`` and ``truncated`` are stored apart: the TD target bootstraps through a
time-limit cut (``truncated``) and only stops at a true terminal state, i.e. it uses
``1 - terminated`` and never ``1 - (terminated or truncated)`` (Pardo et al. 2018; SB3's
``handle_timeout_termination``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch


class Batch(NamedTuple):
    """A mini-batch of transitions as float32 tensors (leading axis = batch)."""

    obs: torch.Tensor
    act: torch.Tensor
    rew: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor


_FIELDS = ("obs", "act", "rew", "next_obs", "terminated", "truncated")


class ReplayBuffer:
    """Ring buffer of ``capacity`` transitions, sampled uniformly with a numpy Generator."""

    def __init__(self, capacity: int, obs_dim: int, act_dim: int) -> None:
        if capacity <= 0:
            raise ValueError(f"buffer capacity must be positive, got {capacity}")
        self.capacity = int(capacity)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.act = np.zeros((capacity, act_dim), np.float32)
        self.rew = np.zeros(capacity, np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.terminated = np.zeros(capacity, np.float32)
        self.truncated = np.zeros(capacity, np.float32)
        self.ptr = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, act: np.ndarray, rew: float, next_obs: np.ndarray,
            terminated: bool, truncated: bool) -> None:
        i = self.ptr
        self.obs[i] = obs
        self.act[i] = act
        self.rew[i] = rew
        self.next_obs[i] = next_obs
        self.terminated[i] = float(terminated)
        self.truncated[i] = float(truncated)
        self.ptr = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def add_batch(self, obs: np.ndarray, act: np.ndarray, rew: np.ndarray,
                  next_obs: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> None:
        """Store n transitions (leading axis) in env order, as n calls of :meth:`add` would."""
        n = len(obs)
        if n == 1:  # one env: plain row writes, a third of the cost of the fancy indexing
            i = self.ptr
            for f, value in zip(_FIELDS, (obs, act, rew, next_obs, terminated, truncated),
                                strict=True):
                getattr(self, f)[i] = value[0]
            self.ptr = (i + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)
            return
        idx = (self.ptr + np.arange(n)) % self.capacity
        if n > self.capacity:  # only the newest ``capacity`` survive, as with n adds
            idx, keep = idx[-self.capacity:], slice(n - self.capacity, n)
        else:
            keep = slice(None)
        for f, value in zip(_FIELDS, (obs, act, rew, next_obs, terminated, truncated),
                            strict=True):
            getattr(self, f)[idx] = np.asarray(value, np.float32)[keep]
        self.ptr = (self.ptr + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def _batch(self, idx: np.ndarray) -> Batch:
        # Fancy indexing copies, so from_numpy wraps fresh arrays without another copy.
        return Batch(*(torch.from_numpy(getattr(self, f)[idx]) for f in _FIELDS))

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        return self._batch(rng.integers(0, self.size, size=batch_size))

    def latest(self, n: int) -> Batch:
        """The ``n`` newest transitions (fewer if the buffer holds fewer), oldest first."""
        n = min(n, self.size)
        if n == 0:
            raise ValueError("the buffer holds no transitions yet")
        return self._batch((self.ptr - n + np.arange(n)) % self.capacity)

    def state_dict(self) -> dict[str, Any]:
        # Only the filled rows, in storage order, so a checkpoint scales with the data held.
        return {"capacity": self.capacity, "ptr": self.ptr, "size": self.size,
                **{f: getattr(self, f)[: self.size].copy() for f in _FIELDS}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["capacity"] != self.capacity:
            raise ValueError(
                f"buffer capacity mismatch: checkpoint {state['capacity']}, here {self.capacity}"
            )
        self.ptr, self.size = int(state["ptr"]), int(state["size"])
        for f in _FIELDS:
            getattr(self, f)[: self.size] = state[f]
