"""What the agents learn, judged on the learned policy: docs/learning.md and its figures.

For each recipe x plant x agent x seed, train from scratch (the package's loop, a run folder
under ``--out``/runs), fly the actor alone (no C-Net) on the paper helix every
``--eval-every`` env steps (the learning curve), and at the end fly the actor alone and the
agent's hybrid action on every evaluation target; the classical references and SB3's TD3 and
SAC (library defaults) fly the same targets. Each run is cached as JSON under ``--out``; a
rerun only trains what is missing. The recipes, targets, metrics and page are
:mod:`uav_track.experiments.learning` and :mod:`uav_track.experiments.learning_report`.

    python scripts/learning_report.py --plants point_mass --agents cddpg ddpg --sb3 td3 sac
    python scripts/learning_report.py --report-only --doc docs/learning.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uav_track.experiments.learning import HEADLINE, RECIPES, REPORT_SEEDS
from uav_track.experiments.learning_report import run_learning_report


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--recipes", nargs="+", default=[HEADLINE], choices=list(RECIPES))
    p.add_argument("--plants", nargs="+", default=["point_mass"])
    p.add_argument("--agents", nargs="*", default=["cddpg", "ddpg"],
                   choices=("qac", "ddpg", "cqac", "cddpg"))
    p.add_argument("--sb3", nargs="*", default=[], choices=("td3", "sac", "td3_g99", "sac_g99"),
                   help="SB3 rows; _g99: the failure term at SB3's discount 0.99")
    p.add_argument("--seeds", type=int, nargs="+", default=list(REPORT_SEEDS))
    p.add_argument("--steps", type=int, default=60_000, help="env steps per run")
    p.add_argument("--eval-every", type=int, default=10_000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, default=Path("runs/learning"))
    p.add_argument("--doc", type=Path, default=None, help="write the report here")
    p.add_argument("--figures", type=Path, default=None, help="default: <doc dir>/figures")
    p.add_argument("--report-only", action="store_true")
    args = p.parse_args(argv)
    for name in ("steps", "eval_every", "threads"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    run_learning_report(args.out, recipes=args.recipes, plants=args.plants,
                        agents=[*args.agents, *(f"sb3_{a}" for a in args.sb3)],
                        seeds=args.seeds, steps=args.steps, eval_every=args.eval_every,
                        threads=args.threads, doc=args.doc, figures=args.figures,
                        report_only=args.report_only)


if __name__ == "__main__":
    sys.exit(main())
