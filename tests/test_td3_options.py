"""TD3's options on the base agent: twin critics, target smoothing, delayed policy updates.

Off (the defaults) they change no bit; on, each does what its AgentConfig field says, in
both backends, through checkpoints and through the training loop.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io

import numpy as np
import pytest
import torch
from conftest import TINY_AGENT, assert_golden
from conftest import agent_with_data as shared_agent_with_data

from uav_track.agents import AgentConfig, agent_from_state_dict, default_agent_config, make_agent
from uav_track.agents.config import DEFAULT_OMITTED, estimated_bytes
from uav_track.envs import TrackingEnv
from uav_track.training import default_config, read_csv, resume, train

TD3 = {"twin_critics": True, "target_noise": 0.2, "policy_delay": 2}
ONE_EACH = {"twin_critics": {"twin_critics": True}, "target_noise": {"target_noise": 0.2},
            "policy_delay": {"policy_delay": 2}}
TARGET_ALGOS = ("ddpg", "cddpg")


def agent_with_data(algo: str, backend: str = "fast", seed: int = 11, **overrides):
    """An agent over 400 random transitions (beta fades to 0 at step 420)."""
    return shared_agent_with_data(algo, backend, seed=seed, transitions=400, data_seed=0,
                                  **overrides)


def run_updates(agent, n: int, start: int = 0) -> None:
    for k in range(start, start + n):
        agent.steps = 400 + 2 * k
        agent.update()


def digest(agent) -> str:
    """The nets, targets and Adam moments the pre-TD3 code had, hashed in its order."""
    h = hashlib.sha256()
    st = agent.state_dict(include_buffer=False)
    for key in ("actor", "critic", "actor_target", "critic_target"):
        for t in st.get(key, {}).values():
            h.update(t.numpy().tobytes())
    for key in ("actor_opt", "critic_opt"):
        for s in st[key]["state"].values():
            for t in s.values():
                h.update(t.numpy().tobytes())
    if agent.comp is not None:
        for t in agent.comp.cnet.state_dict().values():
            h.update(t.numpy().tobytes())
    return h.hexdigest()[:16]


def tensors(agent) -> dict[str, torch.Tensor]:
    """Every net, target net and Adam moment, critic 2's included."""
    nets = {"actor": agent.actor, "critic": agent.critic, "actor_t": agent.actor_target,
            "critic_t": agent.critic_target, "critic2": agent.critic2,
            "critic2_t": agent.critic2_target}
    opts = {"actor_opt": agent.actor_opt, "critic_opt": agent.critic_opt,
            "critic2_opt": agent.critic2_opt}
    if agent.comp is not None:
        nets.update(cnet=agent.comp.cnet, cnet_t=agent.comp.cnet_target)
        opts["cnet_opt"] = agent.comp.optimizer
    out = {f"{n}.{k}": v.clone() for n, net in nets.items() if net is not None
           for k, v in net.state_dict().items()}
    for name, opt in opts.items():
        if opt is not None:
            for i, st in opt.state_dict()["state"].items():
                out.update({f"{name}.{i}.{k}": v.clone() for k, v in st.items()})
    return out


def flat(module) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in module.parameters()])


# ------------------------------------------------------------------------------ off
# tests/data/golden.json "td3_options_off": stored by this file's digest() on the code before
# the options existed, then re-stored from the code of the last version that matched them.
@pytest.mark.golden
@pytest.mark.parametrize("backend", ["fast", "autograd"])
@pytest.mark.parametrize("algo", ["qac", "ddpg", "cqac", "cddpg"])
def test_defaults_give_the_bits_stored_before_the_options(algo, backend):
    """Pins the bits of the builds golden.json holds; on any other, two runs agree."""
    def run() -> str:
        agent = agent_with_data(algo, backend)
        assert agent.critic2 is None and agent.config.policy_delay == 1
        run_updates(agent, 12)
        return digest(agent)

    assert_golden("td3_options_off", algo, run)


