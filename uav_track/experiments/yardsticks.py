"""The classical yardsticks flown on the plant ladder: the tables of docs/plants.md.

Every reference of :data:`uav_track.control.REFERENCES` flies every target of
:data:`TARGETS` (the paper's helix, its accelerating helix and the aggressive held-out
family) on every rung, once on a deterministic rung and on :data:`RANDOM_SEEDS` where the
rung draws something per episode (process noise, parameters, gusts, sensing noise). A
flight that leaves the box or crashes is counted, never dropped: its mean is left out of the
mean and the cell says how many of n failed. :func:`effect_rows` switches the realistic
rung's effects on one at a time on ``quadrotor``, to show what each costs a reference.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from uav_track.experiments.tables import md_table

RANDOM_RUNGS = ("point_mass", "quadrotor_mismatch", "quadrotor_realistic")
RANDOM_SEEDS = (0, 1, 2, 3, 4)


def targets() -> list[tuple[str, Any]]:
    """(label, trajectory) of every target flown: the two paper helices, then the aggressive
    held-out family (fixed in code before any tuning)."""
    from uav_track.targets.aggressive import aggressive_heldout_family

    return [("helix", "helix"), ("accelerating helix", "accelerating_helix"),
            *aggressive_heldout_family()]


def seeds_of(rung: str, plant_kwargs: dict[str, Any] | None = None) -> tuple[int, ...]:
    """The evaluation seeds of a rung: five where something is drawn, else one."""
    random = rung in RANDOM_RUNGS or any(
        (plant_kwargs or {}).get(k) for k in EFFECT_RANDOM_KEYS)
    return RANDOM_SEEDS if random else (0,)


EFFECT_RANDOM_KEYS = ("mass_scale_range", "thrust_coeff_scale_range", "gust_std",
                      "position_noise_std", "velocity_noise_std", "noise_std")


def fly_one(job: tuple) -> dict[str, Any]:
    """One flight: (reference, rung, plant_kwargs, target label, trajectory, seed, env)."""
    import time

    from uav_track.control import make_reference
    from uav_track.evaluation import evaluate

    ref, rung, plant_kwargs, label, trajectory, seed, env = job
    policy = make_reference(ref, a_max=env["a_max"], dt=env["dt"], plant=rung,
                            plant_kwargs=plant_kwargs, envelope=env["envelope"])
    t0 = time.perf_counter()
    res = evaluate(policy, trajectory=trajectory, seed=seed, plant=rung,
                   plant_kwargs=plant_kwargs, **env)
    wall = time.perf_counter() - t0
    m = res.metrics
    return {"reference": ref, "rung": rung, "target": label, "seed": seed,
            "mean": float(m["pos_err_mean"]), "max": float(m["pos_err_max"]),
            "failure": m["failure"], "steps": len(res.log["t"]),
            "ms_per_step": 1e3 * wall / max(len(res.log["t"]), 1)}


def fly_all(jobs: Sequence[tuple], workers: int = 1,
            progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Every job of :func:`fly_one`, on ``workers`` processes (results in job order)."""
    out: list[dict[str, Any]] = []
    if workers > 1 and len(jobs) > 1:
        import multiprocessing

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as p:
            for row in p.map(fly_one, jobs):
                out.append(row)
                if progress:
                    progress(len(out), len(jobs))
        return out
    for job in jobs:
        out.append(fly_one(job))
        if progress:
            progress(len(out), len(jobs))
    return out


def ladder_jobs(references: Iterable[str], rungs: Iterable[str],
                env: dict[str, Any]) -> list[tuple]:
    """Every (reference, rung, target, seed) flight of the ladder tables."""
    return [(ref, rung, {}, label, traj, seed, env)
            for rung in rungs for ref in references for label, traj in targets()
            for seed in seeds_of(rung)]


def effect_jobs(references: Iterable[str], env: dict[str, Any]) -> list[tuple]:
    """Each effect of ``quadrotor_realistic`` alone on ``quadrotor``, on the paper helix."""
    return [(ref, "quadrotor", kwargs, name, "helix", seed, env)
            for name, kwargs in effects() for ref in references
            for seed in seeds_of("quadrotor", kwargs)]


