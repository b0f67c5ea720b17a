"""Grids of training runs (agent x plant x seed x overrides), their aggregation, and the paper's
claims checked on this implementation.

A **grid** is a list of :class:`RunSpec` (:mod:`.grid`); each run lives in its own folder
``<out>/<plant>/<algo>/seed<k>[/<override-tag>]`` and the reference controller (deterministic
given the seed, so evaluated once per plant; :mod:`.reference`) in ``<out>/<plant>/reference``.
A run (:mod:`.run`) trains the agent (:func:`uav_track.training.train`), then flies the
final policy (the actor alone, and for CQAC/CDDPG also the hybrid action A + beta C) on the
paper helix and the accelerating helix on its own plant, and on the helix on the grid's other
plants (the cross-plant table), and writes ``result.json`` atomically as its
last act: that file is the completion marker and holds the run's typed record
(:mod:`.records`). An interrupted grid run again skips finished runs; a run cut mid-training
continues from its checkpoint (:func:`uav_track.training.resume`). A run that raises writes
``error.json`` (message and traceback) instead; it is reported in every table and retried by
the next call. Backends: a local process pool, or Ray (:mod:`.ray_backend`). ``compare`` and
``reproduce`` check every path they write before any run starts and hold a lock on their
``--out`` (:mod:`.outputs`); a record is checked against its schema when read back.

:mod:`.stats`, :mod:`.tables` and :mod:`.figures` turn records into numbers, tables and
figures; :mod:`.claims` checks the paper's claims; :mod:`.reports` writes the ``compare`` and
``reproduce`` reports; :mod:`.cli` parses their arguments. Importing the package loads neither
torch nor ray (the CLI imports it).

Definitions used by the tables and the claims (fixed before any result was seen):

- **first success**: the first training episode that ends with ``success`` = 1 in
  ``metrics.csv`` (``catch``: the target was caught; ``track``: within r at the episode's end,
  without leaving the box). Steps are env steps (``total_steps`` of that episode); wall time is
  training time only (the sum of ``ms_per_step x steps`` over the episodes, so periodic
  evaluations are excluded).
- **accuracy criterion** (the paper's r = 0.3 m, Section 3.1): the first periodic evaluation
  (every ``eval_every`` env steps; deterministic policy, the 60 s paper helix, eval seed 0) whose
  flight completes the helix without leaving the box and whose mean composite position error
  after the 5 s settle time is below :data:`ACCURACY_RADIUS`. Resolution: ``eval_every`` steps
  (``total_steps / EVAL_POINTS`` by default).
- **tracking error**: the final policy's mean composite (and per-axis) position error and mean
  velocity error on the paper helix after 5 s (eval seed 0: every agent meets the same process
  noise), and the mean composite error on the accelerating helix. Averaged over the flights
  that completed the trajectory inside the box, shown with "k/n completed" otherwise (a flight
  cut after a second would otherwise look accurate); the claims count such a flight as an
  infinite error.
"""

from __future__ import annotations

from uav_track.experiments.claims import (
    CLAIM1_RULE,
    CLAIM2_MAX_COST_RATIO,
    CLAIM3_MIN_STEP_REDUCTION,
    CLAIM4_MIN_ERROR_REDUCTION,
    CLAIM_TOLERANCE,
    CLAIMS,
    PAIRS,
    ClaimVerdict,
    check_claims,
    format_verdicts,
)
from uav_track.experiments.cli import add_cli_commands
from uav_track.experiments.figures import grid_figures
from uav_track.experiments.grid import (
    ACCURACY_RADIUS,
    CROSS_TRAJECTORY,
    EVAL_POINTS,
    EVAL_SEED,
    EVAL_TRAJECTORIES,
    RunSpec,
    build_config,
    make_grid,
    override_tag,
)
from uav_track.experiments.records import (
    ERROR_FILE,
    RESULT_FILE,
    Flight,
    RunRecord,
    TrainSummary,
    load_record,
    training_summary,
)
from uav_track.experiments.reference import REFERENCE
from uav_track.experiments.reports import (
    CompareResult,
    ReproduceResult,
    compare,
    reproduce,
    reproduce_seeds,
    reproduce_specs,
)
from uav_track.experiments.run import run_one
from uav_track.experiments.runners import BACKENDS, GridResult, default_workers, run_grid
from uav_track.experiments.stats import Stat, mean_ci, t_quantile_975
from uav_track.experiments.tables import (
    FLIGHT_METRICS,
    METRICS,
    REACH_METRICS,
    WALL_CLOCK_METRICS,
    GroupSummary,
    cross_plant_markdown,
    results_markdown,
    run_metrics,
    summarize,
    summary_text,
    write_results_csv,
)
from uav_track.names import ALGORITHMS as ALGOS
from uav_track.names import PLANTS, PRESETS
from uav_track.overrides import parse_overrides, parse_value

__all__ = [
    "ACCURACY_RADIUS", "ALGOS", "BACKENDS", "CLAIM1_RULE", "CLAIM2_MAX_COST_RATIO",
    "CLAIM3_MIN_STEP_REDUCTION", "CLAIM4_MIN_ERROR_REDUCTION", "CLAIMS", "CLAIM_TOLERANCE",
    "CROSS_TRAJECTORY", "ERROR_FILE", "EVAL_POINTS", "EVAL_SEED", "EVAL_TRAJECTORIES",
    "FLIGHT_METRICS", "METRICS", "PAIRS", "PLANTS", "PRESETS", "REACH_METRICS", "REFERENCE",
    "RESULT_FILE", "WALL_CLOCK_METRICS", "ClaimVerdict", "CompareResult", "Flight",
    "GridResult", "GroupSummary", "ReproduceResult", "RunRecord", "RunSpec", "Stat",
    "TrainSummary", "add_cli_commands", "build_config", "check_claims", "compare",
    "cross_plant_markdown", "default_workers", "format_verdicts", "grid_figures", "load_record",
    "make_grid", "mean_ci", "override_tag", "parse_overrides", "parse_value", "reproduce",
    "reproduce_seeds", "reproduce_specs", "results_markdown", "run_grid", "run_metrics",
    "run_one", "summarize", "summary_text", "t_quantile_975", "training_summary",
    "write_results_csv",
]
