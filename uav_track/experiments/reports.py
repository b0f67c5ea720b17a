"""The two reports a grid writes: :func:`compare` (results.md, results.csv and figures of any
grid) and :func:`reproduce` (the paper's four claims checked, the page docs/results.md is
generated as)."""

from __future__ import annotations

import dataclasses
import os
import textwrap
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uav_track import atomic
from uav_track.experiments.claims import (
    CLAIM1_RULE,
    CLAIM2_MAX_COST_RATIO,
    CLAIM3_MIN_STEP_REDUCTION,
    CLAIM4_MIN_ERROR_REDUCTION,
    CLAIM_ALPHA,
    CLAIM_TOLERANCE,
    ClaimVerdict,
    check_claims,
)
from uav_track.experiments.figures import grid_figures
from uav_track.experiments.grid import ACCURACY_RADIUS, EVAL_POINTS, EVAL_SEED, RunSpec, make_grid
from uav_track.experiments.outputs import GridLock, check_outputs
from uav_track.experiments.records import BETA_FADED, atomic_write_json
from uav_track.experiments.reference import GRID_REFERENCES
from uav_track.experiments.runners import GridResult, run_grid
from uav_track.experiments.tables import (
    ACTOR_LABEL,
    HYBRID_LABEL,
    GroupSummary,
    cross_plant_markdown,
    md_table,
    results_markdown,
    summarize,
    write_results_csv,
)
from uav_track.names import ALGORITHMS, PLANTS


# ------------------------------------------------------------------------------ compare
@dataclass
class CompareResult:
    grid: GridResult
    rows: list[GroupSummary]
    markdown: Path
    csv: Path
    figures: dict[str, list[Path]]


def compare(
    out_dir: str | Path,
    algos: Sequence[str] = ALGORITHMS,
    plants: Sequence[str] = ("point_mass",),
    seeds: Sequence[int] = (0,),
    total_steps: int = 30_000,
    *,
    overrides: Mapping[str, Sequence[Any]] | None = None,
    preset: str = "tracking",
    backend: str = "local",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = False,
    figures: bool = True,
    references: Sequence[str] = GRID_REFERENCES,
) -> CompareResult:
    """Run a grid (see :func:`~uav_track.experiments.grid.make_grid`) and write
    ``results.md``, ``results.csv`` and ``figures/`` into ``out_dir``.

    Every output path is checked before any run starts, and ``out_dir`` is locked
    (:class:`~uav_track.experiments.outputs.GridLock`) until the tables are written: a
    second grid on it fails at once, naming the pid that holds it."""
    specs = make_grid(out_dir, algos, plants, seeds, total_steps, overrides=overrides,
                      preset=preset, references=references)
    out = Path(out_dir).resolve()
    check_outputs(out, [s.run_dir for s in specs], files=[out / "results.md", out / "results.csv"],
                  folders=[out / "figures"] if figures else [])
    with GridLock(out):
        return _compare(out, specs, total_steps, preset, backend, workers, ray_address,
                        progress, figures)


def runs_text(specs: list[RunSpec]) -> str:
    """"5 trained runs and 4 references": a reference controller is flown, never trained."""
    trained = sum(s.trained for s in specs)
    refs = len(specs) - trained
    text = f"{trained} trained run{'s' * (trained != 1)}"
    return text + (f" and {refs} reference{'s' * (refs != 1)} (flown, not trained)" if refs else "")


def _compare(out: Path, specs: list[RunSpec], total_steps: int, preset: str, backend: str,
             workers: int | None, ray_address: str | None, progress: bool, figures: bool
             ) -> CompareResult:
    grid = run_grid(specs, backend=backend, workers=workers, ray_address=ray_address,
                    progress=progress)
    for folder in (out, out / "figures"):  # a killed report's half-written files
        atomic.remove_stale_temps(folder)
    rows = summarize(grid.records)
    figs = grid_figures(grid.records, out / "figures") if figures else {}
    md = out / "results.md"
    atomic.write_text(md, f"# Grid results\n\n{runs_text(specs)}, {total_steps} steps each, "
                      f"preset {preset!r}; mean ± 95 % CI over seeds (t-distribution).\n\n"
                      + preset_settings_text(preset) + "\n\n" + results_markdown(rows)
                      + "\n## Cross-plant evaluation\n\n"
                      + cross_plant_markdown(grid.records))
    return CompareResult(grid, rows, md, write_results_csv(rows, out / "results.csv"), figs)