# ------------------------------------------------------------------------------ on
@pytest.mark.parametrize("option", list(ONE_EACH))
@pytest.mark.parametrize("algo", TARGET_ALGOS)
def test_each_option_changes_the_update(algo, option):
    # tau 0.05: at tau 0.005 the targets barely move and the untrained Q2' can stay above
    # Q1' on every sampled row for many updates, leaving min(Q1', Q2') = Q1'.
    off, on = agent_with_data(algo, tau=0.05), agent_with_data(algo, tau=0.05,
                                                               **ONE_EACH[option])
    # Same seed, same start: critic 2 is drawn after every other net.
    assert torch.equal(flat(off.actor), flat(on.actor))
    assert torch.equal(flat(off.critic), flat(on.critic))
    run_updates(off, 12)
    run_updates(on, 12)
    assert not torch.equal(flat(off.critic), flat(on.critic))
    assert not torch.equal(flat(off.actor), flat(on.actor))


@pytest.mark.parametrize("algo", TARGET_ALGOS)
def test_twin_td_target_is_the_min_of_the_two_target_critics(algo):
    agent = agent_with_data(algo, twin_critics=True, comp_weight_start=0.5, tau=0.05)
    run_updates(agent, 12)
    batch = agent.buffer.sample(64, np.random.default_rng(3))
    beta = agent.beta
    with torch.no_grad():
        a = agent.actor_target(batch.next_obs)
        if agent.comp is not None:
            a = agent.comp.mix(a, agent.comp.cnet_target, batch.next_obs, beta)
        a = a.clamp(-1, 1)
        q1 = agent.critic_target(batch.next_obs, a)
        q2 = agent.critic2_target(batch.next_obs, a)
    # Both critics take the lower value on some rows: a single critic would fail here.
    assert (q1 < q2).any() and (q2 < q1).any()
    want = batch.rew + agent.config.gamma * (1 - batch.terminated) * torch.minimum(q1, q2)
    torch.testing.assert_close(agent.td_target(batch, beta), want, rtol=0, atol=1e-6)
    # Both critics regress on it; the actor ascends critic 1 only.
    c1, c2 = flat(agent.critic), flat(agent.critic2)
    losses = agent.update()
    assert {"critic_loss", "critic2_loss", "actor_loss"} <= set(losses)
    assert not torch.equal(c1, flat(agent.critic)) and not torch.equal(c2, flat(agent.critic2))


def test_actor_ascends_critic_one_only():
    """Scaling critic 2's output layer changes neither the actor's nor critic 1's step."""
    a, b = agent_with_data("ddpg", twin_critics=True, actor_starts=0), agent_with_data(
        "ddpg", twin_critics=True, actor_starts=0)
    with torch.no_grad():
        b.critic2.joint[-1].weight.mul_(7.0)
        b.critic2_target.joint[-1].weight.mul_(7.0)
    # Only the TD target could carry critic 2 into the actor; fix it to critic 1's target.
    for agent in (a, b):
        agent.backend.next_q = lambda s, act, ag=agent: ag.critic_target(s, act)
    run_updates(a, 3)
    run_updates(b, 3)
    assert torch.equal(flat(a.actor), flat(b.actor))
    assert torch.equal(flat(a.critic), flat(b.critic))
    assert not torch.equal(flat(a.critic2), flat(b.critic2))


@pytest.mark.parametrize("algo", TARGET_ALGOS)
def test_policy_delay_moves_actor_and_targets_every_second_update(algo):
    agent = agent_with_data(algo, policy_delay=2, actor_starts=0)
    moved = []
    for k in range(6):
        before = {n: flat(m) for n, m in (("actor", agent.actor), ("critic", agent.critic),
                                          ("actor_t", agent.actor_target),
                                          ("critic_t", agent.critic_target))}
        run_updates(agent, 1, start=k)
        moved.append({n: not torch.equal(v, flat(getattr(agent, {
            "actor": "actor", "critic": "critic", "actor_t": "actor_target",
            "critic_t": "critic_target"}[n]))) for n, v in before.items()})
    assert [m["critic"] for m in moved] == [True] * 6
    for name in ("actor", "actor_t", "critic_t"):
        assert [m[name] for m in moved] == [False, True] * 3, name


