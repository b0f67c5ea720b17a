"""Kernels over K stacked networks (leading seed axis) that give each seed the bits it gets
alone.

Why this can be exact: the fast backend (:mod:`.backprop`) calls one ATen kernel per step on
(batch, width) tensors; here the same step runs once on (K, batch, width) tensors. Two things
decide whether seed k's slice of the stacked result equals seed k's solo result bit for bit:

- **Matrix products.** ``baddbmm``/``bmm`` reach MKL's batched gemm, which agrees with the
  solo ``addmm``/``mm`` on most shapes but not all (a one-column output). Below
  :data:`NAIVE_BELOW` multiply-adds per seed ``bmm`` takes its own naive loop instead, which
  agrees with MKL only on some data, so those products always run seed by seed; on larger
  ones :func:`gemm_plan` asks this torch, once per shape and thread count, on random data
  in the stacked layout, and where the stacked call differs the step runs seed by seed with
  the solo call.
- **Element-wise kernels.** TensorIterator runs vectorised over chunks of ``2 x`` the vector
  width and finishes a tensor's tail with the scalar function; for ``tanh``, ``log1p``,
  ``tanh_backward``, ``lerp`` and Adam the two can differ by an ulp. A stacked tensor whose
  per-seed element count is a multiple of :data:`CHUNK` puts every seed's elements on the
  path they take alone (all vectorised); otherwise :func:`seedwise` runs the op per seed.
  Exact element-wise ops (``relu``, ``threshold_backward``, +, -, x, /, clamp) stack freely.

tests/test_seeds_batched.py checks whole training runs against solo runs bit for bit.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import NamedTuple

import torch
from torch import Tensor

import uav_track.agents.fast.kernels as kernels

CHUNK = 32
"""Elements per vectorised iteration on AVX-512 (16 on AVX2): a per-seed count that is a
multiple of it takes no scalar tail in either layout."""


def aligned(x: Tensor) -> bool:
    """Whether an element-wise op on stacked ``x`` gives every seed its solo bits."""
    return x.is_contiguous() and x[0].numel() % CHUNK == 0


def join(per_seed: Sequence[Tensor]) -> Tensor:
    """Per-seed results as one (K, ...) tensor (one seed's: a view, no copy)."""
    return per_seed[0].unsqueeze(0) if len(per_seed) == 1 else torch.stack(per_seed)


def seedwise(fn: Callable[..., Tensor], *xs: Tensor) -> Tensor:
    """``fn(*xs)`` on the stack when that is exact per seed (:func:`aligned`), else per seed."""
    if all(aligned(x) for x in xs):
        return fn(*xs)
    return join([fn(*(x[i] for x in xs)) for i in range(xs[0].shape[0])])


def rowwise(fn: Callable[[Tensor], Tensor], x: Tensor) -> Tensor:
    """``fn`` (a composite of element-wise ops along the last axis, e.g. an observation
    scaler) on (K, rows, dim): stacked when every intermediate is aligned, i.e. the rows per
    seed are a multiple of CHUNK."""
    if x.is_contiguous() and x.shape[1] % CHUNK == 0:
        return fn(x)
    return join([fn(x[i]) for i in range(x.shape[0])])


def split(tensors: Sequence[Tensor]) -> list[Tensor]:
    """Arguments for a multi-tensor element-wise kernel: each stacked tensor whole when
    aligned, else seed by seed (a contiguous view each)."""
    out: list[Tensor] = []
    for t in tensors:
        if aligned(t):
            out.append(t)
        else:
            out.extend(t.unbind(0))
    return out


# -- matrix products ------------------------------------------------------------------------
_OPS = ("linear", "grad_weight", "grad_input", "grad_bias")
NAIVE_BELOW = 400
"""``bmm_out_or_baddbmm_`` (aten/src/ATen/native/LinearAlgebra.cpp) runs products of fewer
multiply-adds per batch item (contraction x rows x columns) in a naive loop, not MKL."""


@functools.cache
def gemm_plan(op: str, k: int, m: int, n_in: int, n_out: int, threads: int) -> bool:
    """Whether the stacked kernel of ``op`` gives every seed the solo kernel's bits on this
    shape (K seeds, m rows, a layer n_in -> n_out) at this thread count. Never below
    :data:`NAIVE_BELOW`; above, checked on two random draws in the stacked layout against
    the solo call on fresh copies. Cached."""
    if op not in _OPS:
        raise ValueError(f"unknown op {op!r}; choose one of {_OPS}")
    if m * n_in * n_out < NAIVE_BELOW:
        return False
    gen = torch.Generator().manual_seed(0)
    for _ in range(2):
        def r(*shape: int) -> Tensor:
            return torch.randn(*shape, generator=gen)
        x, w, b, g = r(k, m, n_in), r(k, n_out, n_in), r(k, n_out), r(k, m, n_out)
        if op == "linear":
            got = torch.baddbmm(b.unsqueeze(1), x, w.transpose(1, 2))
            want = [torch.addmm(b[i].clone(), x[i].clone(), w[i].clone().t()) for i in range(k)]
        elif op == "grad_weight":
            got = g.transpose(1, 2).bmm(x)
            want = [g[i].clone().t().mm(x[i].clone()) for i in range(k)]
        elif op == "grad_input":
            got = g.bmm(w)
            want = [g[i].clone().mm(w[i].clone()) for i in range(k)]
        else:
            got = g.sum(1)
            want = [g[i].clone().sum(0) for i in range(k)]
        if not all(torch.equal(got[i], want[i]) for i in range(k)):
            return False
    return True


def _stacked(op: str, x: Tensor, n_in: int, n_out: int) -> bool:
    # One seed takes the solo call itself: a batch of one gains nothing from bmm.
    k = x.shape[0]
    return k > 1 and gemm_plan(op, k, x.shape[1], n_in, n_out, torch.get_num_threads())


def _item(t: Tensor, i: int) -> Tensor:
    """Seed ``i``'s operand as a solo product gets it: 16-byte aligned (on less, MKL's small
    gemm takes another kernel, with other bits), copied where the stack puts it off."""
    v = t[i]
    return v if v.data_ptr() % 16 == 0 else v.clone()


class Dense(NamedTuple):
    """K stacked nn.Linear layers: weight (K, out, in), bias (K, out), and the views the
    kernels take (in-place optimiser steps show through them)."""

    weight: Tensor
    weight_t: Tensor
    bias: Tensor
    bias_rows: Tensor  # (K, 1, out)


def dense(weight: Tensor, bias: Tensor) -> Dense:
    return Dense(weight, weight.transpose(1, 2), bias, bias.unsqueeze(1))


def linear(layer: Dense, x: Tensor) -> Tensor:
    """x (K, m, in) -> (K, m, out): seed k's ``addmm(b_k, x_k, W_k.t())``."""
    n_out, n_in = layer.weight.shape[1:]
    if _stacked("linear", x, n_in, n_out):
        return torch.baddbmm(layer.bias_rows, x, layer.weight_t)
    return join([torch.addmm(layer.bias[i], _item(x, i), _item(layer.weight_t, i))
                 for i in range(x.shape[0])])


def grad_weight(g: Tensor, h: Tensor) -> Tensor:
    """d loss / d W per seed, ``g_k.t().mm(h_k)``: (K, out, in)."""
    if _stacked("grad_weight", h, h.shape[2], g.shape[2]):
        return g.transpose(1, 2).bmm(h)
    return join([_item(g, i).t().mm(_item(h, i)) for i in range(g.shape[0])])


def grad_bias(g: Tensor) -> Tensor:
    """d loss / d b per seed, ``g_k.sum(0)``: (K, out)."""
    if _stacked("grad_bias", g, 1, g.shape[2]):
        return g.sum(1)
    return join([g[i].sum(0) for i in range(g.shape[0])])


def grad_input(g: Tensor, weight: Tensor) -> Tensor:
    """d loss / d x per seed, ``g_k.mm(W_k)``: (K, m, in)."""
    if _stacked("grad_input", g, weight.shape[2], weight.shape[1]):
        return g.bmm(weight)
    return join([_item(g, i).mm(_item(weight, i)) for i in range(g.shape[0])])


def forward(layers: Sequence[Dense], x: Tensor, out: str) -> list[Tensor]:
    """:func:`.backprop.forward` for K stacked nets: [x, h_1, ..., h_n]."""
    hs = [x]
    last = len(layers) - 1
    for i, layer in enumerate(layers):
        x = linear(layer, x)
        act = out if i == last else "relu"
        if act == "relu":  # in place on the product's fresh output: the same values
            x = torch.relu_(x)
        elif act == "tanh":
            x = seedwise(torch.tanh, x)
        hs.append(x)
    return hs


def backward(layers: Sequence[Dense], hs: Sequence[Tensor], grad: Tensor, out: str,
             weights: bool = True, input_grad: bool = False
             ) -> tuple[list[Tensor], Tensor | None]:
    """:func:`.backprop.backward` for K stacked nets: stacked parameter gradients in
    ``parameters()`` order and, with ``input_grad``, d loss / d hs[0]."""
    grads: list[Tensor] = [None] * (2 * len(layers))  # type: ignore[list-item]
    g = grad
    for i in range(len(layers) - 1, -1, -1):
        act = out if i == len(layers) - 1 else "relu"
        if act == "relu":
            g = kernels.threshold_backward(g, hs[i + 1], 0)
        elif act == "tanh":
            g = seedwise(kernels.tanh_backward, g, hs[i + 1])
        if weights:
            grads[2 * i] = grad_weight(g, hs[i])
            grads[2 * i + 1] = grad_bias(g)
        if i > 0 or input_grad:
            g = grad_input(g, layers[i].weight)
    return (grads if weights else []), (g if input_grad else None)


# -- optimiser and target nets --------------------------------------------------------------
class StackedAdam:
    """K fused Adam optimisers with one configuration, stepped by one ``_fused_adam_`` call:
    the solo step of ``FusedAdam`` (one step counter per parameter; every seed steps
    together, so the counts agree)."""

    def __init__(self, params: list[Tensor], exp_avgs: list[Tensor], exp_avg_sqs: list[Tensor],
                 step: float, group: dict) -> None:
        self.params, self.exp_avgs, self.exp_avg_sqs = params, exp_avgs, exp_avg_sqs
        self.steps = [torch.tensor(float(step), dtype=torch.float32) for _ in params]
        self.beta1, self.beta2 = group["betas"]
        self.eps, self.weight_decay = group["eps"], group["weight_decay"]
        self.maximize = group["maximize"]
        self._ones = [torch.ones((), dtype=torch.float32)] * len(params)
        # A seed-by-seed parameter reads its (shared, read-only) step counter once per seed.
        self._args = (split(params), split(exp_avgs), split(exp_avg_sqs),
                      [s for p, s in zip(params, self.steps, strict=True)
                       for _ in range(1 if aligned(p) else p.shape[0])])

    @property
    def step_count(self) -> float:
        return float(self.steps[0])

    def step(self, grads: list[Tensor], lr: float) -> None:
        params, exp_avgs, exp_avg_sqs, steps = self._args
        kernels.foreach_add_(self.steps, self._ones)
        kernels.fused_adam_(params, split(grads), exp_avgs, exp_avg_sqs, [], steps,
                            amsgrad=False, lr=lr, beta1=self.beta1, beta2=self.beta2,
                            weight_decay=self.weight_decay, eps=self.eps,
                            maximize=self.maximize, grad_scale=None, found_inf=None)


class Lerp:
    """theta' <- tau theta + (1 - tau) theta' (Eq. 14) on stacked tensors, one fused call,
    the solo ``soft_update`` per seed."""

    def __init__(self, targets: list[Tensor], sources: list[Tensor]) -> None:
        self.targets, self.sources = split(targets), split(sources)

    def __call__(self, tau: float) -> None:
        torch._foreach_lerp_(self.targets, self.sources, tau)
