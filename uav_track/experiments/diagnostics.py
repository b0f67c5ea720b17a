"""Training diagnostics: what an agent's critic and actor look like while it learns.

A :class:`Recorder` watches a run from outside (the loop's public pieces, as
:func:`uav_track.training.seeds.train_solo` drives them: :func:`train_recorded`) and every
``period`` env steps measures, on a probe batch of transitions, with the agent's own TD
target (target nets for DDPG/CDDPG, the online nets for QAC/CQAC; rewards as stored, i.e.
times ``reward_scale``):

- ``td_abs``, ``td_std``: mean |delta| and std of delta, delta = y - Q(s, a);
- ``q_abs``: mean |Q(s, pi(s))|; ``q_taken``: mean Q(s, a) of the actions taken;
- ``sat``: share of the actor's outputs A(s) beyond 0.99 of the bound; ``act_std``: std of
  A(s) across the probe, mean over axes (a near-constant action shows as a std near 0);
  ``act_mean_abs``: |mean A(s)|, mean over axes;
- ``actor_grad``: ||dJ/dtheta_A|| with J = mean Q(s, pi(s)) (the actor step's objective,
  the smoothness term left out); ``dq_da``: mean ||dQ/da|| at a = pi(s);
  ``dq_da_align``: ||mean dQ/da|| / mean ||dQ/da||, 1 when every probe state asks the
  actor to move the same way (a critic whose action gradient ignores the state);
- ``helix_err``, ``helix_done``: the actor alone on the paper helix (mean position error
  after the settle time, and whether it completed the flight inside the box).

The probe: for an agent with replay, a uniform sample of its memory drawn by the
recorder's own generator; for QAC/CQAC, the newest ``probe_size`` transitions of its stream
(its own newest-k window, one transition by default, is too small to give a spread; the TD
error on that window is ``td_abs_window``). pi(s) is the action the actor step judges:
mix(A(s), beta C(s)) with C fixed when ``actor_through_comp``, else A(s).

Recording leaves the run as it was: it draws from no RNG of the agent or env, steps no
optimiser and works on deep copies of the networks (``torch.autograd.grad``, so no ``.grad``
is written); tests/test_diagnostics.py checks that a recorded run ends with the same bits.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from uav_track.agents.buffer import Batch
from uav_track.atomic import write_json, write_text
from uav_track.training import default_config, make_env, make_training_agent, train_and_reset
from uav_track.training.callbacks import evaluate_on_schedule
from uav_track.training.config import TrainConfig

QUANTITIES = ("td_abs", "td_std", "td_abs_window", "q_abs", "q_taken", "sat", "act_std",
              "act_mean_abs", "actor_grad", "dq_da", "dq_da_align", "helix_err", "helix_done")
SAT_LEVEL = 0.99


class _Nets:
    """Deep copies of the networks a probe needs (the originals are never touched)."""

    def __init__(self, agent: Any) -> None:
        self.actor = copy.deepcopy(agent.actor)
        self.critic = copy.deepcopy(agent.critic)
        self.actor_next = copy.deepcopy(agent.actor_target or agent.actor)
        self.critic_next = copy.deepcopy(agent.critic_target or agent.critic)
        self.comp = agent.comp
        self.cnet = self.cnet_next = None
        if agent.comp is not None:
            self.cnet = copy.deepcopy(agent.comp.cnet)
            self.cnet_next = copy.deepcopy(agent.comp.cnet_target or agent.comp.cnet)
        self.beta, self.gamma = float(agent.beta), float(agent.config.gamma)
        self.through_comp = bool(agent.config.actor_through_comp)

    def mix(self, a: torch.Tensor, cnet: Any, obs: torch.Tensor) -> torch.Tensor:
        if self.comp is None:
            return a
        with torch.no_grad():
            c = cnet(obs)
        return self.comp.mix(a, lambda _: c, obs, self.beta)

    @torch.no_grad()
    def td(self, b: Batch) -> torch.Tensor:
        # Target smoothing noise (TD3, off by default) would draw from the agent's generator:
        # left out, the probe's a' is the noiseless target action.
        a2 = self.mix(self.actor_next(b.next_obs), self.cnet_next, b.next_obs).clamp(-1, 1)
        y = b.rew + self.gamma * (1.0 - b.terminated) * self.critic_next(b.next_obs, a2)
        return y - self.critic(b.obs, b.act)


def probe_metrics(agent: Any, batch: Batch) -> dict[str, float]:
    """The diagnostics of ``agent`` on ``batch`` (see the module doc), on copies of its nets."""
    nets = _Nets(agent)
    with torch.enable_grad():
        delta = nets.td(batch)
        a_rl = nets.actor(batch.obs)
        pi = nets.mix(a_rl, nets.cnet, batch.obs) if nets.through_comp else a_rl
        params = [p for p in nets.actor.parameters() if p.requires_grad]
        grads = torch.autograd.grad(nets.critic(batch.obs, pi).mean(), params)
        act = pi.detach().clone().requires_grad_(True)
        q_pi = nets.critic(batch.obs, act)
        (dq_da,) = torch.autograd.grad(q_pi.sum(), act)
    with torch.no_grad():
        a = a_rl.detach()
        q_taken = nets.critic(batch.obs, batch.act)
        return {
            "td_abs": float(delta.abs().mean()),
            "td_std": float(delta.std(unbiased=False)),
            "q_abs": float(q_pi.detach().abs().mean()),
            "q_taken": float(q_taken.mean()),
            "sat": float((a.abs() > SAT_LEVEL).float().mean()),
            "act_std": float(a.std(0, unbiased=False).mean()),
            "act_mean_abs": float(a.mean(0).abs().mean()),
            "actor_grad": float(torch.sqrt(sum((g * g).sum() for g in grads))),
            "dq_da": float(dq_da.norm(dim=-1).mean()),
            "dq_da_align": float(dq_da.mean(0).norm() / dq_da.norm(dim=-1).mean().clamp_min(
                1e-30)),
        }


def _concat(parts: list[Batch]) -> Batch:
    return Batch(*(torch.cat(f) for f in zip(*parts, strict=True)))


class Recorder:
    """Every ``period`` env steps, one row of :data:`QUANTITIES` for the agent in training.

    Call :meth:`after_step` after every vector step (it copies the stream's newest
    transitions, which an online agent's memory of one would drop) and :meth:`record` at
    the end. ``eval_config``: the run's TrainConfig, to fly the helix at each row (None:
    no flights)."""

    def __init__(self, period: int, probe_size: int = 256, seed: int = 0,
                 eval_config: TrainConfig | None = None) -> None:
        if not (isinstance(period, int) and period > 0):
            raise ValueError(f"period must be a positive number of env steps, got {period!r}")
        if not (isinstance(probe_size, int) and probe_size > 0):
            raise ValueError(f"probe_size must be a positive int, got {probe_size!r}")
        self.period, self.probe_size = period, probe_size
        self.rng = np.random.default_rng(seed)  # the probe's own draws, never the agent's
        self.eval_config = eval_config
        self.rows: list[dict[str, float]] = []
        self.recent: list[Batch] = []
        self._seen = 0
        self._next = period

    def after_step(self, agent: Any) -> None:
        new = agent.steps - self._seen
        if new > 0 and not agent.uses_target_networks:
            self.recent.append(agent.buffer.latest(min(new, len(agent.buffer))))
            if len(self.recent) > 2 * self.probe_size:  # compacted now and then, not per step
                self.recent = [_tail(_concat(self.recent), self.probe_size)]
        self._seen = agent.steps
        if agent.steps >= self._next:
            while self._next <= agent.steps:
                self._next += self.period
            self.record(agent)

    def probe(self, agent: Any) -> Batch:
        """The probe batch: a replay sample, or the stream's newest transitions."""
        if agent.uses_target_networks:
            buf = agent.buffer
            idx = self.rng.integers(0, len(buf), size=min(self.probe_size, len(buf)))
            return Batch(*(torch.from_numpy(getattr(buf, f)[idx]) for f in Batch._fields))
        return _tail(_concat(self.recent), self.probe_size)

    def record(self, agent: Any) -> dict[str, float]:
        if agent.steps == 0 or (self.rows and self.rows[-1]["step"] == agent.steps):
            return self.rows[-1] if self.rows else {}
        row: dict[str, float] = {"step": agent.steps, **probe_metrics(agent, self.probe(agent))}
        if not agent.uses_target_networks:
            window = agent.buffer.latest(agent.config.qac_window)
            row["td_abs_window"] = float(_Nets(agent).td(window).abs().mean())
        if self.eval_config is not None:
            ev = evaluate_on_schedule(agent, self.eval_config, agent.steps)
            row["helix_err"] = float(ev["actor_pos_err_mean"])
            row["helix_done"] = float(ev["actor_completed"])
        self.rows.append(row)
        return row


