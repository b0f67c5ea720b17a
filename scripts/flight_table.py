"""Fly trained runs' actors alone, and optionally every reference, on the paper helices and the
aggressive held-out family: the table a tuning ablation is judged by.

RUNS is a run folder or a folder of them (``train --seeds 0-2 --out DIR`` writes DIR/seed<k>).
Each actor alone flies ``uav_track.experiments.yardsticks.targets()`` on eval seeds 0-4 on the
env its run trained on; ``--references`` flies the classical yardsticks on the same env and
envelope. Printed per flyer and target: mean error over completed flights, the worst max
error, chatter (m/s^2 per step) and failures counted; ``--out`` writes every flight as JSON.

    python scripts/flight_table.py runs/tune/h3 --references pd pid pid_drag_lag mpc
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from uav_track.experiments.yardsticks import RANDOM_SEEDS, targets
from uav_track.names import REFERENCES


def fly(name: str, make, env: dict, seeds) -> list[dict]:
    from uav_track.evaluation import evaluate

    rows = []
    for label, trajectory in targets():
        for seed in seeds:
            m = evaluate(make(), trajectory=trajectory, seed=seed, **env).metrics
            rows.append({"flyer": name, "target": label, "seed": seed,
                         "mean": m["pos_err_mean"], "max": m["pos_err_max"],
                         "chatter_accel": m["chatter_accel"], "failure": m["failure"]})
    return rows


def line(rows: list[dict]) -> str:
    ok = [r for r in rows if r["failure"] is None]
    if not ok:
        return f"all {len(rows)} failed"
    text = (f"err {np.mean([r['mean'] for r in ok]):.4f} m, max {max(r['max'] for r in ok):.4f}"
            f" m, chatter {np.mean([r['chatter_accel'] for r in ok]):.3f}")
    return text + (f", {len(rows) - len(ok)} of {len(rows)} failed" if len(ok) < len(rows) else "")


def main(argv: list[str] | None = None) -> int:
    from uav_track.agents.pair import PolicyPair
    from uav_track.control import reference_for_env
    from uav_track.training.loop import load_run

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, help="a run folder or a folder of run folders")
    p.add_argument("--references", nargs="*", default=[], choices=REFERENCES)
    p.add_argument("--seeds", nargs="+", type=int, default=list(RANDOM_SEEDS))
    p.add_argument("--out", type=Path, help="write every flight's row here as JSON")
    args = p.parse_args(argv)
    ckpts = ([args.runs / "checkpoints" / "last.pt"] if (args.runs / "checkpoints").is_dir()
             else sorted(args.runs.glob("*/checkpoints/last.pt")))
    if not ckpts:
        print(f"flight_table: error: no checkpoints/last.pt in {args.runs} or its folders",
              file=sys.stderr)
        return 2
    rows: list[dict] = []
    env: dict = {}
    for ckpt in ckpts:
        run = load_run(ckpt)
        env = run.config.env.env_kwargs()
        actor = PolicyPair.of(run.agent).actor
        rows += fly(f"{ckpt.parent.parent.name} actor alone", lambda a=actor: a, env, args.seeds)
    ref_env = {k: v for k, v in env.items() if k not in ("obs_mode", "action_history")}
    for ref in args.references:
        rows += fly(ref, lambda ref=ref: reference_for_env(ref, env), ref_env, args.seeds)
    for name in dict.fromkeys(r["flyer"] for r in rows):
        for label, _ in targets():
            mine = [r for r in rows if r["flyer"] == name and r["target"] == label]
            print(f"{name:26s} {label:20s} {line(mine)}")
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
