"""docs/learning.md and its figures from the run records of :mod:`.learning`, and the entry
point of ``scripts/learning_report.py`` (:func:`run_learning_report`): train what the cache
lacks, print the tuning summary, write the page.

The classical references (PD + feed-forward, PID + feed-forward) and Stable-Baselines3's TD3
and SAC with their library defaults (:mod:`.learning_sb3`; same env, same env-step budget)
fly the same targets as the agents. Each section names the recipe its tables and figure come
from: a preset of :data:`uav_track.training.presets.PRESET_TABLE`, or a recipe of
:data:`.learning.RECIPES` over the ``tracking`` preset.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path
from typing import Any

import numpy as np

from uav_track.atomic import atomic_path, write_text
from uav_track.experiments.learning import (
    GOAL_RECIPES,
    RECIPES,
    REPORT_SEEDS,
    SETTLE,
    TUNE_SEEDS,
    VALIDATION_SEED,
    eval_targets,
    load_references,
    load_runs,
    record_path,
    reference_flights,
    reference_path,
    run_folder,
    train_run,
    write_record,
)
from uav_track.experiments.reports import preset_settings_text
from uav_track.experiments.stats import Stat, mean_ci
from uav_track.names import ALGORITHMS
from uav_track.training.presets import PRESET_TABLE, default_preset

FAMILIES = ("helix", "accelerating_helix", "training", "heldout", "steps")


# ------------------------------------------------------------------------------ statistics
def family_stat(runs: list[dict], policy: str, family: str, key: str) -> tuple[Stat, int]:
    """Mean over seeds of each run's mean (over the family's targets) of ``key``; a flight
    that failed (its error measured only until it left the box, which would flatter it) is
    left out and counted in the failure count; a run whose every flight failed has no mean."""
    per_run, failed = [], 0
    for r in runs:
        fl = [f for f in r["flights"].get(policy, {}).values() if f["family"] == family]
        done = [f[key] for f in fl if f["failure"] is None]
        failed += len(fl) - len(done)
        if done:
            per_run.append(float(np.mean(done)))
    return mean_ci(per_run), failed


def ref_value(refs: dict, name: str, family: str, key: str) -> float:
    return float(np.mean([f[key] for f in refs[name].values() if f["family"] == family]))


def first_reach(run: dict, threshold: float) -> dict | None:
    """The first curve point whose actor-alone helix flight stayed in the box with an error
    <= ``threshold`` m (records written before the curve kept the flight's failure count
    every point as completed)."""
    return next((c for c in run["curve"] if c["actor_helix"] <= threshold
                 and c.get("actor_helix_failure") is None), None)


def reach_median(rs: list[dict], threshold: float) -> tuple[float | None, int, int]:
    """(median wall s to ``threshold`` over the seeds, a seed that never got there counting
    as slowest; None if that median seed never got there), seeds that got there, seeds."""
    hits = [first_reach(r, threshold) for r in rs if r["curve"]]
    walls = sorted(h["wall_s"] if h is not None else float("inf") for h in hits)
    got = sum(h is not None for h in hits)
    med = walls[(len(walls) - 1) // 2] if walls else float("inf")
    return (None if med == float("inf") else med), got, len(hits)


def reach_cell(rs: list[dict], threshold: float) -> str:
    med, got, n = reach_median(rs, threshold)
    if not got:
        return f"not reached (0/{n})"
    return (f"{med:.0f} s median ({got}/{n} reached)" if med is not None
            else f"median not reached ({got}/{n} reached)")


# ----------------------------------------------------------------------------------- page
def recipe_note(recipe: str, whole: bool = False) -> str:
    """Where a section's recipe comes from: its preset (``whole``: every field it sets), or
    its fields over the "tracking" preset."""
    if recipe in PRESET_TABLE:
        algos = [a for a in ALGORITHMS if default_preset(a) == recipe]
        default = (f" `uav-track train` uses it by default for {', '.join(algos)}."
                   if algos else "")
        if whole:
            return preset_settings_text(recipe) + default
        return (f"Preset `{recipe}` (`uav_track.training.presets.PRESET_TABLE`): "
                f"{PRESET_TABLE[recipe].doc}.{default}")
    fields = {k: v for k, v in RECIPES.get(recipe, {}).items() if k != "select"}
    return (f"Recipe `{recipe}` (`uav_track.experiments.learning.RECIPES`), not a preset: "
            f"the `tracking` preset with `{json.dumps(fields)}`.")


def goals_section(runs: list[dict], refs: dict, recipe: str) -> list[str]:
    """Issue 14's goals for ``recipe``'s runs, each measured figure with its verdict (actor
    alone)."""
    def helix(rs, fam="helix"):
        return family_stat(rs, "actor", fam, "mean")[0]

    by: dict[tuple, list] = {}
    for r in runs:
        by.setdefault((r["plant"], r["agent"]), []).append(r)
    rows = []

    def add(goal, measured, ok):
        rows.append(f"| {goal} | {measured} | {'met' if ok else 'not met'} |")

    for agent, bound in (("cddpg", 0.02), ("ddpg", 0.05)):
        rs = by.get(("point_mass", agent))
        if rs:
            st, ho = helix(rs), helix(rs, "heldout")
            add(f"point mass, paper helix: {agent} <= {bound} m", f"{st.format(3)} (n={st.n})",
                st.mean is not None and st.mean <= bound)
            add(f"point mass: {agent} held-out within 3x its helix error",
                f"{ho.format(3)} vs {st.format(3)}",
                None not in (st.mean, ho.mean) and ho.mean <= 3 * st.mean)
            ref = ref_value(refs["point_mass"], "pd", "helix", "chatter") if "point_mass" in refs \
                else None
            ch = family_stat(rs, "actor", "helix", "chatter")[0]
            if ref is not None and ch.mean is not None:
                add(f"point mass: {agent} chatter <= 2x PD + FF's ({ref:.3g})", ch.format(3),
                    ch.mean <= 2 * ref)
    rs = by.get(("point_mass", "cddpg"))
    if rs:
        med = reach_median(rs, 0.05)[0]
        add("point mass: cddpg actor <= 0.05 m on the helix within 30 s wall (median)",
            reach_cell(rs, 0.05), med is not None and med <= 30)
    rs = by.get(("quadrotor_mismatch", "cddpg"))
    if rs and "quadrotor_mismatch" in refs:
        for fam in ("helix", "heldout"):
            st, pd = helix(rs, fam), ref_value(refs["quadrotor_mismatch"], "pd", fam, "mean")
            pid = ref_value(refs["quadrotor_mismatch"], "pid", fam, "mean")
            add(f"quadrotor_mismatch, {fam}: cddpg below PD + FF ({pd:.3g} m; PID + FF "
                f"{pid:.3g} m)", f"{st.format(3)} (n={st.n})",
                st.mean is not None and st.mean < pd)
        ref = ref_value(refs["quadrotor_mismatch"], "pd", "helix", "chatter")
        ch = family_stat(rs, "actor", "helix", "chatter")[0]
        if ch.mean is not None:
            add(f"quadrotor_mismatch: cddpg chatter <= 2x PD + FF's ({ref:.3g})", ch.format(3),
                ch.mean <= 2 * ref)
        pd = ref_value(refs["quadrotor_mismatch"], "pd", "helix", "mean")
        med = reach_median(rs, pd)[0]
        add("quadrotor_mismatch: cddpg actor below PD + FF on the helix within 10 min",
            reach_cell(rs, pd), med is not None and med <= 600)
    if not rows:
        return []
    return [f"## Goals (issue 14), recipe `{recipe}`, judged on the actor alone", "",
            f"{recipe_note(recipe)} `{recipe}`: {GOAL_RECIPES[recipe]}. Report seeds only.", "",
            "| goal | measured | verdict |", "|---|---|---|", *rows, ""]


def tuning_section(runs: list[dict]) -> list[str]:
    """The recipes tried on the tuning seeds: the evidence each recipe choice rests on."""
    runs = [r for r in runs if r["seed"] in TUNE_SEEDS]
    if not runs:
        return []
    lines = ["## Recipe ablation on the tuning seeds", "",
             f"Seeds {', '.join(map(str, TUNE_SEEDS))} only (never reported above). Actor "
             "alone; final policy; the recipes are the presets of "
             "`uav_track.training.presets` and `RECIPES` in `uav_track.experiments.learning`.",
             "", "| recipe | plant | agent | n | steps | train s | helix | heldout | training | "
             "chatter |", "|" + "---|" * 10]
    groups: dict[tuple, list] = {}
    for r in runs:
        groups.setdefault((r["recipe"], r["plant"], r["agent"]), []).append(r)
    for (recipe, plant, agent), rs in sorted(groups.items()):
        cells = [family_stat(rs, "actor", f, "mean")[0].format(3)
                 for f in ("helix", "heldout", "training")]
        ch = family_stat(rs, "actor", "helix", "chatter")[0].format(2)
        lines.append(f"| `{recipe}` | {plant} | {agent} | {len(rs)} | {rs[0]['steps']} | "
                     f"{mean_ci(r['train_wall_s'] for r in rs).format(3)} | "
                     + " | ".join(cells) + f" | {ch} |")
    return [*lines, ""]


INTRO = (
    "Generated by `python scripts/learning_report.py` "
    "(`uav_track.experiments.learning_report`); do not edit. Every agent row is "
    "the **actor alone** (no C-Net, beta = 0) unless labelled *hybrid* (the action a "
    "compensated agent flies, A + beta C). Seeds {report} (recipes were tuned on seeds "
    "{tune} only); mean ± 95 % CI over seeds (t), n given. Errors are the mean distance to "
    "the target after the first {settle:g} s (m). \"fail\" counts flights that ended early "
    "(left the box); they are left out of the means (a cell names its n when some seeds flew "
    "no target of the family to the end). Chatter: mean |a_k+1 - a_k| per step and axis "
    "(normalised action). Where beta has reached 0 by the end of training (the default decay "
    "ends at 20k steps), the final hybrid is the actor and its row repeats the actor's. "
    "Agents: QAC and CQAC learn online from one env (no replay), DDPG and CDDPG from the "
    "recipe's vector env; `sb3_td3` and `sb3_sac` are Stable-Baselines3's TD3 and SAC with "
    "every hyperparameter at its library default, on the DDPG rows' env (same vector env "
    "through `uav_track.sb3.SB3VecEnv`, failure term and env-step budget; the `_g99` rows "
    "have the failure term at SB3's own discount, 0.99, instead of DDPG's 0.95, so that "
    "leaving never pays them either; SB3's defaults take one gradient step per vector step, "
    "so a quarter of the updates per env step the recipes give DDPG).")


def section(plant: str, recipe: str, rs: list[dict], refs: dict, figures: Path) -> list[str]:
    """One plant x recipe: its recipe, the final flights, time to accuracy, the figure."""
    lines = [f"## {plant}, recipe `{recipe}`", "",
             recipe_note(recipe, whole=True) + " The tables and the figure below are its runs.",
             "",
             "| policy | n | steps | train s | " + " | ".join(FAMILIES) +
             " | chatter (helix) | fail |", "|" + "---|" * (len(FAMILIES) + 6)]
    by_agent: dict[str, list] = {}
    for r in rs:
        by_agent.setdefault(r["agent"], []).append(r)
    for agent, ars in sorted(by_agent.items()):
        for policy in ("actor", "actor_last", "hybrid"):
            if policy not in ars[0]["flights"]:
                continue
            cells, fails = [], 0
            for fam in FAMILIES:
                st, f = family_stat(ars, policy, fam, "mean")
                # Fewer seeds than the row's n: some runs left the box on every target.
                few = f" (n={st.n})" if 1 < st.n < len(ars) else ""
                cells.append(st.format(3) + few if st.n else "all left the box")
                fails += f
            ch, _ = family_stat(ars, policy, "helix", "chatter")
            label = {"actor": agent, "actor_last": f"{agent} *last snapshot*",
                     "hybrid": f"{agent} *hybrid*"}[policy]
            lines.append(f"| {label} | {len(ars)} | {ars[0]['steps']} | "
                         f"{mean_ci(r['train_wall_s'] for r in ars).format(3)} | "
                         + " | ".join(cells) + f" | {ch.format(2)} | {fails} |")
    if plant in refs:
        for name, label in (("pd", "PD + FF"), ("pid", "PID + FF")):
            cells = [f"{ref_value(refs[plant], name, fam, 'mean'):.3g}" for fam in FAMILIES]
            lines.append(f"| {label} | - | - | - | " + " | ".join(cells) +
                         f" | {ref_value(refs[plant], name, 'helix', 'chatter'):.2g} | - |")
    lines.append("")
    if "actor_last" in rs[0]["flights"]:
        chosen = mean_ci(r["selected_steps"] for r in rs)
        lines += ["This recipe flies the snapshot (one per curve point) with the lowest "
                  "mean error on three validation draws of the training family (seeds "
                  f"{VALIDATION_SEED}-{VALIDATION_SEED + 2}, none of them a reported "
                  "target); the *last snapshot* row is the policy at the end of training. "
                  f"Chosen at {chosen.format(3)} env steps; validation flights took "
                  f"{mean_ci(r.get('validation_wall_s', 0.0) for r in rs).format(3)} s "
                  "per run, outside the training time.", ""]
    threshold = (0.05 if plant == "point_mass" else
                 ref_value(refs[plant], "pd", "helix", "mean") if plant in refs else None)
    if threshold is not None:
        lines += [f"Time to an actor-alone helix error <= {threshold:.3g} m (first "
                  f"evaluation there, training wall time), and the best and last "
                  f"evaluation along the curve:", "",
                  "| agent | time to it | best on the curve | last |", "|---|---|---|---|"]
        for agent, ars in sorted(by_agent.items()):
            if not ars[0]["curve"]:
                continue
            best = mean_ci(min(c["actor_helix"] for c in r["curve"]) for r in ars)
            last = mean_ci(r["curve"][-1]["actor_helix"] for r in ars)
            lines.append(f"| {agent} | {reach_cell(ars, threshold)} | {best.format(3)} | "
                         f"{last.format(3)} |")
        lines.append("")
    fig = learning_curve_figure(rs, figures / f"learning_{plant}_{recipe}.png")
    if fig:
        kind = "preset" if recipe in PRESET_TABLE else "recipe"
        lines += [f"![actor-alone helix error, {plant}, {kind} {recipe}]"
                  f"({Path('figures') / fig.name})", ""]
    return lines


def write_report(out: Path, doc: Path, figures: Path) -> None:
    import torch

    every = load_runs(out)
    runs = [r for r in every if r["seed"] in REPORT_SEEDS]
    refs = load_references(out)
    lines = ["# What the agents learn", "",
             INTRO.format(report=", ".join(map(str, REPORT_SEEDS)),
                          tune=", ".join(map(str, TUNE_SEEDS)), settle=SETTLE), ""]
    lines.append("Evaluation targets (fixed in code before tuning): " + ", ".join(
        f"`{label}`" for _, label, _ in eval_targets()) + ".")
    lines.append("")
    goals_at = len(lines)  # the verdicts go first, above the tables they come from
    groups: dict[tuple, list] = {}
    for r in runs:
        groups.setdefault((r["plant"], r["recipe"]), []).append(r)
    for (plant, recipe), rs in sorted(groups.items()):
        lines += section(plant, recipe, rs, refs, figures)
    goals = []
    for recipe in GOAL_RECIPES:
        goals += goals_section([r for r in runs if r["recipe"] == recipe], refs, recipe)
    lines[goals_at:goals_at] = goals
    lines += tuning_section(every)
    lines += ["Machine: " + f"{platform.processor() or platform.machine()}, "
              f"Python {platform.python_version()}, torch {torch.__version__}.", ""]
    write_text(doc, "\n".join(lines))
    print(f"wrote {doc}")


def learning_curve_figure(runs: list[dict], path: Path) -> Path | None:
    """The actor-alone helix error along training (mean and 95 % CI over seeds, per agent),
    against env steps and training wall time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401  (matplotlib.ticker.FuncFormatter below)

    curves = [r for r in runs if r["curve"]]
    if not curves:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for agent in sorted({r["agent"] for r in curves}):
        rs = [r for r in curves if r["agent"] == agent]
        n = min(len(r["curve"]) for r in rs)
        err = np.array([[c["actor_helix"] for c in r["curve"][:n]] for r in rs])
        steps = np.array([c["steps"] for c in rs[0]["curve"][:n]])
        wall = np.mean([[c["wall_s"] for c in r["curve"][:n]] for r in rs], axis=0)
        stats = [mean_ci(err[:, k]) for k in range(n)]
        mean = np.array([s.mean for s in stats])
        half = np.array([s.ci95 or 0.0 for s in stats])
        for ax, x in zip(axes, (steps, wall), strict=True):
            ax.plot(x, mean, label=f"{agent} (n={len(rs)})")
            ax.fill_between(x, np.maximum(mean - half, 1e-4), mean + half, alpha=0.2)
    axes[0].xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(
        lambda x, _: f"{x / 1000:.0f}k"))
    for ax, xl in zip(axes, ("env steps", "training wall time (s)"), strict=True):
        ax.set_yscale("log")
        ax.set_xlabel(xl)
        ax.set_ylabel("actor-alone helix error (m)")
        ax.grid(alpha=0.3)
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def summary(out: Path, seeds: list[int]) -> None:
    """Print the actor-alone family means of the cached runs of ``seeds`` (for tuning)."""
    groups: dict[tuple, list] = {}
    for r in load_runs(out):
        if r["seed"] in seeds:
            groups.setdefault((r["recipe"], r["plant"], r["agent"]), []).append(r)
    print(f"{'recipe/plant/agent':<36} {'n':>2} " + " ".join(f"{f[:9]:>16}" for f in FAMILIES))
    for key, rs in sorted(groups.items()):
        cells = [family_stat(rs, "actor", f, "mean")[0].format(3) for f in FAMILIES]
        print(f"{'/'.join(key):<36} {len(rs):>2} " + " ".join(f"{c:>16}" for c in cells))


