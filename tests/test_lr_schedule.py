"""The learning-rate schedule (AgentConfig.lr_decay_steps, lr_end_factor).

Off (the defaults) it changes no bit; on, every optimiser's lr at an update is the linear
formula of the agent's env-step count, the same in both backends, through checkpoints and
through a resumed training run.
"""

from __future__ import annotations

import hashlib
import io

import numpy as np
import pytest
import torch
from conftest import SMALL_AGENT, TINY_AGENT, assert_golden
from conftest import agent_with_data as shared_agent_with_data

from uav_track.agents import agent_from_state_dict, default_agent_config, make_agent
from uav_track.agents.config import DEFAULT_OMITTED
from uav_track.agents.fast import kernels
from uav_track.envs import TrackingEnv
from uav_track.training import default_config, resume, train

ON = {"lr_decay_steps": 400, "lr_end_factor": 0.1}
# (algo, twin_critics): every optimiser an agent can have (critic 2, C-Net) is covered.
CASES = [("qac", False), ("ddpg", False), ("cqac", False), ("cddpg", False), ("cddpg", True)]


def agent_with_data(algo: str, backend: str = "fast", **overrides):
    """An agent over 300 random transitions."""
    return shared_agent_with_data(algo, backend, seed=5, transitions=300, data_seed=1,
                                  **overrides)


def run_updates(agent, n: int = 12, start: int = 0) -> None:
    for k in range(start, start + n):
        agent.steps = 300 + 10 * k
        agent.update()


def digest(agent) -> str:
    """Nets, Adam moments and Adam lrs, hashed in the order the pre-schedule code had."""
    h = hashlib.sha256()
    st = agent.state_dict(include_buffer=False)
    for key in ("actor", "critic", "actor_target", "critic_target", "critic2"):
        for t in st.get(key, {}).values():
            h.update(t.numpy().tobytes())
    opts = [st["actor_opt"], st["critic_opt"]]
    opts += [st["comp"]["optimizer"]] if "comp" in st else []
    opts += [st["critic2_opt"]] if "critic2_opt" in st else []
    for opt in opts:
        h.update(repr([g["lr"] for g in opt["param_groups"]]).encode())
        for s in opt["state"].values():
            for t in s.values():
                h.update(t.numpy().tobytes())
    if agent.comp is not None:
        for t in agent.comp.cnet.state_dict().values():
            h.update(t.numpy().tobytes())
    return h.hexdigest()[:16]


def optimisers(agent) -> dict[str, tuple[torch.optim.Adam, float]]:
    """Each optimiser the agent has and the lr its config gives it."""
    c = agent.config
    out = {"actor": (agent.actor_opt, c.actor_lr), "critic": (agent.critic_opt, c.critic_lr)}
    if agent.critic2_opt is not None:
        out["critic2"] = (agent.critic2_opt, c.critic_lr)
    if agent.comp is not None:
        out["cnet"] = (agent.comp.optimizer, c.cnet_lr)
    return out


def expected_lr(base: float, steps: int, decay: int, end: float) -> float:
    return base * (1.0 - (1.0 - end) * min(1.0, steps / decay))


# ------------------------------------------------------------------------------ off
# tests/data/golden.json "lr_schedule_off" (key: the algo, "-twin" with twin critics): stored
# by this file's digest() on the code before the schedule existed, then re-stored from the
# code of the last version that matched them.
@pytest.mark.golden
@pytest.mark.parametrize("off", [{}, {"lr_decay_steps": 500, "lr_end_factor": 1.0},
                                 {"lr_decay_steps": 0, "lr_end_factor": 0.5}],
                         ids=["defaults", "factor_1", "steps_0"])
@pytest.mark.parametrize("backend", ["fast", "autograd"])
@pytest.mark.parametrize(("algo", "twin"), CASES)
def test_off_gives_the_bits_stored_before_the_schedule(algo, twin, backend, off):
    """Pins the bits of the builds golden.json holds; on any other, two runs agree."""
    twin_kw = {"twin_critics": True} if twin else {}

    def run() -> str:
        agent = agent_with_data(algo, backend, **twin_kw, **off)
        run_updates(agent)
        return digest(agent)

    assert_golden("lr_schedule_off", f"{algo}-twin" if twin else algo, run)


