"""K seeds of one configuration trained in one process (:class:`~uav_track.agents.fast.
batched.AgentBatch`), and how fast that is against K solo runs.

One vector env holds every seed's ``config.num_envs`` envs, seed k's in rows k N .. k N + N - 1
and seeded as its solo run seeds them (``seed_k + j``), so with the batch's per-seed
numbers each seed's run is its solo run: :func:`train_seeds` gives the agents that K
``train_and_reset`` loops would. The run folders of K such seeds (metrics, checkpoints,
resume) are :mod:`uav_track.training.many`'s.

The timing functions (:func:`timed_batched`, :func:`timed_solo`, :func:`timed_pool`) are
``scripts/bench_seeds.py``'s: every case trains from scratch and its wall time covers
building the env and agents, exploring and updating.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
import torch

from uav_track.agents.fast.batched import AgentBatch
from uav_track.training.config import TrainConfig
from uav_track.training.loop import make_env, make_training_agent, train_and_reset


def check_seeds(seeds: Sequence[int]) -> list[int]:
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("give at least one seed")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must differ (a repeated seed repeats a run): {seeds}")
    return seeds


def seed_env(config: TrainConfig, k: int) -> Any:
    """The vector env of K seeds of ``config``: K x ``config.num_envs`` envs, each as
    :meth:`TrainConfig.make_env` builds them (QAC's K streams included, one env each)."""
    gamma = config.agent.gamma if config.failure_penalty else None
    return config.env.make(k * config.num_envs, failure_penalty_gamma=gamma)


def env_seeds(config: TrainConfig, seeds: Sequence[int]) -> list[int]:
    """The reset seed of every row of :func:`seed_env`: seed k's solo run seeds its env j
    with ``seed_k + j``."""
    return [s + j for s in seeds for j in range(config.num_envs)]


def make_batch(config: TrainConfig, seeds: Sequence[int], env: Any) -> AgentBatch:
    """The K fresh agents of ``config`` with ``seeds``, as their solo runs build them."""
    return AgentBatch([make_training_agent(dataclasses.replace(config, seed=s), env)
                       for s in seeds])


def train_seeds(config: TrainConfig, seeds: Sequence[int],
                steps: int | None = None) -> AgentBatch:
    """Train ``config`` with every seed in ``seeds`` for ``steps`` env steps each (default
    ``config.total_steps``; rounded up to a multiple of num_envs, as a run is), in one
    process on ``config.torch_threads`` threads. ``batch.agent(k)`` is seed k's agent."""
    seeds = check_seeds(seeds)
    steps = config.total_steps if steps is None else int(steps)
    if steps < 1:
        raise ValueError(f"steps must be a positive number of env steps, got {steps}")
    torch.set_num_threads(config.torch_threads)
    env = seed_env(config, len(seeds))
    batch = make_batch(config, seeds, env)
    obs, _ = env.reset(seed=env_seeds(config, seeds))
    for _ in range(-(-steps // config.num_envs)):
        obs = train_and_reset(batch, env, obs)
    return batch


def train_solo(config: TrainConfig, steps: int | None = None) -> Any:
    """``config``'s agent after ``steps`` env steps of the training loop without a run
    folder (the same numbers as :func:`uav_track.train`): the reference a batch equals."""
    steps = config.total_steps if steps is None else int(steps)
    torch.set_num_threads(config.torch_threads)
    env = make_env(config)
    agent = make_training_agent(config, env)
    obs, _ = env.reset(seed=config.seed)
    for _ in range(-(-steps // config.num_envs)):
        obs = train_and_reset(agent, env, obs)
    return agent


# -- timing (scripts/bench_seeds.py) --------------------------------------------------------
def _timed(fn: Any, *args: Any) -> float:
    """CPU seconds of ``fn(*args)`` in this process (all its threads): unlike wall time, the
    same on a busy machine as on an idle one, but for the caches and memory it shares."""
    t0 = time.process_time()
    fn(*args)
    return time.process_time() - t0


def timed_batched(config: TrainConfig, seeds: Sequence[int], steps: int) -> float:
    """CPU seconds of :func:`train_seeds` (``steps`` per seed)."""
    return _timed(train_seeds, config, seeds, steps)


def timed_solo(config: TrainConfig, steps: int) -> float:
    """CPU seconds of one solo run of ``steps`` env steps (:func:`train_solo`)."""
    return _timed(train_solo, config, steps)


def _warm() -> int:
    import uav_track.agents.fast  # noqa: F401  (torch and the agents)

    # The first Adam a process builds imports torch._dynamo (seconds): not training time.
    torch.optim.Adam([torch.zeros(1, requires_grad=True)])
    return 0


def timed_pool(jobs: Sequence[tuple[Any, tuple]], workers: int) -> tuple[float, list[float]]:
    """(wall seconds, each job's CPU seconds) for ``workers`` processes to run ``jobs``
    ((function, args) pairs returning their CPU seconds, e.g. K solo runs), the workers
    started and their imports done before the clock starts."""
    from uav_track.experiments.runners import _die_with_parent  # no orphan times on alone

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_die_with_parent,
                             initargs=(os.getpid(),)) as pool:
        list(pool.map(_warm_wait, [_warm] * workers))
        t0 = time.perf_counter()
        futures = [pool.submit(fn, *args) for fn, args in jobs]
        cpu = [f.result() for f in futures]
        return time.perf_counter() - t0, cpu


def _warm_wait(fn: Any) -> int:
    # Each worker holds its first task a moment, so every worker (not one) does the imports.
    out = fn()
    time.sleep(0.5)
    return out


def makespan(costs: Sequence[float], workers: int) -> float:
    """When the last of ``costs`` (seconds each, in order) ends on ``workers`` idle cores, each
    job going to the first free one (as a process pool hands them out)."""
    free = [0.0] * workers
    for c in costs:
        i = free.index(min(free))
        free[i] += c
    return max(free)


def split_seeds(seeds: Sequence[int], groups: int) -> list[list[int]]:
    """``seeds`` in ``groups`` near-equal consecutive groups (empty groups dropped)."""
    parts = np.array_split(np.asarray(list(seeds)), groups)
    return [[int(s) for s in p] for p in parts if len(p)]


MODES = {
    "solo": "K solo runs, two worker processes (one torch thread each)",
    "batched": "one process, one torch thread: all K seeds in one AgentBatch",
    "batched_2threads": "one process, two torch threads: all K seeds in one AgentBatch",
    "batched_x2": "two worker processes, one torch thread each, half the seeds in each",
}


def time_mode(config: TrainConfig, seeds: Sequence[int], steps: int, mode: str,
              workers: int = 2) -> tuple[float, list[float]]:
    """(wall seconds, CPU seconds of each process's training) to train every seed in
    ``seeds`` for ``steps`` env steps the way ``mode`` says (:data:`MODES`); each case in
    fresh worker processes."""
    seeds = check_seeds(seeds)
    one = dataclasses.replace(config, torch_threads=1)
    if mode == "solo":
        jobs = [(timed_solo, (dataclasses.replace(one, seed=s), steps)) for s in seeds]
        return timed_pool(jobs, min(workers, len(seeds)))
    if mode == "batched":
        return timed_pool([(timed_batched, (one, seeds, steps))], 1)
    if mode == "batched_2threads":
        two = dataclasses.replace(config, torch_threads=2)
        return timed_pool([(timed_batched, (two, seeds, steps))], 1)
    if mode == "batched_x2":
        groups = split_seeds(seeds, workers)
        return timed_pool([(timed_batched, (one, g, steps)) for g in groups], len(groups))
    raise ValueError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
