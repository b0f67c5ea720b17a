"""The claims and tables judge the learned policy (the actor alone), show the hybrid beside it,
and check each pairwise claim with Welch's t-test (implemented without scipy)."""

from __future__ import annotations

import csv
import math

import pytest

from uav_track.experiments import records as rec_mod
from uav_track.experiments import stats
from uav_track.experiments.claims import check_claims, format_verdicts
from uav_track.experiments.records import RunRecord, training_summary
from uav_track.experiments.tables import (
    cross_plant_markdown,
    results_markdown,
    summarize,
    summary_text,
    write_results_csv,
)

PLANT = "point_mass"
BUDGET = 1000
COMP = ("cqac", "cddpg")


def record(algo, seed, *, steps, err, actor_steps="same", actor_err="same", ms=1.0,
           bins=(), faded=0.0, task=None, budget=BUDGET):
    """A result.json of this version. ``actor_*`` default to the hybrid's numbers; for QAC and
    DDPG the actor is the agent, so they are always the hybrid's."""
    comp = algo in COMP
    if actor_steps == "same" or not comp:
        actor_steps = steps
    if actor_err == "same" or not comp:
        actor_err = err

    def flights(e):
        return {PLANT: {"helix": {"pos_err_mean": e, "completed": True}}}

    out = {"status": "ok",
           "spec": {"algo": algo, "plant": PLANT, "seed": seed, "total_steps": budget,
                    "overrides": [], "run_dir": f"/x/{algo}/{seed}", "preset": "paper",
                    "eval_every": 50, "cross_plants": []},
           "train": {"steps_to_criterion": steps, "actor_steps_to_criterion": actor_steps,
                     "actor_measured": True, "ms_per_step": ms,
                     "faded_step": faded if comp else 0.0,
                     "episode_bins": [list(b) for b in bins]},
           "eval": flights(err)}
    if comp:
        out["eval_actor"] = flights(actor_err)
    if task is not None:
        out["config"] = {"env": {"task": task}}
    return out


def grid(comp_hybrid_steps, comp_actor_steps, comp_hybrid_err, comp_actor_err, n=5, **kw):
    """n seeds of the four agents: the bases never reach the criterion and end at 0.5 m."""
    recs = []
    for s in range(n):
        for base in ("qac", "ddpg"):
            recs.append(record(base, s, steps=None, err=0.50 + 0.01 * s))
        for comp in COMP:
            recs.append(record(comp, s, steps=comp_hybrid_steps(s), err=comp_hybrid_err(s),
                               actor_steps=comp_actor_steps(s), actor_err=comp_actor_err(s),
                               **kw))
    return recs


def verdicts(recs):
    return {v.key: v for v in check_claims(recs)}


# ---------------------------------------------------------------------------- acceptance
def test_only_the_hybrid_reaching_the_criterion_is_not_reproduced():
    # The hybrid (mostly the C-Net's PD tutor) reaches 0.3 m within 200-240 steps and ends at
    # ~0.05 m; the actor alone never reaches the criterion and ends at 0.45 m.
    recs = grid(lambda s: 200 + 10 * s, lambda s: None, lambda s: 0.05 + 0.001 * s,
                lambda s: 0.45 + 0.002 * s)
    v = verdicts(recs)
    for key in ("1", "3a", "4"):
        assert v[key].verdict == "not reproduced", (key, v[key])
    assert "CDDPG never reached the criterion" in v["3a"].measured
    assert "1000 vs 1000 steps" in v["3a"].measured  # the actor: censored at the budget
    # The hybrid's numbers are shown beside, and would have passed: 78 % fewer steps.
    assert "220 vs 1000 steps, reduction 78%" in v["3a"].hybrid
    text = format_verdicts(v.values())
    assert "actor alone: CDDPG vs DDPG: 1000 vs 1000 steps" in text
    assert "hybrid A + βC (not judged): CDDPG vs DDPG: 220 vs 1000" in text


def test_the_same_numbers_on_the_actor_are_reproduced():
    # The control of the test above: the check can pass, so its "not reproduced" is the actor's.
    recs = grid(lambda s: 200 + 10 * s, lambda s: 200 + 10 * s, lambda s: 0.05 + 0.001 * s,
                lambda s: 0.05 + 0.001 * s)
    v = verdicts(recs)
    assert v["1"].reproduced and v["3a"].reproduced and v["4"].reproduced
    assert "p = " in v["3a"].significance and "CQAC vs QAC" in v["3a"].significance