def _tail(b: Batch, n: int) -> Batch:
    return Batch(*(f[-n:] for f in b))


def train_recorded(config: TrainConfig, recorder: Recorder | None = None,
                   steps: int | None = None) -> tuple[Any, Any]:
    """Train ``config`` for ``steps`` env steps (default total_steps) as
    :func:`~uav_track.training.seeds.train_solo` does, calling ``recorder`` between steps
    and once at the end; returns (agent, env) as training left them."""
    torch.set_num_threads(config.torch_threads)
    env = make_env(config)
    agent = make_training_agent(config, env)
    obs = env.reset(seed=config.seed)[0]
    while agent.steps < (config.total_steps if steps is None else int(steps)):
        obs = train_and_reset(agent, env, obs)
        if recorder is not None:
            recorder.after_step(agent)
    if recorder is not None:
        recorder.record(agent)
    return agent, env


def run_one(config: TrainConfig, period: int, probe_size: int = 256) -> dict[str, Any]:
    """One recorded run as plain data: its settings, rows and final actor-alone flight."""
    t0 = time.perf_counter()
    rec = Recorder(period, probe_size, seed=config.seed, eval_config=config)
    train_recorded(config, rec)
    last = rec.rows[-1]
    return {"algo": config.agent.algo, "seed": config.seed, "plant": config.env.plant,
            "steps": config.total_steps, "period": period, "probe_size": probe_size,
            "agent": dataclasses.asdict(config.agent), "rows": rec.rows,
            "final": {"helix_err": last["helix_err"], "left_box": not last["helix_done"]},
            "wall_s": time.perf_counter() - t0}


