"""One run of a grid: train (or fly, for a reference), evaluate, write its record.

A compensated agent (CQAC, CDDPG) flies every evaluation twice: as the agent acts (the hybrid
A(s) + beta C(s), flights in ``eval/``) and as its actor alone (beta = 0, the learned policy,
in ``eval_actor/``), so that no accuracy figure measures the C-Net's hand-written tutor.

:func:`run_one` never raises on a run's own error: the record says "failed". The backends
(:mod:`uav_track.experiments.runners`, :mod:`uav_track.experiments.ray_backend`) call it.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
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


def _train(spec: RunSpec) -> RunRecord:
    from uav_track import training

    config = build_config(spec)
    run_dir = Path(spec.run_dir)
    saved = run_dir / "config.json"
    if ((run_dir / "checkpoints" / "last.pt").exists() and saved.exists()
            and json.loads(saved.read_text()) == json.loads(json.dumps(config.to_dict()))):
        result = training.resume(run_dir)  # an interrupted run goes on where it stopped
    else:
        # A checkpoint of some earlier config would be picked up by a later resume().
        shutil.rmtree(run_dir / "checkpoints", ignore_errors=True)
        result = training.train(config)
    flights = _evaluations(result.agent, spec, config.env, config.eval_settle_time,
                           config.env.obs_mode)
    actor_flights: Flights = {}
    if result.agent.comp is not None:  # without a C-Net the actor alone is the agent
        from uav_track.training.loop import ActorAlone

        actor_flights = _evaluations(ActorAlone(result.agent), spec, config.env,
                                     config.eval_settle_time, config.env.obs_mode, "eval_actor")
    train = training_summary(result.episodes, result.evals, budget=config.total_steps,
                             num_envs=config.num_envs)
    return RunRecord(spec, "ok", train=train, flights=flights, config=config.to_dict(),
                     actor_flights=actor_flights)


def _run_one(spec: RunSpec) -> RunRecord:
    if spec.trained:
        return _train(spec)
    policy, env_cfg, settle_time = reference.setup(spec)
    return RunRecord(spec, "ok", flights=_evaluations(policy, spec, env_cfg, settle_time, None))


def run_one(spec: RunSpec) -> RunRecord:
    """Train and evaluate one run; write and return its record (never raises on run errors).

    The record is ``result.json`` (status "ok") or, if anything raised, ``error.json`` (status
    "failed", the message and the traceback).
    """
    Path(spec.run_dir).mkdir(parents=True, exist_ok=True)
    atomic.remove_stale_temps_below(spec.run_dir)  # a killed worker's half-written files
    t0 = time.perf_counter()
    try:
        record = _run_one(spec)
    except Exception as e:  # recorded, reported, retried; never dropped
        record = RunRecord.failed(spec, e)
    record.wall_time_s = time.perf_counter() - t0
    record.save()
    return record


def crash_record(spec: RunSpec, e: BaseException) -> RunRecord:
    """The record of a run whose worker died (not the run itself): written as error.json."""
    record = RunRecord.failed(spec, e)
    record.save()
    return record
