"""Headless render speed: frames per second of TrackingEnv.render() on both plants.

Flies the reference controller along the paper helix and times ``render()`` alone (MuJoCo
offscreen, the backend ``uav_track`` selected: EGL, else OSMesa), median of ``--repeats``.

    python scripts/bench_render.py --out runs/bench/render.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import uav_track  # noqa: F401  (selects the GL backend before mujoco loads)
from uav_track.control import ReferenceController
from uav_track.envs import TrackingEnv


def fps(plant: str, frames: int, width: int, height: int, camera: str) -> float:
    env = TrackingEnv(plant=plant, task="track", obs_mode="error", render_mode="rgb_array",
                      render_size=(width, height), render_camera=camera)
    ctrl = ReferenceController()
    obs, _ = env.reset(seed=0)
    env.render()  # GL context and scene setup are not part of the per-frame cost
    total = 0.0
    for _ in range(frames):
        obs, *_ = env.step(ctrl(obs))
        t0 = time.perf_counter()
        env.render()
        total += time.perf_counter() - t0
    env.close()
    return frames / total


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    rows = []
    for plant in ("point_mass", "quadrotor"):
        for camera in ("follow", "overview"):
            runs = [fps(plant, args.frames, args.width, args.height, camera)
                    for _ in range(args.repeats)]
            rows.append({"plant": plant, "camera": camera, "fps": statistics.median(runs)})
    backend = os.environ.get("MUJOCO_GL")
    print(f"{args.width}x{args.height}, MUJOCO_GL={backend}, median of {args.repeats} x "
          f"{args.frames} frames")
    print(f"{'plant':<11} {'camera':<9} {'frames/s':>9}")
    for r in rows:
        print(f"{r['plant']:<11} {r['camera']:<9} {r['fps']:>9.1f}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"backend": backend, "size": [args.width, args.height],
                                        "machine": platform.platform(), "rows": rows},
                                       indent=2) + "\n")


if __name__ == "__main__":
    main()
