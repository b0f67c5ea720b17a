"""The ``compare`` and ``reproduce`` subcommands: argument parsing and the calls only."""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from uav_track.experiments.claims import format_verdicts
from uav_track.experiments.grid import MAX_GRID_RUNS, MAX_STEPS
from uav_track.experiments.records import RunRecord
from uav_track.experiments.reference import GRID_REFERENCES
from uav_track.experiments.reports import REPRODUCE_PLANTS, compare, reproduce
from uav_track.experiments.runners import BACKENDS
from uav_track.experiments.tables import summary_text
from uav_track.names import ALGORITHMS, PLANTS, PRESETS, canonical
from uav_track.names import REFERENCES as REFERENCE_NAMES
from uav_track.overrides import parse_overrides


def _preset(text: str) -> str:
    return canonical("preset", text)  # the 0.1 spelling "track" still works


def _seed_list(text: str) -> list[range]:
    # Ranges, not lists: cmd_compare checks how many seeds they hold before expanding them.
    out = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        try:
            out.append(range(int(lo), int(hi if sep else lo) + 1))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"seeds are ints, ranges or lists like 0-4 or 0,2,5; got {text!r}") from None
    return out


def _seed_text(groups: list[list[range]]) -> list[str]:
    return [",".join(f"{r.start}-{r.stop - 1}" if len(r) != 1 else str(r.start) for r in g)
            for g in groups]


