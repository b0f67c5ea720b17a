"""The agents' update written with autograd and ``torch.optim.Adam.step``: the oracle.

This is the textbook form of Eq. 11-19 that ``ActorCriticAgent.update`` computes with
hand-written backward passes (``uav_track.agents.backprop``). tests/test_backprop.py runs
both on twin agents and asserts the same bits; scripts/bench_update.py times both.
"""

from __future__ import annotations

import torch
from torch import nn

from uav_track.agents.base import ActorCriticAgent
from uav_track.agents.compensation import soft_update


def _step(opt: torch.optim.Optimizer, params: list[torch.Tensor], loss: torch.Tensor,
          grad_clip: float) -> None:
    opt.zero_grad(set_to_none=True)
    loss.backward(inputs=params)
    if grad_clip > 0:
        nn.utils.clip_grad_norm_(params, grad_clip)
    opt.step()


def _mix(comp, a_rl, c, beta):
    if beta == 0.0:
        return a_rl
    if comp.config.comp_mix == "convex":
        return (1.0 - beta) * a_rl + beta * c
    return a_rl + beta * c


def reference_update(agent: ActorCriticAgent) -> dict[str, float]:
    cfg, comp = agent.config, agent.comp
    batch = agent._batch()
    beta = agent.beta
    with torch.no_grad():
        actor = agent.actor_target if agent.actor_target is not None else agent.actor
        critic = agent.critic_target if agent.critic_target is not None else agent.critic
        next_act = actor(batch.next_obs)
        if comp is not None and beta != 0.0:
            net = comp.cnet_target if comp.cnet_target is not None else comp.cnet
            next_act = _mix(comp, next_act, net(batch.next_obs), beta)
        next_act = next_act.clamp(-1.0, 1.0)
        y = batch.rew + cfg.gamma * (1.0 - batch.terminated) * critic(batch.next_obs, next_act)
    critic_loss = nn.functional.mse_loss(agent.critic(batch.obs, batch.act), y)
    _step(agent.critic_opt, agent.critic_params, critic_loss, cfg.grad_clip)
    losses = {"critic_loss": float(critic_loss.detach())}

    actor_on = agent.updates >= cfg.actor_starts
    if actor_on:
        pi = agent.actor(batch.obs)
        if comp is not None and cfg.actor_through_comp:
            with torch.no_grad():
                c = comp.cnet(batch.obs)
            pi = _mix(comp, pi, c, beta)
        actor_loss = -agent.critic(batch.obs, pi).mean()
        _step(agent.actor_opt, agent.actor_params, actor_loss, cfg.grad_clip)
        losses["actor_loss"] = float(actor_loss.detach())

    if comp is not None and beta > 0.0 and (actor_on
                                            or cfg.cnet_objective == "target_difference"):
        if cfg.cnet_objective == "target_difference":
            loss = nn.functional.mse_loss(comp.cnet(batch.next_obs),
                                          comp.target_difference(batch.next_obs))
        else:
            with torch.no_grad():
                a_rl = agent.actor(batch.obs)
            loss = -agent.critic(batch.obs, _mix(comp, a_rl, comp.cnet(batch.obs), beta)).mean()
        _step(comp.optimizer, comp.params, loss, cfg.grad_clip)
        losses["cnet_loss"] = float(loss.detach())

    if agent.uses_target_networks:
        soft_update(agent.target_params, agent.critic_params + agent.actor_params, cfg.tau)
        if comp is not None and beta > 0.0:
            comp.update_target(cfg.tau)
    agent.updates += 1
    agent.last_losses = losses
    return losses
