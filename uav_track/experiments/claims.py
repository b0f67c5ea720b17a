"""The paper's four claims checked per plant, with thresholds fixed before any result was seen.

Every criterion is computed on the **actor alone** (the learned policy, beta = 0): early in
training a compensated agent's action A(s) + beta C(s) is mostly the C-Net's hand-written PD
tutor, so a verdict on it would credit the tutor to the learning. The same numbers for the
**hybrid** action are reported beside each verdict and never judged. Where the paper's wording
allows a second reading (claim 3: steps to an accuracy, or steps per episode as in its
Fig. 7/9) both are checked, each with its own verdict. A pairwise claim also needs Welch's
t-test to find the difference significant (p < :data:`CLAIM_ALPHA`) in every pair.
Definitions of the measured quantities: see :mod:`uav_track.experiments`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from uav_track.experiments.records import BETA_FADED, EPISODE_BINS, RunRecord, as_records
from uav_track.experiments.stats import Welch, mean_ci, welch_test
from uav_track.experiments.tables import ACTOR_LABEL, HYBRID_LABEL, run_metrics
from uav_track.names import ALGORITHMS, PLANTS

PAIRS = (("cddpg", "ddpg"), ("cqac", "qac"))
"""(compensated, base) pairs: the compensation's effect is measured against its own base."""

CLAIM_TOLERANCE = 0.20
"""The paper says "about" 70 % / 50 %: we accept anything from 20 points below the claim up."""
CLAIM_ALPHA = 0.05
"""Two-sided Welch p-value a pairwise claim needs in every pair; undefined (fewer than 2 seeds,
or an infinite error) fails."""
CLAIM2_MAX_COST_RATIO = 1.25
"""Claim 2 (cost per step about equal): max / min of the four agents' mean ms per step."""
CLAIM3_MIN_STEP_REDUCTION = 0.70 - CLAIM_TOLERANCE
"""Claim 3 (about 70 % fewer steps to equal accuracy), both readings: 1 - comp / base >= 0.5.
3a: steps = mean over seeds of the steps to the accuracy criterion of the actor alone, a run
that never reaches it counted at the budget (a lower bound, so an unreached base only makes
the reduction smaller). 3b (the paper's Fig. 7/9): mean steps per training episode (catch
task) over the episodes that started after every compensated seed's beta fell to
``BETA_FADED``, the same window of env steps for the base."""
CLAIM4_MIN_ERROR_REDUCTION = 0.50 - CLAIM_TOLERANCE
"""Claim 4 (about 50 % lower stable tracking error): 1 - err(comp) / err(base) >= 0.3, err =
mean over seeds of the final helix composite error of the actor alone after the 5 s settle
time, a flight that left the box counted as infinite (it fails the claim for comp, and leaves
Welch's test undefined)."""
CLAIM1_RULE = (
    "for each pair (CDDPG vs DDPG, CQAC vs QAC), on the actor alone: fewer mean steps to the "
    "accuracy criterion (unreached counted at the budget; Welch p < 0.05), at least as many "
    "seeds reaching it, and a smaller across-seed std of the final helix error (needs >= 2 "
    "seeds; infinite if a flight left the box)"
)
"""Claim 1 (compensation improves training efficiency and stability). Stability is the spread
over seeds of where training ends, not the spread of steps-to-criterion: that is censored at the
budget and has no spread when no seed reaches the criterion."""

_P = f"; Welch p < {CLAIM_ALPHA} in both pairs"
_THRESHOLDS = {"1": "both pairs: fewer steps, >= reached, smaller error std" + _P,
               "2": f"max/min <= {CLAIM2_MAX_COST_RATIO}",
               "3a": f"both pairs: reduction of the mean steps to the accuracy criterion >= "
                     f"{CLAIM3_MIN_STEP_REDUCTION:.0%}" + _P,
               "3b": f"both pairs: reduction of the mean steps per episode after the C-Net "
                     f"faded >= {CLAIM3_MIN_STEP_REDUCTION:.0%}" + _P,
               "4": f"both pairs: reduction of the mean final helix composite error >= "
                    f"{CLAIM4_MIN_ERROR_REDUCTION:.0%}" + _P}

CLAIMS = {
    1: "Compensation improves training efficiency and convergence stability.",
    2: "The cost per step is about the same for the four agents.",
    3: "About 70 % fewer training steps to reach the same accuracy.",
    4: "About 50 % lower stable tracking error.",
}
READINGS = {"1": "steps to the accuracy criterion and final-error spread",
            "2": "ms per training step",
            "3a": "steps to the accuracy criterion (periodic evaluations)",
            "3b": "steps per training episode once the C-Net has faded (Fig. 7/9)",
            "4": "final helix composite error"}
