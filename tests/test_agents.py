"""Agents: networks, buffer, noise, compensation, the four update rules, checkpoints."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch

from uav_track.agents import (
    ALGOS,
    AgentConfig,
    OUNoise,
    ReplayBuffer,
    agent_from_state_dict,
    compensation_weight,
    default_agent_config,
    make_agent,
)
from uav_track.agents.buffer import Batch
from uav_track.agents.noise import GaussianNoise
from uav_track.task.observation import OBS_DIMS

ACT = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
SMALL = {"actor_hidden": (16, 16, 16), "critic_state_hidden": (16, 16),
         "critic_action_hidden": (8, 8), "critic_joint_hidden": 16,
         "cnet_hidden": (16, 16, 16), "batch_size": 8, "buffer_size": 64,
         "learning_starts": 1, "actor_starts": 0, "qac_window": 4}


def obs_space(obs_mode: str = "error") -> gym.spaces.Box:
    n = OBS_DIMS[obs_mode]
    return gym.spaces.Box(-30.0, 30.0, (n,), np.float32)


def small_agent(algo: str, seed: int = 0, obs_mode: str = "error", **kw):
    cfg = default_agent_config(algo, obs_mode=obs_mode, **{**SMALL, **kw})
    return make_agent(algo, obs_space(obs_mode), ACT, cfg, seed=seed)


def fill(agent, n: int = 16, seed: int = 1) -> None:
    """Store n random transitions without triggering updates."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        o = rng.uniform(-2, 2, agent.obs_dim).astype(np.float32)
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        agent.buffer.add(o, a, -float(rng.uniform(0, 3)), o + 0.1, False, False)


def params(module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def changed(before: list[torch.Tensor], module) -> bool:
    return any(not torch.equal(b, p) for b, p in zip(before, module.parameters(), strict=True))


# ------------------------------------------------------------------------------ config
@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"actor_lr": 0.0}, "actor_lr must be positive"),
        ({"critic_lr": -1e-3}, "critic_lr must be positive"),
        ({"gamma": 1.5}, r"gamma must lie in \[0, 1\]"),
        ({"tau": 0.0}, "tau"),
        ({"batch_size": 0}, "batch_size must be positive"),
        ({"noise": "pink"}, "noise='pink'"),
        ({"cnet_objective": "magic"}, "cnet_objective"),
        ({"comp_decay": "exponential", "comp_weight_end": 0.0}, "exponential"),
        ({"actor_hidden": ()}, "actor_hidden"),
        ({"comp_weight_start": 0.2, "comp_weight_end": 0.5}, "may only decay"),
        ({"comp_mix": "convex", "comp_weight_start": 1.5}, "convex"),
        ({"obs_mode": "pixels"}, "obs_mode"),
        ({"bogus_field": 1}, "unknown AgentConfig fields"),
    ],
)
def test_bad_agent_config_raises(overrides, match):
    with pytest.raises(ValueError, match=match):
        default_agent_config("cddpg", **overrides)


def test_unknown_algo_and_mismatches_raise():
    with pytest.raises(ValueError, match="unknown algo 'sac'"):
        default_agent_config("sac")
    with pytest.raises(ValueError, match="unknown algo"):
        make_agent("td3", obs_space(), ACT)
    with pytest.raises(ValueError, match="config for algo 'ddpg'"):
        make_agent("cddpg", obs_space(), ACT, default_agent_config("ddpg"))
    with pytest.raises(ValueError, match="expects a 12-D observation"):
        make_agent("ddpg", obs_space("state"), ACT, default_agent_config("ddpg"))
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        make_agent("ddpg", obs_space(), gym.spaces.Box(-2, 2, (3,), np.float32))


def test_config_round_trips_through_dict():
    cfg = default_agent_config("cqac", actor_hidden=(32, 32), comp_decay="exponential",
                               comp_weight_end=0.05)
    assert AgentConfig.from_dict(cfg.to_dict()) == cfg


# ------------------------------------------------------------------------------ networks
def test_critic_branches_join_only_at_the_last_hidden_layer():
    agent = small_agent("ddpg")
    critic = agent.critic
    linears = [m for m in critic.modules() if isinstance(m, torch.nn.Linear)]
    # 2 state + 2 action branch layers, 1 joint hidden layer, 1 output layer.
    assert len(linears) == 6
    assert critic.state_branch[0].in_features == agent.obs_dim
    assert critic.action_branch[0].in_features == 3
    assert critic.joint[0].in_features == 16 + 8
    # The state branch ignores the action entirely.
    o = torch.randn(5, agent.obs_dim)
    h1 = critic.state_branch(o)
    h2 = critic.state_branch(o)
    assert torch.equal(h1, h2)
    q1, q2 = critic(o, torch.zeros(5, 3)), critic(o, torch.ones(5, 3))
    assert not torch.allclose(q1, q2)


