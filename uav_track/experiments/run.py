"""One run of a grid: train (or fly, for a reference), evaluate, write its record.

A compensated agent (CQAC, CDDPG) flies every evaluation twice: as the agent acts (the hybrid
A(s) + beta C(s), flights in ``eval/``) and as its actor alone (beta = 0, the learned policy,
in ``eval_actor/``), so that no accuracy figure measures the C-Net's hand-written tutor.

:func:`run_one` never raises on a run's own error: the record says "failed". The backends
(:mod:`uav_track.experiments.runners`, :mod:`uav_track.experiments.ray_backend`) call it.
It writes or clears nothing in the run folder before it holds the folder's lock
(:class:`~uav_track.training.RunLock`), so a folder another process trains in is left as it is.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from uav_track import atomic
from uav_track.experiments import reference
from uav_track.experiments.grid import (
    CROSS_TRAJECTORY,
    EVAL_SEED,
    EVAL_TRAJECTORIES,
    RunSpec,
    build_config,
)
from uav_track.experiments.records import (
    Flight,
    Flights,
    RunRecord,
    training_summary,
)

Done = Callable[[RunSpec, RunRecord], None]
"""Called with each run's record as it finishes."""


def _fly(policy: Any, spec: RunSpec, env_cfg: Any, plant: str, trajectory: str,
         settle_time: float, obs_mode: str | None, folder: str) -> Flight:
    from uav_track.evaluation import evaluate

    # On another plant, only the plant_kwargs that plant takes (EnvConfig.env_kwargs).
    kwargs = env_cfg.env_kwargs(plant)
    if obs_mode is None:  # a policy that declares its own (the reference controller)
        del kwargs["obs_mode"]
    res = evaluate(policy, trajectory=trajectory, seed=EVAL_SEED, settle_time=settle_time,
                   **kwargs)
    res.save(Path(spec.run_dir) / folder / plant / trajectory)
    return Flight(res.metrics)


def _evaluations(policy: Any, spec: RunSpec, env_cfg: Any, settle_time: float,
                 obs_mode: str | None, folder: str = "eval") -> Flights:
    out: Flights = {spec.plant: {}}
    for trajectory in EVAL_TRAJECTORIES:
        out[spec.plant][trajectory] = _fly(policy, spec, env_cfg, spec.plant, trajectory,
                                           settle_time, obs_mode, folder)
    for other in spec.cross_plants:
        # A failure on the other plant (e.g. its model is broken) must not lose the run.
        try:
            flight = _fly(policy, spec, env_cfg, other, CROSS_TRAJECTORY, settle_time, obs_mode,
                          folder)
        except Exception as e:
            flight = Flight(error=f"{type(e).__name__}: {e}")
        out[other] = {CROSS_TRAJECTORY: flight}
    return out


def _saved_config(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):  # none, or unreadable: not this config
        return None


def _resumes(spec: RunSpec) -> bool:
    """Whether the run resumes: its folder holds a checkpoint of this very config (read
    under the folder's lock). Otherwise train() starts it afresh and, under the same lock,
    clears what an earlier config left (a checkpoint a later resume() would pick up)."""
    run_dir = Path(spec.run_dir)
    if not (run_dir / "checkpoints" / "last.pt").exists():
        return False
    config = build_config(spec)
    saved = _saved_config(run_dir / "config.json")
    try:  # an older version's config.json, read as this version reads it
        saved = type(config).from_dict(saved).to_dict()
    except (TypeError, ValueError, KeyError, AttributeError):
        return False
    return json.loads(json.dumps(saved)) == json.loads(json.dumps(config.to_dict()))


def _fit(spec: RunSpec, resume: bool, lock: Any) -> Any:
    """Train (or resume) the agent under the run lock the caller holds."""
    from uav_track import training

    if resume:  # an interrupted run goes on where it stopped
        return training.resume(spec.run_dir, lock=lock)
    return training.train(build_config(spec), lock=lock)


def _trained_record(spec: RunSpec, result: Any) -> RunRecord:
    config = build_config(spec)
    flights = _evaluations(result.agent, spec, config.env, config.eval_settle_time,
                           config.env.obs_mode)
    from uav_track.agents.pair import PolicyPair  # torch loads only where a run trains

    actor_flights: Flights = {}
    pair = PolicyPair.of(result.agent)
    if pair.hybrid is not None:  # without a C-Net the actor alone is the agent
        actor_flights = _evaluations(pair.actor, spec, config.env, config.eval_settle_time,
                                     config.env.obs_mode, "eval_actor")
    train = training_summary(result.episodes, result.evals, budget=config.total_steps,
                             num_envs=config.num_envs)
    return RunRecord(spec, "ok", train=train, flights=flights, config=config.to_dict(),
                     actor_flights=actor_flights)


def _reference_record(spec: RunSpec) -> RunRecord:
    policy, env_cfg, settle_time = reference.setup(spec)
    return RunRecord(spec, "ok", flights=_evaluations(policy, spec, env_cfg, settle_time, None))


class FolderInUse(RuntimeError):
    """Another process holds the run folder's lock: this run leaves the folder alone."""


@contextlib.contextmanager
def _locked(run_dir: Path) -> Iterator[Any]:
    """Hold the run folder's :class:`~uav_track.training.RunLock` for the block
    (FolderInUse if another process holds it)."""
    from uav_track.training import RunLock

    lock = RunLock(run_dir)
    try:
        lock.acquire()
    except RuntimeError as e:
        raise FolderInUse(str(e)) from None
    try:
        yield lock
    finally:
        lock.release()


def _run_one(spec: RunSpec) -> RunRecord:
    """Train (or fly), evaluate and save, all under the run folder's lock: nothing is
    written or cleared, and no other writer can take the folder, between the decision to
    resume and the saved record."""
    t0 = time.perf_counter()
    with _locked(Path(spec.run_dir)) as lock:
        atomic.remove_stale_temps_below(spec.run_dir)  # a killed worker's half-written files
        if spec.trained:
            record = _trained_record(spec, _fit(spec, _resumes(spec), lock))
        else:
            record = _reference_record(spec)
        record.wall_time_s = time.perf_counter() - t0
        record.save()
    return record


def run_one(spec: RunSpec) -> RunRecord:
    """Train and evaluate one run; write and return its record (never raises on run errors).

    The record is ``result.json`` (status "ok") or, if anything raised, ``error.json`` (status
    "failed", the message and the traceback). A run folder another process holds (its lock,
    :class:`~uav_track.training.RunLock`) is left untouched, nothing removed or written: the
    record returned says "failed" and why, and is not saved (a rerun retries the run).
    """
    t0 = time.perf_counter()
    try:
        return _run_one(spec)
    except FolderInUse as e:
        return RunRecord.failed(spec, e, wall_time_s=time.perf_counter() - t0)
    except Exception as e:  # recorded, reported, retried; never dropped
        return save_record(RunRecord.failed(spec, e, wall_time_s=time.perf_counter() - t0))


def save_record(record: RunRecord) -> RunRecord:
    """Write ``record`` under its run folder's lock. A folder another process holds now is
    left alone: the record comes back failed, saying so, and unsaved."""
    try:
        with _locked(Path(record.spec.run_dir)):
            record.save()
    except FolderInUse as e:
        why = record.error or ""
        if str(e) not in why:
            why = f"{why}; not recorded: {e}" if why else f"not recorded: {e}"
        return dataclasses.replace(record, status="failed", error=why)
    return record


def crash_record(spec: RunSpec, e: BaseException) -> RunRecord:
    """The record of a run whose worker died (not the run itself): written as error.json."""
    return save_record(RunRecord.failed(spec, e))