# ------------------------------------------------------------------------------ reproduce
@dataclass
class ReproduceResult:
    verdicts: list[ClaimVerdict]
    rows: list[GroupSummary]
    grid: GridResult
    docs: Path
    wall_time_s: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "verdicts": [dataclasses.asdict(v) | {"verdict": v.verdict, "key": v.key}
                         for v in self.verdicts],
            "n_runs": len(self.grid.specs), "n_failed": len(self.grid.failed),
            "executed": self.grid.executed, "docs": str(self.docs),
            "wall_time_s": self.wall_time_s,
        }


REPRODUCE_PLANTS = PLANTS[:4]
"""The plants a reproduction trains on by default: the point mass and the three quadrotor
rungs its pages were measured on (``quadrotor_realistic`` joins when they are rerun)."""


def reproduce_seeds(seeds: int | Mapping[str, int] = 5,
                    plants: Sequence[str] = REPRODUCE_PLANTS) -> dict[str, int]:
    """Seeds per plant of a reproduction: ``seeds`` for every one of ``plants``, or a mapping
    plant -> seeds (0 skips that plant). Raises ValueError for an unknown plant, a count
    below 0 or nothing to run."""
    if isinstance(seeds, Mapping):
        counts = dict(seeds)
    else:
        if not plants:
            raise ValueError("give at least one plant")
        counts = dict.fromkeys(plants, seeds)
    for plant, n in counts.items():
        if plant not in PLANTS:
            raise ValueError(f"unknown plant {plant!r}; choose from {', '.join(PLANTS)}")
        if not (isinstance(n, int) and not isinstance(n, bool) and n >= 0):
            raise ValueError(f"seeds on {plant} must be an int >= 0, got {n!r}")
    if not any(counts.values()):
        raise ValueError("nothing to run: every seed count is 0")
    return {p: counts[p] for p in PLANTS if counts.get(p)}


def reproduce_specs(out_dir: str | Path, budget: int, seeds: Mapping[str, int],
                    preset: str = "paper") -> list[RunSpec]:
    """The runs of a reproduction: the four agents on seeds ``0 .. n-1`` of each plant, and
    the references once per plant; every run flies the helix on the other plants as well (a
    one-plant reproduction: on :func:`~uav_track.experiments.grid.default_cross_plant`)."""
    specs: list[RunSpec] = []
    for plant, n in seeds.items():
        for spec in make_grid(out_dir, ALGORITHMS, [plant], list(range(n)), budget,
                              preset=preset):
            if len(seeds) > 1:
                spec = dataclasses.replace(
                    spec, cross_plants=tuple(p for p in seeds if p != plant))
            specs.append(spec)
    return specs


def reproduce(
    out_dir: str | Path,
    budget: int = 30_000,
    seeds: int | Mapping[str, int] = 5,
    *,
    plants: Sequence[str] = REPRODUCE_PLANTS,
    backend: str = "local",
    workers: int | None = None,
    ray_address: str | None = None,
    preset: str = "paper",
    docs_path: str | Path | None = None,
    progress: bool = False,
) -> ReproduceResult:
    """Train the four agents on the plants, check the paper's four claims, write results.md.

    ``budget`` env steps per run; seeds ``0 .. n-1`` on each of ``plants`` (default the whole
    ladder), or a mapping plant -> n (0 skips that plant). Every final policy flies the helix
    on every other plant of the reproduction as well (the train-on-rung x fly-on-rung
    tables). The page goes to ``docs_path`` (default ``out_dir/results.md``; relative paths
    are taken from the working directory), with results.csv and ``figures/`` beside it.
    ``preset`` "paper" is the paper's protocol (catch episodes, paper reward and state);
    "tracking" the tracking-oriented training. As :func:`compare`, every output path is
    checked before any run starts and ``out_dir`` is locked until the page is written.
    """
    t0 = time.perf_counter()
    seeds = reproduce_seeds(seeds, plants)
    specs = reproduce_specs(out_dir, budget, seeds, preset)
    out = Path(out_dir).resolve()
    docs = (out / "results.md" if docs_path is None else Path(docs_path)).resolve()
    check_outputs(out, [s.run_dir for s in specs],
                  files=[docs, docs.with_suffix(".csv"), out / "reproduce.json"],
                  folders=[docs.parent / "figures"])
    if docs.suffix != ".md":
        raise ValueError(f"the results page {docs} must be a .md file (its CSV and figures/ "
                         "go beside it)")
    with GridLock(out):
        return _reproduce(t0, out, docs, specs, budget, seeds, backend, workers, ray_address,
                          preset, progress)


