"""``torch.optim.Adam(fused=True)``'s step on given gradients, without ``Adam.step()``.

Why: ``Adam.step()`` spends ~0.2 ms per call here on bookkeeping (grouping tensors by device
and dtype, checking flags) around one ``_fused_adam_`` kernel call; calling the kernel
directly with the same tensors gives the same bits.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

import uav_track.agents.fast.kernels as kernels


class FusedAdam:
    """Steps of one fused ``torch.optim.Adam``. The Adam object keeps the state, so
    checkpoints are unchanged; when ``optimizer.load_state_dict`` swaps the state tensors the
    next step sees it and re-reads them (:meth:`reset` does so at once). Options the direct
    call does not implement (amsgrad, decoupled weight decay, several groups, unfused) and
    gradient clipping use Adam.step()."""

    def __init__(self, optimizer: torch.optim.Adam) -> None:
        self.opt = optimizer
        self._state: tuple[list[Tensor], list[Tensor], list[Tensor]] | None = None
        groups = optimizer.param_groups
        g = groups[0]
        # The direct call covers plain fused Adam; anything else goes through Adam.step().
        self._direct = (len(groups) == 1 and g["fused"] and not g["amsgrad"]
                        and not g.get("decoupled_weight_decay", False)
                        and not g["capturable"] and not g["differentiable"])
        # Adding a list of tensors skips the per-tensor scalar wrap of _foreach_add_(x, 1).
        self._ones = [torch.ones((), dtype=torch.float32)] * len(g["params"])

    def reset(self) -> None:
        self._state = None

    def step(self, params: list[Tensor], grads: list[Tensor], grad_clip: float = 0.0) -> None:
        group = self.opt.param_groups[0]
        if (self._state is not None
                and self.opt.state.get(params[0], {}).get("exp_avg") is not self._state[0][0]):
            self._state = None  # Adam's state was replaced (load_state_dict): re-read it
        if self._state is None or grad_clip > 0 or not self._direct:
            # First step (Adam creates its state lazily), clipping or an unfused build: let
            # torch do it, with the gradients placed where it reads them.
            for p, g in zip(params, grads, strict=True):
                p.grad = g
            if grad_clip > 0:
                nn.utils.clip_grad_norm_(params, grad_clip)
            self.opt.step()
            for p in params:
                p.grad = None
            if self._direct:
                st = self.opt.state
                self._state = ([st[p]["exp_avg"] for p in params],
                               [st[p]["exp_avg_sq"] for p in params],
                               [st[p]["step"] for p in params])
            return
        exp_avgs, exp_avg_sqs, steps = self._state
        # lr is read from the param group at every step, as Adam.step() does: the agent's
        # learning-rate schedule (ActorCriticAgent.set_learning_rates) sets it there.
        beta1, beta2 = group["betas"]
        kernels.foreach_add_(steps, self._ones)
        kernels.fused_adam_(params, grads, exp_avgs, exp_avg_sqs, [], steps,
                           amsgrad=False, lr=group["lr"], beta1=beta1, beta2=beta2,
                           weight_decay=group["weight_decay"], eps=group["eps"],
                           maximize=group["maximize"], grad_scale=None, found_inf=None)
