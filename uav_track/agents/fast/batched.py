"""K agents of one configuration (the seeds differ) trained together in one process.

K seeds run apart pay every per-call cost (Python, dispatch, the small element-wise and
bookkeeping ops around each product, the env and buffer calls) K times. Here their weights
are stacked along a leading seed axis and one batched kernel call per layer serves all K
(:mod:`.stacked`), with the same bits per seed as K solo
:class:`~uav_track.agents.fast.FastUpdate` runs (tests/test_seeds_batched.py). The
products' arithmetic stays K times one seed's: at the default widths it is most of an
update, which bounds the gain (scripts/bench_seeds.py measures it).

- :class:`BatchedUpdate`: ``FastUpdate``'s schedule and ``DDPGAgent``'s target-net updates
  on stacked nets, one fused Adam call per optimiser; QAC and CQAC likewise.
- :class:`AgentBatch`: the loop's agent calls for K agents over one vector env (agent k owns
  rows k N .. k N + N - 1), K buffers and noise processes; :meth:`AgentBatch.state_dict`
  gives seed k's solo ``ActorCriticAgent.state_dict()``.

Each agent keeps its own random streams and every schedule is a function of the shared
step count, so a seed's numbers do not depend on which other seeds share the process.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor
from torch.nn import functional as F

import uav_track.agents.fast.kernels as kernels
from uav_track.agents.base import ActorCriticAgent
from uav_track.agents.buffer import Batch
from uav_track.agents.config import lr_factor
from uav_track.agents.fast.stacked import (
    Lerp,
    StackedAdam,
    backward,
    dense,
    forward,
    join,
    rowwise,
)
from uav_track.agents.fast.stacked_buffer import StackedBuffer
from uav_track.agents.networks import ObsScaler
from uav_track.agents.update import UpdateBackend


def _stack(modules: Sequence[torch.nn.Module]) -> list[Tensor]:
    """The modules' parameters (``parameters()`` order), each stacked along a new seed axis."""
    return [torch.stack([p.detach() for p in ps])
            for ps in zip(*(m.parameters() for m in modules), strict=True)]


def _scale(scaler: torch.nn.Module, obs: Tensor) -> Tensor:
    if getattr(scaler, "identity", False):  # as backprop.scale: (x - 0) / 1 is x exactly
        return obs
    if isinstance(scaler, ObsScaler):  # a subtraction and a division: exact on any layout
        return scaler(obs)
    return rowwise(scaler, obs)  # ErrorLog's log1p has a scalar tail


class _Policy:
    """An Actor or C-Net (tanh output) for K seeds: :class:`.backprop.PolicyFns` stacked."""

    def __init__(self, params: list[Tensor], scaler: torch.nn.Module) -> None:
        self.params, self.scaler = params, scaler
        self.layers = [dense(w, b) for w, b in zip(params[::2], params[1::2], strict=True)]

    def forward(self, obs: Tensor) -> list[Tensor]:
        return forward(self.layers, _scale(self.scaler, obs), "tanh")

    def __call__(self, obs: Tensor) -> Tensor:
        return self.forward(obs)[-1]

    def backward(self, tape: list[Tensor], grad: Tensor) -> list[Tensor]:
        return backward(self.layers, tape, grad, "tanh")[0]


class _Critic:
    """:class:`.backprop.CriticFns` for K seeds."""

    def __init__(self, params: list[Tensor], critic: torch.nn.Module) -> None:
        self.params, self.scaler = params, critic.scaler
        layers = [dense(w, b) for w, b in zip(params[::2], params[1::2], strict=True)]
        n_s = sum(isinstance(m, torch.nn.Linear) for m in critic.state_branch.modules())
        n_a = sum(isinstance(m, torch.nn.Linear) for m in critic.action_branch.modules())
        self.state, self.action = layers[:n_s], layers[n_s:n_s + n_a]
        self.joint = layers[n_s + n_a:]
        self.n_state = self.state[-1].weight.shape[1]

    def forward(self, obs: Tensor, act: Tensor) -> tuple[Tensor, tuple]:
        hs_s = forward(self.state, _scale(self.scaler, obs), "relu")
        hs_a = forward(self.action, act, "relu") if self.action else [act]
        hs_j = forward(self.joint, torch.cat([hs_s[-1], hs_a[-1]], dim=-1), "none")
        return hs_j[-1].squeeze(-1), (hs_s, hs_a, hs_j)

    def backward(self, tape: tuple, grad_q: Tensor, weights: bool,
                 action_grad: bool) -> tuple[list[Tensor], Tensor | None]:
        hs_s, hs_a, hs_j = tape
        g_j, g_h = backward(self.joint, hs_j, grad_q.unsqueeze(-1), "none", weights,
                            input_grad=True)
        g_s = g_h.narrow(-1, 0, self.n_state)
        g_a = g_h.narrow(-1, self.n_state, g_h.shape[-1] - self.n_state)
        grads: list[Tensor] = []
        if weights:
            grads += backward(self.state, hs_s, g_s, "relu")[0]
        if self.action:
            g_ab, g_a = backward(self.action, hs_a, g_a, "relu", weights,
                                 input_grad=action_grad)
            grads += g_ab
        return grads + g_j, (g_a if action_grad else None)