def _reproduce(t0: float, out: Path, docs: Path, specs: list[RunSpec], budget: int,
               seeds: Mapping[str, int], backend: str, workers: int | None,
               ray_address: str | None, preset: str, progress: bool) -> ReproduceResult:
    grid = run_grid(specs, backend=backend, workers=workers, ray_address=ray_address,
                    progress=progress)
    rows = summarize(grid.records)
    verdicts = check_claims(grid.records)
    for folder in (docs.parent, docs.parent / "figures"):
        atomic.remove_stale_temps(folder)
    figs = grid_figures(grid.records, docs.parent / "figures")
    write_results_csv(rows, docs.with_suffix(".csv"))
    wall = time.perf_counter() - t0
    atomic.write_text(docs, _reproduce_markdown(rows, verdicts, grid, figs, docs, budget, seeds,
                                                preset, backend, wall))
    result = ReproduceResult(verdicts, rows, grid, docs, wall)
    atomic_write_json(out / "reproduce.json", result.to_dict())
    return result


def _seed_counts_text(seeds: Mapping[str, int]) -> str:
    """"5 seeds on `point_mass`, 3 on `quadrotor`" or "5 seeds on each of `point_mass`, ..."."""
    names = [f"`{p}`" for p in seeds]
    counts = list(seeds.values())
    if len(set(counts)) == 1 and len(seeds) > 1:
        return f"{counts[0]} seeds (0, 1, ...) on each of " + ", ".join(names)
    return ", ".join(f"{n} {'seeds (0, 1, ...) ' if i == 0 else ''}on {name}"
                     for i, (n, name) in enumerate(zip(counts, names, strict=True)))


_CAP_NOTE = (" The paper preset has no cap shorter than its targets (60 s, 1200 steps), as "
             "Fig. 7's long early episodes need; an episode over 1000 steps is one that the "
             "preset's former 1000-step cap would have cut.")


def preset_settings_text(preset: str) -> str:
    """Every field a preset sets over the defaults (``uav-track config --presets``), so a
    results page states the whole recipe its numbers come from."""
    from uav_track.training.presets import PRESET_TABLE

    p = PRESET_TABLE[preset]
    parts = [f"{group} " + ", ".join(f"{k}={v}" for k, v in fields.items())
             for group, fields in (("env", p.env), ("agent", p.agent), ("run", p.train),
                                   ("QAC/CQAC run", p.online)) if fields]
    sets = "; ".join(parts) if parts else "no field over the defaults"
    return (f"Preset `{preset}` ({p.doc}) sets: {sets}; every other field is at its default "
            "(`uav-track config --list`), and each run's record holds its whole config.")


