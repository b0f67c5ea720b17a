"""Do Stable-Baselines3's agents, with their library defaults, learn to leave the box?

TD3 and SAC (``MlpPolicy``, every hyperparameter SB3's default, ``device="cpu"``) train
``--steps`` env steps on the project's own training env
(``default_config("ddpg").env.make_single()``: point mass, task "track", obs "error", reward
"dense", random helices, 400-step episodes), once with the env's failure term (``v1``: a
failure step pays -d / (1 - 0.95), staying at that distance forever at the project's agents'
discount) and once without it (``v0``: the 0.1 MDP, where leaving the 10 m box ends the
episode and, the rewards being <= 0, pays). ``g99`` is the term at SB3's default discount,
-d / (1 - 0.99): five times the default, so that leaving never pays SB3's agents either.
Each final policy (deterministic)
flies five fixed targets: the paper helix, the accelerating helix and three random helices
(evaluation seeds 1, 2, 3). The table gives, per algorithm and env, the flights that ended out
of bounds (of 5, per training seed), how long the flights stayed in the box and the mean helix
error, each with its 95 % CI over seeds (a flight that left the box counts its error until it
left, so a longer flight may show a larger error).

Two probes of why TD3 leaves: ``--envs worst`` replaces the failure term by the worst case
-sqrt(300) / (1 - 0.99) (the box's diagonal, 17.3 m, as the distance forever at SB3's gamma:
about -1732), so leaving costs as much wherever it happens; ``--algos td3-noise`` is TD3
with the Gaussian action noise (sigma 0.1) that the RL Zoo's TD3 settings add, SB3's default
being none. The second departs from the library defaults on purpose.

Runs already in ``--out`` (same algorithm, env, failure discount, seed and steps) are kept,
so an interrupted measurement resumes (a record without ``failure_gamma`` has the env's
default term, 0.95). One torch thread per worker.

    python scripts/sb3_on_env.py                      # 30k steps, seeds 0 1 2
    python scripts/sb3_on_env.py --seeds 0 --algos td3 --envs v1 v0
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import platform
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from uav_track.envs.core import DEFAULT_FAILURE_GAMMA

ALGOS = ("td3", "sac", "td3-noise")
ENVS = {"v1": DEFAULT_FAILURE_GAMMA, "g99": 0.99, "v0": None, "worst": DEFAULT_FAILURE_GAMMA}
# failure_penalty_gamma of each env ("worst" replaces the term)
WORST_GAMMA = 0.99
TARGETS = (("helix", 0), ("accelerating_helix", 0), ("random_helix", 1), ("random_helix", 2),
           ("random_helix", 3))


@contextlib.contextmanager
def failure_term(env_name: str) -> Iterator[None]:
    """For "worst", the env's failure term is the worst case while the block runs (the envs
    of later runs in this process get the env's own term back)."""
    import numpy as np

    from uav_track.envs import core

    if env_name != "worst":
        yield
        return
    worst = -math.sqrt(300.0) / (1.0 - WORST_GAMMA)
    own = core.failure_penalty
    core.failure_penalty = lambda cost, failed, gamma: np.where(failed, worst, 0.0)
    try:
        yield
    finally:
        core.failure_penalty = own


def train_and_fly(algo: str, env_name: str, seed: int, steps: int) -> dict:
    with failure_term(env_name):
        return _train_and_fly(algo, env_name, seed, steps)


def _train_and_fly(algo: str, env_name: str, seed: int, steps: int) -> dict:
    import numpy as np
    import stable_baselines3 as sb
    from stable_baselines3.common.noise import NormalActionNoise

    from uav_track.evaluation import evaluate
    from uav_track.training import default_config

    cfg = default_config("ddpg")
    env = cfg.env.make_single(failure_penalty_gamma=ENVS[env_name])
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
            "steps": steps,
            "train_s": round(train_s, 1), "flights": flights}


