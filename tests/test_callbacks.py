"""The training loop's callbacks: a caller's hooks see what the run folder gets, can stop a
run that then resumes to the same numbers, and can log rows of their own."""

from __future__ import annotations

import numpy as np
import torch
from conftest import TINY_AGENT

from uav_track.agents.pair import ACTOR_ALONE, HYBRID, ActorAlone, PolicyPair
from uav_track.training import WALL_CLOCK_FIELDS, default_config, read_csv, resume, train
from uav_track.training.callbacks import Callback


def tiny(run_dir, algo: str = "cddpg", **kw):
    kw = {"total_steps": 240, "eval_every": 120, "checkpoint_every": 80, **kw}
    return default_config(algo, agent=TINY_AGENT, env={"max_episode_steps": 40},
                          run_dir=str(run_dir), progress=False, **kw)


class Recorder(Callback):
    def __init__(self, stop_at: int | None = None) -> None:
        self.hooks, self.rows, self.steps, self.stop_at = [], {}, [], stop_at

    def on_start(self, loop):
        self.hooks.append(("start", loop.step))

    def on_step(self, loop):
        self.steps.append(loop.step)
        if self.stop_at is not None and loop.step >= self.stop_at:
            return False
        return None

    def on_log(self, loop, kind, row):
        self.rows.setdefault(kind, []).append(dict(row))

    def on_end(self, loop, complete):
        self.hooks.append(("end", loop.step, complete))


def _seeded(path):
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK_FIELDS} for r in read_csv(path)]


def test_a_callback_sees_every_row_the_run_folder_gets(tmp_path):
    rec = Recorder()
    train(tiny(tmp_path / "run"), callbacks=[rec])
    assert rec.hooks == [("start", 0), ("end", 240, True)]
    assert rec.steps == list(range(1, 241))
    episodes = read_csv(tmp_path / "run" / "metrics.csv")
    assert len(rec.rows["train"]) == len(episodes) >= 6
    assert [int(r["episode"]) for r in rec.rows["train"]] == [int(r["episode"]) for r in episodes]
    assert np.allclose([r["reward"] for r in rec.rows["train"]],
                       [float(r["reward"]) for r in episodes])
    evals = read_csv(tmp_path / "run" / "eval_metrics.csv")
    assert [r["step"] for r in rec.rows["eval"]] == [120, 240] == [int(r["step"]) for r in evals]


def test_callbacks_change_no_number(tmp_path):
    train(tiny(tmp_path / "plain"))
    train(tiny(tmp_path / "hooked"), callbacks=[Recorder()])
    for name in ("metrics.csv",):
        assert _seeded(tmp_path / "plain" / name) == _seeded(tmp_path / "hooked" / name)
    assert read_csv(tmp_path / "plain/eval_metrics.csv") == read_csv(
        tmp_path / "hooked/eval_metrics.csv")


def test_a_callback_stops_a_run_that_resumes_to_the_same_numbers(tmp_path):
    ref = train(tiny(tmp_path / "ref"))
    rec = Recorder(stop_at=100)
    stopped = train(tiny(tmp_path / "run"), callbacks=[rec])
    assert rec.hooks[-1] == ("end", 100, False)
    assert stopped.agent.steps == 100
    done = resume(tmp_path / "run")  # from the checkpoint at 80
    assert done.agent.steps == 240
    assert _seeded(tmp_path / "run/metrics.csv") == _seeded(tmp_path / "ref/metrics.csv")
    for name, t in ref.agent.actor.state_dict().items():
        assert torch.equal(t, done.agent.actor.state_dict()[name]), name


def test_a_callback_logs_rows_of_its_own_kind(tmp_path):
    class Halfway(Callback):
        def on_step(self, loop):
            if loop.step == 120:
                loop.log("note", {"step": loop.step, "beta": loop.agent.beta})

    rec = Recorder()
    train(tiny(tmp_path / "run"), callbacks=[Halfway(), rec])
    assert len(rec.rows["note"]) == 1 and rec.rows["note"][0]["step"] == 120
    assert 0.0 <= rec.rows["note"][0]["beta"] <= 1.0


def test_the_policy_pair_of_a_compensated_agent_and_a_plain_one(tmp_path):
    cddpg = train(tiny(tmp_path / "c", total_steps=40, eval_every=0)).agent
    ddpg = train(tiny(tmp_path / "d", "ddpg", total_steps=40, eval_every=0)).agent
    pair = PolicyPair.of(cddpg)
    assert isinstance(pair.actor, ActorAlone) and pair.hybrid is cddpg
    assert [name for name, _ in pair.flights()] == [ACTOR_ALONE, HYBRID]
    o = np.full(cddpg.obs_dim, 0.3, np.float32)
    np.testing.assert_array_equal(pair.actor.act(o), cddpg.act(o, compensate=False))
    cddpg.steps = 10**9  # past the decay, beta is 0: flies as the actor alone
    assert PolicyPair.of(cddpg).beta == 0.0
    assert [name for name, _ in PolicyPair.of(cddpg).flights(spent_hybrid=False)] == [ACTOR_ALONE]
    plain = PolicyPair.of(ddpg)
    assert plain.actor is ddpg and plain.hybrid is None and plain.beta == 0.0
    assert [name for name, _ in plain.flights()] == [ACTOR_ALONE]