# -- runs, cached ---------------------------------------------------------------------------
AGENTS = ("qac", "cqac", "ddpg", "cddpg")
PRESET = "tracking"
# Engineering fixes within QAC's definition (online, no replay, no target networks), each an
# AgentConfig override over the preset: what each tests.
FIXES = {
    "actor_lr_1e-5": {"agent": {"actor_lr": 1e-5},
                      "why": "a tenth of the actor's learning rate: slower drift to the bound"},
    "window_64": {"agent": {"qac_window": 64},
                  "why": "the 64 newest transitions per update instead of 1"},
    "error_log": {"agent": {"obs_norm": "error_log"},
                  "why": "log-magnified error inputs (input normalisation)"},
    "warmup_10k": {"agent": {"actor_starts": 10_000},
                   "why": "critic warm-up: 10000 critic-only updates instead of 2000"},
}
FIX_STEPS = 15_000


def run_path(out: Path, variant: str, plant: str, algo: str, seed: int, steps: int) -> Path:
    return out / variant / plant / algo / f"seed{seed}-{steps}steps.json"


def cached_run(path: str | Path, config: TrainConfig, period: int) -> dict[str, Any]:
    """:func:`run_one`, unless ``path`` holds a run of the same settings (its JSON)."""
    path = Path(path)
    if path.is_file():
        old = json.loads(path.read_text())
        agent = json.loads(json.dumps(dataclasses.asdict(config.agent)))  # tuples as lists
        if (old.get("agent") == agent and old["steps"]
                == config.total_steps and old["period"] == period):
            return {**old, "cached": True}
    res = run_one(config, period)
    write_json(path, res)
    return res


def variant_run(out: Path, variant: str, plant: str, algo: str, seed: int, steps: int,
                period: int, agent: dict[str, Any]) -> dict[str, Any]:
    """One cached run of the preset on ``plant`` with the AgentConfig overrides ``agent``."""
    config = default_config(algo, PRESET, agent=agent, env={"plant": plant}, seed=seed,
                            total_steps=steps, progress=False, tensorboard=False)
    return cached_run(run_path(Path(out), variant, plant, algo, seed, steps), config, period)


