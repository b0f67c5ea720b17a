"""Actor, critic and C-Net (Section 3.1, Figs. 4 and 5).

- Critic Q(s, a): the state and the action go through separate hidden layers first and are
  joined ("fully connected through the last hidden layer") before the scalar output; with
  the default two branch layers plus the joint layer that is the paper's three hidden layers.
- Actor A(s): fully connected, tanh output in [-1, 1]^act_dim.
- C-Net C(s): three fully connected hidden layers, tanh output (the compensation is an action
  in the same normalised units).

All weights are drawn from an explicit ``torch.Generator`` so that an agent's seed fixes them
without touching torch's global RNG. Hidden layers use PyTorch's default Linear init; output
layers use U(-3e-3, 3e-3) as in Lillicrap et al. (2016), so the untrained actor, critic and
C-Net start near zero.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

FINAL_INIT = 3e-3


class ObsScaler(nn.Module):
    """Fixed affine map (obs - offset) / scale; identity where the bounds are not finite."""

    def __init__(self, low: np.ndarray | None = None, high: np.ndarray | None = None,
                 dim: int | None = None) -> None:
        super().__init__()
        if low is None or high is None:
            assert dim is not None
            offset, scale = np.zeros(dim), np.ones(dim)
        else:
            low, high = np.asarray(low, np.float64), np.asarray(high, np.float64)
            finite = np.isfinite(low) & np.isfinite(high) & (high > low)
            offset = np.where(finite, 0.5 * (low + high), 0.0)
            scale = np.where(finite, 0.5 * (high - low), 1.0)
        self.register_buffer("offset", torch.as_tensor(offset, dtype=torch.float32))
        self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32))
        self._refresh()

    def _refresh(self) -> None:
        # The hand-written passes skip an identity map (exactly x) to save two ops a layer.
        self.identity = bool(torch.all(self.offset == 0) and torch.all(self.scale == 1))

    def _load_from_state_dict(self, *args, **kwargs) -> None:
        super()._load_from_state_dict(*args, **kwargs)
        self._refresh()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.offset) / self.scale


class ErrorLog(nn.Module):
    """Fixed map of an ``error`` observation that magnifies small errors: each position and
    velocity error x becomes sign(x) log(1 + |x| / s), slope 1/s at zero and logarithmic far
    out; the target's velocity and acceleration pass unchanged. A raw 1 cm error is 1 % of a
    1 m one and hard for a ReLU net to resolve; here it is 20 % of an input unit."""

    identity = False

    def __init__(self, pos_scale: float = 0.05, vel_scale: float = 0.1) -> None:
        super().__init__()
        s = [pos_scale] * 3 + [vel_scale] * 3
        self.register_buffer("inv_scale", torch.tensor([1.0 / x for x in s]))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        e = obs[..., :6]
        e = torch.sign(e) * torch.log1p(e.abs() * self.inv_scale)
        return torch.cat((e, obs[..., 6:]), dim=-1)


def _mlp(sizes: Sequence[int]) -> list[nn.Module]:
    layers: list[nn.Module] = []
    for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(n_in, n_out), nn.ReLU()]
    return layers


def init_weights(module: nn.Module, final: nn.Linear, generator: torch.Generator) -> None:
    """PyTorch's default Linear init, drawn from ``generator``; small uniform output layer."""
    for m in module.modules():
        if isinstance(m, nn.Linear):
            if m is final:
                nn.init.uniform_(m.weight, -FINAL_INIT, FINAL_INIT, generator=generator)
                nn.init.uniform_(m.bias, -FINAL_INIT, FINAL_INIT, generator=generator)
            else:
                nn.init.kaiming_uniform_(m.weight, a=math.sqrt(5), generator=generator)
                bound = 1.0 / math.sqrt(m.in_features)
                nn.init.uniform_(m.bias, -bound, bound, generator=generator)


class Actor(nn.Module):
    """A(s | theta^A): fully connected, tanh output."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int], scaler: ObsScaler,
                 generator: torch.Generator) -> None:
        super().__init__()
        self.scaler = scaler
        out = nn.Linear(hidden[-1], act_dim)
        self.net = nn.Sequential(*_mlp([obs_dim, *hidden]), out, nn.Tanh())
        init_weights(self, out, generator)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(self.scaler(obs))


# The C-Net has the actor's shape (state in, bounded action out): Section 3.1 / Fig. 5.
class CNet(Actor):
    """C(s | omega^C): three fully connected hidden layers, tanh output (a compensation)."""


class Critic(nn.Module):
    """Q(s, a | theta^Q) with separate state and action branches joined at the last layer."""

    def __init__(self, obs_dim: int, act_dim: int, state_hidden: Sequence[int],
                 action_hidden: Sequence[int], joint_hidden: int, scaler: ObsScaler,
                 generator: torch.Generator) -> None:
        super().__init__()
        self.scaler = scaler
        self.state_branch = nn.Sequential(*_mlp([obs_dim, *state_hidden]))
        # An empty action branch feeds the raw action to the joint layer (Lillicrap et al.).
        self.action_branch = nn.Sequential(*_mlp([act_dim, *action_hidden]))
        a_out = action_hidden[-1] if len(action_hidden) else act_dim
        out = nn.Linear(joint_hidden, 1)
        self.joint = nn.Sequential(
            nn.Linear(state_hidden[-1] + a_out, joint_hidden), nn.ReLU(), out
        )
        init_weights(self, out, generator)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        h = torch.cat([self.state_branch(self.scaler(obs)), self.action_branch(act)], dim=-1)
        return self.joint(h).squeeze(-1)
