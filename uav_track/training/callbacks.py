"""The training loop's hooks, and the callbacks a run folder is written by.

:func:`uav_track.training.train` runs one loop; everything beyond acting, stepping and
updating is a :class:`Callback`: the per-episode CSV, the scheduled evaluations, the
checkpoints, TensorBoard and the progress bar are the built-in ones (:func:`builtin`), and
``train(config, callbacks=[...])`` adds a caller's after them. A hook sees the loop as a
:class:`Loop`: the config, the agent, the env, the counters and the last transition.

Hooks, in the order they run:

- ``on_start(loop)``: once, before the first step (after a resume has restored the run).
- ``on_step(loop)``: after every vector step, once its finished episodes are logged. Return
  False to stop the run as if it had been killed (no final checkpoint; ``resume`` goes on).
- ``on_log(loop, kind, row)``: a row for the record: ``"train"`` (a finished episode, a row
  of metrics.csv) or ``"eval"`` (a row of eval_metrics.csv). :meth:`Loop.log` sends a row to
  every callback, so a callback can log rows of its own kinds.
- ``on_end(loop, complete)``: once, after the last step; ``complete`` when the run reached
  ``total_steps`` (not stopped early).

Wall time spent in callbacks is kept out of the ``ms_per_step`` column, which measures
acting, stepping and updating.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uav_track.agents.pair import PolicyPair
from uav_track.evaluation import evaluate
from uav_track.progress import progress_bar
from uav_track.training.config import TrainConfig
from uav_track.training.files import CHECKPOINT_FORMAT, append_csv, save_checkpoint

METRIC_FIELDS = ("episode", "reward", "steps", "ms_per_step", "total_steps", "success",
                 "final_distance", "mean_distance", "beta", "noise_sigma")
EVAL_METRICS = ("pos_err_mean", "pos_err_rms", "pos_err_max", "pos_err_mean_x",
                "pos_err_mean_y", "pos_err_mean_z", "vel_err_mean", "frac_within_r",
                "completed")
EVAL_FIELDS = ("step", *EVAL_METRICS, *(f"actor_{k}" for k in EVAL_METRICS))


@dataclass
class LoopState:
    """The loop's counters, stored in every checkpoint (its ``loop`` section)."""

    step: int = 0
    episode: int = 0
    n_evals: int = 0
    next_eval: int = 0
    next_checkpoint: int = 0


@dataclass
class Loop:
    """What a hook sees. ``obs`` is the observation the agent acts on next; ``ep_reward``,
    ``ep_steps`` and ``ep_dist`` the running sums of each env's episode; ``reward``,
    ``terminated``, ``truncated``, ``info`` the last vector step's, ``done`` the indices of
    the envs whose episode it ended."""

    config: TrainConfig
    run_dir: Path
    agent: Any
    env: Any
    state: LoopState
    obs: np.ndarray
    ep_reward: np.ndarray
    ep_steps: np.ndarray
    ep_dist: np.ndarray
    callbacks: list[Callback] = field(default_factory=list)
    reward: np.ndarray | None = None
    terminated: np.ndarray | None = None
    truncated: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)
    done: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def step(self) -> int:
        return self.state.step

    def log(self, kind: str, row: dict[str, Any]) -> None:
        """Send a row to every callback's ``on_log``."""
        for cb in self.callbacks:
            cb.on_log(self, kind, row)


class Callback:
    """Base class: every hook does nothing."""

    def on_start(self, loop: Loop) -> None:
        pass

    def on_step(self, loop: Loop) -> bool | None:
        return None

    def on_log(self, loop: Loop, kind: str, row: dict[str, Any]) -> None:
        pass

    def on_end(self, loop: Loop, complete: bool) -> None:
        pass


class Every(Callback):
    """A callback that fires every ``period`` env steps (counter ``state_field`` of
    :class:`LoopState`, so a resumed run fires where the first would have), never on the
    last step (``on_end`` covers it). Subclasses define ``fire``."""

    state_field = ""

    def __init__(self, period: int) -> None:
        self.period = period

    def on_step(self, loop: Loop) -> None:
        s, total = loop.state, loop.config.total_steps
        if s.step >= getattr(s, self.state_field) and s.step < total:
            while getattr(s, self.state_field) <= s.step:
                setattr(s, self.state_field, getattr(s, self.state_field) + (self.period or total))
            self.fire(loop)

    def fire(self, loop: Loop) -> None:
        raise NotImplementedError


def evaluate_on_schedule(agent: Any, config: TrainConfig, step: int) -> dict[str, Any]:
    """One row of eval_metrics.csv: the deterministic policy on ``config.eval_trajectory``,
    as the agent flies it and as its actor alone does (``actor_*``)."""
    row: dict[str, Any] = {"step": step}
    pair = PolicyPair.of(agent)
    for prefix, policy in (("", agent), ("actor_", pair.actor if pair.hybrid else None)):
        if policy is None:  # no C-Net: the actor alone is the agent
            row.update({f"{prefix}{k}": row[k] for k in EVAL_METRICS})
            continue
        res = evaluate(policy, trajectory=config.eval_trajectory, seed=config.eval_seed,
                       settle_time=config.eval_settle_time, **config.env.env_kwargs())
        row.update({f"{prefix}{k}": res.metrics[k] for k in EVAL_METRICS if k in res.metrics})
        row[f"{prefix}completed"] = int(bool(res.metrics.get("completed", True)))
    return row


