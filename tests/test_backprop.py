"""The hand-written backward passes give autograd's bits (agents/autograd_reference.py)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from uav_track.agents import ALGOS, default_agent_config, make_agent
from uav_track.agents.autograd_reference import reference_update
from uav_track.agents.backprop import FusedAdam
from uav_track.env import TrackingEnv

VARIANTS = {
    "default": {},
    "add+q_gradient": {"comp_mix": "add", "cnet_objective": "q_gradient"},
    "clip+box+action_branch": {"grad_clip": 0.5, "obs_norm": "box",
                               "critic_action_hidden": (32,)},
    "no_actor_through_comp+copy+batch100": {"actor_through_comp": False,
                                            "tcnet_update": "copy", "batch_size": 100},
}


def twins(algo: str, **overrides):
    env = TrackingEnv(obs_mode="error")
    # beta fades to 0 inside the test so both the mixed and the pure-actor paths run.
    cfg = default_agent_config(algo, actor_starts=5, learning_starts=1, comp_decay_steps=420,
                               **overrides)
    agents = [make_agent(algo, env.observation_space, env.action_space, cfg, seed=7)
              for _ in range(2)]
    rng = np.random.default_rng(0)
    for _ in range(400):
        o, o2 = rng.uniform(-2, 2, (2, 12)).astype(np.float32)
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        r, term = float(-rng.uniform(0, 3)), bool(rng.random() < 0.05)
        for ag in agents:
            ag.buffer.add(o, a, r, o2, term, False)
    for ag in agents:
        ag.steps = 400
    return agents


def all_tensors(agent) -> dict[str, torch.Tensor]:
    out = {}
    nets = {"actor": agent.actor, "critic": agent.critic, "actor_t": agent.actor_target,
            "critic_t": agent.critic_target}
    if agent.comp is not None:
        nets.update(cnet=agent.comp.cnet, cnet_t=agent.comp.cnet_target)
    for name, net in nets.items():
        if net is not None:
            out.update({f"{name}.{k}": v for k, v in net.state_dict().items()})
    opts = {"actor_opt": agent.actor_opt, "critic_opt": agent.critic_opt}
    if agent.comp is not None:
        opts["cnet_opt"] = agent.comp.optimizer
    for name, opt in opts.items():
        for i, st in opt.state_dict()["state"].items():
            out.update({f"{name}.{i}.{k}": v for k, v in st.items()})
    return out


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("algo", ALGOS)
def test_update_equals_autograd_bit_for_bit(algo, variant):
    fast, ref = twins(algo, **VARIANTS[variant])
    for k in range(40):
        fast.steps = ref.steps = 400 + 10 * k  # beta decays to 0 at step 420
        assert fast.update() == reference_update(ref), f"losses differ at update {k}"
    a, b = all_tensors(fast), all_tensors(ref)
    assert a.keys() == b.keys() and len(a) > 20
    for name in a:
        assert torch.equal(a[name], b[name]), f"{name} differs after 40 updates"
    obs = np.linspace(-1, 1, 12, dtype=np.float32)
    np.testing.assert_array_equal(fast.act(obs), ref.act(obs))


@pytest.mark.parametrize("options", [{}, {"amsgrad": True}, {"weight_decay": 0.1},
                                     {"weight_decay": 0.1, "decoupled_weight_decay": True}])
def test_fused_adam_matches_torch_step_and_survives_a_state_reload(options):
    g = torch.Generator().manual_seed(0)
    params = [torch.randn(5, 4, generator=g), torch.randn(5, generator=g)]
    twin = [p.clone() for p in params]
    opt = torch.optim.Adam(params, lr=1e-2, fused=True, **options)
    ref = torch.optim.Adam(twin, lr=1e-2, fused=True, **options)
    fast = FusedAdam(opt)
    for k in range(6):
        grads = [torch.randn(p.shape, generator=g) for p in params]
        if k == 3:  # a checkpoint reload swaps Adam's state tensors; no reset() is called
            opt.load_state_dict(copy.deepcopy(ref.state_dict()))
        fast.step(params, grads)
        for p, gr in zip(twin, grads, strict=True):
            p.grad = gr.clone()
        ref.step()
    for p, q in zip(params, twin, strict=True):
        assert torch.equal(p, q)
    assert opt.state[params[0]]["step"].item() == 6