"""Each verdict's reading of its claim; claim 3 has two."""


@dataclass(frozen=True)
class ClaimVerdict:
    """One reading of the paper's claim ``claim`` (1-4) checked on one plant."""

    claim: int
    statement: str
    plant: str
    reproduced: bool
    measured: str
    """The numbers the verdict rests on: the actor alone (claim 2: the training cost)."""
    threshold: str
    part: str = ""
    """"a", "b": which reading of a claim with two ("" for one)."""
    reading: str = ""
    hybrid: str = ""
    """The same numbers for the hybrid action A(s) + beta C(s): reported, never judged."""
    significance: str = ""
    """Welch's t-test per pair on the judged numbers ("" for claim 2, not pairwise)."""
    applicable: bool = True
    """False where the reading does not apply to the runs (3b on track episodes)."""

    @property
    def key(self) -> str:
        return f"{self.claim}{self.part}"

    @property
    def verdict(self) -> str:
        if not self.applicable:
            return "not applicable"
        return "reproduced" if self.reproduced else "not reproduced"


Run = dict[str, Any]
"""One seed's numbers: :func:`~uav_track.experiments.tables.run_metrics`, its budget and the
record (for its training episodes)."""


def _per_seed(records: Sequence[RunRecord], plant: str, algo: str) -> list[Run]:
    return [run_metrics(r) | {"budget": r.spec.total_steps, "record": r} for r in records
            if r.ok and r.spec.plant == plant and r.spec.algo == algo]


def _prefix(policy: str) -> str:
    return "actor_" if policy == "actor" else ""


def _final_errors(runs: Sequence[Run], policy: str) -> list[float]:
    # A flight that left the box lost the target: its error counts as infinite.
    p = _prefix(policy)
    return [r[f"{p}helix_err"] if r[f"{p}helix_completed"] and r[f"{p}helix_err"] is not None
            else math.inf for r in runs]


def _spread(values: Sequence[float]) -> float | None:
    if any(math.isinf(v) for v in values):
        return math.inf
    return mean_ci(values).std


def _reached(runs: Sequence[Run], policy: str) -> list[bool]:
    return [r[f"{_prefix(policy)}steps_to_criterion"] is not None for r in runs]


def _censored_steps(runs: Sequence[Run], policy: str) -> list[float]:
    key = f"{_prefix(policy)}steps_to_criterion"
    return [r[key] if r[key] is not None else r["budget"] for r in runs]


def _mean(xs: Sequence[float]) -> float:
    return sum(xs) / len(xs)


def _opt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3g}"


def _welch_text(name: str, w: Welch | None, values: Sequence[Sequence[float]]) -> str:
    if w is not None:
        return f"{name}: {w.format()}"
    why = ("a flight left the box" if any(math.isinf(v) for vs in values for v in vs)
           else "fewer than 2 seeds")
    return f"{name}: undefined ({why})"


def _significant(w: Welch | None) -> bool:
    return w is not None and w.p < CLAIM_ALPHA


@dataclass
class _Side:
    """One policy's numbers of one claim (both pairs): pass/fail, text, Welch per pair."""

    ok: bool = True
    parts: list[str] | None = None
    sig: list[str] | None = None

    def add(self, ok: bool, text: str, sig: str = "") -> None:
        self.ok &= ok
        self.parts = (self.parts or []) + [text]
        self.sig = (self.sig or []) + ([sig] if sig else [])

    def text(self) -> str:
        return "; ".join(self.parts or [])


Judge = Callable[[str, str, str, Mapping[str, list[Run]]], tuple[bool, str, str]]
"""(comp, base, policy, runs) -> (passes, measured text, Welch text) of one pair."""


def _pairwise(key: str, plant: str, runs: Mapping[str, list[Run]], judge: Judge
              ) -> ClaimVerdict:
    sides = {}
    for policy in ("actor", "hybrid"):
        side = _Side()
        for comp, base in PAIRS:
            side.add(*judge(comp, base, policy, runs))
        sides[policy] = side
    actor, hybrid = sides["actor"], sides["hybrid"]
    claim = int(key[0])
    return ClaimVerdict(claim, CLAIMS[claim], plant, actor.ok, actor.text(), _THRESHOLDS[key],
                        key[1:], READINGS[key], hybrid.text(), "; ".join(actor.sig or []))


