"""The training diagnostics leave a run as it was and measure what they say they measure."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uav_track.agents import make_agent
from uav_track.agents.buffer import Batch
from uav_track.experiments.diagnostics import Recorder, probe_metrics, train_recorded
from uav_track.training import default_config, make_env
from uav_track.training.seeds import train_solo


def _config(algo: str, steps: int = 240):
    # Updates, actor steps and (CDDPG) target nets all move within a few hundred steps.
    agent = {"learning_starts": 20, "actor_starts": 40}
    if algo in ("ddpg", "cddpg"):
        agent["batch_size"] = 16
    return default_config(algo, "tracking", agent=agent, total_steps=steps, progress=False,
                          tensorboard=False)


def _same(a, b, where="state") -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    elif isinstance(a, np.ndarray):
        assert np.array_equal(a, b), where
    elif isinstance(a, np.random.Generator):
        _same(a.bit_generator.state, b.bit_generator.state, where)
    elif hasattr(a, "__dict__") and not callable(a):
        assert type(a) is type(b), where
        _same(vars(a), vars(b), where)
    else:
        assert a == b, where


@pytest.mark.parametrize("algo", ["qac", "cddpg"])
def test_recording_changes_no_bit_of_the_run(algo):
    cfg = _config(algo)
    rec = Recorder(50, probe_size=32, eval_config=cfg)
    agent, env = train_recorded(cfg, rec)
    plain = train_solo(cfg)
    assert [r["step"] for r in rec.rows] == [50, 100, 150, 200, 240]
    assert rec.rows[-1]["actor_grad"] > 0  # the actor was probed while it learned
    # weights, Adam moments, noise, RNG states, counters, buffer: all the same bits
    _same(agent.state_dict(include_buffer=True), plain.state_dict(include_buffer=True))
    _, plain_env = train_recorded(cfg)  # no recorder
    _same(env.state_dict(), plain_env.state_dict(), "env")


def _agent(algo: str = "qac"):
    cfg = _config(algo)
    env = make_env(cfg)
    return make_agent(algo, env.single_observation_space, env.single_action_space,
                      cfg.agent, seed=0), env


def _batch(agent, n: int = 4, rew=None, terminated=None) -> Batch:
    g = torch.Generator().manual_seed(1)
    obs = torch.randn(n, agent.obs_dim, generator=g)
    act = torch.rand(n, agent.act_dim, generator=g) * 2 - 1
    rew = torch.zeros(n) if rew is None else torch.tensor(rew, dtype=torch.float32)
    term = torch.zeros(n) if terminated is None else torch.tensor(terminated, dtype=torch.float32)
    return Batch(obs, act, rew, torch.randn(n, agent.obs_dim, generator=g), term,
                 torch.zeros(n))


def test_a_saturated_actor_reads_saturation_one_no_spread_and_no_gradient():
    agent, _ = _agent()
    out = agent.actor.net[-2]
    with torch.no_grad():
        out.weight.zero_()
        out.bias.copy_(torch.tensor([20.0, -20.0, 20.0]))
    m = probe_metrics(agent, _batch(agent, 8))
    assert m["sat"] == 1.0 and m["act_std"] == 0.0 and m["act_mean_abs"] == 1.0
    assert m["actor_grad"] < 1e-12 and m["dq_da"] > 0  # tanh' ~ 0: the critic's pull is lost


def test_a_constant_critic_gives_the_td_error_by_hand():
    agent, _ = _agent()  # QAC: the TD target uses the online critic, here Q = 0.5 everywhere
    out = agent.critic.joint[-1]
    with torch.no_grad():
        out.weight.zero_()
        out.bias.fill_(0.5)
    m = probe_metrics(agent, _batch(agent, rew=[0.0, -1.0, 2.0, -3.0],
                                    terminated=[0, 0, 1, 0]))
    # delta = r + 0.95 (1 - term) 0.5 - 0.5 = -0.025, -1.025, 1.5, -3.025
    deltas = np.array([-0.025, -1.025, 1.5, -3.025])
    assert m["td_abs"] == pytest.approx(np.abs(deltas).mean(), rel=1e-6)
    assert m["td_std"] == pytest.approx(deltas.std(), rel=1e-5)
    assert m["q_abs"] == pytest.approx(0.5) and m["q_taken"] == pytest.approx(0.5)
    assert m["dq_da"] == 0.0 and m["actor_grad"] == 0.0


def test_the_action_gradient_matches_finite_differences_and_grads_stay_put():
    agent, _ = _agent()
    b = _batch(agent, 1)
    with torch.no_grad():  # a critic that depends on the action (the init is near flat)
        agent.critic.joint[-1].weight.mul_(300.0)
    marker = [torch.full_like(p, 7.0) for p in agent.actor.parameters()]
    for p, g in zip(agent.actor.parameters(), marker, strict=True):
        p.grad = g.clone()
    m = probe_metrics(agent, b)
    with torch.no_grad():
        a = agent.actor(b.obs)
        h, grad = 1e-3, []
        for i in range(agent.act_dim):
            e = torch.zeros_like(a)
            e[0, i] = h
            grad.append(float(agent.critic(b.obs, a + e) - agent.critic(b.obs, a - e)) / (2 * h))
    assert m["dq_da"] == pytest.approx(np.linalg.norm(grad), rel=1e-2)
    assert m["dq_da_align"] == pytest.approx(1.0)  # one state: it agrees with itself
    assert all(torch.equal(p.grad, g) for p, g in zip(agent.actor.parameters(), marker,
                                                       strict=True))


def test_bad_recorder_settings_are_one_clear_error():
    with pytest.raises(ValueError, match="period must be a positive"):
        Recorder(0)
    with pytest.raises(ValueError, match="probe_size must be a positive"):
        Recorder(10, probe_size=-1)


def test_the_report_writes_a_page_and_figure_from_tiny_runs(tmp_path):
    import importlib.util
    from pathlib import Path

    from uav_track.experiments import diagnostics as D

    spec = importlib.util.spec_from_file_location(
        "diagnostics_report", Path(__file__).parents[1] / "scripts" / "diagnostics_report.py")
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    groups = {a: [D.cached_run(tmp_path / f"{a}.json", _config(a, 120), 40)]
              for a in ("qac", "ddpg")}
    again = D.cached_run(tmp_path / "qac.json", _config("qac", 120), 40)
    assert again.get("cached") and again["rows"] == groups["qac"][0]["rows"]
    settings = {"plant": "point_mass", "steps": 120, "seeds": [0], "period": 40,
                "probe_size": 256, "wall_s": 1.0, "workers": 1, "cpu_s": 1.0, "runs": 2,
                "trained": 2, "command": "python scripts/diagnostics_report.py"}
    fig = report.figure(groups, tmp_path / "figures" / "d.png", "tiny")
    page = D.write_page(tmp_path / "d.md", groups, settings, fig,
                        report.fix_section(groups, {"window_64": groups["qac"]}))
    text = page.read_text()
    assert fig.stat().st_size > 10_000 and "![diagnostics](figures/d.png)" in text
    assert "## Diagnosis" in text and "dQ/da alignment across the probe" in text
    assert text.count("| QAC | 1 |") == len(D.table_points(120, 40))  # one row per table
    assert "| QAC window_64 | qac_window=64 |" in text
