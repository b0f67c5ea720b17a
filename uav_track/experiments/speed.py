"""Error against target speed: the learned actors and every classical reference on helices
flown ever faster, on one rung (docs/quick/speed.md, ``python scripts/speed_sweep.py``).

The helices are the paper's (radius 3 m about (5, 5)) at higher rates: 30 s long, climbing
6 m, entered from rest along a smoothstep clock so no speed asks for an infinite jerk at
t = 0. At 4.5 m/s the centripetal acceleration is 6.74 m/s^2, 82 % of the airframe's 8.23
m/s^2 horizontal reach (docs/plants.md), so the sweep ends where the envelope starts to
bind. Speeds, radius and duration were fixed before any flight was seen.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uav_track.experiments.stats import mean_ci
from uav_track.experiments.yardsticks import RANDOM_SEEDS

SPEEDS = (0.628, 1.0, 2.0, 3.0, 4.0, 4.5)  # m/s; 0.628 is the paper helix's pi/5
RADIUS = 3.0  # m
DURATION = 30.0  # s
CLIMB = 6.0 / DURATION  # m/s: z from 1.5 m to 7.5 m
Z0 = 1.5  # m


def sweep_helix(speed: float) -> Any:
    """The helix flown at ``speed`` m/s along its path, entered from rest (a ramp of
    ``max(1, speed)`` s keeps the entry's extra acceleration within 1.5 m/s^2)."""
    from uav_track.targets.shapes import SmoothStart
    from uav_track.targets.trajectories import Helix

    if not speed > CLIMB:
        raise ValueError(f"a sweep speed must be > the climb rate {CLIMB:g} m/s, got {speed!r}")
    omega = math.sqrt(speed * speed - CLIMB * CLIMB) / RADIUS  # speed along the path
    ramp = max(1.0, speed)
    # The clock lags the base by ramp / 2, so the base must last that much longer.
    turns = omega * (DURATION + ramp) / (2 * math.pi)
    base = Helix(radius=RADIUS, omega=omega, climb=CLIMB, z0=Z0, turns=turns)
    return SmoothStart(base, ramp=ramp, duration=DURATION)


def fly(policy_of: Any, speed: float, seed: int, env: dict[str, Any]) -> dict[str, Any]:
    """One flight of ``policy_of()`` (a fresh policy per flight: a PID starts afresh)."""
    from uav_track.evaluation import evaluate

    m = evaluate(policy_of(), trajectory=sweep_helix(speed), seed=seed, **env).metrics
    return {"speed": speed, "seed": seed, "mean": float(m["pos_err_mean"]),
            "max": float(m["pos_err_max"]), "chatter_accel": float(m["chatter_accel"]),
            "failure": m["failure"]}


def sweep(flyers: dict[str, Sequence[Any]], env: dict[str, Any],
          speeds: Sequence[float] = SPEEDS, seeds: Sequence[int] = RANDOM_SEEDS,
          progress: Any = None) -> list[dict[str, Any]]:
    """Rows of every flight: ``flyers`` maps a name to its policy factories (one per trained
    seed for a learned actor, one for a reference), each flown at every speed and eval seed."""
    rows = []
    for name, makers in flyers.items():
        for run, make in enumerate(makers):
            for speed in speeds:
                for seed in seeds:
                    rows.append({"flyer": name, "run": run, **fly(make, speed, seed, env)})
                    if progress is not None:
                        progress()
    return rows


def summarise(rows: list[dict[str, Any]], key: str = "mean") -> dict[tuple[str, float], dict]:
    """Per (flyer, speed): the mean over runs of each run's mean over its completed eval
    flights, its 95 % CI (over runs; over eval seeds for a lone reference), and failures."""
    out: dict[tuple[str, float], dict] = {}
    for name in dict.fromkeys(r["flyer"] for r in rows):
        mine = [r for r in rows if r["flyer"] == name]
        for speed in dict.fromkeys(r["speed"] for r in mine):
            flights = [r for r in mine if r["speed"] == speed]
            runs = sorted({r["run"] for r in flights})
            ok = [r for r in flights if r["failure"] is None]
            if len(runs) > 1:
                values = [np.mean([r[key] for r in ok if r["run"] == k])
                          for k in runs if any(r["run"] == k for r in ok)]
            else:
                values = [r[key] for r in ok]
            stat = mean_ci(values)
            out[(name, speed)] = {"mean": math.nan if stat.mean is None else stat.mean,
                                  "ci": math.nan if stat.ci95 is None else stat.ci95,
                                  "n": stat.n,
                                  "failed": len(flights) - len(ok), "flights": len(flights)}
    return out


def cell(s: dict[str, Any], scale: float = 1e3) -> str:
    if not s["n"]:
        return f"all {s['flights']} failed"
    text = f"{s['mean'] * scale:.3g}"
    if s["n"] > 1 and math.isfinite(s["ci"]):
        text += f" ± {s['ci'] * scale:.2g}"
    return text + (f", {s['failed']} of {s['flights']} failed" if s["failed"] else "")


def markdown(rows: list[dict[str, Any]], intro: str) -> str:
    """The page: mean error (mm), max error (mm) and chatter (m/s^2 per step) per speed."""
    speeds = list(dict.fromkeys(r["speed"] for r in rows))
    names = list(dict.fromkeys(r["flyer"] for r in rows))
    head = "| flyer | " + " | ".join(f"{v:g} m/s" for v in speeds) + " |"
    rule = "|---|" + "---|" * len(speeds)
    lines = [intro, ""]
    for key, title, scale in (("mean", "Mean position error (mm)", 1e3),
                              ("max", "Max position error (mm)", 1e3),
                              ("chatter_accel", "Chatter (m/s^2 per step)", 1.0)):
        table = summarise(rows, key)
        lines += [f"## {title}", "", head, rule]
        lines += ["| " + name + " | " + " | ".join(cell(table[(name, v)], scale) for v in speeds)
                  + " |" for name in names]
        lines.append("")
    return "\n".join(lines)


def figure(rows: list[dict[str, Any]], path: Path, title: str) -> Path:
    """Mean error against speed, log scale, one line per flyer (95 % CI as error bars)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = summarise(rows)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    markers = "os^vDP*X"
    for i, name in enumerate(dict.fromkeys(r["flyer"] for r in rows)):
        pts = [(v, s) for (n, v), s in table.items() if n == name and s["n"]]
        if not pts:
            continue
        v = [p[0] for p in pts]
        m = [p[1]["mean"] for p in pts]
        ci = [p[1]["ci"] if math.isfinite(p[1]["ci"]) else 0.0 for p in pts]
        ax.errorbar(v, m, yerr=ci, marker=markers[i % len(markers)], capsize=3, label=name,
                    linestyle="-" if i == 0 else "--")
        for (speed, s) in pts:
            if s["failed"]:
                ax.annotate(f"{s['failed']}/{s['flights']} failed", (speed, s["mean"]),
                            fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_yscale("log")
    ax.set_xlabel("target speed (m/s)")
    ax.set_ylabel("mean position error after 5 s (m)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