def _judge1(comp: str, base: str, policy: str, runs: Mapping[str, list[Run]]
            ) -> tuple[bool, str, str]:
    sc, sb = _censored_steps(runs[comp], policy), _censored_steps(runs[base], policy)
    rc, rb = _mean(_reached(runs[comp], policy)), _mean(_reached(runs[base], policy))
    ec = _spread(_final_errors(runs[comp], policy))
    eb = _spread(_final_errors(runs[base], policy))
    w = welch_test(sc, sb)
    stable = ec is not None and eb is not None and ec < eb
    ok = _mean(sc) < _mean(sb) and rc >= rb and stable and _significant(w)
    note = " (neither reached the criterion within the budget)" if rc == rb == 0 else ""
    name = f"{comp.upper()} vs {base.upper()}"
    return ok, (f"{name}: steps {_mean(sc):.0f} vs {_mean(sb):.0f}, reached {rc:.0%} vs "
                f"{rb:.0%}, error std {_opt(ec)} vs {_opt(eb)} m{note}"), \
        _welch_text(name, w, (sc, sb))


def _reduction(name: str, vc: Sequence[float], vb: Sequence[float], min_red: float, unit: str,
               fmt: str, note: str) -> tuple[bool, str, str]:
    mc, mb = _mean(vc), _mean(vb)
    red = 1 - mc / mb if mb > 0 else math.nan  # inf/inf: nan, fails
    w = welch_test(vc, vb)
    ok = math.isfinite(red) and red >= min_red and _significant(w)
    return ok, (f"{name}: {fmt.format(mc)} vs {fmt.format(mb)} {unit}, reduction "
                f"{red:.0%}{note}"), _welch_text(name, w, (vc, vb))


def _judge3a(comp: str, base: str, policy: str, runs: Mapping[str, list[Run]]
             ) -> tuple[bool, str, str]:
    note = ""
    if not any(_reached(runs[comp], policy)):
        note = f" ({comp.upper()} never reached the criterion)"
    elif not all(_reached(runs[base], policy)):
        note = f" (lower bound: {base.upper()} unreached seeds at the budget)"
    return _reduction(f"{comp.upper()} vs {base.upper()}", _censored_steps(runs[comp], policy),
                      _censored_steps(runs[base], policy), CLAIM3_MIN_STEP_REDUCTION, "steps",
                      "{:.0f}", note)


def _episode_mean(run: Run, start_step: float) -> float | None:
    """Mean steps per finished training episode among those that started at >= start_step."""
    train = run["record"].train
    bins = () if train is None else train.episode_bins
    if len(bins) != EPISODE_BINS:  # a record of an earlier version
        return None
    first = math.ceil(start_step * EPISODE_BINS / run["budget"] - 1e-9)
    n = sum(b[0] for b in bins[first:])
    return sum(b[1] for b in bins[first:]) / n if n else None


def _judge3b(comp: str, base: str, policy: str, runs: Mapping[str, list[Run]]
             ) -> tuple[bool, str, str]:
    name = f"{comp.upper()} vs {base.upper()}"
    start, window = 0.0, " over all episodes (C-Net included)"
    if policy == "actor":  # only the episodes after the tutor faded are the actor's
        faded = [r["record"].train.faded_step if r["record"].train else None for r in runs[comp]]
        if any(f is None for f in faded):
            return False, (f"{name}: not measured ({comp.upper()}'s beta stayed above "
                           f"{BETA_FADED} within the budget, or no beta was recorded)"), ""
        start = max(faded)
        window = f" over the episodes from step {start:.0f} (beta <= {BETA_FADED})"
    vc = [_episode_mean(r, start) for r in runs[comp]]
    vb = [_episode_mean(r, start) for r in runs[base]]
    if any(v is None for v in vc + vb):
        return False, f"{name}: not measured (a seed has no finished episode recorded{window})", ""
    return _reduction(name, vc, vb, CLAIM3_MIN_STEP_REDUCTION, "steps/episode", "{:.0f}",
                      window)


def _judge4(comp: str, base: str, policy: str, runs: Mapping[str, list[Run]]
            ) -> tuple[bool, str, str]:
    vc, vb = _final_errors(runs[comp], policy), _final_errors(runs[base], policy)
    note = " (inf: a flight left the box)" if math.isinf(_mean(vc) + _mean(vb)) else ""
    return _reduction(f"{comp.upper()} vs {base.upper()}", vc, vb, CLAIM4_MIN_ERROR_REDUCTION,
                      "m", "{:.3g}", note)


