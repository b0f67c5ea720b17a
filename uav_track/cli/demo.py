"""``uav-track demo``: the main job, resumable at every stage."""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_track.cli.common import CliError, format_metrics, positive_float
from uav_track.names import ALGORITHMS, PLANTS

DEMO_STEPS = 20_000


def add_demo_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--algo", default="cddpg", choices=ALGORITHMS, help="default cddpg")
    p.add_argument("--plant", default="quadrotor", choices=PLANTS, help="default quadrotor")
    p.add_argument("--steps", type=int, default=DEMO_STEPS,
                   help=f"training env steps (default {DEMO_STEPS})")
    p.add_argument("--seed", type=int, default=0, help="default 0")
    p.add_argument("--fps", type=positive_float, default=20.0, help="video fps (default 20)")
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="default runs/demo")
    p.add_argument("--no-video", action="store_true", help="skip the mp4")


def cmd_demo(args: argparse.Namespace) -> int:
    from uav_track import training
    from uav_track.viz import plots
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
    config = training.default_config(args.algo, "tracking", env={"plant": args.plant},
                                     total_steps=args.steps, seed=args.seed,
                                     run_dir=str(run_dir))
    name = args.algo.upper()
    if (run_dir / "config.json").is_file():
        old = training.read_run_config(run_dir)
        changed = training.config_differences(config.to_dict(), old.to_dict())
        if changed:
            raise CliError(f"{run_dir} holds a demo run with other settings "
                           f"({', '.join(changed)}); choose another --out or remove it")
        print(f"[1/4] continuing the {name} run in {run_dir} (to {args.steps} steps)")
        result = training.resume(run_dir)
    else:
        print(f"[1/4] training {name} on the {args.plant} for {args.steps} steps")
        result = training.train(config)

    print("[2/4] evaluating on the helix and the accelerating helix")
    logs = _evaluate_all(result.agent, config, out, name)

    if not args.no_video:
        from uav_track.viz.video import record_video

        print(f"[3/4] rendering the helix flight to {video}")
        record_video(result.agent, str(video), trajectory="helix", fps=args.fps,
                     label=f"{name} (after {args.steps} steps)", seed=args.seed,
                     **config.env.env_kwargs())
    print(f"[4/4] drawing the figures in {out / 'figures'}/")
    figs = plots.training_figures({name: plots.read_metrics_csv(run_dir / "metrics.csv")})
    figs.update(plots.tracking_figures(logs["helix"]))
    figs.update(plots.accelerating_figures(logs["accelerating_helix"]))
    plots.save_figures(figs, out / "figures")
    print(f"done: {out}/ holds the run, the logs, {'' if args.no_video else 'the video, '}"
          "and the figures")
    return 0


def _evaluate_all(agent, config, out: Path, name: str) -> dict[str, dict]:
    """The actor alone, the agent as it acts (when its C-Net still counts) and both
    classical references, on both helices; prints the tables, returns the logs."""
    from uav_track.agents.pair import ACTOR_ALONE, PolicyPair
    from uav_track.control import make_reference
    from uav_track.evaluation import evaluate

    env = config.env.env_kwargs()
    pair = PolicyPair.of(agent)
    flyers = [(policy, f"{name} actor alone" if kind == ACTOR_ALONE
               else f"{name} actor + C-Net (beta {pair.beta:.2f})")
              for kind, policy in pair.flights(spent_hybrid=False)]
    flyers += [(make_reference("pd", a_max=env["a_max"], dt=env["dt"]), "PD+FF reference"),
               (make_reference("pid", a_max=env["a_max"], dt=env["dt"]), "PID+FF reference")]
    logs: dict[str, dict] = {"helix": {}, "accelerating_helix": {}}
    for policy, label in flyers:
        for traj in logs:
            res = evaluate(policy, trajectory=traj, seed=config.seed, **env)
            slug = label.split(" (")[0].lower().replace(" ", "-").replace("+", "")
            res.save(out / f"eval-{slug}-{traj}")
            logs[traj][label.split(" (")[0]] = res.log
            print(format_metrics(res.metrics, f"{label} on {traj} ({env['plant']})"))
    return logs
