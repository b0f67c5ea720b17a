"""Physics-fault soak: random-action quadrotor steps with random resets.

Drives ``TrackingEnv(plant="quadrotor")`` with uniformly random actions (a fraction of them
extreme: every axis at +/-1, i.e. full saturation), resets at every episode end and at random
times, and counts uncaught exceptions, failures by cause, and whether any observation or
velocity diverged. Writes JSON (``--out``) and prints a table.

    python scripts/soak_quadrotor.py --steps 100000 --out soak_quadrotor.json
"""

from __future__ import annotations

import argparse
import collections
import json
import time
import traceback

import numpy as np

from uav_track.envs import TrackingEnv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--extreme",
        type=float,
        default=0.3,
        help="fraction of steps with a saturating +/-1 command (default 0.3)",
    )
    parser.add_argument("--out", default="soak_quadrotor.json")
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    env = TrackingEnv(plant="quadrotor", task="catch", trajectory="mixed")
    env.reset(seed=args.seed)
    causes: collections.Counter[str] = collections.Counter()
    ends = collections.Counter()
    exceptions: list[str] = []
    max_speed = 0.0
    max_obs = 0.0
    saturated = 0
    t0 = time.perf_counter()
    for _ in range(args.steps):
        if rng.random() < args.extreme:
            action = rng.choice([-1.0, 1.0], size=3)
        else:
            action = rng.uniform(-1, 1, size=3)
        try:
            obs, reward, term, trunc, info = env.step(action)
        except Exception:  # the point of the soak: count them, never stop
            exceptions.append(traceback.format_exc(limit=3))
            env.reset()
            continue
        saturated += bool(info.get("saturated", False))
        max_speed = max(max_speed, float(np.linalg.norm(env.plant.velocity)))
        max_obs = max(max_obs, float(np.abs(obs).max()))
        if term:
            cause = info["failure"] or ("success" if info["success"] else "unnamed")
            causes[cause] += 1
        if term or trunc or rng.random() < 0.002:
            ends["terminated" if term else "truncated" if trunc else "random reset"] += 1
            env.reset()
    wall = time.perf_counter() - t0
    result = {
        "steps": args.steps,
        "seed": args.seed,
        "wall_s": wall,
        "steps_per_s": args.steps / wall,
        "uncaught_exceptions": len(exceptions),
        "exception_samples": exceptions[:3],
        "terminations_by_cause": dict(causes),
        "episode_ends": dict(ends),
        "unnamed_failures": causes.get("unnamed", 0),
        "saturated_steps": saturated,
        "max_speed_m_s": max_speed,
        "max_abs_obs": max_obs,
    }
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
    print(f"{args.steps} quadrotor steps in {wall:.1f} s ({args.steps / wall:.0f} steps/s)")
    print(f"uncaught exceptions: {len(exceptions)}")
    print(f"{'episode end':<16} {'count':>7}")
    for cause, n in sorted(causes.items()):
        print(f"{cause:<16} {n:>7}")
    for kind, n in sorted(ends.items()):
        print(f"{kind:<16} {n:>7}")
    print(
        f"steps with a saturated rotor: {saturated}; max speed {max_speed:.1f} m/s; "
        f"max |obs| {max_obs:.1f}"
    )
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