def _reproduce_markdown(rows: Sequence[GroupSummary], verdicts: Sequence[ClaimVerdict],
                        grid: GridResult, figs: Mapping[str, list[Path]], docs: Path,
                        budget: int, seeds: Mapping[str, int], preset: str, backend: str,
                        wall: float) -> str:
    claims = md_table(
        ["claim", "reading", "plant", "verdict", f"measured: {ACTOR_LABEL} (judged)",
         f"{HYBRID_LABEL} (not judged)", "significance (Welch, actor alone)", "threshold"],
        [[f"({v.key}) {v.statement}", v.reading, v.plant.replace("_", " "),
          f"**{v.verdict}**", v.measured, v.hybrid or "-", v.significance or "-", v.threshold]
         for v in verdicts])
    fig_lines = []
    for plant, paths in figs.items():
        fig_lines.append(f"### {plant.replace('_', ' ')}\n")
        for p in paths:
            rel = os.path.relpath(p, docs.parent)
            fig_lines.append(f"![{p.stem}]({rel})")
        fig_lines.append("")
    n_failed = len(grid.failed)
    header = textwrap.fill(
        f"- budget: {budget} env steps per run; preset `{preset}`; {_seed_counts_text(seeds)} "
        f"({len(grid.specs)} runs including the reference controllers, {n_failed} failed); "
        f"backend `{backend}`; wall time {wall:.0f} s.", 95, subsequent_indent="  ")
    header += "\n" + textwrap.fill(preset_settings_text(preset), 95, initial_indent="- ",
                                  subsequent_indent="  ")
    cap_note = _CAP_NOTE if preset == "paper" else ""
    return f"""# Reproduction of the paper's claims

Generated by `uav_track.experiments.reproduce` (`python scripts/reproduce.py` or
`uav-track reproduce`); do not edit by hand. Paper: Wu et al., *A State-Compensated Deep
Deterministic Policy Gradient Algorithm for UAV Trajectory Tracking*, Machines 2022.

{header}
- Every number is a mean over seeds with its 95 % confidence interval (t-distribution);
  "n=1" marks a single value (the reference controller is deterministic given the seed and is
  flown once per plant).

## Definitions

- **First successful episode**: the first training episode with `success` = 1 in
  `metrics.csv`. Steps are env steps; time is training time only (sum of ms per step x steps,
  periodic evaluations excluded).
- **Actor alone / hybrid**: every accuracy number is given for the **{ACTOR_LABEL}** (the
  learned policy without the C-Net, beta = 0) and for the **{HYBRID_LABEL}** (the agent's
  action with the C-Net's current share; early in training mostly the C-Net's hand-written PD
  tutor). The claims are judged on the actor alone; the hybrid is shown beside, never judged.
  QAC and DDPG have no C-Net: their one flight is the actor alone.
- **Accuracy criterion** (the paper's r = {ACCURACY_RADIUS} m): the first periodic evaluation
  (every {max(1, budget // EVAL_POINTS)} steps: deterministic policy on the 60 s paper helix,
  eval seed {EVAL_SEED}) that completes the helix inside the box with a mean composite position
  error below {ACCURACY_RADIUS} m after the 5 s settle time; for the actor alone and the hybrid
  separately (the `actor_*` columns of eval_metrics.csv).
- **Tracking error**: the final policy flown on the paper helix (composite, per axis, velocity)
  and on the accelerating helix, after 5 s, eval seed {EVAL_SEED}; averaged over the flights
  that completed the path inside the box ("k/n completed" otherwise), since a flight cut after
  a second is measured over that second only.
- **Longest finished training episode**: env steps of the longest training episode that
  ended (a catch, a failure, a time limit or the end of its target).{cap_note}
- **Steps per episode after the C-Net faded** (claim 3b, the paper's Fig. 7/9): mean length of
  the training episodes (catch task) that started after every compensated seed's beta fell to
  {BETA_FADED}, from 1/20 bins of the budget; the base agents over the same window.
- Pairs: CDDPG is compared with DDPG and CQAC with QAC (the compensation's own effect); each
  pairwise claim also needs Welch's t-test (two-sided, over seeds) to give p < {CLAIM_ALPHA} in
  both pairs.

## Claims

Thresholds, fixed as constants in `uav_track/experiments/claims.py` before any result was seen
(the actor-alone readings and the significance check were added with issue 15):

1. {CLAIM1_RULE}.
2. Max/min of the four agents' mean ms per step <= {CLAIM2_MAX_COST_RATIO} (wall clock inside
   each run, with the runs sharing the machine: noisy on a busy host).
3. (a) Reduction of the mean steps to the accuracy criterion >= {CLAIM3_MIN_STEP_REDUCTION:.0%}
   (the paper's 70 % less {CLAIM_TOLERANCE:.0%} for "about"); a run that never reaches it counts
   at the budget. (b) The same reduction of the mean steps per episode after the C-Net faded
   (catch episodes only).
4. Reduction of the mean final helix error >= {CLAIM4_MIN_ERROR_REDUCTION:.0%} (50 % less the
   same tolerance); a flight that left the box counts as an infinite error.

{claims}

## Results

{results_markdown(rows)}
## Cross-plant evaluation

Each agent trained on one plant (rows) and its final policy flown on the helix (eval seed
{EVAL_SEED}) on every plant (columns); the PD+FF and PID+FF rows are the references flown on
each plant, on its nominal model.

{cross_plant_markdown(grid.records)}
## Figures

One curve per agent (mean and 95 % band over its seeds) plus the PD+FF and PID+FF references;
the flights of CQAC and CDDPG twice, "{ACTOR_LABEL}" and "{HYBRID_LABEL}". The training curves
(Fig. 6-9) are the training episodes, flown by the hybrid action plus exploration noise.

{chr(10).join(fig_lines)}
"""