def _claim2(plant: str, runs: Mapping[str, list[Run]]) -> ClaimVerdict:
    v = dict(claim=2, statement=CLAIMS[2], plant=plant, threshold=_THRESHOLDS["2"],
             reading=READINGS["2"], hybrid="(training cost: one number per run)")
    cost = {a: mean_ci(r["ms_per_step"] for r in runs[a]).mean for a in ALGORITHMS}
    untimed = [a.upper() for a, c in cost.items() if c is None]
    if untimed:  # a budget shorter than one training episode: nothing to time
        return ClaimVerdict(reproduced=False, measured="not measured: no training episode of "
                            f"{', '.join(untimed)} finished within the budget", **v)
    ratio = max(cost.values()) / min(cost.values())
    return ClaimVerdict(reproduced=ratio <= CLAIM2_MAX_COST_RATIO,
                        measured=", ".join(f"{a.upper()} {c:.3f}" for a, c in cost.items())
                        + f" ms/step; max/min = {ratio:.2f}", **v)


def _task(runs: Mapping[str, list[Run]]) -> str:
    """The training task of the runs; a record without its config: the paper preset's catch."""
    tasks = set()
    for r in (r for rs in runs.values() for r in rs):
        rec = r["record"]
        cfg = (rec.config or {}).get("env", {})
        tasks.add(cfg.get("task", "catch" if rec.spec.preset == "paper" else "track"))
    return tasks.pop() if len(tasks) == 1 else "mixed"


def _plant_verdicts(plant: str, runs: Mapping[str, list[Run]]) -> list[ClaimVerdict]:
    out = [_pairwise("1", plant, runs, _judge1), _claim2(plant, runs),
           _pairwise("3a", plant, runs, _judge3a), _pairwise("4", plant, runs, _judge4)]
    task = _task(runs)
    if task == "catch":
        out.append(_pairwise("3b", plant, runs, _judge3b))
    else:  # a track episode lasts its time limit unless the UAV leaves the box
        out.append(ClaimVerdict(3, CLAIMS[3], plant, False, f"{task} episodes: their length "
                                "does not measure learning speed", _THRESHOLDS["3b"], "b",
                                READINGS["3b"], applicable=False))
    unmeasured = sorted({r["record"].name for rs in runs.values() for r in rs
                         if not r["actor_measured"]})
    if unmeasured:  # never let the hybrid stand in for the actor
        miss = (f"actor alone not measured (records of an earlier version: "
                f"{', '.join(unmeasured)}; rerun them)")
        out = [v if v.claim == 2 else ClaimVerdict(
            v.claim, v.statement, v.plant, False, miss, v.threshold, v.part, v.reading,
            v.hybrid, "", v.applicable) for v in out]
    return out


def check_claims(records: Sequence[RunRecord | Mapping[str, Any]]) -> list[ClaimVerdict]:
    """Each reading of the four claims per plant, with the thresholds of this module."""
    records = as_records(records)
    out = []
    for plant in [p for p in PLANTS if any(r.spec.plant == p for r in records)]:
        runs = {a: _per_seed(records, plant, a) for a in ALGORITHMS}
        missing = [a for a in ALGORITHMS if not runs[a]]
        if missing:
            miss = f"no finished runs of {', '.join(a.upper() for a in missing)}"
            out += [ClaimVerdict(int(k[0]), CLAIMS[int(k[0])], plant, False, miss, t, k[1:],
                                 READINGS[k]) for k, t in _THRESHOLDS.items()]
            continue
        out += _plant_verdicts(plant, runs)
    return sorted(out, key=lambda v: (v.claim, v.part, PLANTS.index(v.plant)))


def format_verdicts(verdicts: Sequence[ClaimVerdict]) -> str:
    lines = []
    for v in verdicts:
        line = f"claim {v.key} ({v.plant}): {v.verdict.upper()}: {v.reading}: "
        line += f"{ACTOR_LABEL}: {v.measured}" if v.claim != 2 else v.measured
        if v.significance:
            line += f"; Welch: {v.significance}"
        if v.hybrid and v.claim != 2:
            line += f" | {HYBRID_LABEL} (not judged): {v.hybrid}"
        lines.append(line + f" [threshold: {v.threshold}]")
    return "\n".join(lines)
