"""Quadrotor plant speed against raw MuJoCo, in one run on one core.

Rows (median of ``--repeats`` runs, ``--steps`` agent steps of 0.05 s = 10 physics steps):

- ``mj_step``: ``mujoco.mj_step`` 10 times per agent step, rotors held at hover: the floor.
- ``inner loop``: ``AttitudeController.update`` alone, 10 calls per agent step.
- ``plant ideal``: ``QuadrotorPlant.step`` of rung ``quadrotor_ideal`` under random commands
  (|a_i| <= 2 m/s^2).
- ``plant credible+weather``: rung ``quadrotor`` (rotor speeds, drag, retuned inner loop)
  plus wind, gusts and process noise.
- ``plant realistic``: rung ``quadrotor_realistic`` (every modelled effect, Dryden gusts,
  a per-episode parameter spread, motion-capture sensing).
- ``env ideal`` / ``env credible`` / ``env realistic``: ``TrackingEnv`` on rungs
  ``quadrotor_ideal`` / ``quadrotor`` / ``quadrotor_realistic`` (its airframe envelope)
  under random actions (obs, reward, bounds); the realistic one must stay >= 100x real time.

The real-time factor is simulated seconds per wall-clock second. Commands are drawn up front.

    python scripts/bench_quadrotor.py --steps 20000 --out bench_quadrotor.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np
from bench_env import random_action_seconds  # this folder: the same timing loop

from uav_track.envs import TrackingEnv
from uav_track.plants import make_plant
from uav_track.plants.quadrotor import QuadrotorPlant

START = np.array([5.0, 5.0, 5.0])
WEATHER = dict(noise_std=0.1, wind=(1.0, 0.0, 0.0), gust_std=0.3)


def bench_mj_step(steps: int, seed: int) -> float:
    plant = QuadrotorPlant()
    plant.reset(START, np.zeros(3), np.random.default_rng(seed))
    m, d, n = plant.model, plant.data, plant.n_substeps
    t0 = time.perf_counter()
    for _ in range(steps):
        for _ in range(n):
            mujoco.mj_step(m, d)
    return time.perf_counter() - t0


def bench_inner_loop(steps: int, seed: int) -> float:
    plant = QuadrotorPlant()
    plant.reset(START, np.zeros(3), np.random.default_rng(seed))
    ctrl, n = plant.controller, plant.n_substeps
    ctrl.set_command(0.5, -0.3, 0.2)
    rot, omega = plant.data.xmat[1].tolist(), [0.1, -0.2, 0.05]
    t0 = time.perf_counter()
    for _ in range(steps * n):
        ctrl.update(rot, omega)
    return time.perf_counter() - t0


def bench_plant(steps: int, seed: int, rung: str = "quadrotor_ideal", **kwargs) -> float:
    plant = make_plant(rung, 0.05, **kwargs)
    rng = np.random.default_rng(seed)
    cmds = rng.uniform(-2.0, 2.0, (steps, 3))
    plant.reset(START, np.zeros(3), rng)
    t0 = time.perf_counter()
    for i, a in enumerate(cmds):
        if "failure" in plant.step(a) or i % 200 == 199:  # stay inside the box
            plant.reset(START, np.zeros(3), rng)
    return time.perf_counter() - t0


def bench_env(steps: int, seed: int, rung: str = "quadrotor") -> float:
    return random_action_seconds(TrackingEnv(plant=rung, task="catch"), steps, seed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="agent steps per run")
    parser.add_argument("--repeats", type=int, default=3, help="median of this many runs")
    parser.add_argument("--out", default="bench_quadrotor.json")
    args = parser.parse_args()

    pinned = None
    if hasattr(os, "sched_setaffinity"):  # one core, as the figure claims
        pinned = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {pinned})

    dt = QuadrotorPlant().dt
    n_sub = QuadrotorPlant().n_substeps
    cases: dict[str, Callable[[int, int], float]] = {
        "mj_step": bench_mj_step,
        "inner loop": bench_inner_loop,
        "plant ideal": bench_plant,
        "plant credible+weather": lambda s, seed: bench_plant(s, seed, "quadrotor", **WEATHER),
        "plant realistic": lambda s, seed: bench_plant(s, seed, "quadrotor_realistic"),
        "env ideal": lambda s, seed: bench_env(s, seed, "quadrotor_ideal"),
        "env credible": bench_env,
        "env realistic": lambda s, seed: bench_env(s, seed, "quadrotor_realistic"),
    }
    rows = []
    for name, fn in cases.items():
        fn(min(args.steps, 500), 0)  # warm-up
        wall = statistics.median(fn(args.steps, r) for r in range(args.repeats))
        rows.append(
            {
                "case": name,
                "agent_steps_per_s": args.steps / wall,
                "us_per_agent_step": 1e6 * wall / args.steps,
                "us_per_physics_step": 1e6 * wall / (args.steps * n_sub),
                "real_time_factor": args.steps * dt / wall,
            }
        )
    base = rows[0]["us_per_agent_step"]
    for r in rows:
        r["cost_vs_mj_step"] = r["us_per_agent_step"] / base
    result = {
        "machine": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "pinned_cpu": pinned,
        "agent_dt_s": dt,
        "physics_steps_per_agent_step": n_sub,
        "steps": args.steps,
        "repeats": args.repeats,
        "rows": rows,
    }
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
    print(f"agent dt {dt} s = {n_sub} physics steps; one core (cpu {pinned})")
    print(f"{'case':<22} {'steps/s':>9} {'us/step':>8} {'us/phys':>8} {'RTF':>7} {'x mj':>6}")
    for r in rows:
        print(
            f"{r['case']:<22} {r['agent_steps_per_s']:>9.0f} {r['us_per_agent_step']:>8.1f} "
            f"{r['us_per_physics_step']:>8.2f} {r['real_time_factor']:>7.0f} "
            f"{r['cost_vs_mj_step']:>6.2f}"
        )
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
