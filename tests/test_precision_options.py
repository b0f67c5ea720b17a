"""Options for precise, smooth policies: log-magnified error inputs (obs_norm "error_log")
and the actor's temporal smoothness term (action_smoothness).

Off, they change no bit (tests/test_td3_options.py's stored digests cover the defaults);
on, each does what its AgentConfig field says, in both backends and through checkpoints.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch
from conftest import agent_with_data

from uav_track.agents import AgentConfig, agent_from_state_dict
from uav_track.agents.networks import ErrorLog


def flat(module) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in module.parameters()])


def run_updates(agent, n: int) -> None:
    for k in range(n):
        agent.steps = 400 + k
        agent.update()


def data_agent(algo="cddpg", backend="fast", **overrides):
    return agent_with_data(algo, backend, seed=5, transitions=400, data_seed=1, **overrides)


# ----------------------------------------------------------------------------- error_log
def test_error_log_magnifies_small_errors_and_passes_the_target_terms():
    f = ErrorLog()
    obs = torch.tensor([[0.001, -0.01, 1.0, 0.001, -0.1, 10.0, 0.3, -0.4, 0.5, 1.2, -0.7, 0.1]])
    out = f(obs)[0].double()
    # Position errors: log(1 + |x| / 0.05 m), sign kept; slope 20 per metre near zero.
    np.testing.assert_allclose(out[:3], [np.log1p(0.02), -np.log1p(0.2), np.log1p(20.0)],
                               rtol=1e-6)
    np.testing.assert_allclose(out[3:6], [np.log1p(0.01), -np.log1p(1.0), np.log1p(100.0)],
                               rtol=1e-6)
    assert out[0] / 0.001 == pytest.approx(20.0, rel=0.02)
    torch.testing.assert_close(f(obs)[0, 6:], obs[0, 6:], rtol=0, atol=0)
    torch.testing.assert_close(f(-obs)[0, :6], -f(obs)[0, :6], rtol=0, atol=0)


def test_error_log_feeds_every_net_the_same_map():
    raw, log = data_agent(), data_agent(obs_norm="error_log")
    # No parameters in the map: the same seed draws the same weights.
    assert torch.equal(flat(raw.actor), flat(log.actor))
    o = np.random.default_rng(2).uniform(-0.05, 0.05, (32, 12)).astype(np.float32)
    a_raw, a_log = raw.act(o, compensate=False), log.act(o, compensate=False)
    assert np.abs(a_raw - a_log).max() > 1e-4
    with torch.no_grad():
        expected = raw.actor(ErrorLog()(torch.as_tensor(o)))
    np.testing.assert_array_equal(a_log, expected.numpy().clip(-1, 1))


def test_error_log_needs_the_error_layout():
    with pytest.raises(ValueError, match="obs_norm='error_log' reads error coordinates"):
        AgentConfig(obs_mode="state", obs_norm="error_log")


def test_error_log_checkpoint_acts_the_same():
    agent = data_agent(obs_norm="error_log")
    run_updates(agent, 5)
    buf = io.BytesIO()
    torch.save(agent.state_dict(include_buffer=False), buf)
    buf.seek(0)
    back = agent_from_state_dict(torch.load(buf, weights_only=False))
    o = np.random.default_rng(3).uniform(-1, 1, (16, 12)).astype(np.float32)
    np.testing.assert_array_equal(back.act(o, compensate=False), agent.act(o, compensate=False))


# ---------------------------------------------------------------------- action_smoothness
@pytest.mark.parametrize("algo", ["ddpg", "cddpg"])
def test_smoothness_changes_the_actor_update_only_through_the_actor(algo):
    off, on = data_agent(algo), data_agent(algo, action_smoothness=1.0)
    # actor_starts 3: the actor first moves on update 4, after that update's critic step.
    run_updates(off, 4)
    run_updates(on, 4)
    assert torch.equal(flat(off.critic), flat(on.critic))
    assert not torch.equal(flat(off.actor), flat(on.actor))


def test_smoothness_is_zero_where_the_next_state_is_the_state():
    off, on = data_agent("ddpg"), data_agent("ddpg", action_smoothness=5.0)
    for agent in (off, on):  # s' = s in every stored transition: |A(s) - A(s')| = 0
        agent.buffer.next_obs[:] = agent.buffer.obs
    run_updates(off, 6)
    run_updates(on, 6)
    assert torch.equal(flat(off.actor), flat(on.actor))


@pytest.mark.parametrize("backend", ["fast", "autograd"])
def test_smoothness_brings_consecutive_actions_together(backend):
    def gap(agent):
        b = agent.buffer
        with torch.no_grad():
            a = agent.actor(torch.as_tensor(b.obs[:400]))
            a2 = agent.actor(torch.as_tensor(b.next_obs[:400]))
        return float(((a - a2) ** 2).sum(-1).mean())

    off = data_agent("ddpg", backend, actor_lr=1e-2)
    on = data_agent("ddpg", backend, actor_lr=1e-2, action_smoothness=50.0)
    run_updates(off, 60)
    run_updates(on, 60)
    assert gap(on) < 0.2 * gap(off)


def test_smoothness_must_be_non_negative():
    with pytest.raises(ValueError, match="action_smoothness must be >= 0"):
        AgentConfig(action_smoothness=-1.0)
