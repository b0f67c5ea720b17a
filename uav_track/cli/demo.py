"""``uav-track demo``: the main job, resumable at every stage.

It trains the package's best measured preset at the demo's budget (:func:`demo_preset`:
``quick`` for DDPG and CDDPG) on the default rung, flies the actor alone (the learned
policy), the hybrid while its C-Net still counts, and three classical references on the
paper's helices, renders the actor alone's helix flight, draws the paper's figures, and
ends with a verdict. A rerun on a
finished run skips what has not changed: training, and the video and figures whose inputs
(the checkpoint, the options) are the same.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import textwrap
from pathlib import Path
from typing import Any

from uav_track.cli.common import CliError, format_metrics, positive_float
from uav_track.names import ALGORITHMS, DEFAULT_PLANT, PLANTS
from uav_track.training.presets import QUICK_STEPS

DEMO_STEPS = QUICK_STEPS  # the quick preset's budget
DEMO_EVALS = 5  # helix evaluations along the run (each costs a flight or two)
# The demo's yardsticks, by reference name (uav_track.control). The MPC, the strongest, flies
# where its extra (uav-track[mpc], CasADi) is installed: about 10 s of solves for both helices.
REFERENCES = {"pd": "PD+FF reference", "pid": "PID+FF reference",
              "pid_drag_lag": "PID+FF+drag/lag reference", "mpc": "MPC reference"}
MPC_MISSING = ("the MPC reference (the strongest) is not flown: it needs CasADi, pip install "
               "-e \".[mpc]\" (docs/quick/results.md measures it)")


def demo_references() -> dict[str, str]:
    """The references this install can fly: all four with CasADi, else the three PIDs."""
    from uav_track.control import installed_references

    return {k: REFERENCES[k] for k in installed_references()}

LEGEND = """\
What the demo prints:
  progress bar  ep = episodes so far, R = the last episode's return (reward summed; <= 0),
                d = its final distance to the target (m)
  r = 0.3 m     the paper's success radius; "time within r" is the fraction of the flight
                spent inside it
  settle 5 s    the first 5 s of each flight (the catch-up) are left out of the errors
  actor alone   the learned policy: the actor without the C-Net (what every verdict judges)
  hybrid        what CQAC/CDDPG fly while training: actor + beta x C-Net (beta decays to 0)
  PD+FF, PID+FF classical references (feed-forward of the target's acceleration), the
                yardsticks; PID+FF+drag/lag also feeds forward the vehicle's nominal
                drag and lag; MPC: a nonlinear model-predictive controller on the
                nominal model (the strongest; flown with the extra uav-track[mpc])"""


def add_demo_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--algo", default="cddpg", choices=ALGORITHMS, help="default cddpg")
    p.add_argument("--plant", default=DEFAULT_PLANT, choices=PLANTS,
                   help=f"default {DEFAULT_PLANT}")
    p.add_argument("--steps", type=int, default=DEMO_STEPS,
                   help=f"training env steps (default {DEMO_STEPS})")
    p.add_argument("--seed", type=int, default=0, help="default 0")
    p.add_argument("--fps", type=positive_float, default=20.0, help="video fps (default 20)")
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="default runs/demo")
    p.add_argument("--no-video", action="store_true", help="skip the mp4")


def demo_preset(algo: str) -> str:
    """The best measured preset at the demo's budget: ``quick`` where ``log_reward`` is the
    algorithm's best (DDPG, CDDPG), else the algorithm's default."""
    from uav_track.training import default_preset

    best = default_preset(algo)
    return "quick" if best == "log_reward" else best


def demo_config(args: argparse.Namespace, run_dir: Path) -> Any:
    """The demo's run: :func:`demo_preset` at ``--steps``, evaluated DEMO_EVALS times."""
    from uav_track import training

    preset = demo_preset(args.algo)
    return training.default_config(
        args.algo, preset, env={"plant": args.plant}, total_steps=args.steps, seed=args.seed,
        eval_every=max(args.steps // DEMO_EVALS, 1), run_dir=str(run_dir))


def cmd_demo(args: argparse.Namespace) -> int:
    from uav_track import training
    from uav_track.viz.video import check_video_args

    # Every option is checked before the minutes of training.
    if args.steps < 1:
        raise CliError(f"--steps must be >= 1, got {args.steps}")
    if args.seed < 0:
        raise CliError(f"--seed must be >= 0, got {args.seed}")
    out: Path = args.out
    video = out / f"{args.algo}-helix-{args.plant}.mp4"
    if not args.no_video:
        check_video_args(video, args.fps)
    run_dir = out / f"train-{args.algo}"
    config = demo_config(args, run_dir)
    name = args.algo.upper()
    print(LEGEND + "\n")
    if (run_dir / "config.json").is_file():
        old = training.read_run_config(run_dir)
        changed = training.config_differences(config.to_dict(), old.to_dict())
        if changed:
            raise CliError(f"{run_dir} holds a demo run with other settings "
                           f"({', '.join(changed)}); choose another --out or remove it")
        print(f"[1/4] continuing the {name} run in {run_dir} (to {args.steps} steps)")
        result = training.resume(run_dir)
    else:
        print(f"[1/4] training {name} ({demo_preset(args.algo)} preset, "
              f"{config.num_envs} envs) on the {args.plant} for {args.steps} steps")
        result = training.train(config)

    print("[2/4] evaluating on the helix and the accelerating helix")
    flights = _evaluate_all(result.agent, config, out, name)
    stamp = _stamp(run_dir, args)
    written = {run_dir: "the training run: config.json, metrics.csv (one row per episode), "
                        "eval_metrics.csv, checkpoints/last.pt (uav-track eval/video take it)"}
    written[out / "eval-*"] = (f"{len(flights['metrics'])} flights (who flew, which helix, "
                               "in the name): log.npz, log.csv, metrics.json each")
    if not args.no_video:
        _video(result.agent, video, config, args, name, stamp)
        written[video] = "the actor alone flying the paper helix, 60 s, real time"
    _figures(out, run_dir, flights["logs"], name, stamp)
    written[out / "figures"] = "the paper's figures (Fig. 6-18) for this run"
    print()
    print(summary(flights["metrics"], f"{name} actor alone", result.agent, written))
    return 0


def _slug(label: str) -> str:
    return (label.split(" (")[0].lower().replace(" ", "-").replace("+", "")
            .replace("/", "-"))  # "drag/lag" would be a folder


def _evaluate_all(agent, config, out: Path, name: str) -> dict[str, dict]:
    """The actor alone, the hybrid (while its C-Net still counts) and the classical
    references, on both helices; prints the tables, returns the logs and metrics."""
    from uav_track.agents.pair import ACTOR_ALONE, PolicyPair
    from uav_track.control import reference_for_env
    from uav_track.evaluation import evaluate

    env = config.env.env_kwargs()
    pair = PolicyPair.of(agent)
    flyers = [(policy, f"{name} actor alone" if kind == ACTOR_ALONE
               else f"{name} actor + C-Net (beta {pair.beta:.2f})")
              for kind, policy in pair.flights(spent_hybrid=False)]
    flyers += [(reference_for_env(name, env), label)
               for name, label in demo_references().items()]
    if "mpc" not in demo_references():
        print(MPC_MISSING)
    logs: dict[str, dict] = {"helix": {}, "accelerating_helix": {}}
    metrics: dict[tuple[str, str], dict] = {}
    for policy, label in flyers:
        for traj in logs:
            res = evaluate(policy, trajectory=traj, seed=config.seed, **env)
            res.save(out / f"eval-{_slug(label)}-{traj}")
            logs[traj][label.split(" (")[0]] = res.log
            metrics[(label.split(" (")[0], traj)] = res.metrics
            print(format_metrics(res.metrics, f"{label} on {traj} ({env['plant']})"))
    return {"logs": logs, "metrics": metrics}


def _stamp(run_dir: Path, args: argparse.Namespace) -> str:
    """What the video and figures are drawn from: the checkpoint's bytes and the options."""
    h = hashlib.sha256((run_dir / "checkpoints" / "last.pt").read_bytes())
    h.update(json.dumps({"fps": args.fps, "plant": args.plant, "seed": args.seed}).encode())
    return h.hexdigest()


def _unchanged(target: Path, stamp: str) -> bool:
    marker = target.parent / f".{target.name}.inputs"
    return target.exists() and marker.is_file() and marker.read_text() == stamp


def _mark(target: Path, stamp: str) -> None:
    from uav_track.atomic import atomic_path

    with atomic_path(target.parent / f".{target.name}.inputs") as tmp:
        tmp.write_text(stamp)


def _video(agent, video: Path, config, args, name: str, stamp: str) -> None:
    from uav_track.agents.pair import PolicyPair
    from uav_track.viz.video import record_video

    if _unchanged(video, stamp):
        print(f"[3/4] {video} is up to date (same checkpoint and options): not rendered again")
        return
    print(f"[3/4] rendering the actor alone's helix flight to {video}")
    record_video(PolicyPair.of(agent).actor, str(video), trajectory="helix", fps=args.fps,
                 label=f"{name} actor alone (after {args.steps} steps)", seed=args.seed,
                 **config.env.env_kwargs())
    _mark(video, stamp)


def _figures(out: Path, run_dir: Path, logs: dict, name: str, stamp: str) -> None:
    from uav_track.viz import plots

    folder = out / "figures"
    if _unchanged(folder, stamp):
        print(f"[4/4] {folder}/ is up to date (same checkpoint): not drawn again")
        return
    print(f"[4/4] drawing the figures in {folder}/")
    figs = {}
    if (run_dir / "metrics.csv").is_file():
        figs = plots.training_figures({name: plots.read_metrics_csv(run_dir / "metrics.csv")})
    else:  # too short a run for one whole episode in any env
        print("      no training episode finished, so Fig. 6-9 (per episode) are left out")
    figs.update(plots.tracking_figures(logs["helix"]))
    figs.update(plots.accelerating_figures(logs["accelerating_helix"]))
    plots.save_figures(figs, folder)
    _mark(folder, stamp)


def summary(metrics: dict[tuple[str, str], dict], learned: str, agent: Any,
            written: dict[Path, str]) -> str:
    """The verdict: the actor alone against every reference on the paper helix (and the
    accelerating one), beta's state, and every file written with what it holds."""
    lines = ["Summary", "-------"]
    if agent.comp is not None:
        if agent.beta > 0:
            lines.append(f"beta is {agent.beta:.2f} after {agent.steps} steps: the hybrid "
                         "still leans on the C-Net; the verdict judges the actor alone")
        else:
            lines.append(f"beta reached 0 by step {agent.steps} (decay over "
                         f"{agent.config.comp_decay_steps} steps): the agent flies its actor "
                         "alone")
    for traj in ("helix", "accelerating_helix"):
        mine = metrics[(learned, traj)]
        err = mine["pos_err_mean"]
        where = "the paper helix" if traj == "helix" else "the accelerating helix"
        if mine.get("failure"):
            lines.append(f"on {where}: the actor alone's flight ended early "
                         f"({mine['failure']}), mean error {err:.4f} m: it beats no reference")
        else:
            parts = []
            for ref in REFERENCES.values():
                if (ref, traj) not in metrics:
                    continue
                theirs = metrics[(ref, traj)]["pos_err_mean"]
                word = "beats" if err < theirs else "does not beat"
                parts.append(f"{word} {ref.split()[0]} ({theirs:.4f} m)")
            lines.append(f"on {where}: the actor alone, {err:.4f} m mean error, "
                         + ", ".join(parts[:-1]) + " and " + parts[-1])
        hybrid = [k for k in metrics if k[1] == traj and "C-Net" in k[0]]
        if hybrid:
            lines.append(f"  (the hybrid, as it trains: "
                         f"{metrics[hybrid[0]]['pos_err_mean']:.4f} m)")
    lines.append("files written:")
    lines += [f"  {path}: {what}" for path, what in written.items()]
    return "\n".join(textwrap.fill(line, 100, subsequent_indent="    ") for line in lines)