def test_records_without_actor_numbers_never_let_the_hybrid_stand_in():
    recs = grid(lambda s: 200 + 10 * s, lambda s: 200 + 10 * s, lambda s: 0.05,
                lambda s: 0.05 + 0.001 * s)
    for r in recs:  # a compensated record of the version before the actor-alone numbers
        if r["spec"]["algo"] in COMP:
            del r["eval_actor"]
            for k in ("actor_steps_to_criterion", "actor_measured", "faded_step",
                      "episode_bins"):
                del r["train"][k]
    loaded = RunRecord.from_json(recs[2])
    assert not loaded.actor_measured and loaded.train.episode_bins == ()
    v = verdicts(recs)
    for key in ("1", "3a", "3b", "4"):
        assert not v[key].reproduced and "actor alone not measured" in v[key].measured
    md = results_markdown(summarize(recs))
    assert "not measured (record predates actor-alone evaluation)" in md


def test_the_steps_per_episode_reading_counts_only_episodes_after_the_cnet_faded():
    # 20 bins of 50 steps: (episodes, steps) by start step. CDDPG/CQAC's episodes are short
    # while beta is high (the tutor catches the target) and as long as the base's after it
    # faded at step 500 (bin 10); the bases' episodes are 200 steps throughout.
    comp_bins = [(5, 100.0)] * 10 + [(1, 200.0 + 0)] * 10
    recs = []
    for s in range(4):
        base_bins = [(1, 200.0 + s)] * 20
        recs += [record(b, s, steps=None, err=0.5, bins=base_bins) for b in ("qac", "ddpg")]
        bins = [(n, st + s) for n, st in comp_bins]
        recs += [record(c, s, steps=None, err=0.5, bins=bins, faded=480.0) for c in COMP]
    v = verdicts(recs)["3b"]
    assert v.applicable and not v.reproduced
    assert "over the episodes from step 480" in v.measured
    assert "reduction 0%" in v.measured  # 201.5 vs 201.5 steps per episode
    assert "reduction" in v.hybrid and "over all episodes" in v.hybrid
    # Over every episode (the tutor's too) the compensated agents look 75 % shorter.
    assert "50 vs 202 steps/episode, reduction 75%" in v.hybrid
    # A C-Net that never faded: nothing of the learned policy alone to measure.
    for r in recs:
        if r["spec"]["algo"] in COMP:
            r["train"]["faded_step"] = None
    v = verdicts(recs)["3b"]
    assert not v.reproduced and "beta stayed above 0.05" in v.measured
    # Track episodes last their time limit: the reading does not apply.
    for r in recs:
        r["config"] = {"env": {"task": "track"}}
    v = verdicts(recs)["3b"]
    assert v.verdict == "not applicable"


def test_a_difference_welch_finds_insignificant_is_not_reproduced():
    # Claim 4: mean 0.15 vs 0.283 m is a 47 % reduction (>= 30 %), but over 3 seeds of this
    # spread Welch's p is ~0.3.
    errs = {"comp": [0.05, 0.30, 0.10], "base": [0.40, 0.10, 0.35]}
    recs = []
    for s in range(3):
        recs += [record(b, s, steps=None, err=errs["base"][s]) for b in ("qac", "ddpg")]
        recs += [record(c, s, steps=None, err=errs["comp"][s]) for c in COMP]
    v = verdicts(recs)["4"]
    assert "reduction 47%" in v.measured and not v.reproduced
    p = stats.welch_test(errs["comp"], errs["base"]).p
    assert 0.2 < p < 0.4 and f"p = {p:.2g}" in v.significance


# ---------------------------------------------------------------------------- tables
def test_tables_label_the_actor_alone_and_the_hybrid(tmp_path):
    recs = grid(lambda s: 200, lambda s: None, lambda s: 0.05, lambda s: 0.45, n=2)
    rows = summarize(recs)
    md = results_markdown(rows)
    section = md.split("### Helix composite position error (m)")[1].split("###")[0]
    header, _, *body = section.strip().splitlines()
    assert header == ("| agent | point mass: actor alone | point mass: hybrid A + βC |")
    by_agent = {line.split(" | ")[0].strip("| "): line for line in body}
    assert by_agent["CDDPG"].startswith("| CDDPG | 0.45 ± 0 | 0.05 ± 0 |")
    assert "| = actor (no C-Net) |" in by_agent["DDPG"]  # no C-Net: one flight
    crit = md.split("### Steps to the accuracy criterion (steps)")[1].split("###")[0]
    assert "| CDDPG | not reached (0/2) | 200 ± 0 (2/2 reached) |" in crit
    assert "actor alone**: the learned policy without the C-Net" in md
    with open(write_results_csv(rows, tmp_path / "r.csv"), newline="") as f:
        table = {r["algo"]: r for r in csv.DictReader(f)}
    assert float(table["cddpg"]["actor_helix_err_mean"]) == pytest.approx(0.45)
    assert float(table["cddpg"]["helix_err_mean"]) == pytest.approx(0.05)
    assert table["cddpg"]["actor_steps_to_criterion_n"] == "0"
    assert table["ddpg"]["actor_helix_err_mean"] == table["ddpg"]["helix_err_mean"]
    text = summary_text(rows)
    assert "steps to criterion, actor alone" in text and "helix error (m), hybrid A + βC" in text