@pytest.mark.parametrize(("algo", "twin"), CASES)
def test_the_schedule_changes_the_update(algo, twin):
    twin_kw = {"twin_critics": True} if twin else {}
    off, on = agent_with_data(algo, **twin_kw), agent_with_data(algo, **twin_kw, **ON)
    run_updates(off)
    run_updates(on)
    assert digest(off) != digest(on)
    for name, p in on.actor.named_parameters():
        assert not torch.equal(p, dict(off.actor.named_parameters())[name]), name


# ------------------------------------------------------------------------------ on
@pytest.mark.parametrize("backend", ["fast", "autograd"])
@pytest.mark.parametrize(("algo", "twin"), CASES)
def test_lr_at_each_update_is_the_linear_formula_of_env_steps(algo, twin, backend,
                                                              monkeypatch):
    agent = agent_with_data(algo, backend, twin_critics=twin, **ON)
    opts = optimisers(agent)
    seen: list[dict[str, float]] = []
    step = agent.backend.update

    def spy(*args, **kwargs):  # the lrs the backend steps with
        seen.append({n: opt.param_groups[0]["lr"] for n, (opt, _) in opts.items()})
        return step(*args, **kwargs)

    monkeypatch.setattr(agent.backend, "update", spy)
    points = [0, 1, 100, 250, 399, 400, 401, 1000, 10**6]
    for s in points:
        agent.steps = s
        agent.update()
    for s, lrs in zip(points, seen, strict=True):
        for name, (_, base) in opts.items():
            if s >= ON["lr_decay_steps"]:  # the end factor exactly, and it stays
                assert lrs[name] == base * ON["lr_end_factor"], (name, s)
            else:
                want = expected_lr(base, s, ON["lr_decay_steps"], ON["lr_end_factor"])
                assert lrs[name] == pytest.approx(want, rel=1e-12, abs=0), (name, s)
    assert seen[0]["actor"] == agent.config.actor_lr  # step 0: the configured lr itself
    assert seen[3]["critic"] == pytest.approx(agent.config.critic_lr * (1 - 0.9 * 250 / 400))


def test_the_fast_kernel_steps_with_the_scheduled_lr(monkeypatch):
    agent = agent_with_data("cddpg", "fast", twin_critics=True, **ON)
    assert agent.backend.name == "fast"
    run_updates(agent, 4)  # each net's first step goes through Adam.step(), later ones direct
    lrs: list[float] = []
    fused = kernels.fused_adam_

    def spy(*args, lr, **kwargs):
        lrs.append(lr)
        return fused(*args, lr=lr, **kwargs)

    monkeypatch.setattr(kernels, "fused_adam_", spy)
    agent.steps = 380
    agent.update()  # critic, critic 2, actor, C-Net (beta > 0 until step 420)
    c, f = agent.config, 1.0 - 0.9 * 380 / 400
    assert lrs == pytest.approx([c.critic_lr * f, c.critic_lr * f, c.actor_lr * f,
                                 c.cnet_lr * f], rel=1e-12)