def _adam(opts: Sequence[torch.optim.Adam], params: list[Tensor]) -> StackedAdam:
    """One StackedAdam continuing K solo optimisers (fresh, or restored from checkpoints)."""
    states = [[opt.state.get(p, {}) for p in opt.param_groups[0]["params"]] for opt in opts]
    counts = {float(s[0]["step"]) if s[0] else 0.0 for s in states}
    if len(counts) != 1:
        raise ValueError(f"the agents' optimisers have taken different numbers of steps "
                         f"({sorted(counts)}); batch agents that have trained alike")
    if not states[0][0]:
        moments = [[torch.zeros_like(p) for p in params] for _ in range(2)]
    else:
        moments = [[torch.stack([s[j][key] for s in states]) for j in range(len(params))]
                   for key in ("exp_avg", "exp_avg_sq")]
    return StackedAdam(params, *moments, step=counts.pop(), group=opts[0].param_groups[0])


def _mse_grad(pred: Tensor, target: Tensor) -> Tensor:
    """:func:`.backprop.mse_grad` per seed: its mean divides by one seed's batch."""
    one = torch.ones((), dtype=pred.dtype)
    return join([kernels.mse_loss_backward(one, pred[i], target[i], 1)
                 for i in range(pred.shape[0])])


def _neg_mean_grad(q: Tensor) -> Tensor:
    """:func:`.backprop.neg_mean_grad` per seed (a mean over one seed's batch)."""
    one = torch.ones((), dtype=q.dtype).neg().expand(q.shape[1:]) / q.shape[1]
    return one.expand(q.shape).contiguous()