def test_policy_delay_counts_with_actor_starts():
    agent = agent_with_data("ddpg", policy_delay=3, actor_starts=4)
    actor_moves = []
    for k in range(9):
        a0 = flat(agent.actor)
        run_updates(agent, 1, start=k)
        actor_moves.append(not torch.equal(a0, flat(agent.actor)))
    # Updates 3, 6, 9 are policy turns; the actor waits for update 5 (4 critic-only first).
    assert actor_moves == [False] * 5 + [True, False, False, True]


@pytest.mark.parametrize("algo", TARGET_ALGOS)
def test_target_noise_is_clipped_seeded_and_gaussian(algo):
    tiny_clip = agent_with_data(algo, target_noise=100.0, target_noise_clip=1e-3)
    s = tiny_clip.buffer.sample(256, np.random.default_rng(0)).next_obs
    backend = tiny_clip.backend
    clean = backend.next_policy(s, 0.0)
    assert clean.abs().max() < 0.9  # untrained: no row is clipped at +-1
    eps = backend.target_action(s, 0.0) - clean
    assert eps.abs().max() <= 1e-3 + 1e-7
    assert eps.abs().min() > 0  # sigma 100 >> clip: every draw hits the bound
    torch.testing.assert_close(eps.abs(), torch.full_like(eps, 1e-3), rtol=0, atol=1e-6)

    wide = agent_with_data(algo, target_noise=0.3, target_noise_clip=10.0)
    d1 = wide.backend.target_action(s, 0.0) - clean
    d2 = wide.backend.target_action(s, 0.0) - clean
    assert not torch.equal(d1, d2)  # a fresh draw per TD target
    assert 0.27 < float(torch.cat([d1, d2]).std()) < 0.33
    again = agent_with_data(algo, target_noise=0.3, target_noise_clip=10.0)
    assert torch.equal(again.backend.target_action(s, 0.0) - clean, d1)  # from the seed

    near_edge = agent_with_data(algo, target_noise=5.0, target_noise_clip=5.0)
    a = near_edge.backend.target_action(s, 0.0)
    assert a.abs().max() == 1.0 and a.abs().max() <= 1.0  # a' is clipped to [-1, 1]


# ------------------------------------------------------------------------------ backends
@pytest.mark.parametrize("options", [TD3, {**TD3, "grad_clip": 0.5},
                                     {**TD3, "cnet_objective": "q_gradient", "policy_delay": 3}])
@pytest.mark.parametrize("algo", TARGET_ALGOS)
def test_fast_and_autograd_backends_agree_with_the_options_on(algo, options):
    fast, ref = (agent_with_data(algo, b, **options) for b in ("fast", "autograd"))
    assert (fast.backend.name, ref.backend.name) == ("fast", "autograd")
    for k in range(12):
        fast.steps = ref.steps = 400 + 2 * k
        assert fast.update() == ref.update(), k
    ta, tb = tensors(fast), tensors(ref)
    assert ta.keys() == tb.keys() and any(k.startswith("critic2_opt") for k in ta)
    for name in ta:
        assert torch.equal(ta[name], tb[name]), name


# ------------------------------------------------------------------------------ checkpoints
@pytest.mark.parametrize("algo", TARGET_ALGOS)
def test_checkpoint_with_the_options_on_resumes_to_identical_weights(algo):
    agent = agent_with_data(algo, **TD3)
    run_updates(agent, 5)  # odd: the clone resumes half-way through a delay cycle
    buf = io.BytesIO()
    torch.save(agent.state_dict(), buf)
    buf.seek(0)
    clone = agent_from_state_dict(torch.load(buf, weights_only=False))
    assert {"critic2", "critic2_opt", "critic2_target"} <= set(agent.state_dict())
    run_updates(agent, 5, start=5)
    run_updates(clone, 5, start=5)
    ta, tb = tensors(agent), tensors(clone)
    assert ta.keys() == tb.keys()
    for name in ta:
        assert torch.equal(ta[name], tb[name]), name
    assert torch.equal(agent.torch_gen.get_state(), clone.torch_gen.get_state())