def test_cross_plant_table_has_an_actor_and_a_hybrid_table_for_compensated_agents():
    recs = []
    for algo, err in (("ddpg", 0.3), ("cddpg", 0.2)):
        r = record(algo, 0, steps=None, err=err, actor_err=0.4)
        r["spec"]["cross_plants"] = ["quadrotor"]
        for key in ("eval", "eval_actor"):
            if key in r:
                r[key]["quadrotor"] = {"helix": {"pos_err_mean": 2 * r[key][PLANT]["helix"][
                    "pos_err_mean"], "completed": True}}
        recs.append(r)
    md = cross_plant_markdown(recs)
    assert "**DDPG** (actor = agent, no C-Net; helix composite error, m)" in md
    actor = md.split("**CDDPG** (actor alone, ")[1].split("**")[0]
    hybrid = md.split("**CDDPG** (hybrid A + βC, ")[1]
    assert "| 0.4 (n=1) | 0.8 (n=1) |" in actor and "| 0.2 (n=1) | 0.4 (n=1) |" in hybrid


# ---------------------------------------------------------------------------- records
def test_training_summary_reads_the_actor_columns_beta_and_episodes():
    episodes = [{"steps": 100, "ms_per_step": 1.0, "total_steps": 100, "success": 0,
                 "beta": 0.9},
                {"steps": 300, "ms_per_step": 1.0, "total_steps": 400, "success": 1,
                 "beta": 0.04},
                {"steps": 200, "ms_per_step": 1.0, "total_steps": 600, "success": 1,
                 "beta": 0.0}]
    evals = [{"step": 200, "completed": 1, "pos_err_mean": 0.1, "actor_completed": 1,
              "actor_pos_err_mean": 0.9},
             {"step": 500, "completed": 1, "pos_err_mean": 0.1, "actor_completed": 1,
              "actor_pos_err_mean": 0.2}]
    s = training_summary(episodes, evals, budget=1000)
    assert (s.steps_to_criterion, s.actor_steps_to_criterion) == (200, 500)
    assert s.actor_measured and s.actor_wall_to_criterion_s == pytest.approx(0.5)
    assert s.faded_step == 100  # the last episode with beta > 0.05 ended there
    assert s.longest_episode == 300
    assert training_summary([], evals).longest_episode is None
    assert len(s.episode_bins) == rec_mod.EPISODE_BINS
    # Started at 0, 100 and 400 of 1000: bins 0, 2 and 8 of 50 steps each.
    assert {k: b for k, b in enumerate(s.episode_bins) if b[0]} == {
        0: (1, 100.0), 2: (1, 300.0), 8: (1, 200.0)}
    assert rec_mod.TrainSummary.from_json(s.to_json()) == s
    # Without the actor columns (an older run): not measured, never the hybrid's numbers.
    old = training_summary(episodes, [{k: v for k, v in ev.items() if "actor" not in k}
                                      for ev in evals])
    assert not old.actor_measured and old.actor_steps_to_criterion is None
    assert old.episode_bins == ()
    never = training_summary(episodes[:1], [], budget=1000)
    assert never.faded_step is None  # beta still 0.9 at the end
    # Two envs: an episode of k steps spans 2k of the global step count.
    two = training_summary(episodes[1:2], [], budget=1000, num_envs=2)
    assert two.episode_bins[0] == (1, 300.0)  # 400 - 2 * 300 < 0: started at step 0


def test_new_records_round_trip_and_hybrid_is_the_default_flight():
    r = RunRecord.from_json(record("cddpg", 0, steps=None, err=0.2, actor_err=0.4))
    assert r.to_json()["eval_actor"][PLANT]["helix"]["pos_err_mean"] == 0.4
    assert RunRecord.from_json(r.to_json()).to_json() == r.to_json()
    assert r.flight(PLANT, "helix").get("pos_err_mean") == 0.2
    assert r.flight(PLANT, "helix", "actor").get("pos_err_mean") == 0.4
    d = RunRecord.from_json(record("ddpg", 0, steps=None, err=0.3))
    assert "eval_actor" not in d.to_json() and d.actor_measured
    assert d.flight(PLANT, "helix", "actor") is d.flight(PLANT, "helix")
    with pytest.raises(ValueError, match="policy"):
        r.flight(PLANT, "helix", "tutor")


