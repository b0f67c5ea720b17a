"""From run records to tables: per-run numbers, mean and CI per group, markdown, CSV and the
cross-plant table (train on one rung of the plant ladder, fly on each).

Every accuracy number comes twice: the **actor alone** (``actor_<key>``: the learned policy,
beta = 0; what the claims judge) and the **hybrid** (``<key>``: the agent's action
A(s) + beta C(s), which for CQAC/CDDPG includes the C-Net's hand-written PD tutor). For QAC,
DDPG and the reference controllers the two are the same flight.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uav_track import atomic
from uav_track.experiments import reference
from uav_track.experiments.grid import CROSS_TRAJECTORY
from uav_track.experiments.records import Flight, RunRecord, as_record, as_records
from uav_track.experiments.stats import Stat, mean_ci
from uav_track.names import COMPENSATED, PLANTS

ACTOR_LABEL = "actor alone"
HYBRID_LABEL = "hybrid A + βC"
SAME_AS_ACTOR = "= actor (no C-Net)"
POLICY_NOTE = (f"**{ACTOR_LABEL}**: the learned policy without the C-Net (beta = 0), the "
               f"numbers the claims judge; **{HYBRID_LABEL}**: the agent's action with the "
               "C-Net's share at that step (for CQAC/CDDPG early in training mostly the C-Net's "
               "hand-written PD tutor). QAC, DDPG and the reference controllers have no C-Net: "
               f"their one flight is in the {ACTOR_LABEL} column.")

# Columns of the table: key, label, unit; the wall-clock ones are machine-, not seed-determined.
METRICS = (
    ("steps_to_first_success", "steps to first successful training episode (A + βC + noise)",
     "steps"),
    ("wall_to_first_success_s", "training time to first successful training episode", "s"),
    ("longest_episode", "longest finished training episode (A + βC + noise)", "steps"),
    ("steps_to_criterion", "steps to the accuracy criterion", "steps"),
    ("wall_to_criterion_s", "training time to the accuracy criterion", "s"),
    ("ms_per_step", "time per training step", "ms"),
    ("helix_err", "helix composite position error", "m"),
    ("helix_err_x", "helix x error", "m"),
    ("helix_err_y", "helix y error", "m"),
    ("helix_err_z", "helix z error", "m"),
    ("helix_vel_err", "helix velocity error", "m/s"),
    ("helix_frac_within_r", "helix fraction of time within r", ""),
    ("helix_chatter", "helix chatter: mean |a(k+1) - a(k)| per step and axis", "m/s^2"),
    ("helix_completed", "helix flights completed (fraction)", ""),
    ("accel_err", "accelerating-helix composite position error", "m"),
    ("accel_completed", "accelerating-helix flights completed (fraction)", ""),
)
POLICY_NEUTRAL = ("steps_to_first_success", "wall_to_first_success_s", "longest_episode",
                  "ms_per_step")
"""Training-episode numbers: flown by whatever acts in training, one value per run."""
ACCURACY_METRICS = tuple(k for k, _, _ in METRICS if k not in POLICY_NEUTRAL)
"""Reported per policy: ``actor_<key>`` (actor alone) and ``<key>`` (hybrid)."""
COLUMNS = tuple(c for k, _, _ in METRICS
                for c in ((f"actor_{k}", k) if k in ACCURACY_METRICS else (k,)))
"""Every per-run number, in the CSV's order."""
WALL_CLOCK_METRICS = ("wall_to_first_success_s", "wall_to_criterion_s",
                      "actor_wall_to_criterion_s", "ms_per_step")
REACH_METRICS = ("steps_to_first_success", "wall_to_first_success_s", "steps_to_criterion",
                 "wall_to_criterion_s", "actor_steps_to_criterion", "actor_wall_to_criterion_s")
"""Metrics that a run may never reach: averaged over the runs that did, shown with k/n."""
TRAINING_METRICS = REACH_METRICS + ("ms_per_step", "longest_episode")
"""Metrics only a trained policy has (a table leaves the reference controller out)."""
_FLIGHT_FLAGS = {"helix_err": "helix_completed", "helix_err_x": "helix_completed",
                 "helix_err_y": "helix_completed", "helix_err_z": "helix_completed",
                 "helix_vel_err": "helix_completed", "helix_frac_within_r": "helix_completed",
                 "helix_chatter": "helix_completed",
                 "accel_err": "accel_completed"}