def add_cli_commands(sub: argparse._SubParsersAction) -> None:
    """Add the ``compare`` and ``reproduce`` subcommands to the CLI's subparsers."""
    p = sub.add_parser(
        "compare",
        help="train a grid of agents x plants x seeds and tabulate the results",
        description=textwrap.fill(
            "Train every combination of --algos x --plants x --seeds (x every combination of "
            "repeated --set values), each run in OUT/<plant>/<algo>/seed<k>[/<overrides>], "
            "evaluate the final agents on the paper helix, the accelerating helix and the other "
            "plants, and write OUT/results.md, OUT/results.csv and OUT/figures/. Finished runs "
            "are skipped, so an interrupted grid resumes; failed runs are listed and retried.",
            79),
        epilog=(
            "examples:\n"
            "  uav-track compare --algos ddpg cddpg --seeds 0-4 --steps 30000\n"
            "  uav-track compare --algos cddpg --set agent.actor_lr=1e-3 "
            "--set agent.actor_lr=3e-4\n"
            "  uav-track compare --plants point_mass quadrotor --backend ray --ray-address auto"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--algos", nargs="+", default=list(ALGORITHMS), choices=ALGORITHMS,
                   metavar="ALGO", help=f"agents, from {', '.join(ALGORITHMS)} (default: all four)")
    p.add_argument("--plants", nargs="+", default=["point_mass"], choices=PLANTS,
                   metavar="PLANT", help=f"plants, from {', '.join(PLANTS)} (default: point_mass)")
    p.add_argument("--seeds", type=_seed_list, nargs="+", default=[[range(1)]],
                   help="training seeds: ints, ranges (0-4) or lists (0,3) (default: 0)")
    p.add_argument("--steps", type=int, default=30_000,
                   help="env steps per run (default: 30000)")
    p.add_argument("--preset", default="tracking", choices=PRESETS, type=_preset,
                   help="training preset of uav_track.training (default: tracking)")
    p.add_argument("--set", dest="overrides", action="append", metavar="KEY=VALUE",
                   help="config override, e.g. agent.actor_lr=3e-4 or env.a_max=3; repeat a key "
                   "with other values to add a grid axis")
    p.add_argument("--references", nargs="*", default=list(GRID_REFERENCES),
                   choices=REFERENCE_NAMES, metavar="REF",
                   help=f"classical references flown once per plant, from "
                        f"{', '.join(REFERENCE_NAMES)} (default: "
                        f"{' '.join(GRID_REFERENCES)}; mpc needs uav-track[mpc]; none: give "
                        "the flag alone)")
    _add_backend_args(p, default_out="runs/compare")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser(
        "reproduce",
        help="check the paper's four claims and write their results page",
        description=textwrap.fill(
            "Train QAC, DDPG, CQAC and CDDPG on every rung of the plant ladder (or --plants), "
            "evaluate them and the two reference controllers, fly every final policy on every "
            "rung, and check the paper's four claims per rung (efficiency and stability, equal "
            "cost per step, ~70 % fewer steps, ~50 % lower error; the third read twice, so five "
            "verdicts per plant), judged on the actor alone, against thresholds fixed in "
            "uav_track/experiments/claims.py. Writes OUT/results.md (or --docs) with the "
            "tables and the train-on-rung x fly-on-rung tables, results.csv and figures/ "
            "beside it, and OUT/reproduce.json.", 79),
        epilog="examples:\n  uav-track reproduce --budget 30000 --seeds 5\n"
               "  uav-track reproduce --plants point_mass quadrotor --seeds-quadrotor 3",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--budget", type=int, default=30_000,
                   help="env steps per run (default: 30000)")
    add_reproduce_seed_args(p)
    p.add_argument("--preset", default="paper", choices=PRESETS, type=_preset,
                   help="training preset (default: paper, the paper's catch episodes)")
    p.add_argument("--docs", type=Path, default=None,
                   help="results page to write, figures/ beside it (default: OUT/results.md; "
                   "the shipped page is docs/results.md)")
    _add_backend_args(p, default_out="runs/reproduce")
    p.set_defaults(func=cmd_reproduce)


def _add_backend_args(p: argparse.ArgumentParser, default_out: str) -> None:
    p.add_argument("--out", type=Path, default=Path(default_out),
                   help=f"output folder, one subfolder per run (default: {default_out})")
    p.add_argument("--backend", default="local", choices=BACKENDS,
                   help="local: a process pool (default); ray: Ray tasks "
                   "(pip install 'uav-track[ray]')")
    p.add_argument("--ray-address", default=None,
                   help="Ray cluster address (default: RAY_ADDRESS, else a local instance)")
    p.add_argument("--workers", type=int, default=None,
                   help="local processes (default: one per core; 0: in this process) or the "
                   "CPUs of a local Ray instance")


def _check_backend_args(args: argparse.Namespace) -> None:
    if args.workers is not None and args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    if args.ray_address and args.backend != "ray":
        raise ValueError("--ray-address needs --backend ray")
    if args.backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError("--backend ray needs Ray: pip install 'uav-track[ray]'") from None


def _report_failures(failed: Sequence[RunRecord]) -> int:
    for r in failed:
        print(f"failed: {r.name}: {r.error}", file=sys.stderr)
    return 1 if failed else 0


def cmd_compare(args: argparse.Namespace) -> int:
    _check_backend_args(args)
    if not 1 <= args.steps <= MAX_STEPS:
        raise ValueError(f"--steps must be in [1, {MAX_STEPS:_}], got {args.steps}")
    ranges = [r for group in args.seeds for r in group]
    n_seeds = sum(len(r) for r in ranges)
    if n_seeds > MAX_GRID_RUNS:
        raise ValueError(f"--seeds {' '.join(_seed_text(args.seeds))} gives {n_seeds} seeds, "
                         f"more than the {MAX_GRID_RUNS} runs a grid may have")
    seeds = [s for r in ranges for s in r]
    res = compare(args.out, args.algos, args.plants, seeds, args.steps,
                  overrides=parse_overrides(args.overrides), preset=args.preset,
                  backend=args.backend, workers=args.workers, ray_address=args.ray_address,
                  progress=True, references=args.references)
    print(summary_text(res.rows))
    print(f"{ran_text(res.grid)}; tables in {res.markdown} and {res.csv}")
    return _report_failures(res.grid.failed)


def ran_text(grid: Any) -> str:
    """What a grid call did, trained runs and untrained references counted apart:
    "2 runs trained and 2 references flown; 0 were already finished"."""
    trained = {s.name: s.trained for s in grid.specs}
    runs = sum(trained[n] for n in grid.executed)
    refs = len(grid.executed) - runs
    done = len(grid.skipped)
    return (f"{runs} run{'s' * (runs != 1)} trained and {refs} reference"
            f"{'s' * (refs != 1)} flown; {done} {'was' if done == 1 else 'were'} already "
            "finished")


def add_reproduce_seed_args(p: argparse.ArgumentParser) -> None:
    """--plants, --seeds and one --seeds-PLANT per rung (read by :func:`reproduce_seed_args`)."""
    p.add_argument("--plants", nargs="+", default=list(REPRODUCE_PLANTS), choices=PLANTS,
                   metavar="PLANT", help=f"plants, from {', '.join(PLANTS)} (default: "
                   f"{', '.join(REPRODUCE_PLANTS)})")
    p.add_argument("--seeds", type=int, default=5,
                   help="seeds 0..N-1 on every plant (default: 5)")
    for plant in PLANTS:
        p.add_argument(f"--seeds-{plant.replace('_', '-')}", type=int, default=None,
                       metavar="N", help=f"seeds on the {plant.replace('_', ' ')} instead of "
                       "--seeds (0 skips it)")


def reproduce_seed_args(args: argparse.Namespace) -> dict[str, int]:
    """Seeds per plant from --plants, --seeds and the --seeds-PLANT flags, checked before
    reproduce lists the runs."""
    if len(set(args.plants)) != len(args.plants):
        raise ValueError(f"repeated plants in --plants {' '.join(args.plants)}")
    seeds = {}
    for plant in PLANTS:
        flag = f"--seeds-{plant.replace('_', '-')}"
        given = getattr(args, f"seeds_{plant}")
        if given and plant not in args.plants:
            raise ValueError(f"{flag} {given} names a plant that --plants leaves out")
        n, name = (args.seeds, "--seeds") if given is None else (given, flag)
        if n < 0:
            raise ValueError(f"{name} must be >= 0, got {n}")
        if n > MAX_GRID_RUNS:
            raise ValueError(f"{name} {n} is more than the {MAX_GRID_RUNS} runs a grid may have")
        if plant in args.plants:
            seeds[plant] = n
    return seeds


def cmd_reproduce(args: argparse.Namespace) -> int:
    _check_backend_args(args)
    if not 1 <= args.budget <= MAX_STEPS:
        raise ValueError(f"--budget must be in [1, {MAX_STEPS:_}], got {args.budget}")
    seeds = reproduce_seed_args(args)
    res = reproduce(args.out, args.budget, seeds,
                    backend=args.backend, workers=args.workers, ray_address=args.ray_address,
                    preset=args.preset, docs_path=args.docs, progress=True)
    print(format_verdicts(res.verdicts))
    print(f"{ran_text(res.grid)}; wall time {res.wall_time_s:.0f} s; results in {res.docs}")
    return _report_failures(res.grid.failed)