# -- summaries ------------------------------------------------------------------------------
def curves(runs: list[dict[str, Any]], key: str) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values of ``key`` per seed x step) over the steps every run recorded."""
    steps = sorted(set.intersection(*({r["step"] for r in run["rows"]} for run in runs)))
    by_step = [{r["step"]: r for r in run["rows"]} for run in runs]
    vals = np.array([[rows[s].get(key) for s in steps] for rows in by_step], dtype=float)
    return np.array(steps), vals


def at(runs: list[dict[str, Any]], key: str, step: int) -> tuple[float, float]:
    """Seed mean and (n - 1) std of ``key`` at the recorded step nearest ``step``."""
    steps, vals = curves(runs, key)
    col = vals[:, int(np.argmin(np.abs(steps - step)))]
    col = col[np.isfinite(col)]
    if not len(col):
        return float("nan"), float("nan")
    return float(col.mean()), float(col.std(ddof=1)) if len(col) > 1 else float("nan")


def outcome(runs: list[dict[str, Any]], step: int | None = None) -> dict[str, Any]:
    """The actor-alone helix flights at the end (or the record nearest ``step``): mean error
    of those that stayed inside the box, and how many left it."""
    flights = []
    for run in runs:
        if step is None:
            flights.append((run["seed"], run["final"]["helix_err"], run["final"]["left_box"]))
            continue
        row = min(run["rows"], key=lambda r: abs(r["step"] - step))
        flights.append((run["seed"], row["helix_err"], not row["helix_done"]))
    inside = [e for _, e, left in flights if not left]
    return {"n": len(runs), "left": len(runs) - len(inside),
            "err": float(np.mean(inside)) if inside else float("nan"), "per_seed": flights}


def mean_curve(runs: list[dict[str, Any]], key: str) -> tuple[np.ndarray, np.ndarray]:
    steps, vals = curves(runs, key)
    with np.errstate(all="ignore"):
        return steps, np.nanmean(vals, 0)


def _over(runs: list[dict[str, Any]], key: str, start: float = 0, end: float = np.inf,
          how: Any = np.nanmean) -> float:
    """``how`` (mean, max, ...) of the seed-mean curve of ``key`` over [start, end)."""
    steps, m = mean_curve(runs, key)
    sel = m[(steps >= start) & (steps < end)]
    return float(how(sel)) if len(sel) and np.isfinite(sel).any() else float("nan")


# -- the page -------------------------------------------------------------------------------
COLUMNS = (("td_abs", "TD abs"), ("td_std", "TD std"), ("q_abs", "abs Q(s,pi)"),
           ("q_taken", "Q(s,a)"), ("sat", "sat"), ("act_std", "act std"),
           ("act_mean_abs", "abs mean act"), ("actor_grad", "actor grad"),
           ("dq_da", "dQ/da"), ("dq_da_align", "dQ/da align"))


def fmt(mean: float, std: float | None = None) -> str:
    if not np.isfinite(mean):
        return "-"
    text = f"{mean:.3g}"
    return text if std is None or not np.isfinite(std) else f"{text} ± {std:.2g}"


def step_table(groups: dict[str, list[dict[str, Any]]], step: int) -> list[str]:
    """Markdown rows: each agent's seed mean ± std of every quantity at ``step``."""
    head = "| agent | n | " + " | ".join(c[1] for c in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]
    for algo, runs in groups.items():
        cells = [fmt(*at(runs, key, step)) for key, _ in COLUMNS]
        lines.append(f"| {algo.upper()} | {len(runs)} | " + " | ".join(cells) + " |")
    return lines


def outcome_cell(runs: list[dict[str, Any]]) -> str:
    o = outcome(runs)
    per = ", ".join(f"{s}: {'left' if left else f'{e:.3f}'}" for s, e, left in o["per_seed"])
    return f"{fmt(o['err'])} | {o['left']}/{o['n']} | {per}"


