"""The one training loop, over a vector env of any size (one env is a vector of one).

``train(config)`` runs until ``config.total_steps`` env steps and writes to
``config.run_dir``:

- ``config.json``: the full :class:`TrainConfig` (env, agent and training fields);
- ``metrics.csv``: one row per episode (the data of the paper's Figs. 6-9): episode, reward,
  steps, ms_per_step (wall time per env step including updates), total_steps, success,
  final_distance, mean_distance, beta (compensation weight), noise_sigma;
- ``eval_metrics.csv``: every ``eval_every`` steps and at the end, the deterministic policy
  flown on ``eval_trajectory`` (the paper helix) with :func:`uav_track.evaluation.evaluate`,
  as the agent flies it and as its actor alone flies it (``actor_*`` columns, the RL policy
  without the C-Net; equal to the others for DDPG and QAC);
- ``checkpoints/last.pt``: everything needed to continue identically (agent networks,
  optimisers, noise, RNGs, counters, the replay buffer, the env's whole state and the run's
  config), written atomically after every ``checkpoint_every`` steps and at the end.

``resume(run_dir)`` reloads ``last.pt``, cuts the CSVs back to what the checkpoint had seen
and carries on; the result equals an uninterrupted run (except the wall-clock column). One
process at a time owns a run folder (:class:`~uav_track.training.files.RunLock`).

Everything written beside acting, stepping and updating is a callback
(:mod:`uav_track.training.callbacks`); ``train(config, callbacks=[...])`` adds more.
:func:`uav_track.training.many.train_many` drives K such loops, K seeds, from one process.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import shutil
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from uav_track.agents import agent_from_state_dict, make_agent
from uav_track.agents.base import ActorCriticAgent
from uav_track.agents.pair import ActorAlone  # noqa: F401  (public here before agents.pair)
from uav_track.atomic import atomic_path
from uav_track.config_checks import machine_cores
from uav_track.training.callbacks import (  # noqa: F401  (evaluate_on_schedule: public)
    EVAL_FIELDS,
    METRIC_FIELDS,
    Callback,
    Loop,
    LoopState,
    builtin,
    evaluate_on_schedule,
    run_callbacks,
)
from uav_track.training.config import EnvConfig, TrainConfig
from uav_track.training.files import (
    RunLock,
    check_replaceable,
    load_checkpoint,
    read_csv,
    truncate_csv,
)

# Columns that depend on the machine, not the seed; excluded when comparing runs.
WALL_CLOCK_FIELDS = ("ms_per_step",)


@dataclass
class TrainResult:
    """What a run produced: the agent, per-episode rows, evaluation rows, the run folder."""

    run_dir: Path
    agent: ActorCriticAgent
    episodes: list[dict[str, Any]]
    evals: list[dict[str, Any]]

    @property
    def final_eval(self) -> dict[str, Any]:
        return self.evals[-1] if self.evals else {}


@dataclass
class LoadedRun:
    """A trained agent and the config of the run that trained it."""

    agent: ActorCriticAgent
    config: TrainConfig
    path: Path

    @property
    def env(self) -> EnvConfig:
        return self.config.env


def load_run(checkpoint_path: str | Path) -> LoadedRun:
    """The agent in a checkpoint file (or a run folder's checkpoints/last.pt) and the
    TrainConfig it was trained with, so it can be flown on the env it learned."""
    ckpt = load_checkpoint(checkpoint_path)
    config = dict(ckpt["config"])
    # Flying a policy uses no training threads: a run from a machine with more cores than
    # this one still flies here (resume keeps refusing, as its numbers may depend on them).
    threads = config.get("torch_threads")
    if type(threads) is int and threads > machine_cores():
        config["torch_threads"] = machine_cores()
    try:
        run_config = TrainConfig.from_dict(config)
    except (TypeError, KeyError) as e:
        raise ValueError(f"{checkpoint_path}: its config is not a valid TrainConfig "
                         f"({type(e).__name__}: {e})") from None
    with _named_damage(checkpoint_path, "agent"):
        agent = agent_from_state_dict(ckpt["agent"])
    return LoadedRun(agent, run_config, Path(checkpoint_path))


@contextlib.contextmanager
def _named_damage(path: str | Path, section: str) -> Iterator[None]:
    """A checkpoint section whose inner keys or types are not what this version wrote is a
    one-line ValueError naming the file, not a KeyError from deep inside a load."""
    try:
        yield
    except (KeyError, TypeError, AttributeError, IndexError) as e:
        raise ValueError(f"{path}: its {section!r} section is not what uav-track writes "
                         f"({type(e).__name__}: {str(e)[:160]}); the file is damaged or from "
                         "another version") from None


def load_agent(checkpoint_path: str | Path) -> ActorCriticAgent:
    """The agent stored in a checkpoint (see :func:`load_run` for its env too)."""
    return load_run(checkpoint_path).agent


def make_env(config: TrainConfig) -> Any:
    """The training env, a TrackingVectorEnv of ``config.num_envs``."""
    return config.make_env()


def make_training_agent(config: TrainConfig, env: Any) -> ActorCriticAgent:
    """``config``'s agent for ``env`` (from :func:`make_env`), seeded with ``config.seed``,
    its exploration noise drawing one row per env."""
    agent = make_agent(config.agent.algo, env.single_observation_space,
                       env.single_action_space, config.agent, seed=config.seed)
    agent.set_num_envs(config.num_envs)
    return agent


def train_step(agent: ActorCriticAgent, env: Any, obs: np.ndarray) -> tuple:
    """Act with exploration on every env, step, store and update. The buffer gets each
    finished episode's true last observation (``final_obs``), not the next one's first.
    Returns ``(next_obs, reward, terminated, truncated, info)``."""
    actions = agent.explore_env(obs)
    next_obs, reward, terminated, truncated, info = env.step(actions)
    agent.observe_env(obs, actions, reward, stored_next(next_obs, info), terminated, truncated)
    return next_obs, reward, terminated, truncated, info


def stored_next(next_obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
    """The next observations a buffer stores for a vector step: where an episode ended, its
    true last one (``final_obs``), not the next episode's first."""
    if "final_obs" not in info:
        return next_obs
    out = next_obs.copy()
    for i in np.flatnonzero(info["_final_obs"]):
        out[i] = info["final_obs"][i]
    return out


def train_and_reset(agent: ActorCriticAgent, env: Any, obs: np.ndarray) -> np.ndarray:
    """:func:`train_step`, then restart the noise of the envs whose episode ended (the env
    has reset them); returns the observation to act on next. For loops that train without
    writing a run folder (benchmarks, scripts)."""
    obs, _, terminated, truncated, _ = train_step(agent, env, obs)
    done = terminated | truncated
    if done.any():
        agent.episode_start(np.flatnonzero(done))
    return obs


def _final(info: dict[str, Any], key: str) -> np.ndarray:
    """``info[key]`` as of each env's last step: the finished episode's value where one ended
    (the step's info then shows the new episode's start)."""
    value = info[key]
    if "final_info" in info:
        done = info["_final_info"]
        value = np.where(done, info["final_info"][key], value)
    return value


def train(config: TrainConfig, stop_after: int | None = None, *,
          lock: RunLock | None = None, callbacks: Sequence[Callback] = ()) -> TrainResult:
    """Run ``config`` from scratch in ``config.run_dir`` (its old metrics are replaced).

    ``stop_after`` stops after that many env steps as if the process had been killed (no
    final checkpoint): for time-sliced jobs and the resume tests. ``lock``: the folder's
    :class:`RunLock`, already held by the caller (a grid run that decided under it whether to
    resume), so that no other writer can take the folder in between; by default train takes
    and releases its own. ``callbacks`` run after the built-in ones
    (:mod:`uav_track.training.callbacks`).
    """
    run_dir = Path(config.run_dir)
    env = make_env(config)  # bad env values fail here, before any file is touched
    check_replaceable(run_dir)  # before the lock file too: a user's folder stays untouched
    with holding(run_dir, lock):
        check_replaceable(run_dir)  # again under the lock: another writer may have been first
        start_run_folder(config, run_dir)
        return _run(config, run_dir, env, checkpoint=None, stop_after=stop_after,
                    callbacks=callbacks)


def start_run_folder(config: TrainConfig, run_dir: Path) -> None:
    """Clear an earlier run's files from ``run_dir`` and write ``config``'s config.json (the
    caller holds the folder's lock)."""
    try:
        # A stale checkpoint from an earlier run here must never be resumed against new CSVs.
        for name in ("metrics.csv", "eval_metrics.csv", "checkpoints/last.pt"):
            (run_dir / name).unlink(missing_ok=True)
        shutil.rmtree(run_dir / "tensorboard", ignore_errors=True)
        with atomic_path(run_dir / "config.json") as tmp:
            tmp.write_text(json.dumps(config.to_dict(), indent=2) + "\n")
    except OSError as e:
        raise OSError(f"cannot write the run folder {run_dir}: {e.strerror or e}") from e


@contextlib.contextmanager
def holding(run_dir: Path, lock: RunLock | None = None) -> Iterator[RunLock]:
    """The run folder's lock for the block: ``lock`` as given (held by the caller, who
    releases it), else one taken here and released after."""
    if lock is not None:
        if lock.path.parent.resolve() != run_dir.resolve() or not lock.held:
            raise ValueError(f"the lock given for {run_dir} is not held on that folder")
        yield lock
        return
    try:
        own = RunLock(run_dir).acquire()
    except OSError as e:
        raise OSError(f"cannot write the run folder {run_dir}: {e.strerror or e}") from e
    try:
        yield own
    finally:
        own.release()


def read_run_config(run_dir: str | Path) -> TrainConfig:
    """The TrainConfig in ``run_dir/config.json`` (run_dir set to that folder)."""
    run_dir = Path(run_dir)
    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        raise FileNotFoundError(f"{run_dir} is not a run folder (no config.json)")
    try:
        config = TrainConfig.from_dict(json.loads(cfg_path.read_text()))
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ValueError(f"{cfg_path} is not a valid run config: {type(e).__name__}: {e}") from e
    return dataclasses.replace(config, run_dir=str(run_dir))


# Fields that do not change a run's numbers: resuming may differ in them.
_NOT_COMPARED = ("run_dir", "progress", "tensorboard")


def config_differences(a: dict[str, Any], b: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted names of the fields where two config dicts differ (run_dir, progress
    ignored)."""
    out = []
    for key in sorted(set(a) | set(b)):
        if key in _NOT_COMPARED and not prefix:
            continue
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict) and key != "plant_kwargs":
            out += config_differences(x, y, f"{prefix}{key}.")
        elif json.dumps(x) != json.dumps(y):
            out.append(f"{prefix}{key}")
    return out


def resume(run_dir: str | Path, stop_after: int | None = None, *,
           lock: RunLock | None = None, callbacks: Sequence[Callback] = ()) -> TrainResult:
    """Continue the run in ``run_dir`` from ``checkpoints/last.pt`` to its total_steps.

    A run killed before its first checkpoint starts again from scratch (same seed, same
    numbers). A config.json edited since the checkpoint is refused, naming the fields.
    ``lock`` and ``callbacks`` as for :func:`train` (a callback with state of its own
    restores it itself).
    """
    run_dir = Path(run_dir)
    config = read_run_config(run_dir)
    if not (run_dir / "checkpoints" / "last.pt").exists():
        return train(config, stop_after=stop_after, lock=lock, callbacks=callbacks)
    with holding(run_dir, lock):
        checkpoint = load_checkpoint(run_dir)
        saved = checkpoint["config"]
        try:  # fields added since the checkpoint was written take their defaults, as here
            saved = TrainConfig.from_dict(saved).to_dict()
        except (TypeError, ValueError):
            pass  # the raw dict: its differences are named below
        changed = config_differences(config.to_dict(), saved)
        if changed:
            raise ValueError(f"{run_dir / 'config.json'} differs from the run's checkpoint in "
                             f"{', '.join(changed)}; a run resumes with the config it started "
                             "with (start a new run for new settings)")
        return _run(config, run_dir, make_env(config), checkpoint, stop_after=stop_after,
                    callbacks=callbacks)


def new_loop(config: TrainConfig, run_dir: Path, agent: Any, env: Any,
             callbacks: Sequence[Callback]) -> Loop:
    """A run's :class:`Loop` at its start: counters and sums at zero, ``env`` reset with the
    run's seed."""
    n = config.num_envs
    state = LoopState(next_eval=config.eval_every or config.total_steps,
                      next_checkpoint=config.checkpoint_every or config.total_steps)
    obs, _ = env.reset(seed=config.seed)
    return Loop(config, run_dir, agent, env, state, obs, np.zeros(n), np.zeros(n, np.int64),
                np.zeros(n), callbacks=list(callbacks))


def _restore(run_dir: Path, agent: ActorCriticAgent, checkpoint: dict[str, Any]) -> LoopState:
    """The checkpoint's counters (agent loaded, CSVs cut back to what it had seen)."""
    with _named_damage(run_dir / "checkpoints" / "last.pt", "agent"):
        agent.load_state_dict(checkpoint["agent"])
    ls = LoopState(**checkpoint["loop"])
    truncate_csv(run_dir / "metrics.csv", METRIC_FIELDS, ls.episode, "episode")
    truncate_csv(run_dir / "eval_metrics.csv", EVAL_FIELDS, ls.n_evals, "step")
    return ls


def _run(config: TrainConfig, run_dir: Path, env: Any, checkpoint: dict[str, Any] | None,
         stop_after: int | None = None, callbacks: Sequence[Callback] = ()) -> TrainResult:
    torch.set_num_threads(config.torch_threads)
    n = config.num_envs
    agent = make_training_agent(config, env)
    callbacks = [*builtin(config), *callbacks]
    if checkpoint is None:
        loop = new_loop(config, run_dir, agent, env, callbacks)
    else:
        state = _restore(run_dir, agent, checkpoint)
        if checkpoint["complete"]:
            return run_result(run_dir, agent)
        with _named_damage(run_dir / "checkpoints" / "last.pt", "env"):
            env.load_state_dict(checkpoint["env"])
        obs = checkpoint["obs"].copy()
        sums = tuple(checkpoint[k].copy() for k in ("ep_reward", "ep_steps", "ep_dist"))
        loop = Loop(config, run_dir, agent, env, state, obs, *sums, callbacks=callbacks)
    state = loop.state
    run_callbacks(loop, "on_start")
    t_start = np.full(n, time.perf_counter())  # wall clock at each env's episode start
    end = config.total_steps if stop_after is None else min(config.total_steps, stop_after)
    go_on = True
    while state.step < end and go_on:
        transition = train_step(agent, env, loop.obs)
        spent = record_step(loop, transition, t_start, time.perf_counter(), n)
        took, go_on = run_callbacks(loop, "on_step")
        t_start += spent + took  # ms_per_step is training time: callbacks are left out
    run_callbacks(loop, "on_end", state.step >= config.total_steps)
    return run_result(run_dir, agent)


def record_step(loop: Loop, transition: tuple, t_start: np.ndarray, now: float,
                width: int) -> float:
    """The loop's bookkeeping after a vector step of its env (``transition``: what
    :func:`train_step` returned, the agent updated): counters, episode sums, a row for every
    finished episode (logged to the callbacks) and its noise restarted. ``t_start``: each
    env's wall clock at its episode's start (reset here where one ended, at ``now``);
    ``width``: env steps the process took in that vector step, so ms_per_step is wall time
    per env step. Returns the wall time the rows' callbacks took."""
    _, reward, terminated, truncated, info = transition
    state, agent = loop.state, loop.agent
    loop.obs, loop.reward, loop.terminated, loop.truncated, loop.info = transition
    state.step += loop.config.num_envs
    loop.ep_reward += reward
    loop.ep_steps += 1
    distance = _final(info, "distance")
    loop.ep_dist += distance
    loop.done = done = np.flatnonzero(terminated | truncated)
    spent = 0.0
    if len(done):
        success, failure = _final(info, "success"), _final(info, "failure")
        for i in done:
            state.episode += 1
            steps = loop.ep_steps[i]
            row = {
                "episode": state.episode, "reward": loop.ep_reward[i], "steps": int(steps),
                "ms_per_step": 1e3 * (now - t_start[i]) / (steps * width),
                "total_steps": state.step,
                "success": int(bool(success[i]) and failure[i] is None),
                "final_distance": distance[i], "mean_distance": loop.ep_dist[i] / steps,
                "beta": agent.beta, "noise_sigma": agent.noise.sigma,
            }
            t0 = time.perf_counter()
            loop.log("train", row)
            spent += time.perf_counter() - t0
        loop.ep_reward[done], loop.ep_steps[done], loop.ep_dist[done] = 0.0, 0, 0.0
        t_start[done] = now
        agent.episode_start(done)
    return spent


def run_result(run_dir: Path, agent: ActorCriticAgent) -> TrainResult:
    """The TrainResult of ``agent``'s run: its rows as ``run_dir``'s CSVs hold them."""
    def parse(rows: list[dict[str, str]]) -> list[dict[str, Any]]:
        return [{k: float(v) for k, v in r.items()} for r in rows]

    return TrainResult(run_dir, agent, parse(read_csv(run_dir / "metrics.csv")),
                       parse(read_csv(run_dir / "eval_metrics.csv")))