def upgrade(run: dict) -> dict:
    """A record named by its failure discount: one without it (older) has the env's own,
    and a term-on run is "v1" at the default discount, "g99" at 0.99 (as "g95" and "v1"
    at 0.99 were written for a while)."""
    gamma = run.get("failure_gamma", ENVS.get(run["env"], DEFAULT_FAILURE_GAMMA))
    env = run["env"]
    if env in ("v1", "g95", "g99"):
        env = {DEFAULT_FAILURE_GAMMA: "v1", 0.99: "g99"}[gamma]
    return {**run, "env": env, "failure_gamma": gamma}


def _key(run: dict) -> tuple:
    """A run's cell (of an upgraded record, whose env name says its failure discount)."""
    return run["algo"], run["env"], run["seed"], run["steps"]


def _cell(cell: tuple) -> dict:
    import torch

    torch.set_num_threads(1)
    return train_and_fly(*cell)


def table(runs: list[dict]) -> str:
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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--steps", type=int, default=30_000, help="env steps per run (30000)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2],
                   help="training seeds (0 1 2)")
    p.add_argument("--algos", nargs="+", choices=ALGOS, default=["td3", "sac"],
                   help="td3, sac (library defaults) or td3-noise (default: td3 sac)")
    p.add_argument("--envs", nargs="+", choices=list(ENVS), default=["v1", "v0"],
                   help="v1: the env's failure term on (the default env); v0: without it; "
                   "g99: the term at SB3's discount 0.99; worst: the worst-case term "
                   "(default: v1 v0)")
    p.add_argument("--workers", type=int, default=1,
                   help="runs at once, one process and one torch thread each (1)")
    p.add_argument("--out", type=Path, default=Path("runs/bench/sb3_on_env.json"))
    args = p.parse_args(argv)
    if args.steps < 1:
        p.error(f"--steps must be >= 1, got {args.steps}")
    if args.workers < 1:
        p.error(f"--workers must be >= 1, got {args.workers}")
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        p.error("needs Stable-Baselines3: pip install 'uav-track[sb3]'")

    import torch

    from uav_track.atomic import write_text

    torch.set_num_threads(1)
    runs = ([upgrade(r) for r in json.loads(args.out.read_text())["runs"]]
            if args.out.exists() else [])
    done = {_key(r) for r in runs}
    # seed-major: a cut-short measurement still covers every cell
    cells = [(algo, env_name, seed, args.steps) for seed in args.seeds for algo in args.algos
             for env_name in args.envs
             if (algo, env_name, seed, args.steps) not in done]
    with contextlib.ExitStack() as stack:
        if args.workers > 1 and len(cells) > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            pool = stack.enter_context(ProcessPoolExecutor(
                min(args.workers, len(cells)), mp_context=multiprocessing.get_context("spawn")))
            results = pool.map(_cell, cells)
        else:
            results = map(_cell, cells)
        for i, run in enumerate(results, 1):
            oob = sum(f["failure"] == "out_of_bounds" for f in run["flights"])
            print(f"[{i}/{len(cells)}] {run['algo']} {run['env']} seed {run['seed']}: {oob}/5 "
                  f"out of bounds, helix {run['flights'][0]['pos_err_mean']:.3f} m "
                  f"({run['train_s']:.0f} s)", flush=True)
            runs.append(run)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            write_text(args.out, json.dumps(
                {"python": platform.python_version(), "torch": torch.__version__,
                 "stable_baselines3": stable_baselines3.__version__,
                 "targets": [list(t) for t in TARGETS], "runs": runs}, indent=1))
    shown = [r for r in runs if r["steps"] == args.steps and r["seed"] in args.seeds
             and r["algo"] in args.algos and r["env"] in args.envs]
    print(f"\n{args.steps} steps, library defaults; flights: helix (60 s), accelerating "
          f"helix (15 s), random helices (seeds 1-3, 60 s each); time in the box: per seed, "
          f"the mean over its five flights\n")
    print(table(shown))
    return 0


if __name__ == "__main__":
    sys.exit(main())
