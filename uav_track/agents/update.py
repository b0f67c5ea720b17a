"""How an agent's update is computed: the schedule, and the autograd backend.

Every backend runs the same schedule (:meth:`UpdateBackend.update`): the TD target, a critic
step (two with ``twin_critics``), an actor step when the agent says (from ``actor_starts`` on,
every ``policy_delay``-th update), a C-Net step while beta > 0. The TD target's parts shared
by every backend (target smoothing noise) are drawn here, so the backends see the same
numbers. A backend says how each step's gradients are found:

- :class:`AutogradUpdate` (here): ``loss.backward()`` and ``Adam.step()``, the textbook form
  of Eq. 11-19, on torch's public API only;
- :class:`uav_track.agents.fast.FastUpdate` (the default): hand-written backward passes and
  a direct fused Adam call, the same bits 1.35-2x faster (tests/test_backprop.py).

``AgentConfig.update_backend`` picks one. The target-network updates (Eq. 14, 19) are the
agent's, the same call whatever the backend.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from uav_track.agents.buffer import Batch
from uav_track.agents.compensation import Compensation
from uav_track.agents.config import AgentConfig
from uav_track.agents.networks import Actor, Critic


class UpdateBackend:
    """The nets and optimisers an update moves, and the order it moves them in."""

    name: str

    def __init__(self, config: AgentConfig, actor: Actor, critic: Critic,
                 actor_opt: torch.optim.Adam, critic_opt: torch.optim.Adam,
                 comp: Compensation | None, actor_target: Actor | None = None,
                 critic_target: Critic | None = None, *, critic2: Critic | None = None,
                 critic2_opt: torch.optim.Adam | None = None,
                 critic2_target: Critic | None = None,
                 generator: torch.Generator | None = None) -> None:
        self.config, self.comp = config, comp
        self.actor, self.critic = actor, critic
        self.actor_opt, self.critic_opt = actor_opt, critic_opt
        self.actor_params = list(actor.parameters())
        self.critic_params = list(critic.parameters())
        # The TD target's nets: the targets, or the online nets for QAC (it has none).
        self.actor_next = actor if actor_target is None else actor_target
        self.critic_next = critic if critic_target is None else critic_target
        # twin_critics: critic 2, its optimiser and target (None without the option).
        self.critic2, self.critic2_opt, self.critic2_next = critic2, critic2_opt, critic2_target
        self.critic2_params = [] if critic2 is None else list(critic2.parameters())
        self.generator = generator  # draws target_noise; the agent's seeded torch generator
        if config.target_noise > 0.0 and generator is None:
            raise ValueError("target_noise needs the agent's torch generator")

    def update(self, batch: Batch, beta: float, actor_on: bool) -> dict[str, float]:
        """One step of the critic(s) (Eq. 12/17), the actor (Eq. 13/18) and the C-Net."""
        y = self.td_target(batch, beta)
        losses = {"critic_loss": self.critic_step(batch, y)}
        if self.critic2 is not None:  # TD3: both critics regress on the one clipped target
            losses["critic2_loss"] = self.critic_step(batch, y, second=True)
        if actor_on:
            losses["actor_loss"] = self.actor_step(batch, beta)
        # beta only decays, so once it is 0 the C-Net can no longer matter: stop paying for it.
        if self.comp is not None and beta > 0.0 and (
                actor_on or self.config.cnet_objective == "target_difference"):
            losses["cnet_loss"] = self.cnet_step(batch, beta)
        return losses

    @torch.no_grad()
    def td_target(self, batch: Batch, beta: float) -> Tensor:
        """y = R + gamma (1 - terminated) Q'(s', a') (Eq. 11 / Eq. 16); with twin_critics
        min(Q1'(s', a'), Q2'(s', a')) (TD3)."""
        q = self.next_q(batch.next_obs, self.target_action(batch.next_obs, beta))
        # Bootstrap through time-limit cuts: only a true terminal state stops the return.
        return batch.rew + self.config.gamma * (1.0 - batch.terminated) * q

    @torch.no_grad()
    def target_action(self, next_obs: Tensor, beta: float) -> Tensor:
        """a' = clip(mix(A'(s'), beta C'(s')) + clip(eps, -c, c), -1, 1) with eps ~
        N(0, target_noise^2) from the agent's generator (TD3's smoothing; none when 0)."""
        act = self.next_policy(next_obs, beta)
        sigma, bound = self.config.target_noise, self.config.target_noise_clip
        if sigma > 0.0:
            eps = torch.randn(act.shape, generator=self.generator, dtype=act.dtype)
            act = act + (eps * sigma).clamp(-bound, bound)
        return act.clamp(-1.0, 1.0)

    # -- what a backend implements --------------------------------------------------------
    def policy(self, obs: Tensor, beta: float) -> Tensor:
        """The hybrid action mix(A(s), beta C(s)) (A(s) alone when beta is 0), unclipped."""
        raise NotImplementedError

    def next_policy(self, next_obs: Tensor, beta: float) -> Tensor:
        """mix(A'(s'), beta C'(s')), unclipped: the target nets' action (Eq. 11 / Eq. 16)."""
        raise NotImplementedError

    def next_q(self, next_obs: Tensor, act: Tensor) -> Tensor:
        """Q'(s', a') for the target action a'; the smaller of Q1', Q2' with twin_critics."""
        raise NotImplementedError

    def critic_step(self, batch: Batch, y: Tensor, second: bool = False) -> float:
        """One Adam step on mean (y - Q(s, a))^2 (critic 2's when ``second``); the loss."""
        raise NotImplementedError

    def actor_step(self, batch: Batch, beta: float) -> float:
        """One Adam step on -mean Q(s, mix(A(s), beta C(s))), C held fixed; returns the loss."""
        raise NotImplementedError

    def cnet_step(self, batch: Batch, beta: float) -> float:
        """One Adam step on the C-Net's objective (``config.cnet_objective``); the loss."""
        raise NotImplementedError