# ----------------------------------------------------------------------------- entry point
def train_missing(out: Path, recipes: list[str], plants: list[str], agents: list[str],
                  seeds: list[int], steps: int, eval_every: int, threads: int = 1) -> None:
    """Fly the references and train every run the cache under ``out`` lacks (an SB3 record
    of another failure term than its row's is retrained); agents named ``sb3_*`` are SB3's."""
    from uav_track.experiments.learning_sb3 import sb3_run, stale

    for plant in plants:
        ref = reference_path(out, plant)
        if not ref.exists():
            write_record(ref, reference_flights(plant))
        for recipe in recipes:
            for agent in agents:
                for seed in seeds:
                    path = record_path(out, recipe, plant, agent, seed)
                    if path.exists() and not stale(path):
                        continue
                    print(f"{recipe}/{plant}/{agent} seed {seed}: training {steps} steps",
                          flush=True)
                    run: dict[str, Any] = (
                        sb3_run(recipe, plant, agent[4:], seed, steps, eval_every)
                        if agent.startswith("sb3_") else
                        train_run(recipe, plant, agent, seed, steps, eval_every,
                                  run_folder(out, recipe, plant, agent, seed), threads))
                    write_record(path, run)
                    h = run["flights"]["actor"]["helix"]["mean"]
                    ho = np.mean([f["mean"] for f in run["flights"]["actor"].values()
                                  if f["family"] == "heldout"])
                    print(f"  done in {run['train_wall_s']:.0f} s: actor helix {h:.4f} m,"
                          f" held-out {ho:.4f} m", flush=True)


def run_learning_report(out: Path, *, recipes: list[str], plants: list[str],
                        agents: list[str], seeds: list[int], steps: int, eval_every: int,
                        threads: int = 1, doc: Path | None = None,
                        figures: Path | None = None, report_only: bool = False) -> None:
    """``scripts/learning_report.py``: train what is missing (unless ``report_only``), print
    the summary of ``seeds``, write ``doc`` (figures in ``figures``, default <doc dir>/figures)."""
    import torch

    torch.set_num_threads(threads)
    if not report_only:
        train_missing(out, recipes, plants, agents, seeds, steps, eval_every, threads)
    summary(out, seeds)
    if doc is not None:
        write_report(out, doc, figures or doc.parent / "figures")
