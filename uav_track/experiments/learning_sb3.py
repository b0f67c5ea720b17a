"""Stable-Baselines3's agents, at their library defaults, on the project's env: the SB3 rows
of docs/learning.md (:func:`sb3_run`) and the probe of whether they learn to leave the box
(:func:`probe`, ``scripts/sb3_on_env.py``).

The probe trains TD3 and SAC (``MlpPolicy``, every hyperparameter SB3's default,
``device="cpu"``) for ``steps`` env steps on the project's own training env
(``default_config("ddpg").env.make_single()``: point mass, task "track", obs "error", reward
"dense", random helices, 400-step episodes), each env of :data:`ENVS`: ``v1`` the env's
failure term (a failure step pays -d / (1 - 0.95)), ``v0`` without it (the 0.1 MDP, where
leaving pays, the rewards being <= 0), ``g99`` the term at SB3's default discount 0.99, and
``worst`` the worst-case term (:class:`uav_track.sb3.WorstCaseFailure`). Each final policy
(deterministic) flies :data:`TARGETS`. SB3 is imported only by what trains.
"""

from __future__ import annotations

import contextlib
import inspect
import json
import platform
import time
from pathlib import Path
from typing import Any

from uav_track.envs.config import DEFAULT_FAILURE_GAMMA
from uav_track.experiments.learning import config_for, fly, fly_all

ALGOS = ("td3", "sac", "td3-noise")
# failure_penalty_gamma of each env ("worst" then replaces the term by the worst case)
ENVS = {"v1": DEFAULT_FAILURE_GAMMA, "g99": 0.99, "v0": None, "worst": DEFAULT_FAILURE_GAMMA}
WORST_GAMMA = 0.99  # the worst case's discount: SB3's default
TARGETS = (("helix", 0), ("accelerating_helix", 0), ("random_helix", 1), ("random_helix", 2),
           ("random_helix", 3))


# --------------------------------------------------------------- the learning report's rows
def sb3_class(agent: str) -> type:
    """The SB3 algorithm of a row ("sb3_td3", "sb3_sac_g99", ...)."""
    import stable_baselines3 as sb

    return {"td3": sb.TD3, "sac": sb.SAC}[agent.split("_")[1]]


def sb3_failure_gamma(recipe: str, plant: str, agent: str) -> float:
    """The failure term's discount an SB3 row trains with: SB3's default gamma for a
    ``*_g99`` row, else the recipe's DDPG's (the env the DDPG rows learn on)."""
    if agent.endswith("_g99"):
        return inspect.signature(sb3_class(agent)).parameters["gamma"].default
    return config_for(recipe, plant, "ddpg", 0, 1).agent.gamma


def sb3_run(recipe: str, plant: str, algo: str, seed: int, steps: int,
            eval_every: int) -> dict[str, Any]:
    """SB3's TD3 or SAC, every hyperparameter its library default, on the env the recipe's
    DDPG trains on (same vector env, failure term and env-step budget), through SB3VecEnv;
    ``algo`` "td3_g99" or "sac_g99": with the failure term at SB3's own discount (0.99)
    instead of DDPG's, so that leaving never pays SB3's agents either. SB3 trains in its
    own loop (``learn``), one call per curve point."""
    from uav_track.sb3 import SB3VecEnv

    cfg = config_for(recipe, plant, "ddpg", seed, steps)
    gamma = sb3_failure_gamma(recipe, plant, f"sb3_{algo}")
    venv = SB3VecEnv(cfg.env.make(cfg.num_envs, failure_penalty_gamma=gamma))
    model = sb3_class(f"sb3_{algo}")("MlpPolicy", venv, seed=seed, device="cpu", verbose=0)
    policy = lambda o: model.predict(o, deterministic=True)[0]  # noqa: E731
    env_kwargs = cfg.env.env_kwargs()
    curve, wall = [], 0.0
    while model.num_timesteps < steps:
        t0 = time.perf_counter()
        model.learn(min(eval_every, steps - model.num_timesteps), reset_num_timesteps=False)
        wall += time.perf_counter() - t0
        helix = fly(policy, "helix", env_kwargs)
        curve.append({"steps": model.num_timesteps, "wall_s": wall,
                      "actor_helix": helix["mean"], "actor_helix_failure": helix["failure"]})
    venv.close()
    return {"recipe": recipe, "plant": plant, "agent": f"sb3_{algo}", "seed": seed,
            "steps": model.num_timesteps, "train_wall_s": wall, "num_envs": cfg.num_envs,
            "curve": curve, "flights": {"actor": fly_all(policy, env_kwargs)},
            "library_defaults": True, "failure_gamma": gamma}


def stale(path: Path) -> bool:
    """An SB3 record trained with another failure term than its row's (records without
    ``failure_gamma`` were all trained at DDPG's, 0.95)."""
    agent = path.parent.name
    if not agent.startswith("sb3_"):
        return False
    recipe, plant = path.parent.parent.parent.name, path.parent.parent.name
    had = json.loads(path.read_text()).get("failure_gamma", 0.95)
    return had != sb3_failure_gamma(recipe, plant, agent)