def _frozen(net: nn.Module) -> Callable[[Tensor], Tensor]:
    """``net`` as a constant: called without recording a graph."""
    def call(x: Tensor) -> Tensor:
        with torch.no_grad():
            return net(x)
    return call


class AutogradUpdate(UpdateBackend):
    """The update through autograd and ``torch.optim.Adam.step()``."""

    name = "autograd"

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        comp = self.comp
        if comp is not None:
            # C'(s') for the TD target (Eq. 16); the online C-Net when there is no TC-Net.
            self._cnet_next = comp.cnet if comp.cnet_target is None else comp.cnet_target

    def update(self, batch: Batch, beta: float, actor_on: bool) -> dict[str, float]:
        with torch.enable_grad():
            return super().update(batch, beta, actor_on)

    def policy(self, obs: Tensor, beta: float) -> Tensor:
        act = self.actor(obs)
        return act if self.comp is None else self.comp.mix(act, self.comp.cnet, obs, beta)

    @torch.no_grad()
    def next_policy(self, next_obs: Tensor, beta: float) -> Tensor:
        act = self.actor_next(next_obs)
        if self.comp is not None:
            act = self.comp.mix(act, self._cnet_next, next_obs, beta)
        return act

    @torch.no_grad()
    def next_q(self, next_obs: Tensor, act: Tensor) -> Tensor:
        q = self.critic_next(next_obs, act)
        return q if self.critic2 is None else torch.minimum(q, self.critic2_next(next_obs, act))

    def critic_step(self, batch: Batch, y: Tensor, second: bool = False) -> float:
        critic, opt = (self.critic2, self.critic2_opt) if second else (self.critic,
                                                                       self.critic_opt)
        loss = F.mse_loss(critic(batch.obs, batch.act), y)
        self._step(opt, self.critic2_params if second else self.critic_params, loss)
        return float(loss.detach())

    def actor_step(self, batch: Batch, beta: float) -> float:
        pi = a_rl = self.actor(batch.obs)
        if self.comp is not None and self.config.actor_through_comp:
            # The critic judges the hybrid action the env sees; C is the fixed part of it.
            pi = self.comp.mix(pi, _frozen(self.comp.cnet), batch.obs, beta)
        # Eq. 13: only theta^A moves; backward(inputs=...) leaves the critic's .grad alone.
        loss = -self.critic(batch.obs, pi).mean()
        lam = self.config.action_smoothness
        if lam > 0.0:
            d = a_rl - self.actor(batch.next_obs)
            loss = loss + lam * (d * d).sum(-1).mean()
        self._step(self.actor_opt, self.actor_params, loss)
        return float(loss.detach())

    def cnet_step(self, batch: Batch, beta: float) -> float:
        comp = self.comp
        if self.config.cnet_objective == "target_difference":
            # Input is the state after the action (s'), output the target difference.
            loss = F.mse_loss(comp.cnet(batch.next_obs), comp.target_difference(batch.next_obs))
        else:  # Eq. 18: omega ascends Q(s, A(s) + beta C(s)) with A held fixed
            a_rl = _frozen(self.actor)(batch.obs)
            loss = -self.critic(batch.obs, comp.mix(a_rl, comp.cnet, batch.obs, beta)).mean()
        self._step(comp.optimizer, comp.params, loss)
        return float(loss.detach())

    def _step(self, opt: torch.optim.Adam, params: list[Tensor], loss: Tensor) -> None:
        opt.zero_grad(set_to_none=True)
        loss.backward(inputs=params)
        if self.config.grad_clip > 0:
            nn.utils.clip_grad_norm_(params, self.config.grad_clip)
        opt.step()
