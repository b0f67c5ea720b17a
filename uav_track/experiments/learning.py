"""What the agents learn, judged on the learned policy: the recipes, evaluation targets,
metrics, training and run records behind docs/learning.md (the page and its figures:
:mod:`.learning_report`; the Stable-Baselines3 rows: :mod:`.learning_sb3`).

For each recipe x plant x agent x seed, a run trains from scratch through the package's loop
(:func:`uav_track.training.train`, a run folder under ``<out>/runs``); its
:class:`LearningCurve` callback flies the actor alone on the paper helix every ``eval_every``
env steps (the learning curve, against env steps and training wall time), and at the end
the actor alone and the agent's hybrid action fly every evaluation target
(:func:`eval_targets`):

- ``helix``: the paper's 60 s helix; ``accelerating_helix``: Fig. 16's;
- ``training``: draws of the training family (``train_family``) at seeds no run trains on;
- ``heldout``: the three shapes of :func:`uav_track.targets.heldout.heldout_family` that training
  never samples (figure-eight, racetrack, conical spiral);
- ``steps``: hover with step changes of the target.

Each run is cached as JSON at ``<out>/<recipe>/<plant>/<agent>/seed<k>.json``; a rerun only
trains what is missing. Seeds: recipes are tuned on TUNE_SEEDS; the report uses REPORT_SEEDS
only. The recipes the goals are judged on are the package's presets measured on this page
(:data:`uav_track.training.presets.PRESET_TABLE`).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from uav_track.agents.pair import PolicyPair
from uav_track.atomic import write_json
from uav_track.control import make_reference
from uav_track.evaluation import evaluate
from uav_track.targets.heldout import heldout_family
from uav_track.targets.trajectories import make_trajectory
from uav_track.training import TrainConfig, default_config, train
from uav_track.training.callbacks import Callback, Loop
from uav_track.training.presets import PRESET_TABLE, default_preset

TUNE_SEEDS = (0, 1, 2)
REPORT_SEEDS = (3, 4, 5, 6, 7)  # fixed before any tuning; never tuned on
SETTLE = 5.0  # s excluded from every error statistic
PAGE = "docs/learning.md"
# The report's default recipe: the preset ``train`` uses for CDDPG (and DDPG).
HEADLINE = default_preset("cddpg")
# How each preset measured on this page was chosen (on tuning seeds only).
CHOSEN = {
    "log_reward": "chosen on the tuning seeds over the recipes of the ablation below",
    "log_smooth1": ("`log_reward` with action_smoothness 1.0, chosen on quadrotor_mismatch "
                    "tuning seed 0 over 0.3 (log_reward) and 3.0 after log_reward's "
                    "report-seed chatter on that plant was seen; for DDPG on the point mass, "
                    "on tuning seed 0, after the same for DDPG"),
}
# The recipes judged against the goals: every preset whose measurement is this page.
GOAL_RECIPES = {name: CHOSEN.get(name, p.doc) for name, p in PRESET_TABLE.items()
                if p.measured.startswith(PAGE)}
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
# Recipes that are not presets: the "tracking" preset (the 0.2 defaults) with these fields.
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
    # The presets measured here (uav_track.training.presets): family_log with the "log"
    # reward (-log(1 + d / 0.05 m) for -d) and smoothness 0.3 (log_reward), and 1.0.
    **{name: {"preset": name} for name in GOAL_RECIPES},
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


# ---------------------------------------------------------------------- targets and metrics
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


def validation_targets() -> list[Any]:
    """Training-family draws at seeds neither training nor the report uses: the only
    flights a recipe with ``select`` may choose its snapshot on."""
    return [make_trajectory("train_family", np.random.default_rng(VALIDATION_SEED + k))
            for k in range(3)]


def chatter(actions: np.ndarray) -> float:
    """Mean |a_k+1 - a_k| per step and axis of a flight's (normalised) actions."""
    return float(np.abs(np.diff(actions, axis=0)).mean()) if len(actions) > 1 else 0.0