class Evaluator(Every):
    """Flies the helix every ``eval_every`` steps and at the end; logs ``"eval"`` rows."""

    state_field = "next_eval"

    def fire(self, loop: Loop) -> None:
        row = evaluate_on_schedule(loop.agent, loop.config, loop.step)
        loop.state.n_evals += 1
        loop.log("eval", row)

    def on_end(self, loop: Loop, complete: bool) -> None:
        if complete:
            self.fire(loop)


class Checkpointer(Every):
    """Writes checkpoints/last.pt every ``checkpoint_every`` steps and at the end: everything
    a resume needs to go on with the same numbers."""

    state_field = "next_checkpoint"

    def fire(self, loop: Loop, complete: bool = False) -> None:
        save_checkpoint({
            "format": CHECKPOINT_FORMAT, "config": loop.config.to_dict(),
            "agent": loop.agent.state_dict(include_buffer=True), "env": loop.env.state_dict(),
            "obs": loop.obs, "ep_reward": loop.ep_reward, "ep_steps": loop.ep_steps,
            "ep_dist": loop.ep_dist, "loop": dataclasses.asdict(loop.state),
            "complete": complete,
        }, loop.run_dir / "checkpoints" / "last.pt")

    def on_end(self, loop: Loop, complete: bool) -> None:
        if complete:
            self.fire(loop, complete=True)


class CSVLogger(Callback):
    """``"train"`` rows to metrics.csv, ``"eval"`` rows to eval_metrics.csv."""

    FILES = {"train": ("metrics.csv", METRIC_FIELDS), "eval": ("eval_metrics.csv", EVAL_FIELDS)}

    def on_log(self, loop: Loop, kind: str, row: dict[str, Any]) -> None:
        if kind in self.FILES:
            name, fields = self.FILES[kind]
            append_csv(loop.run_dir / name, fields, row)


_TENSORBOARD_MISSING_SAID = False


class TensorBoardLogger(Callback):
    """The rows again as TensorBoard scalars (``run_dir/tensorboard``), when the tensorboard
    package is there; a resumed run purges the events past its checkpoint."""

    def __init__(self) -> None:
        self.writer = None

    def on_start(self, loop: Loop) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:  # the optional extra is not installed: said once per process
            global _TENSORBOARD_MISSING_SAID
            if not _TENSORBOARD_MISSING_SAID:
                _TENSORBOARD_MISSING_SAID = True
                print("note: no tensorboard/ is written: the tensorboard package is not "
                      "installed (pip install 'uav-track[tensorboard]'; --set tensorboard="
                      "false hides this)", file=sys.stderr)
            return
        step = loop.step
        self.writer = SummaryWriter(str(loop.run_dir / "tensorboard"),
                                    purge_step=step if step > 0 else None)

    def on_log(self, loop: Loop, kind: str, row: dict[str, Any]) -> None:
        if self.writer is not None:
            for key, value in row.items():
                if key not in ("episode", "step", "total_steps"):
                    self.writer.add_scalar(f"{kind}/{key}", float(value), loop.step)

    def on_end(self, loop: Loop, complete: bool) -> None:
        if self.writer is not None:
            self.writer.close()


class ProgressBar(Callback):
    """Steps done, episodes, the last episode's reward and final distance."""

    def on_start(self, loop: Loop) -> None:
        n = loop.config.num_envs
        label = f"train {loop.config.agent.algo}" + (f" x{n}" if n > 1 else "")
        self.bar = progress_bar(loop.config.total_steps, label, "step", initial=loop.step,
                                disable=not loop.config.progress)
        self.at, self.last = loop.step, None

    def on_log(self, loop: Loop, kind: str, row: dict[str, Any]) -> None:
        if kind == "train":
            self.last = row

    def on_step(self, loop: Loop) -> None:
        self.bar.update(loop.step - self.at)
        self.at = loop.step
        if len(loop.done) and self.last is not None:
            self.bar.set_postfix(ep=self.last["episode"], R=f"{self.last['reward']:.1f}",
                                 d=f"{self.last['final_distance']:.2f}")

    def on_end(self, loop: Loop, complete: bool) -> None:
        self.bar.close()


def builtin(config: TrainConfig) -> list[Callback]:
    """What every run writes, in order: progress, CSVs, TensorBoard (if asked for),
    evaluations, checkpoints. The checkpoint comes last, so it holds every row before it."""
    out: list[Callback] = [ProgressBar(), CSVLogger()]
    if config.tensorboard:
        out.append(TensorBoardLogger())
    return out + [Evaluator(config.eval_every), Checkpointer(config.checkpoint_every)]


def run_callbacks(loop: Loop, hook: str, *args: Any) -> tuple[float, bool]:
    """Call ``hook`` on every callback; returns (wall time spent, whether to go on)."""
    t0, go_on = time.perf_counter(), True
    for cb in loop.callbacks:
        if getattr(cb, hook)(loop, *args) is False:
            go_on = False
    return time.perf_counter() - t0, go_on
