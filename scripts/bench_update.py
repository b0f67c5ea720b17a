"""What each change to the update bought: ms per update along the way to today's code.

Times one agent update (sample, TD target, critic, actor, C-Net, target nets) on a full
buffer, the paths taking turns, all giving the same bits (tests/test_backprop.py):

- ``autograd``: autograd's ``backward()`` and ``torch.optim.Adam(fused=True).step()`` (the
  agents' first implementation, now the ``update_backend="autograd"`` backend,
  ``uav_track.agents.update``);
- ``manual+Adam.step``: hand-written backward passes, still through ``Adam.step()``;
- ``manual+fused``: hand-written backward and a direct ``torch._fused_adam_`` call (the
  default ``"fast"`` backend, ``uav_track.agents.fast``);
- the same with 2 torch threads (the machine has 2 cores).

    python scripts/bench_update.py --out runs/bench/update.json
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from uav_track.agents import default_agent_config, make_agent
from uav_track.agents.fast.adam import FusedAdam
from uav_track.envs import TrackingEnv

SIZES = {"64": {"critic_state_hidden": (64, 64), "critic_joint_hidden": 64},
         "default": {}}


def filled_agent(algo: str, size: str, backend: str, seed: int = 0):
    env = TrackingEnv(obs_mode="error")
    cfg = default_agent_config(algo, actor_starts=0, comp_decay_steps=10**9,
                               update_backend=backend, **SIZES[size])
    agent = make_agent(algo, env.observation_space, env.action_space, cfg, seed=seed)
    rng = np.random.default_rng(seed)
    n = 5000
    agent.buffer.add_batch(rng.uniform(-1, 1, (n, 12)), rng.uniform(-1, 1, (n, 3)),
                           -rng.uniform(0, 2, n), rng.uniform(-1, 1, (n, 12)),
                           np.zeros(n), np.zeros(n))
    agent.steps = n  # beta stays > 0, so CDDPG's C-Net is updated every time
    return agent


class _ThroughAdamStep(FusedAdam):
    """FusedAdam that always hands the step to Adam.step() (no cached state)."""

    def step(self, params, grads, grad_clip=0.0):
        self.reset()
        super().step(params, grads, grad_clip)


def make_update(algo: str, size: str, path: str):
    agent = filled_agent(algo, size, "autograd" if path == "autograd" else "fast")
    if path == "manual+Adam.step":
        b = agent.backend
        b.actor_adam, b.critic_adam = _ThroughAdamStep(b.actor_opt), _ThroughAdamStep(b.critic_opt)
        if agent.comp is not None:
            b.cnet_adam = _ThroughAdamStep(agent.comp.optimizer)
    return agent.update


def time_paths(algo: str, size: str, reps: int, repeats: int) -> dict[str, float]:
    """Median ms per update of each path; the paths take turns so that a slow spell of a
    shared machine hits all of them alike."""
    updates = {path: make_update(algo, size, path) for path in PATHS}
    runs: dict[str, list[float]] = {path: [] for path in PATHS}
    for k in range(repeats + 1):
        for path, update in updates.items():
            torch.set_num_threads(2 if path.endswith("2 threads") else 1)
            t0 = time.perf_counter()
            for _ in range(reps if k else 30):  # the first round warms up
                update()
            if k:
                runs[path].append(1e3 * (time.perf_counter() - t0) / reps)
    torch.set_num_threads(1)
    return {path: statistics.median(v) for path, v in runs.items()}


PATHS = ("autograd", "manual+Adam.step", "manual+fused", "manual+fused, 2 threads")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=150, help="updates per timing")
    p.add_argument("--repeats", type=int, default=5, help="timings per case (median)")
    p.add_argument("--algos", nargs="+", default=["ddpg", "cddpg"])
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    rows = []
    print(f"{'agent':<6} {'critic':<8} " + " ".join(f"{x:>24}" for x in PATHS))
    for algo in args.algos:
        for size in SIZES:
            ms = time_paths(algo, size, args.reps, args.repeats)
            rows += [{"algo": algo, "critic": size, "path": k, "ms_per_update": v}
                     for k, v in ms.items()]
            print(f"{algo:<6} {size:<8} " + " ".join(f"{ms[x]:>24.3f}" for x in PATHS),
                  flush=True)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        meta = {"torch": torch.__version__, "reps": args.reps, "repeats": args.repeats,
                "machine": platform.machine(), "python": platform.python_version()}
        args.out.write_text(json.dumps({"meta": meta, "results": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
