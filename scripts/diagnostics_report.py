"""Why QAC and CQAC do not learn: their training diagnostics beside DDPG's and CDDPG's.

Trains the four agents under the "tracking" preset on tuning seeds 0-2 with
:class:`uav_track.experiments.diagnostics.Recorder` watching (critic TD error, Q scale,
action saturation, actor and action gradients, the actor alone on the paper helix), then
QAC with a few engineering fixes that stay within its definition, and writes
runs/diagnostics/**.json, docs/figures/diagnostics.png and docs/diagnostics.md (the
diagnosis included, every number from the runs). A rerun trains only what is missing.

    python scripts/diagnostics_report.py            # the page (about 10 CPU minutes)
    python scripts/diagnostics_report.py --quick    # 3000 steps, seed 0, no fixes: a smoke
                                                    # run into runs/diagnostics/quick/
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from uav_track.experiments import diagnostics as D
from uav_track.names import PLANTS

COMMAND = "python scripts/diagnostics_report.py"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=30_000,
                   help="env steps per run (default: the tracking preset's 30000)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2],
                   help="tuning seeds (default 0 1 2)")
    p.add_argument("--period", type=int, default=1000, help="env steps between records")
    p.add_argument("--plant", default="point_mass", choices=PLANTS)
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--fix-steps", type=int, default=D.FIX_STEPS,
                   help=f"env steps per QAC fix run (default {D.FIX_STEPS})")
    p.add_argument("--no-fixes", action="store_true", help="skip the QAC fix runs")
    p.add_argument("--out", type=Path, default=Path("runs/diagnostics"))
    p.add_argument("--doc", type=Path, default=Path("docs/diagnostics.md"))
    p.add_argument("--figure", type=Path, default=Path("docs/figures/diagnostics.png"))
    p.add_argument("--quick", action="store_true",
                   help="3000 steps, seed 0, no fixes; page and figure under --out/quick")
    args = p.parse_args(argv)
    if args.quick:
        args.steps, args.seeds, args.period, args.no_fixes = 3000, [0], 500, True
        args.out = args.out / "quick"
        args.doc, args.figure = args.out / "diagnostics.md", args.out / "diagnostics.png"
    for name in ("steps", "fix_steps", "period", "workers"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be a positive int, got {getattr(args, name)}")
    if min(args.seeds) < 0 or len(set(args.seeds)) != len(args.seeds):
        p.error(f"--seeds must be distinct ints >= 0, got {args.seeds}")

    variants = {D.PRESET: {a: {} for a in D.AGENTS}}
    if not args.no_fixes:
        variants.update({name: {"qac": fix["agent"]} for name, fix in D.FIXES.items()})
    jobs = [(args.out, v, args.plant, algo, s,
             args.steps if v == D.PRESET else args.fix_steps, args.period, over)
            for v, algos in variants.items() for algo, over in algos.items()
            for s in args.seeds]
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(min(args.workers, len(jobs)), mp_context=ctx) as pool:
        results = list(pool.map(D.variant_run, *zip(*jobs, strict=True)))
    wall = time.perf_counter() - t0
    runs: dict[str, dict[str, list]] = {}
    for job, res in zip(jobs, results, strict=True):
        runs.setdefault(job[1], {}).setdefault(job[3], []).append(res)

    base = runs[D.PRESET]
    title = (f"{args.plant}, preset {D.PRESET}, {args.steps} steps, seeds "
             f"{', '.join(map(str, args.seeds))}: seed mean, band min-max")
    figure(base, args.figure, title)
    settings = {"plant": args.plant, "steps": args.steps, "seeds": args.seeds,
                "period": args.period, "probe_size": results[0]["probe_size"],
                "wall_s": wall, "workers": min(args.workers, len(jobs)),
                "cpu_s": sum(r["wall_s"] for r in results), "runs": len(results),
                "trained": sum(not r.get("cached") for r in results),
                "command": COMMAND + (" --quick" if args.quick else "")}
    fixes = {name: v["qac"] for name, v in runs.items() if name != D.PRESET}
    D.write_page(args.doc, base, settings, args.figure, fix_section(base, fixes))
    print_table(base, fixes, args.steps, args.fix_steps)
    print(f"\nwrote {args.doc}, {args.figure} and {args.out}/ ({wall:.0f} s wall, "
          f"{settings['cpu_s']:.0f} s of runs)")
    return 0


# -- the figure -----------------------------------------------------------------------------
PANELS = (("td_abs", "critic TD error mean |delta|", True),
          ("td_std", "TD error std", True),
          ("q_abs", "mean |Q(s, pi(s))|", True),
          ("sat", "actor outputs beyond 0.99 of the bound (share)", False),
          ("act_std", "action std across the probe", True),
          ("actor_grad", "actor gradient norm ||dJ/dtheta||", True),
          ("dq_da", "critic action gradient mean ||dQ/da||", True),
          ("dq_da_align", "dQ/da alignment across states", False),
          ("helix_err", "actor alone on the paper helix: error (m); x: a seed left the box",
           True))
COLOURS = {"qac": "tab:red", "cqac": "tab:orange", "ddpg": "tab:blue", "cddpg": "tab:green"}


def figure(groups: dict[str, list[dict[str, Any]]], path: str | Path, title: str) -> Path:
    """One panel per quantity: each agent's seed mean and its min-max band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 3, figsize=(13, 10), sharex=True)
    for ax, (key, label, log) in zip(axes.flat, PANELS, strict=True):
        for algo, runs in groups.items():
            steps, vals = D.curves(runs, key)
            with np.errstate(all="ignore"):
                mean = np.nanmean(vals, 0)
            ax.plot(steps, mean, color=COLOURS.get(algo), label=f"{algo.upper()} (n={len(runs)})")
            ax.fill_between(steps, np.nanmin(vals, 0), np.nanmax(vals, 0),
                            color=COLOURS.get(algo), alpha=0.2, lw=0)
            if key == "helix_err":  # x: a seed's flight left the box (a cut flight's error)
                _, done = D.curves(runs, "helix_done")
                out = done.min(0) < 1
                ax.scatter(steps[out], mean[out], marker="x", s=14, color=COLOURS.get(algo))
        if log:
            ax.set_yscale("log")
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("env steps")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def fix_section(groups: dict, fixes: dict) -> list[str]:
    """The fixes' table and what it shows, every number from the runs."""
    if not fixes or "qac" not in groups:
        return []
    at_step = next(iter(fixes.values()))[0]["steps"]
    rows = [("QAC (preset)", "-", "the preset as it is", groups["qac"])]
    rows += [(f"QAC {name}", ", ".join(f"{k}={v}" for k, v in D.FIXES[name]["agent"].items()),
              D.FIXES[name]["why"], runs) for name, runs in fixes.items()]
    if "ddpg" in groups:
        rows.append(("DDPG (preset)", "-", "for scale", groups["ddpg"]))
    out = ["## Engineering fixes within QAC's definition", "",
           f"Each is an AgentConfig override over the preset (no default changed), QAC on the "
           f"same seeds for {at_step} env steps; the preset's runs are read at their record at "
           "that step. Helix: the actor alone on the paper helix at that step (the fix runs' "
           "final evaluation). Seed means.", "",
           "| variant | override | what it tests | helix error inside (m) | left the box | "
           "sat | act std | actor grad | dQ/da align |", "|---|---|---|---|---|---|---|---|---|"]
    for name, over, why, runs in rows:
        o = D.outcome(runs, at_step)
        cells = [D.fmt(D.at(runs, k, at_step)[0])
                 for k in ("sat", "act_std", "actor_grad", "dq_da_align")]
        out.append(f"| {name} | {over} | {why} | {D.fmt(o['err'])} | {o['left']}/{o['n']} | "
                   + " | ".join(cells) + " |")

    def mean(runs: list, key: str) -> float:
        return D.at(runs, key, at_step)[0]

    calm = [n for n, r in fixes.items() if mean(r, "sat") < 0.1 and mean(r, "act_std") < 0.1]
    varied = [n for n, r in fixes.items() if mean(r, "act_std") >= 0.1]
    kept = [n for n, r in fixes.items() if D.outcome(r, at_step)["left"] == 0]
    best = min(fixes, key=lambda n: D.outcome(fixes[n], at_step)["left"])
    out += [""]
    if calm:
        out += [f"Unsaturated but still near-constant (sat < 0.1, act std < 0.1): "
                f"{', '.join(calm)}. Saturation is where the collapse ends, not its cause: "
                "the actor still gives every state about the same action.", ""]
    out += [f"A state-dependent action (act std >= 0.1) at {at_step} steps: "
            f"{', '.join(varied) or 'none'}. Every seed inside the box: "
            f"{', '.join(kept) or 'none'}; fewest seeds lost: {best} "
            f"({D.outcome(fixes[best], at_step)['left']}/{len(fixes[best])})"
            + (f"; DDPG at the same step: {D.outcome(groups['ddpg'], at_step)['left']}/"
               f"{len(groups['ddpg'])} left, error of those inside "
               f"{D.fmt(D.outcome(groups['ddpg'], at_step)['err'])} m." if "ddpg" in groups
               else ".")]
    return out


def print_table(base: dict, fixes: dict, steps: int, fix_steps: int) -> None:
    keys = ("td_abs", "q_abs", "sat", "act_std", "actor_grad", "dq_da", "dq_da_align")
    print(f"{'agent':14s} " + " ".join(f"{k:>11s}" for k in keys) + "   helix (left/n)")
    rows = [(a.upper(), r, steps) for a, r in base.items()]
    rows += [(f"QAC {n}", r, fix_steps) for n, r in fixes.items()]
    print(f"(seed means at {steps} env steps; the QAC fixes at {fix_steps})")
    for name, group, at_step in rows:
        o = D.outcome(group)
        vals = " ".join(f"{D.at(group, k, at_step)[0]:11.3g}" for k in keys)
        print(f"{name:14s} {vals}   {D.fmt(o['err'])} ({o['left']}/{o['n']})")


if __name__ == "__main__":
    sys.exit(main())
