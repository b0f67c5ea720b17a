"""The training loop's own cost per env step: act with noise, env step, store, no updates.

What a refactor of the env, the loop or the agent's bookkeeping adds or saves, without the
update's arithmetic (which dominates a training step and hides it). Median of ``--repeats``
x ``--steps`` steps on one env, DDPG, point mass; JSON and a table.

    python scripts/bench_loop.py --out runs/bench/loop.json
"""

from __future__ import annotations

import argparse
import inspect
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import torch

from uav_track.training import default_config, make_env, make_training_agent, train_and_reset


def loop_us(steps: int, repeats: int, algo: str = "ddpg") -> list[float]:
    cfg = default_config(algo, seed=0, agent={"learning_starts": 10**9})  # updates off
    env = make_env(cfg)
    agent = make_training_agent(cfg, env)
    obs, _ = env.reset(seed=0)
    # The 0.1 loop took the config too; this script times either side of a refactor.
    extra = (cfg,) if len(inspect.signature(train_and_reset).parameters) == 4 else ()
    for _ in range(500):
        obs = train_and_reset(agent, env, obs, *extra)
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            obs = train_and_reset(agent, env, obs, *extra)
        out.append(1e6 * (time.perf_counter() - t0) / steps)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--algo", default="ddpg", choices=("qac", "ddpg", "cqac", "cddpg"))
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    runs = loop_us(args.steps, args.repeats, args.algo)
    med = statistics.median(runs)
    print(f"{args.algo}: loop overhead {med:.1f} us per env step (median of {args.repeats} x "
          f"{args.steps}; runs {', '.join(f'{r:.1f}' for r in runs)})")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"algo": args.algo, "us_per_env_step": med,
                                        "runs_us": runs, "machine": platform.machine(),
                                        "torch": torch.__version__}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
