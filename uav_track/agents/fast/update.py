"""The update through hand-written backward passes and direct fused Adam steps.

Step for step the same arithmetic as :class:`uav_track.agents.update.AutogradUpdate`, on the
same kernels (:mod:`.backprop`), without building a graph.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torch.nn import functional as F

from uav_track.agents.buffer import Batch
from uav_track.agents.fast.adam import FusedAdam
from uav_track.agents.fast.backprop import CriticFns, PolicyFns, mse_grad, neg_mean_grad
from uav_track.agents.update import UpdateBackend


class FastUpdate(UpdateBackend):
    """The default backend; the same bits as autograd, 1.35-2x faster at these sizes."""

    name = "fast"

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # Functional views of the same parameters.
        self._actor, self._critic = PolicyFns(self.actor), CriticFns(self.critic)
        self._actor_next = PolicyFns(self.actor_next)
        self._critic_next = CriticFns(self.critic_next)
        self.actor_adam, self.critic_adam = FusedAdam(self.actor_opt), FusedAdam(self.critic_opt)
        if self.critic2 is not None:
            self._critic2 = CriticFns(self.critic2)
            self._critic2_next = CriticFns(self.critic2_next)
            self.critic2_adam = FusedAdam(self.critic2_opt)
        comp = self.comp
        if comp is not None:
            self._cnet = PolicyFns(comp.cnet)
            self._cnet_next = PolicyFns(comp.cnet if comp.cnet_target is None
                                        else comp.cnet_target)
            self.cnet_adam = FusedAdam(comp.optimizer)

    def update(self, batch: Batch, beta: float, actor_on: bool) -> dict[str, float]:
        with torch.no_grad():  # the gradients are computed by hand
            return super().update(batch, beta, actor_on)

    def policy(self, obs: Tensor, beta: float) -> Tensor:
        act = self._actor(obs)
        return act if self.comp is None else self.comp.mix(act, self._cnet, obs, beta)

    def next_policy(self, next_obs: Tensor, beta: float) -> Tensor:
        act = self._actor_next(next_obs)
        if self.comp is not None:
            act = self.comp.mix(act, self._cnet_next, next_obs, beta)
        return act

    def next_q(self, next_obs: Tensor, act: Tensor) -> Tensor:
        q = self._critic_next.forward(next_obs, act)[0]
        if self.critic2 is None:
            return q
        return torch.minimum(q, self._critic2_next.forward(next_obs, act)[0])

    def critic_step(self, batch: Batch, y: Tensor, second: bool = False) -> float:
        fns, adam, params = ((self._critic2, self.critic2_adam, self.critic2_params) if second
                             else (self._critic, self.critic_adam, self.critic_params))
        q, tape = fns.forward(batch.obs, batch.act)
        loss = F.mse_loss(q, y)
        grads, _ = fns.backward(tape, mse_grad(q, y), weights=True, action_grad=False)
        adam.step(params, grads, self.config.grad_clip)
        return float(loss)

    def actor_step(self, batch: Batch, beta: float) -> float:
        tape = self._actor.forward(batch.obs)
        pi = tape[-1]
        through_comp = self.comp is not None and self.config.actor_through_comp
        if through_comp:
            c = self._cnet(batch.obs)
            pi = self.comp.mix(pi, lambda _: c, batch.obs, beta)
        # Eq. 13: only theta^A moves; the critic passes d Q / d a back and keeps its weights.
        q, q_tape = self._critic.forward(batch.obs, pi)
        loss = -q.mean()
        _, grad = self._critic.backward(q_tape, neg_mean_grad(q), weights=False,
                                        action_grad=True)
        if through_comp:
            grad = self.comp.grad_to_actor(grad, beta)
        lam = self.config.action_smoothness
        if lam <= 0.0:
            grads = self._actor.backward(tape, grad)
        else:
            # d/dA of lam mean |A(s) - A(s')|^2, in autograd's order: (lam / B) d twice, summed.
            next_tape = self._actor.forward(batch.next_obs)
            d = tape[-1] - next_tape[-1]
            g = torch.tensor(lam, dtype=d.dtype) / d.shape[0]
            gd = g * d
            gd = gd + gd
            loss = loss + lam * float((d * d).sum(-1).mean())
            grads = self._actor.backward(tape, grad + gd)
            grads = [a + b for a, b in zip(grads, self._actor.backward(next_tape, -gd),
                                           strict=True)]
        self.actor_adam.step(self.actor_params, grads, self.config.grad_clip)
        return float(loss)

    def cnet_step(self, batch: Batch, beta: float) -> float:
        comp = self.comp
        if self.config.cnet_objective == "target_difference":
            tape = self._cnet.forward(batch.next_obs)
            target = comp.target_difference(batch.next_obs)
            loss = F.mse_loss(tape[-1], target)
            grad = mse_grad(tape[-1], target)
        else:
            a_rl = self._actor(batch.obs)
            tape = self._cnet.forward(batch.obs)
            q, q_tape = self._critic.forward(
                batch.obs, comp.mix(a_rl, lambda _: tape[-1], batch.obs, beta))
            loss = -q.mean()
            _, grad = self._critic.backward(q_tape, neg_mean_grad(q), weights=False,
                                            action_grad=True)
            grad = grad * beta  # d mix / d C is beta for both mixes
        self.cnet_adam.step(comp.params, self._cnet.backward(tape, grad), self.config.grad_clip)
        return float(loss)
