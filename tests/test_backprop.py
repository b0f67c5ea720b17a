"""The two update backends give the same bits; the fast one's start-up check and fallback."""

from __future__ import annotations

import copy
import re
import time
import warnings

import numpy as np
import pytest
import torch

from uav_track.agents import ALGOS, AgentConfig, agent_from_state_dict, default_agent_config
from uav_track.agents import make_agent as _make_agent
from uav_track.agents.fast import check, kernels
from uav_track.agents.fast.adam import FusedAdam
from uav_track.envs import TrackingEnv

VARIANTS = {
    "default": {},
    "add+q_gradient": {"comp_mix": "add", "cnet_objective": "q_gradient"},
    "clip+box+action_branch": {"grad_clip": 0.5, "obs_norm": "box",
                               "critic_action_hidden": (32,)},
    "no_actor_through_comp+copy+batch100": {"actor_through_comp": False,
                                            "tcnet_update": "copy", "batch_size": 100},
    # assert_same_training runs steps 400-790: the lrs decay, then stay at the end factor.
    "lr_schedule": {"lr_decay_steps": 600, "lr_end_factor": 0.2},
    "error_log": {"obs_norm": "error_log"},
    "action_smoothness": {"action_smoothness": 0.5},
    "action_smoothness+through_comp": {"action_smoothness": 0.5, "comp_mix": "add"},
}


def make_agent(algo: str, backend: str, **overrides):
    env = TrackingEnv(obs_mode="error")
    # beta fades to 0 inside the tests so both the mixed and the pure-actor paths run.
    cfg = default_agent_config(algo, actor_starts=5, learning_starts=1, comp_decay_steps=420,
                               update_backend=backend, **overrides)
    agent = _make_agent(algo, env.observation_space, env.action_space, cfg, seed=7)
    rng = np.random.default_rng(0)
    for _ in range(400):
        o, o2 = rng.uniform(-2, 2, (2, 12)).astype(np.float32)
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        r, term = float(-rng.uniform(0, 3)), bool(rng.random() < 0.05)
        agent.buffer.add(o, a, r, o2, term, False)
    agent.steps = 400
    return agent


def all_tensors(agent) -> dict[str, torch.Tensor]:
    out = {}
    nets = {"actor": agent.actor, "critic": agent.critic, "actor_t": agent.actor_target,
            "critic_t": agent.critic_target, "critic2": agent.critic2,
            "critic2_t": agent.critic2_target}
    if agent.comp is not None:
        nets.update(cnet=agent.comp.cnet, cnet_t=agent.comp.cnet_target)
    for name, net in nets.items():
        if net is not None:
            out.update({f"{name}.{k}": v for k, v in net.state_dict().items()})
    opts = {"actor_opt": agent.actor_opt, "critic_opt": agent.critic_opt,
            "critic2_opt": agent.critic2_opt}
    if agent.comp is not None:
        opts["cnet_opt"] = agent.comp.optimizer
    for name, opt in opts.items():
        if opt is None:
            continue
        for i, st in opt.state_dict()["state"].items():
            out.update({f"{name}.{i}.{k}": v for k, v in st.items()})
    return out


def assert_same_training(a, b, n: int = 40) -> None:
    """``n`` updates of twin agents give the same losses, weights, Adam moments, actions."""
    for k in range(n):
        a.steps = b.steps = 400 + 10 * k  # beta decays to 0 at step 420
        assert a.update() == b.update(), f"losses differ at update {k}"
    ta, tb = all_tensors(a), all_tensors(b)
    assert ta.keys() == tb.keys() and len(ta) > 20
    for name in ta:
        assert torch.equal(ta[name], tb[name]), f"{name} differs after {n} updates"
    obs = np.linspace(-1, 1, 12, dtype=np.float32)
    np.testing.assert_array_equal(a.act(obs), b.act(obs))
    np.testing.assert_array_equal(a.act(np.stack([obs, -obs])), b.act(np.stack([obs, -obs])))


# Variants whose extra options are C-Net options: QAC and DDPG, which have none, train with
# them bit for bit as with the variant without them, so they run on CQAC and CDDPG only.
CNET_ONLY = {"add+q_gradient": "default", "action_smoothness+through_comp": "action_smoothness"}


def _lane(algo: str, variant: str, *args):
    """The development lane runs every agent at the defaults and every variant on CDDPG (the
    agent with every net); the other pairs are slow-marked, run in the full suite."""
    marks = () if algo == "cddpg" or variant in ("default", "td3") else pytest.mark.slow
    return pytest.param(algo, variant, *args, marks=marks)


