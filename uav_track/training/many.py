"""K seeds of one configuration trained in one process, each writing its own run folder.

``train_many(config, seeds, run_dirs)`` writes in ``run_dirs[k]`` the folder the solo run
``train(replace(config, seed=seeds[k], run_dir=run_dirs[k]))`` writes: config.json,
metrics.csv, eval_metrics.csv and checkpoints/last.pt with the same contents (the wall-clock
column ms_per_step aside), so each folder loads alone and resumes alone with
:func:`~uav_track.training.loop.resume` to the solo run's numbers.

The K agents learn in one :class:`~uav_track.agents.fast.batched.AgentBatch` (one batched
kernel call per layer for all seeds). Every seed keeps the vector env its solo run builds and
seeds, and a :class:`~uav_track.training.callbacks.Loop` of its own, driven in lock-step: one
batched act, every seed's env steps, one batched store and update, then each seed's
bookkeeping and built-in callbacks (CSVs, evaluations, checkpoints, TensorBoard) exactly as
its solo run fires them. A seed's evaluations fly that seed's agent alone. One progress bar
counts every seed's env steps. There is no batched resume: a cut batch resumes seed by seed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from uav_track.agents import agent_from_state_dict
from uav_track.agents.fast.batched import AgentBatch
from uav_track.progress import progress_bar
from uav_track.training.callbacks import Loop, ProgressBar, builtin, run_callbacks
from uav_track.training.config import TrainConfig
from uav_track.training.files import check_replaceable, is_run_folder
from uav_track.training.loop import (
    TrainResult,
    holding,
    make_training_agent,
    new_loop,
    record_step,
    run_result,
    start_run_folder,
    stored_next,
)
from uav_track.training.seeds import check_seeds


class SeedAgent:
    """Seed ``k`` of a batch where a run's loop and callbacks expect its agent. What the loop
    itself reads (the compensation weight, the noise, the counters, ``episode_start``,
    ``state_dict`` for checkpoints) comes from the batch; anything else (``act``, the nets:
    an evaluation's flight) from an ordinary agent copied from seed k at the current step,
    without its buffer (training that copy leaves the batch alone)."""

    def __init__(self, batch: AgentBatch, k: int) -> None:
        self.batch, self.k = batch, k
        self._copy: Any = None
        self._copied_at: tuple[int, int] | None = None

    @property
    def beta(self) -> float:
        return self.batch.beta

    @property
    def noise(self) -> Any:
        return self.batch.agents[self.k].noise

    @property
    def steps(self) -> int:
        return self.batch.steps

    @property
    def updates(self) -> int:
        return self.batch.updates

    def episode_start(self, envs: np.ndarray | None = None) -> None:
        n = self.batch.n
        rows = np.arange(n) if envs is None else np.asarray(envs)
        self.batch.episode_start(rows + self.k * n)

    def state_dict(self, include_buffer: bool = True) -> dict[str, Any]:
        return self.batch.state_dict(self.k, include_buffer)

    def solo(self) -> Any:
        """Seed k as an ordinary agent at this step (no buffer)."""
        at = (self.batch.steps, self.batch.updates)
        if self._copied_at != at:
            self._copy = agent_from_state_dict(self.state_dict(include_buffer=False))
            self._copied_at = at
        return self._copy

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name in ("batch", "k", "_copy", "_copied_at"):
            raise AttributeError(name)
        return getattr(self.solo(), name)


def seed_run_dirs(base: str | Path, seeds: Sequence[int]) -> list[Path]:
    """``base/seed<k>`` for every seed: where ``uav-track train --seeds ... --out base``
    writes."""
    return [Path(base) / f"seed{s}" for s in seeds]


def train_many(config: TrainConfig, seeds: Sequence[int], run_dirs: Sequence[str | Path], *,
               overwrite: bool = False, stop_after: int | None = None) -> list[TrainResult]:
    """Train ``config`` with every seed in ``seeds`` in one process, seed ``seeds[k]`` into
    ``run_dirs[k]``, as its solo run would (see the module's docstring); one
    :class:`TrainResult` per seed, in order.

    A folder that already holds a run is refused unless ``overwrite`` (then its run is
    replaced, as ``train`` replaces one); a folder holding files of a run's names but no run
    is always refused. Every folder's :class:`~uav_track.training.files.RunLock` is taken
    before anything is written or deleted in any of them. ``stop_after`` stops every seed
    after that many env steps as if the process had been killed (no final checkpoint; each
    folder then resumes alone)."""
    seeds = check_seeds(seeds)
    dirs = [Path(d) for d in run_dirs]
    if len(dirs) != len(seeds):
        raise ValueError(f"give one run folder per seed: {len(seeds)} seeds, {len(dirs)} "
                         "folders")
    if len({d.resolve() for d in dirs}) != len(dirs):
        raise ValueError(f"every seed needs a run folder of its own, got {[str(d) for d in dirs]}")
    configs = [dataclasses.replace(config, seed=s, run_dir=str(d))
               for s, d in zip(seeds, dirs, strict=True)]
    torch.set_num_threads(config.torch_threads)
    # Bad values fail here, before any file is touched: the envs, the agents, the batch.
    envs = [c.make_env() for c in configs]
    batch = AgentBatch([make_training_agent(c, e) for c, e in zip(configs, envs, strict=True)])
    for d in dirs:  # before the lock files too: a user's folder stays untouched
        _check_free(d, overwrite)
    with contextlib.ExitStack() as locks:
        for d in dirs:
            locks.enter_context(holding(d))
        for d in dirs:  # again under the locks: another writer may have been first
            _check_free(d, overwrite)
        for c, d in zip(configs, dirs, strict=True):
            start_run_folder(c, d)
        return _run_batch(configs, envs, batch, stop_after)


def _check_free(run_dir: Path, overwrite: bool) -> None:
    if run_dir.exists() and not run_dir.is_dir():
        raise ValueError(f"{run_dir} is a file, not a run folder")
    check_replaceable(run_dir)
    if not overwrite and is_run_folder(run_dir):
        raise ValueError(f"{run_dir} already holds a run; resume it alone, replace it "
                         "(overwrite), or choose another folder")


def _run_batch(configs: list[TrainConfig], envs: list[Any], batch: AgentBatch,
               stop_after: int | None) -> list[TrainResult]:
    config, k, n = configs[0], len(configs), configs[0].num_envs
    loops: list[Loop] = []
    for i, (c, env) in enumerate(zip(configs, envs, strict=True)):
        callbacks = [cb for cb in builtin(c) if not isinstance(cb, ProgressBar)]
        loops.append(new_loop(c, Path(c.run_dir), SeedAgent(batch, i), env, callbacks))
    bar = progress_bar(k * config.effective_steps, f"train {config.agent.algo} x{k} seeds"
                       + (f" x{n} envs" if n > 1 else ""), "step", disable=not config.progress)
    for loop in loops:
        run_callbacks(loop, "on_start")
    t_start = [np.full(n, time.perf_counter()) for _ in loops]
    end = config.total_steps if stop_after is None else min(config.total_steps, stop_after)
    go_on = True
    while loops[0].state.step < end and go_on:
        obs = np.concatenate([loop.obs for loop in loops])
        actions = batch.explore_env(obs)
        steps = [loop.env.step(actions[i * n:(i + 1) * n]) for i, loop in enumerate(loops)]
        batch.observe_env(obs, actions, np.concatenate([s[1] for s in steps]),
                          np.concatenate([stored_next(s[0], s[4]) for s in steps]),
                          *(np.concatenate([s[j] for s in steps]) for j in (2, 3)))
        now = time.perf_counter()
        # ms_per_step is wall time per env step of the whole batch, callbacks left out.
        spent = sum(record_step(loop, s, t, now, k * n)
                    for loop, s, t in zip(loops, steps, t_start, strict=True))
        for loop in loops:
            took, go = run_callbacks(loop, "on_step")
            spent += took
            go_on = go_on and go
        for t in t_start:
            t += spent
        bar.update(k * n)
    for loop in loops:
        run_callbacks(loop, "on_end", loop.state.step >= loop.config.total_steps)
    bar.close()
    return [run_result(loop.run_dir, batch.agent(i)) for i, loop in enumerate(loops)]