def write_page(path: str | Path, groups: dict[str, list[dict[str, Any]]],
               settings: dict[str, Any], figure_path: str | Path,
               extra: list[str] = ()) -> Path:
    """docs/diagnostics.md: settings, definitions, figure, diagnosis, tables, then the
    markdown lines ``extra`` (the fixes)."""
    path = Path(path)
    steps, seeds = settings["steps"], settings["seeds"]
    fig = Path(os.path.relpath(Path(figure_path).resolve(), path.parent.resolve()))
    online = {a: groups[a][0]["agent"] for a in groups}
    diffs = sorted({f"{k}={v}" for a in ("qac", "cqac") if a in online
                    for k, v in online[a].items() if online.get("ddpg", {}).get(k) != v
                    and k != "algo"})
    out = [
        "# Training diagnostics: why QAC and CQAC do not learn", "",
        f"Generated by `{settings['command']}` (`uav_track.experiments.diagnostics`); do not "
        "edit. Every number and sentence with a number below comes from its runs.", "",
        f"Settings: plant `{settings['plant']}`, preset `{PRESET}` (every field at the "
        f"preset's value: one env, random paper-rate helices, dense reward, error "
        f"observations), {steps} env steps per run, tuning seeds {', '.join(map(str, seeds))} "
        f"(n = {len(seeds)} per agent), a record every {settings['period']} env steps on a "
        f"probe of {settings['probe_size']} transitions. QAC and CQAC differ from DDPG's "
        f"AgentConfig in: {', '.join(diffs) or 'nothing'} (their per-algorithm defaults; "
        "no replay memory and no target networks by definition). The last invocation "
        f"trained {settings['trained']} of its {settings['runs']} runs in "
        f"{settings['wall_s']:.0f} s ({settings['workers']} worker processes; the others "
        f"were cached); the runs' own wall times sum to {settings['cpu_s']:.0f} s, on a "
        "2-core machine shared with other jobs, so they say more about the load than "
        "about the agents.", "",
        "## What is measured", "",
        "Every record, on copies of the agent's networks (recording changes no bit of the "
        "run: `tests/test_diagnostics.py`), with the agent's own TD target (target nets for "
        "DDPG and CDDPG, the online nets for QAC and CQAC), rewards as stored (x "
        "`reward_scale`). The probe is a uniform sample of the replay memory for DDPG and "
        "CDDPG, and the newest transitions of the stream for QAC and CQAC (their own update "
        "window is the newest `qac_window` = 1 transition).", "",
        "- **TD abs / TD std**: mean |delta| and std of delta, delta = y - Q(s, a);",
        "- **abs Q(s,pi)**: mean |Q(s, pi(s))|; **Q(s,a)**: mean Q of the actions taken;",
        "- **sat**: share of the actor's outputs A(s) beyond 0.99 of the bound; **act std**: "
        "std of A(s) across the probe (mean over axes; near 0 is a near-constant action); "
        "**abs mean act**: |mean A(s)| (mean over axes);",
        "- **actor grad**: ||dJ/dtheta_A||, J = mean Q(s, pi(s)), the actor step's "
        "objective; **dQ/da**: mean ||dQ/da|| at a = pi(s); **dQ/da align**: ||mean dQ/da|| "
        "/ mean ||dQ/da||: 1 when the critic asks every probe state's action to move the "
        "same way;",
        "- **helix**: the actor alone on the paper helix (mean position error after 5 s; "
        "flights that left the box are counted apart).", "",
        f"![diagnostics]({fig.as_posix()})", "",
        "## Diagnosis", "", *diagnosis(groups, steps), "",
        "## The quantities during training", "",
        "Seed mean ± std (n - 1) at the recorded step nearest each point.", ""]
    for point in table_points(steps, settings["period"]):
        out += [f"### At {point} env steps", "", *step_table(groups, point), ""]
    out += ["## Outcome: the final actor alone on the paper helix", "",
            "| agent | mean error of flights inside (m) | left the box | per seed |",
            "|---|---|---|---|"]
    out += [f"| {a.upper()} | {outcome_cell(r)} |" for a, r in groups.items()]
    out += ["", *extra]
    write_text(path, "\n".join(out).rstrip() + "\n")
    return path