FLIGHT_METRICS = {f"{p}{k}": f"{p}{flag}" for p in ("actor_", "") for k, flag in
                  _FLIGHT_FLAGS.items()}
"""Error metrics averaged over the flights that completed (a flight that left the box early is
measured over its few seconds only, which would flatter it), each with its completion flag."""
_FLIGHT_SOURCES = (("helix", (("helix_err", "pos_err_mean"), ("helix_err_x", "pos_err_mean_x"),
                              ("helix_err_y", "pos_err_mean_y"), ("helix_err_z", "pos_err_mean_z"),
                              ("helix_vel_err", "vel_err_mean"),
                              ("helix_frac_within_r", "frac_within_r"),
                              ("helix_chatter", "chatter_accel"),
                              ("helix_completed", "completed"))),
                   ("accelerating_helix", (("accel_err", "pos_err_mean"),
                                           ("accel_completed", "completed"))))


def run_metrics(record: RunRecord | Mapping[str, Any]) -> dict[str, Any]:
    """The table's per-run numbers, :data:`COLUMNS` (None where a run has none: never reached,
    not trained, not measured, or the flight left the box before the end, see
    :data:`FLIGHT_METRICS`), plus ``actor_measured``."""
    record = as_record(record)
    train = record.train
    out: dict[str, Any] = {
        k: None if train is None else getattr(train, k)
        for k in (*POLICY_NEUTRAL, "steps_to_criterion", "wall_to_criterion_s")}
    for k in ("steps_to_criterion", "wall_to_criterion_s"):
        if not record.compensated:  # no C-Net: the agent's evaluations are the actor's
            out[f"actor_{k}"] = out[k]
        else:
            measured = train is not None and train.actor_measured
            out[f"actor_{k}"] = getattr(train, f"actor_{k}") if measured else None
    for policy, prefix in (("actor", "actor_"), ("hybrid", "")):
        for trajectory, sources in _FLIGHT_SOURCES:
            flight = record.flight(record.spec.plant, trajectory, policy) or Flight()
            out.update((prefix + key, flight.get(src)) for key, src in sources)
    for key, flag in FLIGHT_METRICS.items():
        if not out[flag]:
            out[key] = None
    out["actor_measured"] = record.actor_measured
    return out


@dataclass
class GroupSummary:
    """One row of the table: the runs of one (plant, algo, override tag) over seeds."""

    plant: str
    algo: str
    tag: str
    n_runs: int
    n_ok: int
    stats: dict[str, Stat]
    errors: list[tuple[str, str]]
    """(run name, error message) of each run that failed or has not run."""
    n_actor_missing: int = 0
    """Finished runs without actor-alone numbers (compensated runs of an earlier version)."""

    @property
    def trained(self) -> bool:
        return reference.is_trained(self.algo)

    @property
    def compensated(self) -> bool:
        return self.algo in COMPENSATED

    @property
    def label(self) -> str:
        name = reference.table_label(self.algo)
        return f"{name} [{self.tag}]" if self.tag else name


def summarize(records: Sequence[RunRecord | Mapping[str, Any]]) -> list[GroupSummary]:
    """Mean and 95 % CI over seeds per (plant, algo, tag), in first-seen order."""
    groups: dict[tuple[str, str, str], list[RunRecord]] = {}
    for r in as_records(records):
        groups.setdefault((r.spec.plant, r.spec.algo, r.spec.tag), []).append(r)
    rows = []
    for (plant, algo, tag), recs in groups.items():
        per_run = [run_metrics(r) for r in recs if r.ok]
        stats = {k: mean_ci(m[k] for m in per_run) for k in COLUMNS}
        errors = [(r.name, r.error or "") for r in recs if not r.ok]
        missing = sum(not m["actor_measured"] for m in per_run)
        rows.append(GroupSummary(plant, algo, tag, len(recs), len(per_run), stats, errors,
                                 missing))
    return rows


