"""Do Stable-Baselines3's agents, with their library defaults, learn to leave the box?

TD3 and SAC (``MlpPolicy``, every hyperparameter SB3's default, ``device="cpu"``) train
``--steps`` env steps on the project's own training env
(``default_config("ddpg").env.make_single()``: point mass, task "track", obs "error", reward
"dense", random helices, 400-step episodes), once with the env's failure term (``v1``: a
failure step pays -d / (1 - 0.95), staying at that distance forever at the project's agents'
discount) and once without it (``v0``: the 0.1 MDP, where leaving the 10 m box ends the
episode and, the rewards being <= 0, pays). ``g99`` is the term at SB3's default discount,
-d / (1 - 0.99): five times the default, so that leaving never pays SB3's agents either.
Each final policy (deterministic)
flies five fixed targets: the paper helix, the accelerating helix and three random helices
(evaluation seeds 1, 2, 3). The table gives, per algorithm and env, the flights that ended out
of bounds (of 5, per training seed), how long the flights stayed in the box and the mean helix
error, each with its 95 % CI over seeds (a flight that left the box counts its error until it
left, so a longer flight may show a larger error).

Two probes of why TD3 leaves: ``--envs worst`` replaces the failure term by the worst case
-sqrt(300) / (1 - 0.99) (the box's diagonal, 17.3 m, as the distance forever at SB3's gamma:
about -1732; the env wrapped in ``uav_track.sb3.WorstCaseFailure``), so leaving costs as
much wherever it happens; ``--algos td3-noise`` is TD3 with the Gaussian action noise (sigma
0.1) that the RL Zoo's TD3 settings add, SB3's default being none. The second departs from
the library defaults on purpose.

Runs already in ``--out`` (same algorithm, env, failure discount, seed and steps) are kept,
so an interrupted measurement resumes (a record without ``failure_gamma`` has the env's
default term, 0.95). One torch thread per worker. The probe is
:mod:`uav_track.experiments.learning_sb3`.

    python scripts/sb3_on_env.py                      # 30k steps, seeds 0 1 2
    python scripts/sb3_on_env.py --seeds 0 --algos td3 --envs v1 v0
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uav_track.experiments.learning_sb3 import ALGOS, ENVS, probe


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--steps", type=int, default=30_000, help="env steps per run (30000)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2],
                   help="training seeds (0 1 2)")
    p.add_argument("--algos", nargs="+", choices=ALGOS, default=["td3", "sac"],
                   help="td3, sac (library defaults) or td3-noise (default: td3 sac)")
    p.add_argument("--envs", nargs="+", choices=list(ENVS), default=["v1", "v0"],
                   help="v1: the env's failure term on (the default env); v0: without it; "
                   "g99: the term at SB3's discount 0.99; worst: the worst-case term "
                   "(default: v1 v0)")
    p.add_argument("--workers", type=int, default=1,
                   help="runs at once, one process and one torch thread each (1)")
    p.add_argument("--out", type=Path, default=Path("runs/bench/sb3_on_env.json"))
    args = p.parse_args(argv)
    if args.steps < 1:
        p.error(f"--steps must be >= 1, got {args.steps}")
    if args.workers < 1:
        p.error(f"--workers must be >= 1, got {args.workers}")
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        p.error("needs Stable-Baselines3: pip install 'uav-track[sb3]'")
    shown = probe(args.steps, args.seeds, args.algos, args.envs, args.workers, args.out)
    print(f"\n{args.steps} steps, library defaults; flights: helix (60 s), accelerating "
          f"helix (15 s), random helices (seeds 1-3, 60 s each); time in the box: per seed, "
          f"the mean over its five flights\n")
    print(shown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