# -------------------------------------------------------------------- do they leave the box?
def train_and_fly(algo: str, env_name: str, seed: int, steps: int) -> dict[str, Any]:
    """One probe run: train ``algo`` on env ``env_name``, fly :data:`TARGETS`."""
    import numpy as np
    import stable_baselines3 as sb
    from stable_baselines3.common.noise import NormalActionNoise

    from uav_track.evaluation import evaluate
    from uav_track.sb3 import WorstCaseFailure
    from uav_track.training import default_config

    cfg = default_config("ddpg")
    env = cfg.env.make_single(failure_penalty_gamma=ENVS[env_name])
    if env_name == "worst":
        env = WorstCaseFailure(env, gamma=WORST_GAMMA)
    cls = {"td3": sb.TD3, "sac": sb.SAC, "td3-noise": sb.TD3}[algo]
    kw = {"action_noise": NormalActionNoise(np.zeros(3), 0.1 * np.ones(3))
          } if algo == "td3-noise" else {}
    t0 = time.perf_counter()
    model = cls("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **kw).learn(steps)
    train_s = time.perf_counter() - t0

    def policy(obs):
        return model.predict(obs, deterministic=True)[0]

    flights = []
    for trajectory, eval_seed in TARGETS:
        res = evaluate(policy, trajectory=trajectory, seed=eval_seed, settle_time=5,
                       **cfg.env.env_kwargs())
        flights.append({"trajectory": trajectory, "seed": eval_seed,
                        "failure": res.metrics["failure"],
                        "pos_err_mean": float(res.metrics["pos_err_mean"]),
                        "duration_s": float(res.log["t"][-1])})
    env.close()
    return {"algo": algo, "env": env_name, "failure_gamma": ENVS[env_name], "seed": seed,
            "steps": steps, "train_s": round(train_s, 1), "flights": flights}


def upgrade(run: dict[str, Any]) -> dict[str, Any]:
    """A record named by its failure discount: one without it (older) has the env's own,
    and a term-on run is "v1" at the default discount, "g99" at 0.99 (as "g95" and "v1"
    at 0.99 were written for a while)."""
    gamma = run.get("failure_gamma", ENVS.get(run["env"], DEFAULT_FAILURE_GAMMA))
    env = run["env"]
    if env in ("v1", "g95", "g99"):
        env = {DEFAULT_FAILURE_GAMMA: "v1", 0.99: "g99"}[gamma]
    return {**run, "env": env, "failure_gamma": gamma}


def cell_key(run: dict[str, Any]) -> tuple:
    """A run's cell (of an upgraded record, whose env name says its failure discount)."""
    return run["algo"], run["env"], run["seed"], run["steps"]


def _cell(cell: tuple) -> dict[str, Any]:
    import torch

    torch.set_num_threads(1)
    return train_and_fly(*cell)


def table(runs: list[dict[str, Any]]) -> str:
    from uav_track.experiments.stats import mean_ci

    lines = ["| algo | env | seeds | out of bounds (of 5, per seed) | time in the box (s), 95 % CI "
             "| helix error (m), 95 % CI |", "|---|---|---|---|---|---|"]
    for algo in ALGOS:
        for env_name in ENVS:
            rows = sorted((r for r in runs if r["algo"] == algo and r["env"] == env_name),
                          key=lambda r: r["seed"])
            if not rows:
                continue
            oob = [sum(f["failure"] == "out_of_bounds" for f in r["flights"]) for r in rows]
            helix = [r["flights"][0] for r in rows]
            left = sum(f["failure"] is not None for f in helix)
            err = mean_ci(f["pos_err_mean"] for f in helix).format()
            # per seed, the mean over its five flights of how long each stayed inside
            stay = mean_ci(sum(f["duration_s"] for f in r["flights"]) / len(r["flights"])
                           for r in rows).format()
            note = f" ({left} of {len(helix)} left the box)" if left else ""
            lines.append(f"| {algo} | {env_name} | {','.join(str(r['seed']) for r in rows)} | "
                         f"{', '.join(map(str, oob))} | {stay} | {err}{note} |")
    return "\n".join(lines)


def probe(steps: int, seeds: list[int], algos: list[str], envs: list[str], workers: int,
          out: Path) -> str:
    """Train every missing (algo, env, seed) cell, seed-major so that a cut-short
    measurement still covers every cell, keeping ``out`` (JSON, written atomically after
    every run) up to date; returns the table of the asked-for runs."""
    import stable_baselines3
    import torch

    from uav_track.atomic import write_text

    torch.set_num_threads(1)
    runs = [upgrade(r) for r in json.loads(out.read_text())["runs"]] if out.exists() else []
    done = {cell_key(r) for r in runs}
    cells = [(algo, env_name, seed, steps) for seed in seeds for algo in algos
             for env_name in envs if (algo, env_name, seed, steps) not in done]
    with contextlib.ExitStack() as stack:
        if workers > 1 and len(cells) > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            pool = stack.enter_context(ProcessPoolExecutor(
                min(workers, len(cells)), mp_context=multiprocessing.get_context("spawn")))
            results = pool.map(_cell, cells)
        else:
            results = map(_cell, cells)
        for i, run in enumerate(results, 1):
            oob = sum(f["failure"] == "out_of_bounds" for f in run["flights"])
            print(f"[{i}/{len(cells)}] {run['algo']} {run['env']} seed {run['seed']}: {oob}/5 "
                  f"out of bounds, helix {run['flights'][0]['pos_err_mean']:.3f} m "
                  f"({run['train_s']:.0f} s)", flush=True)
            runs.append(run)
            write_text(out, json.dumps(
                {"python": platform.python_version(), "torch": torch.__version__,
                 "stable_baselines3": stable_baselines3.__version__,
                 "targets": [list(t) for t in TARGETS], "runs": runs}, indent=1))
    shown = [r for r in runs if r["steps"] == steps and r["seed"] in seeds
             and r["algo"] in algos and r["env"] in envs]
    return table(shown)