def cell(row: GroupSummary, key: str) -> str:
    """One table cell: mean ± CI, with what was reached, completed or failed. ``key`` is one
    of :data:`COLUMNS` (``actor_<key>``: the actor alone; ``<key>``: the hybrid)."""
    if key in TRAINING_METRICS and not row.trained:
        return "-"
    if key in ACCURACY_METRICS and not row.compensated:
        return SAME_AS_ACTOR if row.trained else "-"
    if row.n_ok == 0:
        return f"failed ({row.n_runs - row.n_ok})" if row.errors else "-"
    n_ok, suffix = row.n_ok, ""
    if key.startswith("actor_") and row.n_actor_missing:
        # An earlier version flew only the hybrid: never stand it in for the actor.
        if row.n_actor_missing == row.n_ok:
            return "not measured (record predates actor-alone evaluation)"
        n_ok -= row.n_actor_missing
        suffix = f" [{row.n_actor_missing} not measured]"
    st = row.stats[key]
    if key in REACH_METRICS:
        return (f"{st.format()} ({st.n}/{n_ok} reached)" if st.n else
                f"not reached (0/{n_ok})") + suffix
    text = st.format()
    flag = FLIGHT_METRICS.get(key)
    if flag is not None:
        done = row.stats[flag]
        k = round((done.mean or 0.0) * done.n)
        if k < done.n:
            text = f"{text} ({k}/{done.n} completed)" if k else f"left the box (0/{done.n})"
    if row.n_ok < row.n_runs:
        text += f" [{row.n_runs - row.n_ok} failed]"
    return text + suffix


def md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _plant_text(plant: str) -> str:
    return plant.replace("_", " ")


def results_markdown(rows: Sequence[GroupSummary], heading_level: int = 3) -> str:
    """One table per metric: agents down, plants side by side (an accuracy metric: the actor
    alone, then the hybrid, per plant); then the failed runs."""
    plants = [p for p in PLANTS if any(r.plant == p for r in rows)]
    labels = list(dict.fromkeys((r.algo, r.tag, r.label, r.trained) for r in rows))
    by_key = {(r.plant, r.algo, r.tag): r for r in rows}
    h = "#" * heading_level
    parts = [POLICY_NOTE]
    for key, label, unit in METRICS:
        split = key in ACCURACY_METRICS
        columns = [(p, f"actor_{key}", f"{_plant_text(p)}: {ACTOR_LABEL}") for p in plants]
        if split:
            columns = [c for p, actor, text in columns for c in
                       ((p, actor, text), (p, key, f"{_plant_text(p)}: {HYBRID_LABEL}"))]
        else:
            columns = [(p, key, _plant_text(p)) for p in plants]
        body = []
        for algo, tag, text, trained in labels:
            if key in TRAINING_METRICS and not trained:
                continue
            cells = [cell(by_key[(p, algo, tag)], k) if (p, algo, tag) in by_key else "-"
                     for p, k, _ in columns]
            body.append([text] + cells)
        title = f"{label} ({unit})" if unit else label
        parts.append(f"{h} {title[0].upper()}{title[1:]}\n\n"
                     + md_table(["agent"] + [c[2] for c in columns], body))
    failures = [(name, err) for r in rows for name, err in r.errors]
    if failures:
        body = [[f"`{name}`", err.replace("|", "\\|").replace("\n", " ")]
                for name, err in failures]
        parts.append(f"{h} Failed or missing runs\n\n" + md_table(["run", "error"], body))
    return "\n\n".join(parts) + "\n"


def write_results_csv(rows: Sequence[GroupSummary], path: str | Path) -> Path:
    """One row per (plant, algo, tag): counts, then mean / ci95 / n of every metric of
    :data:`COLUMNS` (``actor_*``: the actor alone; the others, the hybrid as flown)."""
    path = Path(path)
    header = ["plant", "algo", "tag", "n_runs", "n_ok", "n_failed"]
    for key in COLUMNS:
        header += [f"{key}_mean", f"{key}_ci95", f"{key}_n"]
    header.append("errors")
    with atomic.atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            line: list[Any] = [r.plant, r.algo, r.tag, r.n_runs, r.n_ok, r.n_runs - r.n_ok]
            for key in COLUMNS:
                st = r.stats[key]
                line += ["" if st.mean is None else repr(st.mean),
                         "" if st.ci95 is None else repr(st.ci95), st.n]
            line.append("; ".join(f"{n}: {e}" for n, e in r.errors))
            w.writerow(line)
    return path


