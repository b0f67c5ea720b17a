"""Training diagnostics: what an agent's critic and actor look like while it learns.

A :class:`Recorder` watches a run from outside (the loop's public pieces, as
:func:`uav_track.training.seeds.train_solo` drives them: :func:`train_recorded`) and every
``period`` env steps measures, on a probe batch of transitions, with the agent's own TD
target (target nets for DDPG/CDDPG, the online nets for QAC/CQAC; rewards as stored, i.e.
times ``reward_scale``):

- ``td_abs``, ``td_std``: mean |delta| and std of delta, delta = y - Q(s, a);
- ``q_abs``: mean |Q(s, pi(s))|; ``q_taken``: mean Q(s, a) of the actions taken;
- ``sat``: share of the actor's outputs A(s) beyond 0.99 of the bound; ``act_std``: std of
  A(s) across the probe, mean over axes (a near-constant action shows as a std near 0);
  ``act_mean_abs``: |mean A(s)|, mean over axes;
- ``actor_grad``: ||dJ/dtheta_A|| with J = mean Q(s, pi(s)) (the actor step's objective,
  the smoothness term left out); ``dq_da``: mean ||dQ/da|| at a = pi(s);
  ``dq_da_align``: ||mean dQ/da|| / mean ||dQ/da||, 1 when every probe state asks the
  actor to move the same way (a critic whose action gradient ignores the state);
- ``helix_err``, ``helix_done``: the actor alone on the paper helix (mean position error
  after the settle time, and whether it completed the flight inside the box).

The probe: for an agent with replay, a uniform sample of its memory drawn by the
recorder's own generator; for QAC/CQAC, the newest ``probe_size`` transitions of its stream
(its own newest-k window, one transition by default, is too small to give a spread; the TD
error on that window is ``td_abs_window``). pi(s) is the action the actor step judges:
mix(A(s), beta C(s)) with C fixed when ``actor_through_comp``, else A(s).

Recording leaves the run as it was: it draws from no RNG of the agent or env, steps no
optimiser and works on deep copies of the networks (``torch.autograd.grad``, so no ``.grad``
is written); tests/test_diagnostics.py checks that a recorded run ends with the same bits.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from typing import Any

import numpy as np
import torch

from uav_track.agents.buffer import Batch
from uav_track.training import make_env, make_training_agent, train_and_reset
from uav_track.training.callbacks import evaluate_on_schedule
from uav_track.training.config import TrainConfig

QUANTITIES = ("td_abs", "td_std", "td_abs_window", "q_abs", "q_taken", "sat", "act_std",
              "act_mean_abs", "actor_grad", "dq_da", "dq_da_align", "helix_err", "helix_done")
SAT_LEVEL = 0.99


class _Nets:
    """Deep copies of the networks a probe needs (the originals are never touched)."""

    def __init__(self, agent: Any) -> None:
        self.actor = copy.deepcopy(agent.actor)
        self.critic = copy.deepcopy(agent.critic)
        self.actor_next = copy.deepcopy(agent.actor_target or agent.actor)
        self.critic_next = copy.deepcopy(agent.critic_target or agent.critic)
        self.comp = agent.comp
        self.cnet = self.cnet_next = None
        if agent.comp is not None:
            self.cnet = copy.deepcopy(agent.comp.cnet)
            self.cnet_next = copy.deepcopy(agent.comp.cnet_target or agent.comp.cnet)
        self.beta, self.gamma = float(agent.beta), float(agent.config.gamma)
        self.through_comp = bool(agent.config.actor_through_comp)

    def mix(self, a: torch.Tensor, cnet: Any, obs: torch.Tensor) -> torch.Tensor:
        if self.comp is None:
            return a
        with torch.no_grad():
            c = cnet(obs)
        return self.comp.mix(a, lambda _: c, obs, self.beta)

    @torch.no_grad()
    def td(self, b: Batch) -> torch.Tensor:
        # Target smoothing noise (TD3, off by default) would draw from the agent's generator:
        # left out, the probe's a' is the noiseless target action.
        a2 = self.mix(self.actor_next(b.next_obs), self.cnet_next, b.next_obs).clamp(-1, 1)
        y = b.rew + self.gamma * (1.0 - b.terminated) * self.critic_next(b.next_obs, a2)
        return y - self.critic(b.obs, b.act)


def probe_metrics(agent: Any, batch: Batch) -> dict[str, float]:
    """The diagnostics of ``agent`` on ``batch`` (see the module doc), on copies of its nets."""
    nets = _Nets(agent)
    with torch.enable_grad():
        delta = nets.td(batch)
        a_rl = nets.actor(batch.obs)
        pi = nets.mix(a_rl, nets.cnet, batch.obs) if nets.through_comp else a_rl
        params = [p for p in nets.actor.parameters() if p.requires_grad]
        grads = torch.autograd.grad(nets.critic(batch.obs, pi).mean(), params)
        act = pi.detach().clone().requires_grad_(True)
        q_pi = nets.critic(batch.obs, act)
        (dq_da,) = torch.autograd.grad(q_pi.sum(), act)
    with torch.no_grad():
        a = a_rl.detach()
        q_taken = nets.critic(batch.obs, batch.act)
        return {
            "td_abs": float(delta.abs().mean()),
            "td_std": float(delta.std(unbiased=False)),
            "q_abs": float(q_pi.detach().abs().mean()),
            "q_taken": float(q_taken.mean()),
            "sat": float((a.abs() > SAT_LEVEL).float().mean()),
            "act_std": float(a.std(0, unbiased=False).mean()),
            "act_mean_abs": float(a.mean(0).abs().mean()),
            "actor_grad": float(torch.sqrt(sum((g * g).sum() for g in grads))),
            "dq_da": float(dq_da.norm(dim=-1).mean()),
            "dq_da_align": float(dq_da.mean(0).norm() / dq_da.norm(dim=-1).mean().clamp_min(
                1e-30)),
        }


def _concat(parts: list[Batch]) -> Batch:
    return Batch(*(torch.cat(f) for f in zip(*parts, strict=True)))


class Recorder:
    """Every ``period`` env steps, one row of :data:`QUANTITIES` for the agent in training.

    Call :meth:`after_step` after every vector step (it copies the stream's newest
    transitions, which an online agent's memory of one would drop) and :meth:`record` at
    the end. ``eval_config``: the run's TrainConfig, to fly the helix at each row (None:
    no flights)."""

    def __init__(self, period: int, probe_size: int = 256, seed: int = 0,
                 eval_config: TrainConfig | None = None) -> None:
        if not (isinstance(period, int) and period > 0):
            raise ValueError(f"period must be a positive number of env steps, got {period!r}")
        if not (isinstance(probe_size, int) and probe_size > 0):
            raise ValueError(f"probe_size must be a positive int, got {probe_size!r}")
        self.period, self.probe_size = period, probe_size
        self.rng = np.random.default_rng(seed)  # the probe's own draws, never the agent's
        self.eval_config = eval_config
        self.rows: list[dict[str, float]] = []
        self.recent: list[Batch] = []
        self._seen = 0
        self._next = period

    def after_step(self, agent: Any) -> None:
        new = agent.steps - self._seen
        if new > 0 and not agent.uses_target_networks:
            self.recent.append(agent.buffer.latest(min(new, len(agent.buffer))))
            if len(self.recent) > 2 * self.probe_size:  # compacted now and then, not per step
                self.recent = [_tail(_concat(self.recent), self.probe_size)]
        self._seen = agent.steps
        if agent.steps >= self._next:
            while self._next <= agent.steps:
                self._next += self.period
            self.record(agent)

    def probe(self, agent: Any) -> Batch:
        """The probe batch: a replay sample, or the stream's newest transitions."""
        if agent.uses_target_networks:
            buf = agent.buffer
            idx = self.rng.integers(0, len(buf), size=min(self.probe_size, len(buf)))
            return Batch(*(torch.from_numpy(getattr(buf, f)[idx]) for f in Batch._fields))
        return _tail(_concat(self.recent), self.probe_size)

    def record(self, agent: Any) -> dict[str, float]:
        if agent.steps == 0 or (self.rows and self.rows[-1]["step"] == agent.steps):
            return self.rows[-1] if self.rows else {}
        row: dict[str, float] = {"step": agent.steps, **probe_metrics(agent, self.probe(agent))}
        row["td_abs_window"] = float("nan")
        if not agent.uses_target_networks:
            window = agent.buffer.latest(agent.config.qac_window)
            row["td_abs_window"] = float(_Nets(agent).td(window).abs().mean())
        row["helix_err"], row["helix_done"] = float("nan"), float("nan")
        if self.eval_config is not None:
            ev = evaluate_on_schedule(agent, self.eval_config, agent.steps)
            row["helix_err"] = float(ev["actor_pos_err_mean"])
            row["helix_done"] = float(ev["actor_completed"])
        self.rows.append(row)
        return row