class BatchedUpdate:
    """``FastUpdate`` and ``DDPGAgent``'s target updates for K agents of one configuration.

    Built from the K agents' current nets and optimiser states; afterwards it holds the
    weights (:meth:`write_back` copies seed k's into agent k)."""

    def __init__(self, agents: Sequence[ActorCriticAgent]) -> None:
        a0 = agents[0]
        self.config = c = a0.config
        self.comp = a0.comp
        self.gens = [a.torch_gen for a in agents]
        # (stacked params, the agents' modules) of every net, in one list for write_back.
        self.nets: list[tuple[list[Tensor], list[torch.nn.Module]]] = []

        def stacked(name: str) -> list[Tensor]:
            mods = [_get(a, name) for a in agents]
            params = _stack(mods)
            self.nets.append((params, mods))
            return params

        self.actor = _Policy(stacked("actor"), a0.actor.scaler)
        self.critic = _Critic(stacked("critic"), a0.critic)
        # The TD target's nets: the targets, or the online nets for QAC (it has none).
        self.targets = a0.uses_target_networks
        self.actor_next, self.critic_next = self.actor, self.critic
        if self.targets:
            self.actor_next = _Policy(stacked("actor_target"), a0.actor.scaler)
            self.critic_next = _Critic(stacked("critic_target"), a0.critic)
        self.adams = [(_adam([a.actor_opt for a in agents], self.actor.params), "actor_opt"),
                      (_adam([a.critic_opt for a in agents], self.critic.params), "critic_opt")]
        self.actor_adam, self.critic_adam = self.adams[0][0], self.adams[1][0]
        targets = self.critic_next.params + self.actor_next.params
        sources = self.critic.params + self.actor.params
        self.critic2 = None
        if c.twin_critics:
            self.critic2 = _Critic(stacked("critic2"), a0.critic2)
            self.critic2_next = _Critic(stacked("critic2_target"), a0.critic2)
            self.critic2_adam = _adam([a.critic2_opt for a in agents], self.critic2.params)
            self.adams.append((self.critic2_adam, "critic2_opt"))
            targets, sources = targets + self.critic2_next.params, sources + self.critic2.params
        self.soft_update = Lerp(targets, sources) if self.targets else None
        if self.comp is not None:
            self.cnet = self.cnet_next = _Policy(stacked("comp.cnet"), a0.comp.cnet.scaler)
            self.cnet_adam = _adam([a.comp.optimizer for a in agents], self.cnet.params)
            self.adams.append((self.cnet_adam, "comp.optimizer"))
            if self.targets:
                self.cnet_next = _Policy(stacked("comp.cnet_target"), a0.comp.cnet.scaler)
                self.cnet_soft_update = Lerp(self.cnet_next.params, self.cnet.params)
        # Each optimiser's configured lr (ActorCriticAgent.lr_groups) and the schedule's
        # share of it at the last update (None: no update yet, the agents' lrs stand).
        base = {id(opt): lr for opt, lr in a0.lr_groups}
        self.lr = {id(adam): base[id(_get(a0, name))] for adam, name in self.adams}
        self.factor: float | None = None

    # -- the update -----------------------------------------------------------------------
    # UpdateBackend's schedule and TD target themselves: critic(s), actor, C-Net in the solo
    # order; each loss is a (K,) tensor.
    update = torch.no_grad()(UpdateBackend.update)
    td_target = UpdateBackend.td_target

    def policy(self, obs: Tensor, beta: float) -> Tensor:
        act = self.actor(obs)
        return act if self.comp is None else self.comp.mix(act, self.cnet, obs, beta)

    def target_action(self, next_obs: Tensor, beta: float) -> Tensor:
        """:meth:`UpdateBackend.target_action`, each seed's noise from its own generator."""
        act = self.actor_next(next_obs)
        if self.comp is not None:
            act = self.comp.mix(act, self.cnet_next, next_obs, beta)
        sigma, bound = self.config.target_noise, self.config.target_noise_clip
        if sigma > 0.0:
            eps = torch.stack([torch.randn(act.shape[1:], generator=g, dtype=act.dtype)
                               for g in self.gens])
            act = act + (eps * sigma).clamp(-bound, bound)
        return act.clamp(-1.0, 1.0)

    def next_q(self, next_obs: Tensor, act: Tensor) -> Tensor:
        q = self.critic_next.forward(next_obs, act)[0]
        if self.critic2 is None:
            return q
        return torch.minimum(q, self.critic2_next.forward(next_obs, act)[0])

    def critic_step(self, batch: Batch, y: Tensor, second: bool = False) -> Tensor:
        critic, adam = ((self.critic2, self.critic2_adam) if second
                        else (self.critic, self.critic_adam))
        q, tape = critic.forward(batch.obs, batch.act)
        loss = F.mse_loss(q, y, reduction="none").mean(-1)
        grads, _ = critic.backward(tape, _mse_grad(q, y), weights=True, action_grad=False)
        adam.step(grads, self._lr(adam))
        return loss

    def actor_step(self, batch: Batch, beta: float) -> Tensor:
        tape = self.actor.forward(batch.obs)
        pi = tape[-1]
        through_comp = self.comp is not None and self.config.actor_through_comp
        if through_comp:
            c = self.cnet(batch.obs)
            pi = self.comp.mix(pi, lambda _: c, batch.obs, beta)
        q, q_tape = self.critic.forward(batch.obs, pi)
        loss = -q.mean(-1)
        _, grad = self.critic.backward(q_tape, _neg_mean_grad(q), weights=False,
                                       action_grad=True)
        if through_comp:
            grad = self.comp.grad_to_actor(grad, beta)
        lam = self.config.action_smoothness
        if lam <= 0.0:
            grads = self.actor.backward(tape, grad)
        else:  # FastUpdate.actor_step's smoothness term, per seed over its own batch
            next_tape = self.actor.forward(batch.next_obs)
            d = tape[-1] - next_tape[-1]
            g = torch.tensor(lam, dtype=d.dtype) / d.shape[1]
            gd = g * d
            gd = gd + gd
            loss = loss + lam * (d * d).sum(-1).mean(-1)
            grads = self.actor.backward(tape, grad + gd)
            grads = [a + b for a, b in zip(grads, self.actor.backward(next_tape, -gd),
                                           strict=True)]
        self.actor_adam.step(grads, self._lr(self.actor_adam))
        return loss

    def cnet_step(self, batch: Batch, beta: float) -> Tensor:
        comp = self.comp
        if self.config.cnet_objective == "target_difference":
            tape = self.cnet.forward(batch.next_obs)
            target = comp.target_difference(batch.next_obs)
            loss = F.mse_loss(tape[-1], target, reduction="none").mean((1, 2))
            grad = _mse_grad(tape[-1], target)
        else:
            a_rl = self.actor(batch.obs)
            tape = self.cnet.forward(batch.obs)
            q, q_tape = self.critic.forward(
                batch.obs, comp.mix(a_rl, lambda _: tape[-1], batch.obs, beta))
            loss = -q.mean(-1)
            _, grad = self.critic.backward(q_tape, _neg_mean_grad(q), weights=False,
                                           action_grad=True)
            grad = grad * beta
        self.cnet_adam.step(self.cnet.backward(tape, grad),
                            self._lr(self.cnet_adam))
        return loss

    def _lr(self, adam: StackedAdam) -> float:
        lr = self.lr[id(adam)]
        return lr if self.factor is None else lr * self.factor

    def after_update(self, beta: float) -> None:
        """``DDPGAgent._after_update``: the target nets (Eq. 14) and the TC-Net; nothing
        for QAC."""
        if not self.targets:
            return
        self.soft_update(self.config.tau)
        if self.comp is not None and beta > 0.0:
            self.cnet_soft_update(1.0 if self.config.tcnet_update == "copy" else self.config.tau)

    # -- back to solo agents --------------------------------------------------------------
    @torch.no_grad()
    def write_back(self, i: int, agent: ActorCriticAgent) -> None:
        """Copy seed ``i``'s weights and Adam states into ``agent`` (one of the K built from)."""
        for params, mods in self.nets:
            for p, s in zip(mods[i].parameters(), params, strict=True):
                p.copy_(s[i])
        for adam, name in self.adams:
            opt = _get(agent, name)
            if adam.step_count == 0:
                continue
            for j, p in enumerate(opt.param_groups[0]["params"]):
                opt.state[p] = {"step": adam.steps[j].clone(),
                                "exp_avg": adam.exp_avgs[j][i].clone(),
                                "exp_avg_sq": adam.exp_avg_sqs[j][i].clone()}
            if self.factor is not None:  # as set_learning_rates left it at the last update
                opt.param_groups[0]["lr"] = self._lr(adam)


