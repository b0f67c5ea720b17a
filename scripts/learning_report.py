"""What the agents learn, judged on the learned policy: docs/learning.md and its figures.

For each recipe x plant x agent x seed, train from scratch (the library's own loop over a
vector env), fly the actor alone (no C-Net) on the paper helix every ``--eval-every`` env steps
(the learning curve, against env steps and training wall time), and at the end fly the actor
alone and the agent's hybrid action on every evaluation target:

- ``helix``: the paper's 60 s helix; ``accelerating_helix``: Fig. 16's;
- ``training``: draws of the training family (``train_family``) at seeds no run trains on;
- ``heldout``: the three shapes of :func:`uav_track.targets.heldout.heldout_family` that training
  never samples (figure-eight, racetrack, conical spiral);
- ``steps``: hover with step changes of the target.

The classical references (PD + feed-forward, PID + feed-forward) and Stable-Baselines3 TD3
and SAC with their library defaults (same env, same env-step budget) fly the same targets.
Each run is cached as JSON under ``--out``; a rerun only trains what is missing.
Seeds: recipes are tuned on TUNE_SEEDS; the report uses REPORT_SEEDS only.

    python scripts/learning_report.py --plants point_mass --agents cddpg ddpg --sb3 td3 sac
    python scripts/learning_report.py --report-only --doc docs/learning.md
"""

from __future__ import annotations

import argparse
import copy
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from uav_track.control import make_reference
from uav_track.evaluation import evaluate
from uav_track.experiments.stats import mean_ci
from uav_track.targets.heldout import heldout_family
from uav_track.targets.trajectories import make_trajectory
from uav_track.training import default_config, make_env, make_training_agent, train_and_reset

TUNE_SEEDS = (0, 1, 2)
REPORT_SEEDS = (3, 4, 5, 6, 7)  # fixed before any tuning; never tuned on
SETTLE = 5.0  # s excluded from every error statistic
HEADLINE = "log_reward"  # the recipe the goals are judged on
# Recipes judged against the goals too, each with how it was chosen (on tuning seeds only).
GOAL_RECIPES = {
    HEADLINE: "chosen on the tuning seeds over the recipes of the ablation below",
    "log_smooth1": ("`log_reward` with action_smoothness 1.0, chosen on quadrotor_mismatch "
                    "tuning seed 0 over 0.3 (log_reward) and 3.0 after log_reward's "
                    "report-seed chatter on that plant was seen; for DDPG on the point mass, "
                    "on tuning seed 0, after the same for DDPG"),
}
VALIDATION_SEED = 300_000  # training-family draws for snapshot selection, never reported

def _family(env: dict[str, Any] | None = None, select: bool = False,
            **agent: Any) -> dict[str, Any]:
    """A recipe on training targets that cover the task: 16 envs, one update per 4 env steps
    (``agent`` may override it), plus ``env`` and ``agent`` fields."""
    recipe = {"num_envs": 16, "env": {"trajectory": "train_family", **(env or {})},
              "agent": {"train_freq": 4, **agent}}
    if select:
        recipe["select"] = True
    return recipe


LOG, INTEGRAL = {"reward": "log"}, {"obs_mode": "error_integral"}
RECIPES: dict[str, dict[str, Any]] = {
    # The 0.2 defaults: paper-rate random helices, one env, one update per env step.
    "baseline": {},
    # Training targets that cover the task, 16 envs, one update per 4 env steps.
    "family": _family(),
    # ... with twice the updates per env step.
    "family_tf2": _family(train_freq=2),
    # ... with a longer horizon (gamma 0.98: 1 s -> 2.5 s at dt 0.05 s).
    "family_g98": _family(gamma=0.98),
    # ... with every learning rate decaying linearly to a tenth over 200k env steps.
    "family_lr": _family(lr_decay_steps=200_000, lr_end_factor=0.1),
    # ... with TD3's three devices (twin critics, target smoothing, delayed actor).
    "td3": _family(twin_critics=True, target_noise=0.2, policy_delay=2),
    # ... and slower learning rates.
    "td3_slow": _family(twin_critics=True, target_noise=0.2, policy_delay=2, actor_lr=1e-4,
                        critic_lr=5e-4),
    # ... with the precision reward and a lower final exploration noise.
    "precise": _family({"reward": "precise"}, noise_sigma_end=0.05),
    # ... with the position and velocity errors fed log-magnified (obs_norm "error_log").
    "family_log": _family(obs_norm="error_log"),
    # ... and the precision reward.
    "precise_log": _family({"reward": "precise"}, obs_norm="error_log"),
    # family_log with CAPS' temporal smoothness term on the actor, against chatter.
    "smooth": _family(obs_norm="error_log", action_smoothness=1.0),
    # ... observing the integral of the position error too (obs_mode "error_integral").
    "smooth_int": _family(INTEGRAL, obs_norm="error_log", action_smoothness=1.0),
    # The package's presets of that name (uav_track.training.presets): family_log with the
    # "log" reward (-log(1 + d / 0.05 m) for -d) and smoothness 0.3, and with 1.0.
    "log_reward": {"preset": "log_reward"},
    "log_smooth1": {"preset": "log_smooth1"},
    # log_reward with three times log_smooth1's smoothness.
    "log_smooth3": _family(LOG, obs_norm="error_log", action_smoothness=3.0),
    # log_smooth1 observing the integral of the position error (obs_mode "error_integral"):
    # a smooth, low-gain policy that can still cancel a steady bias.
    "log_int_smooth1": _family({**LOG, **INTEGRAL}, obs_norm="error_log",
                               action_smoothness=1.0),
    # smooth (and smooth_int), flying the snapshot (one per --eval-every) that does best on
    # three validation draws of the training family: early stopping, never on a reported
    # target.
    "smooth_sel": _family(select=True, obs_norm="error_log", action_smoothness=1.0),
    "smooth_int_sel": _family(INTEGRAL, select=True, obs_norm="error_log",
                              action_smoothness=1.0),
}