def _tail(b: Batch, n: int) -> Batch:
    return Batch(*(f[-n:] for f in b))


def train_recorded(config: TrainConfig, recorder: Recorder | None = None,
                   steps: int | None = None) -> tuple[Any, Any]:
    """Train ``config`` for ``steps`` env steps (default total_steps) as
    :func:`~uav_track.training.seeds.train_solo` does, calling ``recorder`` between steps
    and once at the end; returns (agent, env) as training left them."""
    torch.set_num_threads(config.torch_threads)
    env = make_env(config)
    agent = make_training_agent(config, env)
    obs = env.reset(seed=config.seed)[0]
    while agent.steps < (config.total_steps if steps is None else int(steps)):
        obs = train_and_reset(agent, env, obs)
        if recorder is not None:
            recorder.after_step(agent)
    if recorder is not None:
        recorder.record(agent)
    return agent, env


def run_one(config: TrainConfig, period: int, probe_size: int = 256) -> dict[str, Any]:
    """One recorded run as plain data: its settings, rows and final actor-alone flight."""
    t0 = time.perf_counter()
    rec = Recorder(period, probe_size, seed=config.seed, eval_config=config)
    train_recorded(config, rec)
    last = rec.rows[-1]
    return {"algo": config.agent.algo, "seed": config.seed, "plant": config.env.plant,
            "steps": config.total_steps, "period": period, "probe_size": probe_size,
            "agent": dataclasses.asdict(config.agent), "rows": rec.rows,
            "final": {"helix_err": last["helix_err"], "left_box": not last["helix_done"]},
            "wall_s": time.perf_counter() - t0}
