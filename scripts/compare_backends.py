"""Do two reproductions give the same numbers? Compares the runs of two output folders (e.g.
one run on the local process pool, one through Ray) that train the same thing.

Runs match on (plant, algo, seed, preset, budget, overrides); the folders may differ in their
plants (a two-plant reproduction against the ladder). For each matched pair it compares
everything seeded: the training summary without its wall-clock fields (training time, ms per
step, times to a criterion) and every flight on the plants both runs flew. Then it renders the
tables and claim verdicts of docs/results.md from each side's matched runs and compares them
table by table; the wall-clock tables (and claim 2, which is one) are expected to differ and
are listed apart. Wall times come from each folder's reproduce.json.

Writes ``--json`` (default runs/bench/compare_backends.json) and ``--doc`` (a markdown page),
and prints the page. Exit status 1 when a seeded number differs.

    python scripts/compare_backends.py runs/reproduce runs/reproduce-ladder-ray \\
        --labels "local pool" "Ray" --doc docs/backends.md --commands "..." "..."
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path
from typing import Any

from uav_track.experiments import RESULT_FILE, RunRecord, check_claims, results_markdown, summarize

REPO = Path(__file__).resolve().parent.parent
WALL_FIELDS = ("train_wall_s", "ms_per_step", "wall_to_first_success_s", "wall_to_criterion_s",
               "actor_wall_to_criterion_s")
"""TrainSummary fields measured by the clock: machine-, not seed-determined."""
WALL_TABLES = ("Training time to", "Time per training step")


def load_records(folder: Path) -> dict[tuple, RunRecord]:
    out = {}
    for path in sorted(folder.rglob(RESULT_FILE)):
        rec = RunRecord.from_json(json.loads(path.read_text()))
        s = rec.spec
        out[(s.plant, s.algo, s.seed, s.preset, s.total_steps, s.overrides)] = rec
    return out


def seeded(rec: RunRecord, plants: set[str]) -> dict[str, Any]:
    """What a seed determines: the config (less its folder), the training summary without clock
    fields, and the flights on ``plants``."""
    data = rec.to_json()
    config = {k: v for k, v in (data.get("config") or {}).items() if k != "run_dir"}
    train = {k: v for k, v in (data.get("train") or {}).items() if k not in WALL_FIELDS}
    flights = {k: v for k, v in data.items() if k in ("eval", "eval_actor")}
    flights = {k: {p: f for p, f in v.items() if p in plants} for k, v in flights.items()}
    return {"config": config, "train": train, "flights": flights}


def sections(markdown: str) -> dict[str, str]:
    out, title = {}, None
    for line in markdown.splitlines():
        if line.startswith("### "):
            title = line[4:]
            out[title] = ""
        elif title is not None:
            out[title] += line + "\n"
    return out


def reproduce_json(folder: Path) -> dict[str, Any]:
    path = folder / "reproduce.json"
    return json.loads(path.read_text()) if path.exists() else {}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path, help="first reproduction's output folder")
    parser.add_argument("b", type=Path, help="second reproduction's output folder")
    parser.add_argument("--labels", nargs=2, default=None, metavar=("A", "B"),
                        help="names of the two (default: the folder names)")
    parser.add_argument("--json", type=Path, default=REPO / "runs" / "bench" /
                        "compare_backends.json", help="results file")
    parser.add_argument("--doc", type=Path, default=None, help="also write the page here")
    parser.add_argument("--commands", nargs=2, default=None, metavar=("A", "B"),
                        help="the commands that made the two folders, for the page")
    args = parser.parse_args(argv)
    for folder in (args.a, args.b):
        if not folder.is_dir():
            parser.error(f"{folder} is not a folder")
    labels = args.labels or [args.a.name, args.b.name]

    ra, rb = load_records(args.a), load_records(args.b)
    keys = sorted(set(ra) & set(rb), key=str)
    if not keys:
        parser.error(f"no run of {args.a} matches one of {args.b}")
    differ = []
    for key in keys:
        a, b = ra[key], rb[key]
        plants = {a.spec.plant, *a.spec.cross_plants} & {b.spec.plant, *b.spec.cross_plants}
        if a.status != b.status or seeded(a, plants) != seeded(b, plants):
            differ.append("/".join(map(str, key[:3])))
    common_plants = sorted({k[0] for k in keys})
    side = {}
    for label, recs in zip(labels, (ra, rb), strict=True):
        matched = [recs[k] for k in keys]
        tables = sections(results_markdown(summarize(matched)))
        verdicts = {f"{v.key} {v.plant}": f"{v.verdict}: {v.measured} | {v.significance}"
                    for v in check_claims(matched)}
        side[label] = (tables, verdicts)
    (ta, va), (tb, vb) = side[labels[0]], side[labels[1]]
    wall = [t for t in ta if t.startswith(WALL_TABLES)]
    same_tables = [t for t in ta if t not in wall and ta[t] == tb.get(t)]
    diff_tables = [t for t in ta if t not in wall and ta[t] != tb.get(t)]
    same_verdicts = [k for k in va if not k.startswith("2 ") and va[k] == vb.get(k)]
    diff_verdicts = [k for k in va if not k.startswith("2 ") and va[k] != vb.get(k)]
    ja, jb = reproduce_json(args.a), reproduce_json(args.b)
    result = {
        "a": str(args.a), "b": str(args.b), "labels": labels, "plants": common_plants,
        "matched_runs": len(keys), "runs_with_different_seeded_numbers": differ,
        "tables_identical": same_tables, "tables_different": diff_tables,
        "wall_clock_tables": wall, "verdicts_identical": same_verdicts,
        "verdicts_different": diff_verdicts,
        "wall_time_s": {labels[0]: ja.get("wall_time_s"), labels[1]: jb.get("wall_time_s")},
        "n_runs": {labels[0]: ja.get("n_runs"), labels[1]: jb.get("n_runs")},
        "flights_per_matched_run": {
            label: sum(len(t) for k in keys for fl in (recs[k].flights, recs[k].actor_flights)
                       for t in fl.values()) / len(keys)
            for label, recs in zip(labels, (ra, rb), strict=True)},
        "matched_run_time_s": {label: sum(recs[k].wall_time_s or 0.0 for k in keys)
                               for label, recs in zip(labels, (ra, rb), strict=True)},
        "machine": platform.platform(), "python": platform.python_version(),
        "commands": args.commands,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    page = render(result)
    print(page)
    if args.doc:
        args.doc.write_text(page)
    return 1 if differ or diff_tables or diff_verdicts else 0


def render(r: dict[str, Any]) -> str:
    la, lb = r["labels"]

    def per_run(label: str) -> str:
        wall, n = r["wall_time_s"][label], r["n_runs"][label]
        if wall is None or not n:
            return "not recorded"
        return f"{wall:.0f} s for {n} runs ({wall / n:.1f} s per run)"

    lines = [
        f"# {la} against {lb}", "",
        "Generated by `python scripts/compare_backends.py`; do not edit by hand.", "",
        f"- Runs trained by both: **{r['matched_runs']}**, on {', '.join(r['plants'])}.",
        f"- Runs whose seeded numbers differ (training summary without clock fields, every "
        f"flight both flew): **{len(r['runs_with_different_seeded_numbers'])}**"
        + (f" ({', '.join(r['runs_with_different_seeded_numbers'])})"
           if r["runs_with_different_seeded_numbers"] else "") + ".",
        f"- Tables of the results page rendered from each side's matched runs: "
        f"{len(r['tables_identical'])} identical, {len(r['tables_different'])} different"
        + (f" ({'; '.join(r['tables_different'])})" if r["tables_different"] else "") + ".",
        f"- Claim verdicts with their measured numbers and Welch figures (claim 2 aside, a "
        f"clock measurement): {len(r['verdicts_identical'])} identical, "
        f"{len(r['verdicts_different'])} different"
        + (f" ({'; '.join(r['verdicts_different'])})" if r["verdicts_different"] else "") + ".",
        f"- Clock tables, expected to differ: {'; '.join(r['wall_clock_tables']) or 'none'}.",
        f"- Wall time of the whole reproduction, {la}: {per_run(la)}; {lb}: {per_run(lb)}.",
        f"- Time inside the matched runs (sum of each run's own wall time, training and its "
        f"flights): {la} {r['matched_run_time_s'][la]:.0f} s, {lb} "
        f"{r['matched_run_time_s'][lb]:.0f} s; evaluation flights per matched run: {la} "
        f"{r['flights_per_matched_run'][la]:.1f}, {lb} {r['flights_per_matched_run'][lb]:.1f} "
        "(a run flies the helix on every other plant of its reproduction).",
        "",
    ]
    if r.get("commands"):
        lines += ["Made by:", "", *(f"- {label}: `{cmd}`" for label, cmd in zip(
            r["labels"], r["commands"], strict=True)), ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