def test_actor_and_cnet_are_bounded_and_three_hidden_layers():
    agent = small_agent("cddpg")
    for net in (agent.actor, agent.comp.cnet):
        hidden = [m for m in net.modules() if isinstance(m, torch.nn.Linear)][:-1]
        assert len(hidden) == 3
        out = net(100.0 * torch.randn(64, agent.obs_dim))
        assert out.shape == (64, 3) and out.abs().max() <= 1.0


def test_weights_depend_on_the_seed_only():
    a, b, c = small_agent("ddpg", seed=3), small_agent("ddpg", seed=3), small_agent("ddpg", 4)
    torch.manual_seed(123)  # the global RNG must not matter
    for pa, pb, pc in zip(a.actor.parameters(), b.actor.parameters(), c.actor.parameters(),
                          strict=True):
        assert torch.equal(pa, pb)
        assert not torch.equal(pa, pc)


# ------------------------------------------------------------------------------ buffer
def test_buffer_keeps_terminated_and_truncated_apart_and_wraps():
    buf = ReplayBuffer(4, obs_dim=2, act_dim=1)
    for i in range(6):
        buf.add(np.full(2, i), np.full(1, i), float(i), np.full(2, i + 1), i == 4, i == 5)
    assert len(buf) == 4 and buf.ptr == 2
    latest = buf.latest(3)
    assert latest.rew.tolist() == [3.0, 4.0, 5.0]
    assert latest.terminated.tolist() == [0.0, 1.0, 0.0]
    assert latest.truncated.tolist() == [0.0, 0.0, 1.0]
    batch = buf.sample(32, np.random.default_rng(0))
    assert set(batch.rew.tolist()) <= {2.0, 3.0, 4.0, 5.0}
    assert batch.obs.dtype == torch.float32 and batch.obs.shape == (32, 2)

    other = ReplayBuffer(4, 2, 1)
    other.load_state_dict(buf.state_dict())
    assert other.ptr == buf.ptr and np.array_equal(other.obs, buf.obs)
    with pytest.raises(ValueError, match="capacity mismatch"):
        ReplayBuffer(8, 2, 1).load_state_dict(buf.state_dict())
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(4, 2, 1).sample(1, np.random.default_rng(0))


@pytest.mark.parametrize("algo", ALGOS)
def test_td_target_bootstraps_through_truncation_only(algo):
    agent = small_agent(algo, gamma=0.9)
    o = torch.randn(3, agent.obs_dim)
    rew = torch.tensor([-1.0, -1.0, -1.0])
    batch = Batch(o, torch.zeros(3, 3), rew, o + 0.5,
                  terminated=torch.tensor([1.0, 0.0, 0.0]),
                  truncated=torch.tensor([0.0, 1.0, 0.0]))
    y = agent.td_target(batch, agent.beta)
    q_next = agent.backend.next_q(batch.next_obs,
                                  agent.backend.target_action(batch.next_obs, agent.beta))
    assert y[0].item() == -1.0  # terminal: no bootstrap
    assert y[1].item() == pytest.approx(-1.0 + 0.9 * q_next[1].item())  # time limit
    assert y[2].item() == pytest.approx(-1.0 + 0.9 * q_next[2].item())
    assert q_next[1].item() != 0.0


# ------------------------------------------------------------------------------ noise
@pytest.mark.parametrize("cls", [OUNoise, GaussianNoise])
def test_noise_is_seeded_and_restorable(cls):
    n1 = cls(3, 0.3, np.random.default_rng(7))
    n2 = cls(3, 0.3, np.random.default_rng(7))
    for _ in range(5):
        np.testing.assert_array_equal(n1(), n2())
    saved = n1.state_dict()
    after = [n1() for _ in range(4)]
    n3 = cls(3, 0.1, np.random.default_rng(999))
    n3.load_state_dict(saved)
    np.testing.assert_array_equal(np.array(after), np.array([n3() for _ in range(4)]))


def test_ou_noise_is_mean_reverting_and_correlated():
    n = OUNoise(1, 0.2, np.random.default_rng(0), theta=0.15)
    xs = np.array([n()[0] for _ in range(20000)])
    # Stationary std of x <- (1 - theta) x + sigma eps is sigma / sqrt(1 - (1 - theta)^2).
    assert xs.std() == pytest.approx(0.2 / np.sqrt(1 - 0.85**2), rel=0.1)
    assert np.corrcoef(xs[:-1], xs[1:])[0, 1] == pytest.approx(0.85, abs=0.03)
    n.reset()
    assert np.all(n.x == 0.0)