def fly(policy: Any, trajectory: Any, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """One flight's record: mean and max position error after SETTLE, failure, chatter."""
    res = evaluate(policy, trajectory=trajectory, seed=0, settle_time=SETTLE, **env_kwargs)
    return {"mean": res.metrics["pos_err_mean"], "max": res.metrics["pos_err_max"],
            "failure": res.metrics["failure"], "chatter": chatter(res.log["action"][:-1])}


def validate(policy: Any, env_kwargs: dict[str, Any]) -> float:
    return float(np.mean([fly(policy, t, env_kwargs)["mean"] for t in validation_targets()]))


def fly_all(policy: Any, env_kwargs: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {label: {"family": fam, **fly(policy, traj, env_kwargs)}
            for fam, label, traj in eval_targets()}


def reference_flights(plant: str) -> dict[str, Any]:
    kw = default_config("cddpg", env={"plant": plant}).env.env_kwargs()
    return {name: fly_all(make_reference(name, a_max=kw["a_max"], dt=kw["dt"],
                                         envelope=kw["envelope"]), kw)
            for name in ("pd", "pid")}


# ------------------------------------------------------------------------------- training
def config_for(recipe: str, plant: str, algo: str, seed: int, steps: int) -> TrainConfig:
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


class LearningCurve(Callback):
    """The report's view of a run: after the first vector step at or past every ``every``
    env steps since the last point (and at the end), the actor alone flies the paper helix;
    with ``select`` it also flies the validation targets, and the actor of the lowest
    validation error (the earliest of equal ones) is kept in ``best`` as (error, steps,
    actor state). ``wall`` is training time: this callback's own flights are left out."""

    def __init__(self, every: int, env_kwargs: dict[str, Any], select: bool = False,
                 label: str = "") -> None:
        if every < 1:
            raise ValueError(f"every must be >= 1 env step, got {every}")
        self.every, self.env_kwargs, self.select, self.label = every, env_kwargs, select, label
        self.curve: list[dict[str, Any]] = []
        self.best: tuple[float, int, dict[str, Any]] | None = None
        self.wall = self.validation_wall = 0.0

    def on_start(self, loop: Loop) -> None:
        self.next = min(self.every, loop.config.total_steps)
        self.since = time.perf_counter()

    def on_step(self, loop: Loop) -> None:
        if loop.step < self.next:
            return
        self.wall += time.perf_counter() - self.since
        self.next = min(loop.step + self.every, loop.config.total_steps)
        actor = PolicyPair.of(loop.agent).actor
        helix = fly(actor, "helix", self.env_kwargs)
        point = {"steps": loop.step, "wall_s": self.wall, "actor_helix": helix["mean"],
                 "actor_helix_failure": helix["failure"]}
        if self.select:
            t0 = time.perf_counter()
            point["validation"] = validate(actor, self.env_kwargs)
            self.validation_wall += time.perf_counter() - t0
            if self.best is None or point["validation"] < self.best[0]:
                self.best = (point["validation"], loop.step,
                             copy.deepcopy(loop.agent.actor.state_dict()))
        self.curve.append(point)
        print(f"  {self.label}: {loop.step} steps, {self.wall:.0f} s, actor helix "
              f"{helix['mean']:.4f} m" + (f", validation {point['validation']:.4f} m"
                                          if self.select else ""), flush=True)
        self.since = time.perf_counter()


def run_folder(out: Path, recipe: str, plant: str, agent: str, seed: int) -> Path:
    """The loop's run folder of a report run (config.json, the CSVs, the final checkpoint)."""
    return Path(out) / "runs" / f"{recipe}-{plant}-{agent}-{seed}"


def train_run(recipe: str, plant: str, algo: str, seed: int, steps: int, eval_every: int,
              run_dir: Path, threads: int = 1) -> dict[str, Any]:
    """Train one run through the package's loop in ``run_dir`` and fly its final policies:
    the run's record. The record's config is the recipe's (the loop's own fields, run_dir,
    eval_every, checkpoint_every and tensorboard, are in the run folder's config.json); the
    loop's own helix evaluation flies only at the end (eval_every 0), as the curve replaces
    it, and it checkpoints only at the end."""
    cfg = dataclasses.replace(config_for(recipe, plant, algo, seed, steps),
                              torch_threads=threads)
    kw = cfg.env.env_kwargs()
    select = RECIPES[recipe].get("select", False)
    curve = LearningCurve(eval_every, kw, select, f"{recipe}/{plant}/{algo} seed {seed}")
    loop_cfg = dataclasses.replace(cfg, run_dir=str(run_dir), eval_every=0,
                                   checkpoint_every=0, tensorboard=False, progress=False)
    agent = train(loop_cfg, callbacks=[curve]).agent
    pair = PolicyPair.of(agent)
    flights = {}
    if select:
        # The last policy, then the snapshot the validation targets chose, flown as "actor".
        assert curve.best is not None
        flights["actor_last"] = fly_all(pair.actor, kw)
        agent.actor.load_state_dict(curve.best[2])
    flights["actor"] = fly_all(pair.actor, kw)
    if pair.hybrid is not None:
        flights["hybrid"] = fly_all(pair.hybrid, kw)
    out = {"recipe": recipe, "plant": plant, "agent": algo, "seed": seed, "steps": agent.steps,
           "train_wall_s": curve.wall, "num_envs": cfg.num_envs, "curve": curve.curve,
           "flights": flights, "config": cfg.to_dict()}
    if select:
        out["selected_steps"], out["validation_wall_s"] = curve.best[1], curve.validation_wall
    return out


# ---------------------------------------------------------------------------- run records
def record_path(out: Path, recipe: str, plant: str, agent: str, seed: int) -> Path:
    return Path(out) / recipe / plant / agent / f"seed{seed}.json"


def reference_path(out: Path, plant: str) -> Path:
    return Path(out) / "references" / plant / "refs.json"


def write_record(path: Path, record: dict[str, Any]) -> None:
    """A run record or the references, written atomically (a kill leaves no torn file)."""
    write_json(path, record, indent=1)


def load_runs(out: Path) -> list[dict[str, Any]]:
    """Every cached run record under ``out``, in path order."""
    return [json.loads(p.read_text()) for p in sorted(Path(out).glob("*/*/*/seed*.json"))]


def load_references(out: Path) -> dict[str, Any]:
    """The reference flights cached under ``out``, by plant."""
    return {p.parent.name: json.loads(p.read_text())
            for p in Path(out).glob("references/*/refs.json")}