def cross_plant_markdown(records: Sequence[RunRecord | Mapping[str, Any]]) -> str:
    """Per agent, trained on (rows) x flown on (columns): the helix composite error (m); for
    CQAC/CDDPG one table of the actor alone and one of the hybrid. The reference controllers
    of the grid are rows too, each flown on every plant it has a run on ("-" elsewhere).

    With several plants in a grid that is every rung x every rung; a one-plant grid flies its
    policies on one other plant as well.
    """
    records = as_records(records)
    ok = [r for r in records if r.ok and r.spec.trained and r.spec.cross_plants]
    if not ok:
        return "No finished agent runs with cross-plant evaluation.\n"
    trained_on = [p for p in PLANTS if any(r.spec.plant == p for r in ok)]
    flown_on = [p for p in PLANTS if any(p in r.flights for r in ok)]
    refs = [r for r in records if r.ok and not r.spec.trained]
    ref_rows = [[reference.LABELS[algo]] + [_flight_cell([
        f for r in refs if r.spec.algo == algo and r.spec.plant == flown
        and (f := r.flight(flown, CROSS_TRAJECTORY)) is not None]) for flown in flown_on]
        for algo in reference.ALL_REFERENCES if any(r.spec.algo == algo for r in refs)]
    parts = []
    for algo in dict.fromkeys(r.spec.algo for r in ok):
        policies = ((("actor", f"{ACTOR_LABEL}, "), ("hybrid", f"{HYBRID_LABEL}, "))
                    if algo in COMPENSATED else (("actor", "actor = agent, no C-Net; "),))
        for policy, what in policies:
            body = []
            for trained in trained_on:
                recs = [r for r in ok if r.spec.algo == algo and r.spec.plant == trained]
                cells = [_flight_cell([f for r in recs if (f := r.flight(
                    flown, CROSS_TRAJECTORY, policy)) is not None]) for flown in flown_on]
                body.append([f"trained on {_plant_text(trained)}"] + cells)
            body += ref_rows
            parts.append(f"**{algo.upper()}** ({what}helix composite error, m)\n\n" + md_table(
                ["", *(f"flown on {_plant_text(p)}" for p in flown_on)], body))
    return "\n\n".join(parts) + "\n"


def _flight_cell(flights: Sequence[Flight]) -> str:
    """Mean composite error of the completed flights, with k/n completed and any errors."""
    if not flights:
        return "-"
    done = [f for f in flights if f.completed]
    errs = sorted({f.error for f in flights if f.error is not None})
    if done:
        text = mean_ci(f.get("pos_err_mean") for f in done).format()
    else:
        text = "left the box" if len(errs) < len(flights) else "not flown"
    if done and len(done) < len(flights):
        text += f" ({len(done)}/{len(flights)} completed)"
    elif not done and len(errs) < len(flights):
        text += f" (0/{len(flights)})"
    if errs:
        text += " error: " + "; ".join(errs).replace("|", "\\|")
    return text


def summary_text(rows: Sequence[GroupSummary]) -> str:
    """A terminal-sized table: runs ok, steps to the criterion and helix error per group, each
    for the actor alone and the hybrid."""
    body = [[r.plant, r.label, f"{r.n_ok}/{r.n_runs}", cell(r, "actor_steps_to_criterion"),
             cell(r, "steps_to_criterion"), cell(r, "actor_helix_err"), cell(r, "helix_err")]
            for r in rows]
    return md_table(["plant", "agent", "ok", f"steps to criterion, {ACTOR_LABEL}",
                     f"steps to criterion, {HYBRID_LABEL}", f"helix error (m), {ACTOR_LABEL}",
                     f"helix error (m), {HYBRID_LABEL}"], body)