def effects() -> list[tuple[str, dict[str, Any]]]:
    """(name, the plant arguments that turn it on over ``quadrotor``): what
    ``quadrotor_realistic`` adds, one group at a time, then all of it."""
    from uav_track.plants.vehicles import rung_kwargs

    base, full = rung_kwargs("quadrotor"), rung_kwargs("quadrotor_realistic")
    added = {k: v for k, v in full.items() if base.get(k) != v}
    groups = {
        "none (quadrotor)": (),
        "body-z drag": ("body_z_drag",),
        "induced lift": ("induced_lift",),
        "rate limits": ("body_rate_max",),
        "thrust averaging": ("thrust_average",),
        "per-hub rotor drag": ("hub_drag",),
        "parameter spread": tuple(k for k in added if k.endswith("_range")),
        "gusts": tuple(k for k in added if k.startswith("gust")),
        "sensing noise": ("position_noise_std", "velocity_noise_std"),
        "latency": ("latency_steps",),
    }
    rows = [(name, {k: added[k] for k in keys if k in added}) for name, keys in groups.items()]
    listed = {k for _, kw in rows for k in kw}
    if set(added) - listed:  # a new effect must get its own row
        raise ValueError(f"effects not in a group: {sorted(set(added) - listed)}")
    return rows + [("all (quadrotor_realistic)", added)]


def cell(rows: list[dict[str, Any]], key: str = "mean") -> str:
    """mean ± 95 % CI in mm over the completed flights, failures counted (of n)."""
    from uav_track.experiments.stats import fmt, mean_ci

    done = [1e3 * r[key] for r in rows if r["failure"] is None]
    failed = len(rows) - len(done)
    if not done:
        return f"all {len(rows)} failed"
    text = fmt(done[0]) if len(done) == 1 else mean_ci(done).format()
    n = f" (n={len(rows)})" if len(rows) > 1 else ""
    return text + (f", {failed} of {len(rows)} failed" if failed else n)


def table(rows: list[dict[str, Any]], by: str, columns: Sequence[str], column_key: str,
          references: Sequence[str], key: str = "mean") -> list[list[str]]:
    """Rows of (``by`` value, reference) with one cell per column."""
    out = []
    for value in dict.fromkeys(r[by] for r in rows):
        for ref in references:
            mine = [r for r in rows if r[by] == value and r["reference"] == ref]
            if mine:
                out.append([f"`{value}`" if by == "rung" else value, ref] + [
                    cell([r for r in mine if r[column_key] == c], key) for c in columns])
    return out