# ---------------------------------------------------------------------------- Welch's test
def test_t_distribution_against_closed_forms_and_the_quantile_table():
    for t in (0.0, 0.3, 1.0, 2.5, 12.7, 150.0):
        # df = 1 is the Cauchy distribution, df = 2 has a closed form too.
        assert stats.t_two_sided_p(t, 1) == pytest.approx(1 - 2 / math.pi * math.atan(t),
                                                          abs=1e-13)
        assert stats.t_two_sided_p(-t, 2) == pytest.approx(1 - t / math.sqrt(2 + t * t),
                                                           abs=1e-13)
    for df in range(1, 31):  # the 3-decimal table of 95 % quantiles: p = 0.05 at each
        assert stats.t_two_sided_p(stats.t_quantile_975(df), df) == pytest.approx(0.05,
                                                                                 abs=2e-4)
    assert stats.t_two_sided_p(math.inf, 3) == 0.0
    # I_x(1, b) = 1 - (1 - x)^b, I_x(a, 1) = x^a, I_1/2(a, a) = 1/2; scipy: I_0.99(0.5, 7).
    for (a, b, x), want in (((1.0, 3.5, 0.3), 1 - 0.7**3.5), ((2.5, 1.0, 0.7), 0.7**2.5),
                            ((4.0, 4.0, 0.5), 0.5), ((0.5, 7.0, 0.99), 0.9999999999999979)):
        assert stats.betainc(a, b, x) == pytest.approx(want, abs=1e-14)
    assert stats.betainc(0.5, 7.0, 0.0) == 0.0 and stats.betainc(0.5, 7.0, 1.0) == 1.0
    with pytest.raises(ValueError):
        stats.betainc(1.0, 1.0, 1.5)


# Reference numbers: scipy.stats.ttest_ind(a, b, equal_var=False) (scipy 1.17), computed once;
# the tests do not need scipy.
A1 = [27.5, 21.0, 19.0, 23.6, 17.0, 17.9, 16.9, 20.1, 21.9, 22.6, 23.1, 19.6, 19.0, 21.7, 21.4]
A2 = [27.1, 22.0, 20.8, 23.4, 23.4, 23.5, 25.8, 22.0, 24.8, 20.2, 21.9, 22.1, 22.9, 20.5, 24.4]
B1 = [19.8, 20.4, 19.6, 17.8, 18.5, 18.9, 18.3, 18.9, 19.5, 22.0]
B2 = [28.2, 26.6, 20.1, 23.3, 25.2, 22.1, 17.7, 27.6, 20.6, 13.7, 23.2, 17.5, 20.6, 18.0,
      23.9, 21.6, 24.3, 20.4, 23.9, 13.3]


@pytest.mark.parametrize("a, b, t, df, p", [
    (A1, A2, -2.455356398286006, 24.988529290231416, 0.021378001462866992),
    (B1, B2, -2.225512039969852, 24.524634944257343, 0.035484530830010394),
    ([200, 210, 220], [1000, 1001, 999], -136.15294254027796, 2.0399960003999604,
     4.5500686853551724e-05),
])
def test_welch_against_reference_values(a, b, t, df, p):
    w = stats.welch_test(a, b)
    assert w.t == pytest.approx(t, rel=1e-9) and w.df == pytest.approx(df, rel=1e-7)
    assert w.p == pytest.approx(p, rel=1e-9)
    assert stats.welch_test(b, a).p == pytest.approx(w.p, rel=1e-12)  # two-sided: symmetric
    assert stats.t_two_sided_p(2.0, 10) == pytest.approx(0.07338803477074037, rel=1e-12)


def test_welch_edge_cases():
    assert stats.welch_test([1.0], [2.0, 3.0]) is None  # fewer than 2 seeds
    assert stats.welch_test([1.0, math.inf], [2.0, 3.0]) is None  # a flight left the box
    same = stats.welch_test([5.0, 5.0], [5.0, 5.0, 5.0])
    assert same.p == 1.0  # no spread, no difference
    differ = stats.welch_test([1000.0, 1000.0], [400.0, 400.0])
    assert differ.p == 0.0 and differ.t == math.inf
