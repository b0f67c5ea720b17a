"""The actor alone (compensate=False, ActorAlone) is the learned policy without the C-Net."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import TINY_AGENT

from uav_track.agents import default_agent_config, make_agent
from uav_track.envs import TrackingEnv
from uav_track.training.loop import ActorAlone


def agent(mix: str):
    env = TrackingEnv(obs_mode="error")
    cfg = default_agent_config("cddpg", **{**TINY_AGENT, "comp_mix": mix})
    return make_agent("cddpg", env.observation_space, env.action_space, cfg, seed=4)


def observations(n=64):
    rng = np.random.default_rng(0)
    return rng.uniform(-2, 2, (n, 12)).astype(np.float32)


def zero_cnet(a) -> None:
    last = [m for m in a.comp.cnet.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.zero_()


def test_with_the_add_mix_the_actor_alone_is_the_agent_with_its_cnet_zeroed():
    a = agent("add")
    o = observations()
    assert a.beta == pytest.approx(1.0)
    alone = a.act(o, compensate=False)
    assert not np.array_equal(alone, a.act(o))  # the C-Net moves the hybrid action
    zero_cnet(a)
    np.testing.assert_array_equal(alone, a.act(o))  # A + beta * 0 = A
    np.testing.assert_array_equal(alone, ActorAlone(a).act(o))


def test_the_actor_alone_ignores_beta_and_the_cnet_under_the_convex_mix():
    a = agent("convex")
    o = observations()
    with torch.no_grad():
        direct = a.actor(torch.from_numpy(o)).numpy()
    alone = a.act(o, compensate=False)
    np.testing.assert_allclose(alone, np.clip(direct, -1, 1), rtol=0, atol=1e-7)
    zero_cnet(a)
    np.testing.assert_array_equal(alone, ActorAlone(a).act(o))  # the C-Net plays no part
    # At beta ~ 1 the hybrid is (1 - beta) A + beta C, not the actor.
    assert not np.allclose(a.act(o), alone)