def markdown_sections(workers: int, flights: Path | None = None,
                      reuse: bool = False) -> list[str]:
    """The references on every rung and target, and each realistic effect alone. Every
    flight's row is written to ``flights`` (JSON); with ``reuse`` the rows are read from it
    instead of flown again (the page re-rendered)."""
    import json

    import numpy as np

    from uav_track.control import REFERENCES
    from uav_track.envs.config import EnvConfig
    from uav_track.names import PLANTS
    from uav_track.progress import progress_bar

    # The box on every rung, realistic flight's default airframe envelope included: one
    # envelope down the ladder, so the rungs' columns differ by their physics alone.
    env = {"a_max": EnvConfig.a_max, "dt": EnvConfig.dt, "obs_mode": "error", "envelope": "box"}
    bar = progress_bar(total=0, desc="flights", unit="flight")

    def tick(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    if reuse and flights is not None and flights.is_file():
        saved = json.loads(flights.read_text())
        ladder, effect = saved["ladder"], saved["effects"]
    else:
        ladder = fly_all(ladder_jobs(REFERENCES, PLANTS, env), workers, tick)
        effect = fly_all(effect_jobs(REFERENCES, env), workers, tick)
        if flights is not None:
            from uav_track.atomic import write_json

            flights.parent.mkdir(parents=True, exist_ok=True)
            write_json(flights, {"ladder": ladder, "effects": effect})
    bar.close()
    labels = [label for label, _ in targets()]
    solve = {ref: np.median([r["ms_per_step"] for r in ladder if r["reference"] == ref])
             for ref in REFERENCES}
    return [
        "## The classical yardsticks on every rung",
        "",
        "Position error after the first 5 s in **mm**, mean (± 95 % CI over seeds 0-4 on the "
        f"rungs that draw something per episode: {', '.join(RANDOM_RUNGS)}; seed 0 "
        "elsewhere), `evaluate(make_reference(NAME, plant=RUNG), trajectory=..., plant=RUNG, "
        "obs_mode=\"error\")`, a_max 2 m/s^2 (the box envelope), dt 0.05 s. A flight that "
        "left the box or crashed is counted in its cell, never averaged. `pd`: PD + FF (kp 9, "
        "kd 6); `pid`: the same plus ki 4 and anti-windup; both know no drag. The model-based "
        "references know the rung's nominal model only (`uav_track.control`). The aggressive "
        "targets are `aggressive_heldout` (`uav_track.targets.aggressive`: 1-5 m/s, up to 80 % "
        "of the airframe envelope), which the box envelope cannot fly: they show what a_max 2 "
        "costs.",
        "",
        md_table(["rung", "reference", *labels],
               table(ladder, "rung", labels, "target", REFERENCES)),
        "",
        "Max error (mm), same flights:",
        "",
        md_table(["rung", "reference", *labels],
               table(ladder, "rung", labels, "target", REFERENCES, key="max")),
        "",
        "Wall time per agent step of each reference's flights (median, ms; the plant's step "
        "included): " + ", ".join(f"`{r}` {v:.2f}" for r, v in solve.items()) + ".",
        "",
        "## What each effect of `quadrotor_realistic` costs",
        "",
        "Each effect alone on `quadrotor`, the paper helix, mean error (mm); five seeds where "
        "the effect draws something.",
        "",
        md_table(["effect", "reference", "helix"], effect_table_rows(effect, REFERENCES)),
        "",
    ]


def envelope_section() -> list[str]:
    """The airframe's actuator envelope, computed from the model."""
    import numpy as np

    from uav_track.plants import make_plant
    from uav_track.task.envelope import MIN_THRUST_FRACTION, THRUST_MARGIN, airframe_envelope

    e, plant = airframe_envelope(), make_plant("quadrotor", 0.05)
    p = plant.params
    t_max = len(p.rotor_xy) * p.thrust_max
    return [
        "## The actuator envelope (`envelope=\"airframe\"`)",
        "",
        "Derived from the model by `uav_track.task.envelope.airframe_envelope`: the specific "
        f"thrust f = a + g e_z may reach {THRUST_MARGIN:g} x 4 T_max / m = {THRUST_MARGIN:g} x "
        f"{t_max:.1f} N / {p.mass:g} kg = {e.f_max:.2f} m/s^2 (the rest keeps the attitude "
        "loop's torque authority), at least "
        f"{MIN_THRUST_FRACTION:g} g = {e.f_min:.2f} m/s^2, and tilt at most the inner loop's "
        f"{np.degrees(e.tilt_max):.0f} deg. So up to {e.up_max:.2f} m/s^2 up, "
        f"{e.down_max:.2f} down, and {e.horizontal_max:.2f} m/s^2 horizontally at zero "
        "vertical acceleration (g tan 40 deg). The paper's box, a_max 2 per axis, uses "
        f"{100 * 2 / e.horizontal_max:.0f} % of that horizontal reach and "
        f"{100 * 2 / e.up_max:.0f} % of the climb. Saturation keeps the vertical part first, "
        "then shrinks the horizontal part in its direction; the agent's normalised action "
        "maps onto the same set (`ThrustEnvelope.command`).",
        "",
    ]


def effect_table_rows(rows: list[dict], references) -> list[list[str]]:
    out = []
    for name, _ in effects():
        for ref in references:
            mine = [r for r in rows if r["target"] == name and r["reference"] == ref]
            out.append([name, ref, cell(mine)])
    return out