@pytest.mark.parametrize(("algo", "variant"), [_lane(a, v) for v in VARIANTS for a in ALGOS
                                               if a in ("cqac", "cddpg") or v not in CNET_ONLY])
def test_fast_backend_equals_autograd_backend_bit_for_bit(algo, variant):
    fast, ref = (make_agent(algo, b, **VARIANTS[variant]) for b in ("fast", "autograd"))
    assert (fast.backend.name, ref.backend.name) == ("fast", "autograd")
    assert_same_training(fast, ref)


# TD3's options (DDPG/CDDPG only; tests/test_td3_options.py tests what they do).
TD3_VARIANTS = {"td3": {"twin_critics": True, "target_noise": 0.2, "policy_delay": 2},
                "td3+q_gradient+clip": {"twin_critics": True, "target_noise": 0.2,
                                        "target_noise_clip": 0.1, "policy_delay": 3,
                                        "cnet_objective": "q_gradient", "grad_clip": 0.5},
                "td3+lr_schedule": {"twin_critics": True, "policy_delay": 2,
                                    "lr_decay_steps": 600, "lr_end_factor": 0.2}}


@pytest.mark.parametrize(("algo", "variant"), [_lane(a, v) for v in TD3_VARIANTS
                                               for a in ("ddpg", "cddpg")])
def test_fast_backend_equals_autograd_backend_with_td3_options(algo, variant):
    fast, ref = (make_agent(algo, b, **TD3_VARIANTS[variant]) for b in ("fast", "autograd"))
    assert (fast.backend.name, ref.backend.name) == ("fast", "autograd")
    assert fast.critic2 is not None
    assert_same_training(fast, ref)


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


def test_update_backend_is_validated_and_not_saved_with_the_agent():
    with pytest.raises(ValueError, match="update_backend='jax'"):
        AgentConfig(update_backend="jax")
    agent = make_agent("cddpg", "autograd")
    state = agent.state_dict(include_buffer=False)
    assert "update_backend" not in state["config"]
    assert agent_from_state_dict(state).backend.name == "fast"


# ------------------------------------------------------------------------ start-up check
@pytest.fixture
def fresh_check():
    """The check as in a new process (its verdict is cached per process)."""
    check.problem.cache_clear()
    yield
    check.problem.cache_clear()


def test_check_passes_on_this_torch_in_well_under_half_a_second(fresh_check):
    torch.optim.Adam([torch.zeros(1)])  # torch's one-off import of torch._dynamo, not ours
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        t0 = time.perf_counter()
        assert check.problem() is None
        elapsed = time.perf_counter() - t0
    assert elapsed < 0.5, f"the start-up check took {elapsed:.3f} s"
    assert make_agent("ddpg", "fast").backend.name == "fast"


def _wrong(kernel):
    calls = []

    def wrong(*args):
        calls.append(1)
        return kernel(*args) * 1.5
    return wrong, calls


def _raises(*args):
    raise TypeError("tanh_backward() got an unexpected keyword argument")


@pytest.mark.parametrize("case", ["missing", "wrong", "raises"])
def test_failed_check_falls_back_to_autograd_with_one_warning(fresh_check, monkeypatch, case):
    calls: list[int] = []
    if case == "missing":
        monkeypatch.setattr(kernels, "fused_adam_", None)
        reason = "torch .* lacks aten::_fused_adam_"
    elif case == "wrong":
        wrong, calls = _wrong(kernels.tanh_backward)
        monkeypatch.setattr(kernels, "tanh_backward", wrong)
        # A wrong gradient shows first in the second update's losses or in the weights after
        # it, depending on rounding; either is the same verdict.
        reason = (r"the fast update differs from autograd on torch .* "
                  r"\((losses of update 2|actor\.net\.\d\.weight after)")
    else:
        monkeypatch.setattr(kernels, "tanh_backward", _raises)
        reason = r"the fast update fails on torch .* \(TypeError: tanh_backward\(\) got"
    with pytest.warns(RuntimeWarning) as record:
        agents = [make_agent("cddpg", "fast") for _ in range(2)]
    assert len(record) == 1
    assert str(record[0].message).startswith("uav-track: ")
    assert str(record[0].message).endswith("; using the autograd update (1.35-2x slower)")
    assert re.search(reason, str(record[0].message)), record[0].message
    assert [a.backend.name for a in agents] == ["autograd", "autograd"]
    n_probe = len(calls)
    assert n_probe > 0 or case != "wrong"
    # Training works and gives the autograd backend's bits; the bad kernel is not called.
    assert_same_training(agents[0], make_agent("cddpg", "autograd"))
    assert len(calls) == n_probe
