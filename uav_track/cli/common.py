"""What the commands share: the one-line error, metric tables, and the policy to fly with
the env it was trained on."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uav_track.envs.config import EnvConfig
from uav_track.names import PLANTS, REFERENCES

METRIC_ROWS = (
    ("pos_err_mean", "mean composite position error", "m"),
    ("pos_err_rms", "RMS composite position error", "m"),
    ("pos_err_max", "max composite position error", "m"),
    ("pos_err_mean_x", "mean |x error|", "m"),
    ("pos_err_mean_y", "mean |y error|", "m"),
    ("pos_err_mean_z", "mean |z error|", "m"),
    ("vel_err_mean", "mean velocity error", "m/s"),
    ("frac_within_r", "fraction of time within r", ""),
)


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def name_of(kind: str):
    """An argparse ``type`` that maps a 0.1 spelling to today's name before ``choices``."""
    from uav_track.names import canonical

    def parse(text: str) -> str:
        return canonical(kind, text)

    parse.__name__ = kind
    return parse


def _finite_float(text: str, positive: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
        raise argparse.ArgumentTypeError(
            f"must be a finite number {'>' if positive else '>='} 0, got {text}")
    return value


def positive_float(text: str) -> float:
    return _finite_float(text, positive=True)


def non_negative_float(text: str) -> float:
    return _finite_float(text, positive=False)


def format_metrics(metrics: dict, title: str) -> str:
    lines = [title, "-" * len(title)]
    for key, label, unit in METRIC_ROWS:
        if key in metrics:
            lines.append(f"{label:<32} {metrics[key]:>10.4f} {unit}")
    if metrics.get("failure"):
        lines.append(f"{'episode ended early':<32} {metrics['failure']:>10}")
    return "\n".join(lines)


def add_env_options(p: argparse.ArgumentParser) -> None:
    """The env options of ``eval`` and ``video``: for a checkpoint they default to the run's
    own and may only differ from it with --override."""
    # A reference flies the env's defaults (EnvConfig's).
    p.add_argument("--plant", default=None, choices=PLANTS,
                   help=f"plant (default: the run's; {EnvConfig.plant} for a reference)")
    p.add_argument("--a-max", type=positive_float, default=None,
                   help=f"action scale in m/s^2 (default: the run's; {EnvConfig.a_max:g} for "
                        "a reference)")
    p.add_argument("--dt", type=positive_float, default=None,
                   help=f"agent step in s (default: the run's; {EnvConfig.dt:g} for a "
                        "reference)")
    p.add_argument("--noise-std", type=float, default=None,
                   help="point-mass process noise in m/s^2 (default: the run's, or the plant's)")
    p.add_argument("--reference", default="pd", choices=REFERENCES,
                   help="for POLICY 'reference': pd (PD + feed-forward, default), pid, "
                        "pid_drag_lag (PID + FF with the plant's nominal drag and lag), "
                        "mpc (nonlinear MPC; needs uav-track[mpc])")
    p.add_argument("--override", action="store_true",
                   help="fly a checkpoint on an env other than the one it was trained on")


@dataclass
class FlightSetup:
    """A policy, its name for output files, and the env arguments to fly it with."""

    policy: Any
    name: str
    env: dict[str, Any]
    notes: list[str] = field(default_factory=list)
    actor_alone: Any = None  # a compensated agent's actor without the C-Net, or None

    def describe(self) -> str:
        e = self.env
        extra = f", plant_kwargs={e['plant_kwargs']}" if e.get("plant_kwargs") else ""
        return (f"flying {self.name} on plant={e['plant']}, a_max={e['a_max']:g} m/s^2, "
                f"dt={e['dt']:g} s, obs_mode={e['obs_mode']}{extra}")


def plant_noise_std(plant: str, dt: float, plant_kwargs: dict[str, Any]) -> float:
    """The process noise (m/s^2) ``plant`` flies with: ``plant_kwargs``' noise_std, else the
    rung's own default (read from the plant it builds, so it is the plant's word)."""
    if "noise_std" in plant_kwargs:
        return plant_kwargs["noise_std"]
    from uav_track.plants import make_plant

    return make_plant(plant, dt, **plant_kwargs).noise_std


def resolve_flight(args: argparse.Namespace) -> FlightSetup:
    """POLICY ('reference' or a checkpoint/run folder) with the env to fly it on: a
    checkpoint's own training env, unless options given with --override change it."""
    asked = {"plant": args.plant, "a_max": args.a_max, "dt": args.dt,
             "noise_std": args.noise_std}
    if args.policy == "reference":
        from uav_track.control import ReferenceController, make_reference

        given = {k: v for k, v in asked.items() if v is not None and k != "noise_std"}
        env = EnvConfig(**given, obs_mode=ReferenceController.obs_mode).env_kwargs()
        if args.noise_std is not None:
            env["plant_kwargs"] = {"noise_std": args.noise_std}
        policy = make_reference(args.reference, a_max=env["a_max"], dt=env["dt"],
                                plant=env["plant"], plant_kwargs=env.get("plant_kwargs"),
                                envelope=env["envelope"])
        return FlightSetup(policy, f"reference-{args.reference}", env)
    path = Path(args.policy)
    if not path.exists():
        raise CliError(f"policy {args.policy!r} is neither 'reference' nor an existing "
                       "checkpoint file or run folder")
    from uav_track.training import load_run

    run = load_run(path)
    env = run.env.env_kwargs()
    # The values the run really flew: the plant's default noise when its config set none.
    trained = {"plant": env["plant"], "a_max": env["a_max"], "dt": env["dt"],
               "noise_std": plant_noise_std(env["plant"], env["dt"], env["plant_kwargs"])}
    changed = {k: v for k, v in asked.items() if v is not None and v != trained[k]}
    if changed and not args.override:
        given = ", ".join(f"--{k.replace('_', '-')} {v:g}" if isinstance(v, float)
                          else f"--{k.replace('_', '-')} {v}" for k, v in changed.items())
        was = ", ".join(f"{k}={trained[k]}" for k in changed)
        raise CliError(f"{path} was trained with {was}; {given} contradicts it (add "
                       "--override to fly it there anyway)")
    notes = [f"override: {k} {trained[k]} -> {v}" for k, v in changed.items()]
    if "plant" in changed:
        env = run.env.env_kwargs(plant=changed["plant"])
    for key in ("a_max", "dt"):
        if key in changed:
            env[key] = changed[key]
    if args.noise_std is not None:  # also when it only restates the run's: another plant's
        # default may differ (a point-mass run's 0.1 flown on a quadrotor rung)
        env["plant_kwargs"] = {**env["plant_kwargs"], "noise_std": args.noise_std}
    run_name = (path.name if path.is_dir() else
                f"{path.parent.parent.name}-{path.stem}" if path.parent.name == "checkpoints"
                else path.stem)
    from uav_track.agents.pair import PolicyPair

    pair = PolicyPair.of(run.agent)
    # A spent hybrid flies as its actor alone: one flight then says all.
    actor = pair.actor if pair.beta > 0 else None
    return FlightSetup(run.agent, run_name, env, notes, actor)