def table_points(steps: int, period: int) -> list[int]:
    pts = [period, 3 * steps // 20, steps // 3, steps]
    return sorted({max(period, round(p / period) * period) if p != steps else p for p in pts})


def actor_start(runs: list[dict[str, Any]]) -> int:
    """About the env step of the first actor update (``actor_starts`` updates after the
    first, one update per ``train_freq`` steps from ``learning_starts``)."""
    a = runs[0]["agent"]
    return a["learning_starts"] + a["actor_starts"] * a["train_freq"]


def _vanishing(q: list[dict[str, Any]], d: list[dict[str, Any]], cut: int,
               ds: int) -> list[str]:
    """Whether the actor's gradient falls with saturation more than the critic's pull."""
    g0, g1 = _over(q, "actor_grad", 0, cut, np.nanmax), _over(q, "actor_grad", cut)
    p0, p1 = _over(q, "dq_da", 0, cut, np.nanmax), _over(q, "dq_da", cut)
    tanh = g0 / g1 > 2 * p0 / p1
    return [("**At the bound the actor's gradient vanishes.** " if tanh else
             "**The actor's gradient falls with the critic's pull.** ")
            + f"||dJ/dtheta|| peaks at {fmt(g0)} before saturation and averages {fmt(g1)} "
            f"after it ({g0 / g1:.2g} x less), while the critic's pull ||dQ/da|| goes from a "
            f"peak of {fmt(p0)} to {fmt(p1)} ({p0 / p1:.2g} x less; DDPG "
            f"{fmt(_over(d, 'dq_da', ds))})"
            + (": the rest of the loss is tanh' ~ 0 at the bound, which keeps the critic's "
               "pull from reaching the weights and pins the actor there." if tanh else "."), ""]


def diagnosis(groups: dict[str, list[dict[str, Any]]], steps: int) -> list[str]:
    """The diagnosis of QAC against DDPG, every figure in it read from the runs."""
    if not {"qac", "ddpg"} <= set(groups):
        return ["(QAC and DDPG runs are needed for a diagnosis.)"]
    q, d = groups["qac"], groups["ddpg"]
    qs, ds = actor_start(q), actor_start(d)
    t, sat = mean_curve(q, "sat")
    hit = t[sat > 0.5]
    t_sat = int(hit[0]) if len(hit) else None
    cut = t_sat if t_sat is not None else steps + 1
    ratio = _over(q, "td_abs") / _over(d, "td_abs", ds)
    qmax = _over(q, "q_abs", how=np.nanmax) / _over(d, "q_abs", ds, how=np.nanmax)
    left = {a: outcome(r)["left"] for a, r in groups.items()}
    n = len(q)
    calm = max(ratio, qmax) < 10
    out = [
        ("**The critic does not diverge.** " if calm else "**The critic's scale grows.** ")
        + f"Over training QAC's mean TD error is {ratio:.2g} x DDPG's (after DDPG's actor "
        f"starts: {fmt(_over(q, 'td_abs'))} against {fmt(_over(d, 'td_abs', ds))}) and its "
        f"largest mean |Q| {qmax:.2g} x DDPG's"
        + (": fitted worse, but within an order of magnitude; no explosion." if calm
           else "."), "",
        f"**It gives every state the same action gradient.** dQ/da alignment across the "
        f"probe averages {_over(q, 'dq_da_align'):.3f} for QAC over the run, against "
        f"{_over(d, 'dq_da_align', ds):.3f} for DDPG once its actor learns: QAC's critic, fitted "
        "one transition at a time on a stream of near-identical consecutive states, learns an "
        "action dependence that holds for whatever state it saw last, and asks the actor to "
        "move every state's action the same way.", ""]
    if t_sat is not None:
        out += [
            f"**So the actor learns one action and drives it to the tanh bound.** Its first "
            f"step is near env step {qs}; by step {t_sat} over half its outputs are beyond 0.99 "
            f"of the bound, and at the end {fmt(_over(q, 'sat', steps))} of them are, with an "
            f"action std across the probe of {fmt(_over(q, 'act_std', steps))} (DDPG: "
            f"{fmt(_over(d, 'act_std', steps))}) and |mean action| "
            f"{fmt(_over(q, 'act_mean_abs', steps))}: "
            + ("a near-constant full-scale command, whatever the error. "
               if _over(q, "act_std", steps) < 0.2 * _over(d, "act_std", steps)
               else "a command that varies far less than DDPG's. ")
            + "Adam scales each step to the learning rate whatever the "
            "gradient's size, so a gradient of constant sign moves the output layer at full "
            "speed every env step.", "",
            *_vanishing(q, d, cut, ds)]
    else:
        out += [f"QAC's outputs never reach half saturation (at the end {fmt(sat[-1])}); its "
                f"action std across the probe ends at {fmt(_over(q, 'act_std', steps))} "
                f"(DDPG {fmt(_over(d, 'act_std', steps))}).", ""]
    out += [f"**Outcome.** A constant acceleration flies the UAV out of the box: the final actor "
            f"alone left it in {left['qac']}/{n} QAC seeds"
            + (f" and {left['cqac']}/{len(groups['cqac'])} CQAC seeds" if "cqac" in left else "")
            + f", against {left['ddpg']}/{len(d)} for DDPG"
            + (f" and {left['cddpg']}/{len(groups['cddpg'])} CDDPG" if "cddpg" in left else "")
            + "."]
    if "cqac" in groups:
        c = groups["cqac"]
        out += ["", f"CQAC is QAC's learner under a fading C-Net tutor: while beta is high the "
                f"hybrid flies the tutor, but its actor learns from the same one-transition "
                f"critic (alignment {_over(c, 'dq_da_align'):.3f}) and ends with "
                f"{fmt(_over(c, 'sat', steps))} of its outputs saturated and an action std of "
                f"{fmt(_over(c, 'act_std', steps))}."]
    return out
