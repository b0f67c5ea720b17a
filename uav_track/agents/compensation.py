"""The state-compensation component shared by CQAC and CDDPG (Section 2.2.2, Algorithm 1).

A base agent (QAC or DDPG) *holds* one of these when its algorithm is compensated; nothing
is copied. The component owns

- the C-Net C(s | omega^C) and, for CDDPG, the target TC-Net C'(s | omega^C');
- the compensation weight beta_t, which decays with the agent's env-step counter so the RL
  policy becomes dominant (Section 1): behaviour a_t = A(s_t) + beta_t C(s_t) + O_t (Eq. 15,
  Algorithm 1 line "Perform action");
- the C-Net's objective (the update backend, ``uav_track.agents.update``, takes the
  gradient steps). ``cnet_objective="target_difference"`` (default) is Section 3.1:
  "optimize the network with its tracking average error as the objective function ... the
  input of the network is the state after the UAV performs the action, and the output is the
  target difference". The C-Net regresses, on sampled next states s', onto the bounded
  observed error clip(k_p e_p(s') + k_d e_v(s'), -1, 1), a learned proportional(-derivative)
  guide read only from the observation (``uav_track.task.observation``; e_v = v* - v with
  obs_mode "error", -v with "state", which does not observe v*). ``"q_gradient"`` reads
  Eq. 18 literally: omega ascends Q(s, A(s) + beta C(s)) with A held fixed.

See docs/algorithms.md for why each reading was chosen.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import torch

from uav_track.agents.config import AgentConfig
from uav_track.agents.networks import CNet, ObsScaler
from uav_track.task.observation import ERROR_LAYOUTS, position_error, velocity_error


def compensation_weight(config: AgentConfig, step: int) -> float:
    """beta_t after ``step`` env steps: decays from comp_weight_start to comp_weight_end."""
    start, end = config.comp_weight_start, config.comp_weight_end
    if config.comp_decay == "constant":
        return start
    frac = min(1.0, step / config.comp_decay_steps)
    if config.comp_decay == "linear":
        return start + (end - start) * frac
    if start <= 0.0:
        return 0.0
    return start * (end / start) ** frac  # exponential: geometric interpolation


def soft_update(target: list[torch.Tensor], source: list[torch.Tensor], tau: float) -> None:
    """theta' <- tau theta + (1 - tau) theta' (Eq. 14), one fused call over all tensors."""
    with torch.no_grad():
        torch._foreach_lerp_(target, source, tau)


def make_adam(params: list[torch.Tensor], lr: float) -> torch.optim.Adam:
    """Adam with the fused CPU kernel: ~4x faster steps than the per-tensor loop here."""
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, ValueError):  # a torch build without the fused CPU kernel
        return torch.optim.Adam(params, lr=lr, foreach=True)


class Compensation:
    """C-Net (+ optional TC-Net), its optimiser and the beta schedule."""

    def __init__(self, obs_dim: int, act_dim: int, config: AgentConfig, scaler: ObsScaler,
                 generator: torch.Generator, use_target: bool) -> None:
        self.config = config
        self.cnet = CNet(obs_dim, act_dim, config.cnet_hidden, scaler, generator)
        self.params = list(self.cnet.parameters())
        self.cnet_target: CNet | None = None
        if use_target:
            # Algorithm 1: omega^C' <- omega^C at initialisation.
            self.cnet_target = copy.deepcopy(self.cnet).requires_grad_(False)
            self.target_params = list(self.cnet_target.parameters())
        self.optimizer = make_adam(self.params, config.cnet_lr)

    def weight(self, step: int) -> float:
        return compensation_weight(self.config, step)

    def mix(self, a_rl: torch.Tensor, cnet: Callable[[torch.Tensor], torch.Tensor],
            obs: torch.Tensor, beta: float) -> torch.Tensor:
        """The hybrid action: A + beta C (Eq. 15, "add") or (1 - beta) A + beta C ("convex").

        ``cnet`` is only called when beta > 0, so a faded compensation costs nothing.
        """
        if self.config.comp_mix == "convex":
            return a_rl if beta == 0.0 else (1.0 - beta) * a_rl + beta * cnet(obs)
        return a_rl if beta == 0.0 else a_rl + beta * cnet(obs)

    def target_difference(self, obs: torch.Tensor) -> torch.Tensor:
        """The C-Net's regression target, read from the observation only."""
        cfg = self.config
        target = cfg.cnet_gain * position_error(obs, cfg.obs_mode)
        if cfg.cnet_vel_gain > 0.0:
            if cfg.obs_mode in ERROR_LAYOUTS:
                e_v = velocity_error(obs, cfg.obs_mode)
            else:  # the paper state has v (indices 3-5) but not v*: damp towards rest
                e_v = -obs[..., 3:6]
            target = target + cfg.cnet_vel_gain * e_v
        return target.clamp(-1.0, 1.0)

    def grad_to_actor(self, grad: torch.Tensor, beta: float) -> torch.Tensor:
        """d loss / d A from d loss / d mix(A, C) (the backward of :meth:`mix` in A)."""
        if beta == 0.0 or self.config.comp_mix != "convex":
            return grad
        return grad * (1.0 - beta)

    def update_target(self, tau: float) -> None:
        """TC-Net update: Eq. 14's soft rule, or Eq. 19 read literally ("copy", see docs)."""
        if self.cnet_target is None:
            return
        soft_update(self.target_params, self.params,
                    1.0 if self.config.tcnet_update == "copy" else tau)

    def state_dict(self) -> dict[str, Any]:
        state = {"cnet": self.cnet.state_dict(),
                 "optimizer": copy.deepcopy(self.optimizer.state_dict())}
        if self.cnet_target is not None:
            state["cnet_target"] = self.cnet_target.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.cnet.load_state_dict(state["cnet"])
        self.optimizer.load_state_dict(state["optimizer"])
        if self.cnet_target is not None:
            self.cnet_target.load_state_dict(state["cnet_target"])