def test_parallel_envs_count_env_steps():
    """4 envs for 50 calls reach the lr one env reaches in 200: the schedule is per env step."""
    env = TrackingEnv(obs_mode="error")
    # train_freq 40: few updates, the last one at step 200 in both runs.
    cfg = default_agent_config("ddpg", **{**SMALL_AGENT, **ON, "learning_starts": 8,
                                          "train_freq": 40})
    lrs = {}
    for n in (1, 4):
        agent = make_agent("ddpg", env.observation_space, env.action_space, cfg, seed=0)
        agent.set_num_envs(n)
        obs = np.zeros((n, 12), np.float32)
        for _ in range(200 // n):
            agent.observe_batch(obs, np.zeros((n, 3), np.float32), np.zeros(n), obs,
                                np.zeros(n, bool), np.zeros(n, bool))
        assert agent.steps == 200
        lrs[n] = agent.actor_opt.param_groups[0]["lr"]
    assert lrs[1] == lrs[4] == expected_lr(cfg.actor_lr, 200, 400, 0.1)


# ------------------------------------------------------------------------------ checkpoints
@pytest.mark.parametrize("algo", ["cqac", "cddpg"])
def test_a_checkpoint_mid_decay_resumes_to_identical_weights(algo):
    twin = algo == "cddpg"
    agent = agent_with_data(algo, twin_critics=twin, **ON)
    run_updates(agent, 5)  # steps 340: mid-decay
    buf = io.BytesIO()
    torch.save(agent.state_dict(), buf)
    buf.seek(0)
    state = torch.load(buf, weights_only=False)
    assert state["config"]["lr_decay_steps"] == 400 and state["config"]["lr_end_factor"] == 0.1
    clone = agent_from_state_dict(state)
    assert clone.config == agent.config
    # Loading sets the lrs for the loaded step count, not some other step's.
    for name, (opt, base) in optimisers(clone).items():
        assert opt.param_groups[0]["lr"] == pytest.approx(
            expected_lr(base, clone.steps, 400, 0.1), rel=1e-12), name
    run_updates(agent, 10, start=5)  # through the end of the decay (step 400)
    run_updates(clone, 10, start=5)
    assert digest(agent) == digest(clone)
    assert agent.actor_opt.param_groups[0]["lr"] == agent.config.actor_lr * 0.1


def test_loading_uses_this_agents_schedule_not_the_checkpoints_lr():
    """A checkpoint's Adam lr is that of its last update; the loading agent's config and step
    count decide the lr it steps with."""
    decayed = agent_with_data("ddpg", **ON)
    run_updates(decayed, 12)  # steps 410: lr at the end factor
    constant = agent_with_data("ddpg")
    constant.load_state_dict(decayed.state_dict(include_buffer=False))
    assert constant.actor_opt.param_groups[0]["lr"] == constant.config.actor_lr


def test_checkpoint_names_the_schedule_only_when_on():
    """Off, a checkpoint is what it was before the schedule (the seeded hashes hold)."""
    off = agent_with_data("cddpg").state_dict(include_buffer=False)
    assert {"lr_decay_steps", "lr_end_factor"} <= set(DEFAULT_OMITTED)
    assert not {"lr_decay_steps", "lr_end_factor"} & set(off["config"])
    assert agent_from_state_dict(off).config == agent_with_data("cddpg").config
    only_steps = agent_with_data("cddpg", lr_decay_steps=100).state_dict(include_buffer=False)
    assert only_steps["config"]["lr_decay_steps"] == 100
    assert "lr_end_factor" not in only_steps["config"]


# ------------------------------------------------------------------------------ training
@pytest.mark.parametrize("num_envs", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_schedule_trains_and_resumes_through_the_training_loop(num_envs, tmp_path):
    def cfg(run_dir):
        return default_config("cddpg", agent={**TINY_AGENT, "lr_decay_steps": 200,
                                              "lr_end_factor": 0.2, "twin_critics": True},
                              env={"max_episode_steps": 60}, total_steps=300, eval_every=150,
                              checkpoint_every=100, num_envs=num_envs, progress=False,
                              run_dir=str(run_dir))
    whole = train(cfg(tmp_path / "a"))
    train(cfg(tmp_path / "b"), stop_after=150)  # killed mid-decay, checkpoint at step 100
    resumed = resume(tmp_path / "b")
    assert digest(whole.agent) == digest(resumed.agent)
    for a, b in zip(whole.agent.actor.parameters(), resumed.agent.actor.parameters(),
                    strict=True):
        assert torch.equal(a, b)
    for name, (opt, base) in optimisers(whole.agent).items():
        assert opt.param_groups[0]["lr"] == base * 0.2, name


# ------------------------------------------------------------------------------ config
@pytest.mark.parametrize(("overrides", "match"), [
    ({"lr_decay_steps": -1}, "lr_decay_steps must be >= 0"),
    ({"lr_decay_steps": 1.5}, "lr_decay_steps must be an integer"),
    ({"lr_decay_steps": True}, "lr_decay_steps must be an integer"),
    ({"lr_end_factor": 0.0}, r"lr_end_factor must lie in \(0, 1\]"),
    ({"lr_end_factor": -0.5}, r"lr_end_factor must lie in \(0, 1\]"),
    ({"lr_end_factor": 1.5}, r"lr_end_factor must lie in \(0, 1\]"),
    ({"lr_end_factor": float("nan")}, "lr_end_factor must be a finite number"),
])
def test_bad_schedule_values_are_one_line_value_errors(overrides, match):
    with pytest.raises(ValueError, match=match) as e:
        default_agent_config("ddpg", **overrides)
    assert "\n" not in str(e.value)
