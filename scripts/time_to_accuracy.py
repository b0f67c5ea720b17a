"""Wall time for an agent to reach a helix error target on the point mass, from scratch.

Trains with the library's own steps (``training.train_step``, or ``vector_train_step`` with
``--set num_envs=N``: explore, step, store, update) and every ``--eval-every`` env steps
flies the deterministic policy along the paper helix; stops at the first evaluation whose
mean composite error (t >= 5 s) is <= ``--target`` m. The default ``--policy actor`` judges
the actor alone (no C-Net): the RL policy itself. For a compensated agent the hybrid action
(A + beta C, with the C-Net's hand-written tutor in it) is flown beside it at every
evaluation and its first time to the target is reported too, labelled "hybrid".
Reports env steps and wall time, with and without the evaluation flights, per seed, as JSON
and a table. Agent, env and training fields are set as in ``uav-track train --set``.

    python scripts/time_to_accuracy.py --algo cddpg --target 0.1 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import torch

from uav_track.agents.pair import PolicyPair
from uav_track.evaluation import evaluate
from uav_track.overrides import single_overrides
from uav_track.training import (
    default_config,
    evaluate_on_schedule,
    make_env,
    make_training_agent,
    train_and_reset,
)


def _actor_error(agent, cfg) -> float:
    e = cfg.env
    res = evaluate(PolicyPair.of(agent).actor, obs_mode=e.obs_mode,
                   trajectory=cfg.eval_trajectory, seed=cfg.eval_seed,
                   settle_time=cfg.eval_settle_time, plant=e.plant, dt=e.dt, a_max=e.a_max,
                   success_radius=e.success_radius, plant_kwargs=dict(e.plant_kwargs))
    return res.metrics["pos_err_mean"]


def run(algo: str, seed: int, target: float, eval_every: int, max_steps: int, over: dict,
        policy: str) -> dict:
    cfg = default_config(algo, agent=over["agent"], env=over["env"],
                         **{**over["train"], "seed": seed})
    n = cfg.num_envs
    env = make_env(cfg)
    agent = make_training_agent(cfg, env)
    obs, _ = env.reset(seed=seed)
    agent.episode_start()
    t0 = time.perf_counter()
    eval_s, errs, hybrid_at = 0.0, [], None
    step, next_eval = 0, eval_every
    while step < max_steps:
        obs = train_and_reset(agent, env, obs)
        step += n
        if step >= next_eval:
            while next_eval <= step:  # N envs may cross several evaluation points at once
                next_eval += eval_every
            te = time.perf_counter()
            actor = _actor_error(agent, cfg)
            hybrid = (evaluate_on_schedule(agent, cfg, step)["pos_err_mean"]
                      if agent.comp is not None else actor)
            eval_s += time.perf_counter() - te
            if hybrid_at is None and hybrid <= target:
                hybrid_at = {"steps": step, "wall_s": time.perf_counter() - t0 - eval_s}
            err = actor if policy == "actor" else hybrid
            errs.append((step, err, actor, hybrid))
            if err <= target:
                break
    wall = time.perf_counter() - t0
    reached = bool(errs) and errs[-1][1] <= target
    return {"algo": algo, "seed": seed, "reached": reached, "steps": step,
            "updates": agent.updates, "wall_s": wall, "train_wall_s": wall - eval_s,
            "final_err": errs[-1][1] if errs else None, "hybrid_reached": hybrid_at,
            "curve": [dict(zip(("steps", "err", "actor_err", "hybrid_err"), e, strict=True))
                      for e in errs]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", default="cddpg")
    p.add_argument("--target", type=float, default=0.1, help="helix error target (m)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--eval-every", type=int, default=1000)
    p.add_argument("--max-steps", type=int, default=40_000)
    p.add_argument("--policy", choices=("actor", "agent"), default="actor",
                   help="stop when the actor alone (default; no C-Net) or the agent's hybrid "
                        "action reaches the target")
    p.add_argument("--set", action="append", metavar="FIELD=VALUE",
                   help="[agent.|env.]field=value override (repeatable)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    try:
        over = single_overrides(args.set)
        rows = [run(args.algo, s, args.target, args.eval_every, args.max_steps, over,
                    args.policy) for s in args.seeds]
    except ValueError as e:
        print(f"time_to_accuracy: error: {e}", file=sys.stderr)
        return 2
    print(f"{args.algo} ({args.policy}), target {args.target} m, overrides "
          f"{args.set or 'none'}")
    print(f"{'seed':>4} {'reached':>8} {'steps':>7} {'updates':>8} {'wall s':>8} "
          f"{'train s':>8} {'err m':>7} {'hybrid: steps':>14}")
    for r in rows:
        print(f"{r['seed']:>4} {str(r['reached']):>8} {r['steps']:>7} {r['updates']:>8} "
              f"{r['wall_s']:>8.1f} {r['train_wall_s']:>8.1f} {r['final_err']:>7.3f} "
              f"{(r['hybrid_reached'] or {}).get('steps', '-')!s:>14}")
    done = [r["wall_s"] for r in rows if r["reached"]]
    if done:
        print(f"median wall time to {args.target} m: {statistics.median(done):.1f} s "
              f"({len(done)}/{len(rows)} seeds reached it)")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"args": vars(args) | {"out": str(args.out)},
                                        "machine": platform.platform(), "runs": rows},
                                       indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