def _get(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


class _Noises:
    """The K noise processes as the schedule anneals one: setting sigma sets each one's."""

    def __init__(self, agents: Sequence[ActorCriticAgent]) -> None:
        self._agents = agents

    @property
    def sigma(self) -> float:
        return self._agents[0].noise.sigma

    @sigma.setter
    def sigma(self, value: float) -> None:
        for a in self._agents:
            a.noise.sigma = value


class AgentBatch:
    """K agents of one configuration (any of the four algorithms), trained in lock-step.

    ``agents``: K agents built alike (``make_agent`` with K seeds; or loaded from K
    checkpoints of one configuration at one step count), each with ``set_num_envs(N)``
    (QAC and CQAC: N = 1, one stream per seed).
    The batch takes over their weights, optimiser states and buffers; their noise and
    generators it uses in place. Rows of the vector env: agent k owns k N .. k N + N - 1.
    """

    def __init__(self, agents: Sequence[ActorCriticAgent]) -> None:
        agents = list(agents)
        if not agents:
            raise ValueError("AgentBatch needs at least one agent")
        a0 = agents[0]
        c = self.config = a0.config
        if not a0.uses_target_networks and a0.num_envs not in (None, 1):
            raise ValueError(f"{c.algo.upper()} is an online learner from one stream of "
                             f"transitions: one env per seed, not {a0.num_envs}")
        if c.grad_clip > 0:
            raise ValueError("AgentBatch does not clip gradients (AgentConfig.grad_clip="
                             f"{c.grad_clip}): train these seeds one by one")
        for a in agents[1:]:
            if a.config != c or (a.steps, a.updates, a.num_envs) != (a0.steps, a0.updates,
                                                                     a0.num_envs):
                raise ValueError(
                    f"agent seed {a.seed} differs from seed {a0.seed} in its config, step "
                    "count or num_envs; an AgentBatch holds K agents of one configuration "
                    "at one step")
        if a0.num_envs is None:
            raise ValueError("call set_num_envs(N) on every agent first (N envs per seed)")
        self.agents, self.k, self.n = agents, len(agents), a0.num_envs
        self.online = not a0.uses_target_networks
        self.seeds = [a.seed for a in agents]
        self.steps, self.updates = a0.steps, a0.updates
        self.obs_dim, self.act_dim = a0.obs_dim, a0.act_dim
        self.backend = BatchedUpdate(agents)
        self.buffer = StackedBuffer(self.k, a0.buffer.capacity, a0.obs_dim, a0.act_dim)
        for i, a in enumerate(agents):
            self.buffer.load(i, a.buffer.state_dict())
            a.buffer = None  # the batch holds the data; state_dict(i) rebuilds it
        self._rngs = [a.rng for a in agents]
        self.noise = _Noises(agents)
        self.last_losses: dict[str, Tensor] = {}

    @classmethod
    def from_state_dicts(cls, states: Sequence[dict[str, Any]]) -> AgentBatch:
        """K agents restored from K ``state_dict()`` s (solo checkpoints or this batch's)."""
        from uav_track.agents.registry import agent_from_state_dict

        return cls([agent_from_state_dict(s) for s in states])

    @property
    def beta(self) -> float:
        """The compensation weight every seed acts with now (0 without a C-Net)."""
        comp = self.backend.comp
        return 0.0 if comp is None else comp.weight(self.steps)

    # -- the loop's calls ------------------------------------------------------------------
    @torch.inference_mode()
    def explore_env(self, obs: np.ndarray) -> np.ndarray:
        """Every seed's ``explore_env`` on its N rows of the (K N, obs_dim) observations."""
        x = torch.from_numpy(obs.astype(np.float32)).view(self.k, self.n, self.obs_dim)
        act = self.backend.policy(x, self.beta).numpy().astype(np.float64)
        act = act + np.stack([a.noise() for a in self.agents])
        return np.clip(act, -1.0, 1.0).astype(np.float32).reshape(self.k * self.n, -1)

    def observe_env(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                    next_obs: np.ndarray, terminated: np.ndarray,
                    truncated: np.ndarray) -> dict[str, Tensor] | None:
        """Every seed's ``observe_env`` on its rows: store, count N steps, run the updates."""
        shape = (self.k, self.n)
        self.buffer.add_batch([np.reshape(v, shape + np.shape(v)[1:]) for v in (
            obs, actions, rewards * self.config.reward_scale, next_obs, terminated,
            truncated)])
        return self._advance(self.n)

    def episode_start(self, envs: np.ndarray | None = None) -> None:
        """Restart the noise of the envs (rows of the vector env) whose episodes ended."""
        if envs is None:
            for a in self.agents:
                a.noise.reset(None)
            return
        envs = np.asarray(envs)
        for i in np.unique(envs // self.n):
            self.agents[i].noise.reset(envs[envs // self.n == i] - i * self.n)

    # -- the schedule ---------------------------------------------------------------------
    # ActorCriticAgent's own: the K seeds count steps, anneal the noise and update exactly
    # as a solo run does (every schedule is a function of the shared step count).
    _advance = ActorCriticAgent._advance
    update = ActorCriticAgent.update

    def _batch(self) -> Batch:
        if self.online:  # QACAgent._batch: the newest transitions
            return self.buffer.latest(self.config.qac_window)
        return self.buffer.sample(self.config.batch_size, self._rngs)

    def set_learning_rates(self) -> None:
        self.backend.factor = lr_factor(self.config, self.steps)

    def _after_update(self) -> None:
        self.backend.after_update(self.beta)

    # -- solo agents back ------------------------------------------------------------------
    def state_dict(self, i: int, include_buffer: bool = True) -> dict[str, Any]:
        """Seed ``i``'s ``ActorCriticAgent.state_dict()``: what its solo run would save."""
        a = self.agents[i]
        self.backend.write_back(i, a)
        a.steps, a.updates = self.steps, self.updates
        state = a.state_dict(include_buffer=False)
        if include_buffer:
            state["buffer"] = self.buffer.state_dict(i)
        return state

    def agent(self, i: int) -> ActorCriticAgent:
        """Seed ``i`` as an ordinary agent of its own (a copy: training it leaves the batch
        alone)."""
        from uav_track.agents.registry import agent_from_state_dict

        return agent_from_state_dict(self.state_dict(i))