# ------------------------------------------------------------------------------ compensation
def test_compensation_weight_schedules():
    lin = default_agent_config("cddpg", comp_weight_start=1.0, comp_weight_end=0.2,
                               comp_decay_steps=100)
    assert compensation_weight(lin, 0) == 1.0
    assert compensation_weight(lin, 50) == pytest.approx(0.6)
    assert compensation_weight(lin, 100) == pytest.approx(0.2)
    assert compensation_weight(lin, 10_000) == pytest.approx(0.2)
    exp = dataclasses.replace(lin, comp_decay="exponential", comp_weight_end=0.01)
    assert compensation_weight(exp, 50) == pytest.approx(0.1)
    const = dataclasses.replace(lin, comp_decay="constant")
    assert compensation_weight(const, 10_000) == 1.0


@pytest.mark.parametrize("obs_mode", ["error", "state"])
def test_target_difference_is_the_bounded_observed_error(obs_mode):
    agent = small_agent("cddpg", obs_mode=obs_mode, cnet_gain=2.0, cnet_vel_gain=0.5)
    if obs_mode == "error":
        obs = torch.tensor([[0.1, -0.2, 3.0, 0.4, 0.0, -0.2, 0, 0, 0, 0, 0, 0]])
        want = [2 * 0.1 + 0.5 * 0.4, 2 * -0.2, 1.0]  # z saturates at 1
    else:  # p, v, p*: e_p = p* - p, velocity term damps v
        obs = torch.tensor([[1.0, 1.0, 1.0, 0.4, 0.0, 0.0, 1.1, 0.8, 5.0]])
        want = [2 * 0.1 - 0.5 * 0.4, 2 * -0.2, 1.0]
    got = agent.comp.target_difference(obs)[0]
    np.testing.assert_allclose(got.numpy(), want, atol=1e-6)


# ------------------------------------------------------------------------------ updates
@pytest.mark.parametrize("algo", ALGOS)
def test_one_update_moves_the_right_parameters(algo):
    tau = 0.05
    # beta < 1: with the convex mix at beta = 1 the actor has no say and no gradient.
    agent = small_agent(algo, tau=tau, comp_weight_start=0.5)
    fill(agent)
    actor0, critic0 = params(agent.actor), params(agent.critic)
    targets0 = [t.clone() for t in agent.target_params]
    cnet0 = params(agent.comp.cnet) if agent.comp is not None else None
    tcnet0 = (params(agent.comp.cnet_target)
              if agent.comp is not None and agent.comp.cnet_target is not None else None)

    losses = agent.update()
    assert np.isfinite(list(losses.values())).all()
    assert changed(actor0, agent.actor) and changed(critic0, agent.critic)

    if algo in ("qac", "cqac"):
        assert agent.actor_target is None and agent.critic_target is None
        assert agent.target_params == []
    else:
        online = list(agent.critic.parameters()) + list(agent.actor.parameters())
        for old, new, theta in zip(targets0, agent.target_params, online, strict=True):
            # Eq. 14: theta' = eta theta + (1 - eta) theta'_old, after the online step.
            torch.testing.assert_close(new, tau * theta.detach() + (1 - tau) * old,
                                       rtol=0, atol=1e-6)
            assert not torch.equal(new, old)

    if algo in ("cqac", "cddpg"):
        assert changed(cnet0, agent.comp.cnet)
        assert "cnet_loss" in losses
        if algo == "cddpg":
            for old, new, w in zip(tcnet0, agent.comp.cnet_target.parameters(),
                                   agent.comp.cnet.parameters(), strict=True):
                torch.testing.assert_close(new, tau * w.detach() + (1 - tau) * old,
                                           rtol=0, atol=1e-6)
        else:
            assert agent.comp.cnet_target is None
    else:
        assert agent.comp is None and "cnet_loss" not in losses


def test_q_gradient_objective_and_copy_target_update():
    agent = small_agent("cddpg", cnet_objective="q_gradient", tcnet_update="copy")
    fill(agent)
    cnet0 = params(agent.comp.cnet)
    agent.update()
    assert changed(cnet0, agent.comp.cnet)
    for w, wt in zip(agent.comp.cnet.parameters(), agent.comp.cnet_target.parameters(),
                     strict=True):
        assert torch.equal(w, wt)  # Eq. 19 literally: the TC-Net takes the same step


