"""Check the paper's four claims on this implementation and write docs/results.md.

Trains QAC, DDPG, CQAC and CDDPG on every rung of the plant ladder (or ``--plants``; one run
per seed, each in ``--out``; an interrupted reproduction resumes), evaluates them and the
reference controllers, prints the verdicts and the wall time, and writes the verdicts as JSON
(``--json``). The thresholds are the constants of ``uav_track/experiments/claims.py``. The
page goes to the shipped ``docs/results.md`` unless ``--docs`` says otherwise (``uav-track
reproduce`` writes under ``runs/``).

    python scripts/reproduce.py --budget 30000 --json reproduce.json
    python scripts/reproduce.py --budget 30000 --backend ray --ray-address auto
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

from uav_track import experiments as ex
from uav_track.atomic import write_json
from uav_track.experiments.cli import add_reproduce_seed_args, reproduce_seed_args
from uav_track.experiments.outputs import check_file, check_not_in_a_run

REPO = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=30_000,
                        help="env steps per run (default: 30000)")
    add_reproduce_seed_args(parser)
    parser.add_argument("--preset", default="paper", choices=ex.PRESETS,
                        help="training preset (default: paper)")
    parser.add_argument("--backend", default="local", choices=ex.BACKENDS,
                        help="local process pool (default) or ray")
    parser.add_argument("--ray-address", default=None,
                        help="Ray cluster address (default: a local instance)")
    parser.add_argument("--workers", type=int, default=None,
                        help="local processes or Ray CPUs (default one per core; 0: this "
                        "process)")
    parser.add_argument("--out", type=Path, default=REPO / "runs" / "reproduce",
                        help="run folders (default: runs/reproduce)")
    parser.add_argument("--docs", type=Path, default=REPO / "docs" / "results.md",
                        help="page to write (default: docs/results.md)")
    parser.add_argument("--json", type=Path, default=None, help="write the verdicts here")
    args = parser.parse_args(argv)

    t0 = time.perf_counter()
    try:
        if args.json:  # checked with the other outputs, before any run starts
            check_file(args.json.resolve(), "--json")
            check_not_in_a_run(args.json.resolve(), "--json")
        res = ex.reproduce(args.out, args.budget, reproduce_seed_args(args),
                           backend=args.backend, workers=args.workers,
                           ray_address=args.ray_address, preset=args.preset,
                           docs_path=args.docs, progress=True)
    except (ValueError, ImportError, OSError, RuntimeError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"reproduce: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    wall = time.perf_counter() - t0
    print(ex.format_verdicts(res.verdicts))
    print(f"{len(res.grid.executed)} runs ran ({len(res.grid.failed)} failed), "
          f"{len(res.grid.skipped)} already finished; wall time {wall:.0f} s; "
          f"results in {res.docs}")
    if args.json:
        data = res.to_dict() | {"args": {k: str(v) for k, v in vars(args).items()},
                                "machine": platform.platform(), "python": platform.python_version()}
        write_json(args.json, data)
    return 1 if res.grid.failed else 0


if __name__ == "__main__":
    sys.exit(main())
