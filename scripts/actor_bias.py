"""Why a learned actor misses: its bias at zero error and its gain, on the paper helix.

Trains CDDPG on the point mass with a ``learning_report.py`` recipe, then probes the actor
alone along the helix: with zero position and velocity error, how far its output is from
the target's feed-forward a*/a_max (normalised action, per axis), and its gain d a / d e
(normalised action per metre). Bias over gain is the steady error it flies with.

    python scripts/actor_bias.py --recipe precise --steps 20000
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from uav_track.agents.pair import PolicyPair
from uav_track.experiments.learning import RECIPES, config_for, fly
from uav_track.targets.trajectories import make_trajectory
from uav_track.training import make_env, make_training_agent, train_and_reset


def probe(agent, a_max: float) -> dict:
    h = make_trajectory("helix")
    t = np.linspace(5, 60, 200)
    o = np.concatenate([np.zeros((200, 6)), h.vel(t), h.acc(t)], axis=1).astype(np.float32)
    with torch.no_grad():
        a = agent.actor(torch.from_numpy(o)).numpy()
        gains = []
        for axis in range(3):
            shifted = o.copy()
            shifted[:, axis] += 0.01
            moved = agent.actor(torch.from_numpy(shifted)).numpy()[:, axis]
            gains.append(float((moved - a[:, axis]).mean() / 0.01))
    off = a - h.acc(t) / a_max
    return {"bias_mean": off.mean(0).tolist(), "bias_abs": np.abs(off).mean(0).tolist(),
            "gain_per_m": gains}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--recipe", default="precise", choices=list(RECIPES))
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    cfg = config_for(args.recipe, "point_mass", "cddpg", args.seed, args.steps)
    env = make_env(cfg)
    agent = make_training_agent(cfg, env)
    obs, _ = env.reset(seed=cfg.seed)
    while agent.steps < args.steps:
        obs = train_and_reset(agent, env, obs)
    kw = cfg.env.env_kwargs()
    res = {"helix": fly(PolicyPair.of(agent).actor, "helix", kw),
           **probe(agent, kw["a_max"])}
    print(f"actor alone, helix: {res['helix']['mean']:.4f} m mean")
    print("at zero error, |A - a*/a_max| per axis: "
          + " / ".join(f"{x:.2f}" for x in res["bias_abs"]))
    print("gain, normalised action per m, per axis: "
          + " / ".join(f"{x:.1f}" for x in res["gain_per_m"]))
    if args.out is not None:
        args.out.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