def test_checkpoint_names_only_the_options_that_are_on():
    """Off, a checkpoint is what it was before the options (older checkpoints load too)."""
    off = agent_with_data("cddpg").state_dict(include_buffer=False)
    assert not set(DEFAULT_OMITTED) & set(off["config"]) and "critic2" not in off
    assert agent_from_state_dict(off).config == agent_with_data("cddpg").config
    on = agent_with_data("cddpg", twin_critics=True, policy_delay=2)
    state = on.state_dict(include_buffer=False)
    assert state["config"]["twin_critics"] is True and state["config"]["policy_delay"] == 2
    assert "target_noise" not in state["config"]
    assert agent_from_state_dict(state).config == on.config


def test_checkpoint_refuses_a_critic_count_mismatch():
    twin, single = agent_with_data("ddpg", twin_critics=True), agent_with_data("ddpg")
    with pytest.raises(ValueError, match="twin_critics=True, this agent False"):
        single.load_state_dict(twin.state_dict(include_buffer=False))
    with pytest.raises(ValueError, match="twin_critics=False, this agent True"):
        twin.load_state_dict(single.state_dict(include_buffer=False))


# ------------------------------------------------------------------------------ config
@pytest.mark.parametrize("algo", ["qac", "cqac"])
@pytest.mark.parametrize("option", list(ONE_EACH))
def test_online_agents_refuse_the_options(algo, option):
    with pytest.raises(ValueError, match=f"{option} .*needs target networks.*not the online"):
        default_agent_config(algo, **ONE_EACH[option])


@pytest.mark.parametrize(("overrides", "match"), [
    ({"policy_delay": 0}, "policy_delay must be positive"),
    ({"policy_delay": True}, "policy_delay must be an integer"),
    ({"target_noise": -0.1}, "target_noise must be >= 0"),
    ({"target_noise_clip": 0.0}, "target_noise_clip must be positive"),
    ({"twin_critics": 1}, "twin_critics must be true/false"),
])
def test_bad_option_values_raise(overrides, match):
    with pytest.raises(ValueError, match=match):
        default_agent_config("ddpg", **overrides)


def test_memory_estimate_counts_the_second_critic():
    one = default_agent_config("cddpg")
    two = dataclasses.replace(one, twin_critics=True)
    three = dataclasses.replace(one, critic_state_hidden=(128, 128, 128))  # a bigger critic
    a, b = estimated_bytes(one), estimated_bytes(two)
    assert a["replay buffer"] == b["replay buffer"]
    assert b["networks"] > a["networks"] and b["mini-batch"] > a["mini-batch"]
    # The networks term grows by exactly one critic: its params x 4 bytes x 5 copies.
    env = TrackingEnv(obs_mode="error")
    agent = make_agent("cddpg", env.observation_space, env.action_space, two)
    n_critic = sum(p.numel() for p in agent.critic2.parameters())
    assert b["networks"] - a["networks"] == n_critic * 4 * 5
    assert estimated_bytes(three) != a and AgentConfig.from_dict(two.to_dict()) == two


# ------------------------------------------------------------------------------ training
@pytest.mark.parametrize("algo", TARGET_ALGOS)
def test_options_train_and_resume_through_the_training_loop(algo, tmp_path):
    def cfg(run_dir):
        return default_config(algo, agent={**TINY_AGENT, **TD3, "actor_starts": 20},
                              env={"max_episode_steps": 60}, total_steps=300, eval_every=150,
                              checkpoint_every=100, progress=False, run_dir=str(run_dir))
    whole = train(cfg(tmp_path / "a"))
    train(cfg(tmp_path / "b"), stop_after=150)
    resumed = resume(tmp_path / "b")
    agent = whole.agent
    assert agent.config.twin_critics and agent.critic2 is not None
    assert agent.updates == 300 - TINY_AGENT["learning_starts"] + 1
    rows = read_csv(tmp_path / "a" / "metrics.csv")
    assert rows and all(np.isfinite(float(r["reward"])) for r in rows)
    ta, tb = tensors(agent), tensors(resumed.agent)
    for name in ta:
        assert torch.equal(ta[name], tb[name]), name