def eval_targets() -> list[tuple[str, str, Any]]:
    """(family, label, trajectory) of every final evaluation flight, fixed in code."""
    out: list[tuple[str, str, Any]] = [("helix", "helix", "helix"),
                                       ("accelerating_helix", "accelerating_helix",
                                        "accelerating_helix")]
    for k in range(4):
        seed = 100_000 + k  # training draws use the run's own env seeds (< 100 per env)
        out.append(("training", f"train_family#{seed}",
                    make_trajectory("train_family", np.random.default_rng(seed))))
    out += [("heldout", name, traj) for name, traj in heldout_family()]
    for k in range(2):
        seed = 200_000 + k
        out.append(("steps", f"steps#{seed}", make_trajectory("steps",
                                                              np.random.default_rng(seed))))
    return out


def fly(policy, trajectory, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    res = evaluate(policy, trajectory=trajectory, seed=0, settle_time=SETTLE, **env_kwargs)
    a = res.log["action"][:-1]
    chatter = float(np.abs(np.diff(a, axis=0)).mean()) if len(a) > 1 else 0.0
    return {"mean": res.metrics["pos_err_mean"], "max": res.metrics["pos_err_max"],
            "failure": res.metrics["failure"], "chatter": chatter}


def validation_targets() -> list[Any]:
    """Training-family draws at seeds neither training nor the report uses: the only
    flights a recipe with ``select`` may choose its snapshot on."""
    return [make_trajectory("train_family", np.random.default_rng(VALIDATION_SEED + k))
            for k in range(3)]


def validate(policy, env_kwargs: dict[str, Any]) -> float:
    return float(np.mean([fly(policy, t, env_kwargs)["mean"] for t in validation_targets()]))


def fly_all(policy, env_kwargs: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {label: {"family": fam, **fly(policy, traj, env_kwargs)}
            for fam, label, traj in eval_targets()}


def config_for(recipe: str, plant: str, algo: str, seed: int, steps: int):
    """The recipe's run config. QAC and CQAC learn online from one stream (no replay): they
    get one env and update every step, and the recipe's other agent fields."""
    r = RECIPES[recipe]
    if "preset" in r:
        return default_config(algo, r["preset"], seed=seed, total_steps=steps, progress=False,
                              env={"plant": plant})
    agent = dict(r.get("agent", {}))
    replay = algo in ("ddpg", "cddpg")
    if not replay:
        agent.pop("train_freq", None)
    return default_config(algo, seed=seed, total_steps=steps, progress=False,
                          num_envs=r.get("num_envs", 1) if replay else 1,
                          env={"plant": plant, **r.get("env", {})}, agent=agent)


def train_run(recipe: str, plant: str, algo: str, seed: int, steps: int,
              eval_every: int) -> dict[str, Any]:
    torch.manual_seed(seed)
    cfg = config_for(recipe, plant, algo, seed, steps)
    env_kwargs = cfg.env.env_kwargs()
    env = make_env(cfg)
    agent = make_training_agent(cfg, env)
    obs, _ = env.reset(seed=cfg.seed)
    curve, wall, done = [], 0.0, 0
    select, best, val_wall = RECIPES[recipe].get("select", False), None, 0.0
    while done < steps:
        chunk = min(eval_every, steps - done)
        t0 = time.perf_counter()
        for _ in range(-(-chunk // cfg.num_envs)):
            obs = train_and_reset(agent, env, obs)
        wall += time.perf_counter() - t0
        done = agent.steps
        helix = fly(lambda o: agent.act(o, compensate=False), "helix", env_kwargs)
        point = {"steps": done, "wall_s": wall, "actor_helix": helix["mean"],
                 "actor_helix_failure": helix["failure"]}
        if select:
            t1 = time.perf_counter()
            point["validation"] = validate(lambda o: agent.act(o, compensate=False),
                                           env_kwargs)
            val_wall += time.perf_counter() - t1
            if best is None or point["validation"] < best[0]:
                best = (point["validation"], done, copy.deepcopy(agent.actor.state_dict()))
        curve.append(point)
        print(f"  {recipe}/{plant}/{algo} seed {seed}: {done} steps, {wall:.0f} s, actor "
              f"helix {helix['mean']:.4f} m" + (f", validation {point['validation']:.4f} m"
                                      if select else ""), flush=True)
    flights = {}
    if select:
        # The last policy, then the snapshot the validation targets chose, flown as "actor".
        flights["actor_last"] = fly_all(lambda o: agent.act(o, compensate=False), env_kwargs)
        agent.actor.load_state_dict(best[2])
    flights["actor"] = fly_all(lambda o: agent.act(o, compensate=False), env_kwargs)
    if agent.comp is not None:
        flights["hybrid"] = fly_all(lambda o: agent.act(o), env_kwargs)
    out = {"recipe": recipe, "plant": plant, "agent": algo, "seed": seed, "steps": done,
           "train_wall_s": wall, "num_envs": cfg.num_envs, "curve": curve, "flights": flights,
           "config": cfg.to_dict()}
    if select:
        out["selected_steps"], out["validation_wall_s"] = best[1], val_wall
    return out


def sb3_run(recipe: str, plant: str, algo: str, seed: int, steps: int,
            eval_every: int) -> dict[str, Any]:
    """SB3's TD3 or SAC, every hyperparameter its library default, on the env the recipe's
    DDPG trains on (same vector env, failure term and env-step budget), through SB3VecEnv;
    ``algo`` "td3_g99" or "sac_g99": with the failure term at SB3's own discount (0.99)
    instead of DDPG's, so that leaving never pays SB3's agents either."""
    from uav_track.sb3 import SB3VecEnv

    cfg = config_for(recipe, plant, "ddpg", seed, steps)
    gamma = sb3_failure_gamma(recipe, plant, f"sb3_{algo}")
    venv = SB3VecEnv(cfg.env.make(cfg.num_envs, failure_penalty_gamma=gamma))
    model = sb3_class(f"sb3_{algo}")("MlpPolicy", venv, seed=seed, device="cpu", verbose=0)
    policy = lambda o: model.predict(o, deterministic=True)[0]  # noqa: E731
    env_kwargs = cfg.env.env_kwargs()
    curve, wall = [], 0.0
    while model.num_timesteps < steps:
        t0 = time.perf_counter()
        model.learn(min(eval_every, steps - model.num_timesteps), reset_num_timesteps=False)
        wall += time.perf_counter() - t0
        helix = fly(policy, "helix", env_kwargs)
        curve.append({"steps": model.num_timesteps, "wall_s": wall,
                      "actor_helix": helix["mean"], "actor_helix_failure": helix["failure"]})
    venv.close()
    return {"recipe": recipe, "plant": plant, "agent": f"sb3_{algo}", "seed": seed,
            "steps": model.num_timesteps, "train_wall_s": wall, "num_envs": cfg.num_envs,
            "curve": curve, "flights": {"actor": fly_all(policy, env_kwargs)},
            "library_defaults": True, "failure_gamma": gamma}


def sb3_class(agent: str) -> type:
    """The SB3 algorithm of a row ("sb3_td3", "sb3_sac_g99", ...)."""
    import stable_baselines3 as sb

    return {"td3": sb.TD3, "sac": sb.SAC}[agent.split("_")[1]]


def sb3_failure_gamma(recipe: str, plant: str, agent: str) -> float:
    """The failure term's discount an SB3 row trains with: SB3's default gamma for a
    ``*_g99`` row, else the recipe's DDPG's (the env the DDPG rows learn on)."""
    import inspect

    if agent.endswith("_g99"):
        return inspect.signature(sb3_class(agent)).parameters["gamma"].default
    return config_for(recipe, plant, "ddpg", 0, 1).agent.gamma


def _stale(path: Path) -> bool:
    """An SB3 record trained with another failure term than its row's (records without
    ``failure_gamma`` were all trained at DDPG's, 0.95)."""
    agent = path.parent.name
    if not agent.startswith("sb3_"):
        return False
    recipe, plant = path.parent.parent.parent.name, path.parent.parent.name
    had = json.loads(path.read_text()).get("failure_gamma", 0.95)
    return had != sb3_failure_gamma(recipe, plant, agent)


def reference_flights(plant: str) -> dict[str, Any]:
    kw = default_config("cddpg", env={"plant": plant}).env.env_kwargs()
    return {name: fly_all(make_reference(name, a_max=kw["a_max"], dt=kw["dt"]), kw)
            for name in ("pd", "pid")}


# ---------------------------------------------------------------------------- report
FAMILIES = ("helix", "accelerating_helix", "training", "heldout", "steps")


def family_stat(runs: list[dict], policy: str, family: str, key: str):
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


def goals_section(runs: list[dict], refs: dict, recipe: str) -> list[str]:
    """Issue 14's goals for ``recipe``'s runs, each measured figure with its verdict (actor
    alone)."""
    def helix(rs, fam="helix"):
        return family_stat(rs, "actor", fam, "mean")[0]

    by = {}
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
            f"`{recipe}`: {GOAL_RECIPES[recipe]}. Report seeds only.", "",
            "| goal | measured | verdict |", "|---|---|---|", *rows, ""]


def tuning_section(runs: list[dict]) -> list[str]:
    """The recipes tried on the tuning seeds: the evidence each recipe choice rests on."""
    runs = [r for r in runs if r["seed"] in TUNE_SEEDS]
    if not runs:
        return []
    lines = ["## Recipe ablation on the tuning seeds", "",
             f"Seeds {', '.join(map(str, TUNE_SEEDS))} only (never reported above). Actor "
             "alone; final policy; the recipes are `RECIPES` in the script.", "",
             "| recipe | plant | agent | n | steps | train s | helix | heldout | training | "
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


def write_report(out: Path, doc: Path, figures: Path) -> None:
    every = [json.loads(p.read_text()) for p in sorted(out.glob("*/*/*/seed*.json"))]
    runs = [r for r in every if r["seed"] in REPORT_SEEDS]
    refs = {p.parent.name: json.loads(p.read_text()) for p in out.glob("references/*/refs.json")}
    lines = ["# What the agents learn", "",
             "Generated by `python scripts/learning_report.py`; do not edit. Every agent row is "
             "the **actor alone** (no C-Net, beta = 0) unless labelled *hybrid* (the action a "
             "compensated agent flies, A + beta C). Seeds "
             f"{', '.join(map(str, REPORT_SEEDS))} (recipes were tuned on seeds "
             f"{', '.join(map(str, TUNE_SEEDS))} only); mean ± 95 % CI over seeds (t), n "
             "given. Errors are the mean distance to the target after the first "
             f"{SETTLE:g} s (m). \"fail\" counts flights that ended early (left the box); "
             "they are left out of the means (a cell names its n when some seeds flew no "
             "target of the family to the end). Chatter: mean |a_k+1 - a_k| per step and axis "
             "(normalised action). Where beta has reached 0 by the end of training (the "
             "default decay ends at 20k steps), the final hybrid is the actor and its row "
             "repeats the actor's. Agents: QAC and CQAC learn online from one env (no replay), "
             "DDPG and CDDPG from the recipe's vector env; `sb3_td3` and `sb3_sac` are "
             "Stable-Baselines3's TD3 and SAC with every hyperparameter at its library "
             "default, on the DDPG rows' env (same vector env through `uav_track.sb3."
             "SB3VecEnv`, failure term and env-step budget; the `_g99` rows have the failure "
             "term at SB3's own discount, 0.99, instead of DDPG's 0.95, so that leaving never "
             "pays them either; SB3's defaults take one gradient "
             "step per vector step, so a quarter of the updates per env step the recipes "
             "give DDPG).", ""]
    lines.append("Evaluation targets (fixed in code before tuning): " + ", ".join(
        f"`{label}`" for _, label, _ in eval_targets()) + ".")
    lines.append("")
    goals_at = len(lines)  # the verdicts go first, above the tables they come from
    groups: dict[tuple, list] = {}
    for r in runs:
        groups.setdefault((r["plant"], r["recipe"]), []).append(r)
    for (plant, recipe), rs in sorted(groups.items()):
        lines += [f"## {plant}, recipe `{recipe}`", "",
                  "| policy | n | steps | train s | " + " | ".join(FAMILIES) +
                  " | chatter (helix) | fail |",
                  "|" + "---|" * (len(FAMILIES) + 6)]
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
            lines += [f"![actor-alone helix error, {plant}, {recipe}]"
                      f"({Path('figures') / fig.name})", ""]
    goals = []
    for recipe in GOAL_RECIPES:
        goals += goals_section([r for r in runs if r["recipe"] == recipe], refs, recipe)
    lines[goals_at:goals_at] = goals
    lines += tuning_section(every)
    lines += ["Machine: " + f"{platform.processor() or platform.machine()}, "
              f"Python {platform.python_version()}, torch {torch.__version__}.", ""]
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text("\n".join(lines))
    print(f"wrote {doc}")


def learning_curve_figure(runs: list[dict], path: Path) -> Path | None:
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def summary(out: Path, seeds: list[int]) -> None:
    """Print the actor-alone family means of the cached runs of ``seeds`` (for tuning)."""
    runs = [json.loads(p.read_text()) for p in sorted(out.glob("*/*/*/seed*.json"))]
    groups: dict[tuple, list] = {}
    for r in runs:
        if r["seed"] in seeds:
            groups.setdefault((r["recipe"], r["plant"], r["agent"]), []).append(r)
    print(f"{'recipe/plant/agent':<36} {'n':>2} " + " ".join(f"{f[:9]:>16}" for f in FAMILIES))
    for key, rs in sorted(groups.items()):
        cells = [family_stat(rs, "actor", f, "mean")[0].format(3) for f in FAMILIES]
        print(f"{'/'.join(key):<36} {len(rs):>2} " + " ".join(f"{c:>16}" for c in cells))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--recipes", nargs="+", default=[HEADLINE], choices=list(RECIPES))
    p.add_argument("--plants", nargs="+", default=["point_mass"])
    p.add_argument("--agents", nargs="*", default=["cddpg", "ddpg"],
                   choices=("qac", "ddpg", "cqac", "cddpg"))
    p.add_argument("--sb3", nargs="*", default=[], choices=("td3", "sac", "td3_g99", "sac_g99"),
                   help="SB3 rows; _g99: the failure term at SB3's discount 0.99")
    p.add_argument("--seeds", type=int, nargs="+", default=list(REPORT_SEEDS))
    p.add_argument("--steps", type=int, default=60_000, help="env steps per run")
    p.add_argument("--eval-every", type=int, default=10_000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, default=Path("runs/learning"))
    p.add_argument("--doc", type=Path, default=None, help="write the report here")
    p.add_argument("--figures", type=Path, default=None, help="default: <doc dir>/figures")
    p.add_argument("--report-only", action="store_true")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    if not args.report_only:
        for plant in args.plants:
            ref = args.out / "references" / plant / "refs.json"
            if not ref.exists():
                ref.parent.mkdir(parents=True, exist_ok=True)
                ref.write_text(json.dumps(reference_flights(plant), indent=1))
            for recipe in args.recipes:
                for agent in [*args.agents, *(f"sb3_{a}" for a in args.sb3)]:
                    for seed in args.seeds:
                        path = args.out / recipe / plant / agent / f"seed{seed}.json"
                        if path.exists() and not _stale(path):
                            continue
                        print(f"{recipe}/{plant}/{agent} seed {seed}: training "
                              f"{args.steps} steps", flush=True)
                        run = (sb3_run(recipe, plant, agent[4:], seed, args.steps,
                                       args.eval_every)
                               if agent.startswith("sb3_") else
                               train_run(recipe, plant, agent, seed, args.steps,
                                         args.eval_every))
                        path.parent.mkdir(parents=True, exist_ok=True)
                        tmp = path.with_suffix(".tmp")
                        tmp.write_text(json.dumps(run, indent=1))
                        tmp.replace(path)
                        h = run["flights"]["actor"]["helix"]["mean"]
                        ho = np.mean([f["mean"] for f in run["flights"]["actor"].values()
                                      if f["family"] == "heldout"])
                        print(f"  done in {run['train_wall_s']:.0f} s: actor helix {h:.4f} m,"
                              f" held-out {ho:.4f} m", flush=True)
    summary(args.out, args.seeds)
    if args.doc is not None:
        write_report(args.out, args.doc, args.figures or args.doc.parent / "figures")


if __name__ == "__main__":
    sys.exit(main())