@pytest.mark.parametrize("objective", ["target_difference", "q_gradient"])
def test_cnet_is_frozen_once_beta_reaches_zero(objective):
    agent = small_agent("cddpg", cnet_objective=objective, comp_decay_steps=1)
    fill(agent)
    agent.steps = 1  # beta = 0 from here on
    cnet0, tcnet0 = params(agent.comp.cnet), params(agent.comp.cnet_target)
    actor0 = params(agent.actor)
    losses = agent.update()
    assert agent.beta == 0.0 and "cnet_loss" not in losses
    assert not changed(cnet0, agent.comp.cnet) and not changed(tcnet0, agent.comp.cnet_target)
    assert changed(actor0, agent.actor)


def test_actor_starts_delays_the_actor():
    agent = small_agent("ddpg", actor_starts=2)
    fill(agent)
    actor0 = params(agent.actor)
    agent.update()
    agent.update()
    assert not changed(actor0, agent.actor)
    agent.update()
    assert changed(actor0, agent.actor)


def test_observe_schedules_updates_and_anneals():
    agent = small_agent("cddpg", learning_starts=5, train_freq=2, noise_sigma=0.4,
                        noise_sigma_end=0.0, noise_decay_steps=10, comp_decay_steps=10)
    o = np.zeros(agent.obs_dim, np.float32)
    results = [agent.observe(o, np.zeros(3, np.float32), -1.0, o, False, False)
               for _ in range(10)]
    assert [r is not None for r in results] == [False] * 5 + [True, False, True, False, True]
    assert agent.updates == 3 and agent.steps == 10
    assert agent.noise.sigma == pytest.approx(0.0) and agent.beta == pytest.approx(0.0)


# ------------------------------------------------------------------------------ acting
@pytest.mark.parametrize("algo", ALGOS)
def test_act_is_float32_in_bounds_and_deterministic_without_noise(algo):
    agent = small_agent(algo, noise_sigma=5.0)
    o = np.linspace(-3, 3, agent.obs_dim).astype(np.float32)
    a1, a2 = agent.act(o, explore=False), agent.act(o, explore=False)
    assert a1.dtype == np.float32 and a1.shape == (3,)
    np.testing.assert_array_equal(a1, a2)
    noisy = np.array([agent.act(o, explore=True) for _ in range(50)])
    assert noisy.min() >= -1.0 and noisy.max() <= 1.0
    assert noisy.std(axis=0).min() > 0.1


@pytest.mark.parametrize("mix", ["add", "convex"])
def test_compensation_enters_the_behaviour_action(mix):
    agent = small_agent("cddpg", comp_mix=mix, comp_weight_start=0.75)
    o = torch.randn(agent.obs_dim)
    with torch.no_grad():
        a, c = agent.actor(o), agent.comp.cnet(o)
        assert not torch.allclose(a, c)
        want = a + 0.75 * c if mix == "add" else 0.25 * a + 0.75 * c
    np.testing.assert_allclose(agent.act(o.numpy()), want.clamp(-1, 1).numpy(), atol=1e-6)


def test_default_critic_feeds_the_raw_action_to_the_joint_layer():
    agent = make_agent("ddpg", obs_space(), ACT)
    assert len(agent.critic.action_branch) == 0
    assert agent.critic.joint[0].in_features == 128 + 3


@pytest.mark.parametrize("algo", ALGOS)
def test_state_dict_round_trip_gives_identical_actions(algo):
    agent = small_agent(algo, seed=5)
    fill(agent, n=32)
    for _ in range(3):
        agent.update()
    o = np.random.default_rng(0).uniform(-2, 2, (5, agent.obs_dim)).astype(np.float32)
    state = agent.state_dict()
    clone = agent_from_state_dict(state)
    for x in o:
        np.testing.assert_array_equal(agent.act(x), clone.act(x))
        np.testing.assert_array_equal(agent.act(x, explore=True), clone.act(x, explore=True))
    # Updates continue identically too (optimiser moments, sampling RNG, counters).
    agent.update()
    clone.update()
    for p, q in zip(agent.actor.parameters(), clone.actor.parameters(), strict=True):
        assert torch.equal(p, q)
    assert clone.steps == agent.steps and clone.updates == agent.updates


def test_load_state_dict_rejects_another_algo():
    with pytest.raises(ValueError, match="checkpoint is for algo 'ddpg'"):
        small_agent("cddpg").load_state_dict(small_agent("ddpg").state_dict())
