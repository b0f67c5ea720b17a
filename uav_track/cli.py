"""The ``uav-track`` command line. It only parses arguments and calls the library."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from uav_track.plants import PLANTS
from uav_track.trajectories import TRAJECTORIES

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


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def format_metrics(metrics: dict, title: str) -> str:
    lines = [title, "-" * len(title)]
    for key, label, unit in METRIC_ROWS:
        if key in metrics:
            lines.append(f"{label:<32} {metrics[key]:>10.4f} {unit}")
    if metrics.get("failure"):
        lines.append(f"{'episode ended early':<32} {metrics['failure']:>10}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------- eval
def _add_eval(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "eval",
        help="fly a policy along a trajectory and report its tracking error",
        description=(
            "Fly POLICY along a trajectory (task 'track') and write log.npz, log.csv and "
            "metrics.json to --out. POLICY is 'reference' (the PD + feed-forward yardstick) "
            "or the path of a training checkpoint."
        ),
    )
    p.add_argument("policy", help="'reference' or a checkpoint file (.pt)")
    p.add_argument(
        "--trajectory",
        default="helix",
        choices=sorted(TRAJECTORIES),
        help="trajectory to fly (default: the paper's 60 s helix)",
    )
    p.add_argument("--plant", default="point_mass", choices=PLANTS, help="default: point_mass")
    p.add_argument("--seed", type=int, default=0, help="env seed (default 0)")
    p.add_argument(
        "--noise-std",
        type=float,
        default=None,
        help="process noise std in m/s^2 (default: the plant's own default)",
    )
    p.add_argument(
        "--settle-time",
        type=float,
        default=5.0,
        help="seconds excluded from the error statistics (default 5)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: runs/eval-<policy>-<trajectory>-<plant>)",
    )
    p.set_defaults(func=cmd_eval)


def _load_policy(spec: str, a_max: float):
    if spec == "reference":
        from uav_track.control import ReferenceController

        return ReferenceController(a_max=a_max), "reference"
    path = Path(spec)
    if not path.exists():
        raise CliError(f"policy {spec!r} is neither 'reference' nor an existing checkpoint file")
    try:
        from uav_track.training import load_agent
    except ImportError:
        raise CliError("this install has no trained agents (uav_track.training missing)") from None
    return load_agent(path), path.stem


def cmd_eval(args: argparse.Namespace) -> int:
    from uav_track.evaluation import evaluate

    policy, name = _load_policy(args.policy, a_max=2.0)
    plant_kwargs = {}
    if args.noise_std is not None:
        plant_kwargs["noise_std"] = args.noise_std
    result = evaluate(
        policy,
        trajectory=args.trajectory,
        plant=args.plant,
        seed=args.seed,
        settle_time=args.settle_time,
        plant_kwargs=plant_kwargs,
    )
    out = args.out or Path("runs") / f"eval-{name}-{args.trajectory}-{args.plant}"
    result.save(out)
    print(
        format_metrics(
            result.metrics,
            f"{name} on {args.trajectory} ({args.plant}), after {args.settle_time:g} s",
        )
    )
    print(f"log and metrics written to {out}/")
    return 0


# ---------------------------------------------------------------------------- train
ALGOS = ("qac", "ddpg", "cqac", "cddpg")


def parse_overrides(items: Sequence[str] | None) -> dict[str, dict]:
    """``--set`` items ``[agent.|env.]field=value`` into agent/env/train override dicts.

    Values are read as JSON where they parse (numbers, true/false, lists), else as strings.
    """
    import json

    out: dict[str, dict] = {"agent": {}, "env": {}, "train": {}}
    for item in items or ():
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise CliError(f"--set takes FIELD=VALUE (e.g. agent.actor_lr=3e-4), got {item!r}")
        scope, dot, name = key.partition(".")
        if not dot:
            scope, name = "train", key
        if scope not in out:
            raise CliError(f"--set {key}: prefix must be agent. or env. (or none), got {scope!r}")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        if isinstance(value, list):
            value = tuple(value)
        out[scope][name] = value
    return out


def _add_train(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train an agent (QAC, DDPG, CQAC, CDDPG) and write its run folder",
        description=(
            "Train an agent and write config.json, metrics.csv (one row per episode: the data "
            "of the paper's Fig. 6-9), eval_metrics.csv (periodic helix evaluations) and "
            "checkpoints/last.pt to --out. Any config field can be set with --set, e.g. "
            "--set agent.actor_lr=3e-4 --set env.max_episode_steps=600 --set eval_every=0. "
            "--resume DIR continues an interrupted run from its last checkpoint."
        ),
    )
    p.add_argument("--algo", default="cddpg", choices=ALGOS, help="default cddpg")
    p.add_argument("--plant", default="point_mass", choices=PLANTS, help="default point_mass")
    p.add_argument(
        "--preset",
        default="track",
        choices=("track", "paper"),
        help="track: tracking-oriented training (default); paper: the paper's "
        "catch episodes, paper reward and 9-D state",
    )
    p.add_argument("--seed", type=int, default=0, help="seeds env and agent (default 0)")
    p.add_argument("--steps", type=int, default=None, help="env steps to train (default 30000)")
    p.add_argument(
        "--obs-mode",
        choices=("paper", "error"),
        default=None,
        help="observation layout (default: the preset's)",
    )
    p.add_argument(
        "--reward",
        choices=("paper", "dense"),
        default=None,
        help="reward preset (default: the preset's)",
    )
    p.add_argument(
        "--num-envs",
        type=int,
        default=None,
        help="parallel point-mass envs in one numpy call (default 1; DDPG/CDDPG); updates "
        "stay one per env step unless --set agent.train_freq=N",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="FIELD=VALUE",
        help="override any config field (repeatable)",
    )
    p.add_argument(
        "--out", type=Path, default=None, help="run folder (default runs/<algo>-<plant>-seed<seed>)"
    )
    p.add_argument(
        "--resume",
        type=Path,
        metavar="RUN_DIR",
        default=None,
        help="continue the run in RUN_DIR (other options are taken from its config)",
    )
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=cmd_train)


def cmd_train(args: argparse.Namespace) -> int:
    from uav_track import training

    if args.resume is not None:
        if not (args.resume / "config.json").is_file():
            raise CliError(f"{args.resume} is not a run folder (no config.json)")
        result = training.resume(args.resume)
    else:
        over = parse_overrides(args.set)
        env = {"plant": args.plant, **over["env"]}
        if args.obs_mode:
            env["obs_mode"] = args.obs_mode
        if args.reward:
            env["reward"] = args.reward
        train_kw = dict(over["train"])
        if args.steps is not None:
            if args.steps < 1:
                raise CliError(f"--steps must be >= 1, got {args.steps}")
            train_kw["total_steps"] = args.steps
        if args.num_envs is not None:
            train_kw["num_envs"] = args.num_envs
        # --set seed=... / run_dir=... win over the flags' defaults, as --set documents.
        seed = train_kw.setdefault("seed", args.seed)
        out = args.out or Path("runs") / f"{args.algo}-{args.plant}-seed{seed}"
        train_kw.setdefault("run_dir", str(out))
        train_kw["progress"] = not args.no_progress
        try:
            config = training.default_config(
                args.algo, args.preset, agent=over["agent"], env=env, **train_kw
            )
        except TypeError as e:  # an override of the wrong type reached a dataclass
            raise CliError(f"bad --set value: {e}") from None
        result = training.train(config)
    final = result.final_eval
    print(f"trained {len(result.episodes)} episodes; run folder {result.run_dir}/")
    if final:
        print(format_metrics(final, f"final helix evaluation ({result.run_dir.name})"))
    return 0


# ---------------------------------------------------------------------------- video
def _add_video(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "video",
        help="render a tracking flight to mp4, headless",
        description=(
            "Fly POLICY along a trajectory and write an mp4 that plays in real time (the 60 s "
            "helix gives a 60 s video). Rendering is MuJoCo offscreen: MUJOCO_GL=egl by "
            "default, osmesa as the fallback."
        ),
    )
    p.add_argument("policy", help="'reference' or a checkpoint file (.pt)")
    p.add_argument(
        "--trajectory",
        default="helix",
        choices=sorted(TRAJECTORIES),
        help="default: the paper's 60 s helix",
    )
    p.add_argument("--plant", default="point_mass", choices=PLANTS, help="default: point_mass")
    p.add_argument("--fps", type=_positive_float, default=20.0, help="frames per second (20)")
    p.add_argument("--width", type=int, default=640, help="frame width in pixels (640)")
    p.add_argument("--height", type=int, default=480, help="frame height in pixels (480)")
    p.add_argument(
        "--camera",
        default="follow",
        choices=("follow", "overview", "track"),
        help="follow: keeps UAV and target in view (default); overview: the box",
    )
    p.add_argument("--seed", type=int, default=0, help="env seed (default 0)")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="mp4 path (default: runs/video-<policy>-<trajectory>-<plant>.mp4)",
    )
    p.set_defaults(func=cmd_video)


def cmd_video(args: argparse.Namespace) -> int:
    from uav_track.render import record_video

    policy, name = _load_policy(args.policy, a_max=2.0)
    out = args.out or Path("runs") / f"video-{name}-{args.trajectory}-{args.plant}.mp4"
    out.parent.mkdir(parents=True, exist_ok=True)
    info = record_video(
        policy,
        str(out),
        trajectory=args.trajectory,
        plant=args.plant,
        fps=args.fps,
        size=(args.width, args.height),
        camera=args.camera,
        label=name,
        seed=args.seed,
    )
    print(
        f"{info['frames']} frames ({info['video_seconds']:.1f} s of video) rendered at "
        f"{info['render_fps']:.1f} frames/s, written to {out}"
    )
    return 0


# ---------------------------------------------------------------------------- plot
def _labelled(items: Sequence[str] | None, what: str) -> dict[str, Path]:
    out: dict[str, Path] = {}
    for item in items or ():
        label, sep, path = item.partition("=")
        if not sep:
            label, path = Path(item).stem if Path(item).is_file() else Path(item).name, item
        p = Path(path)
        if not p.exists():
            raise CliError(f"{what} {path!r} does not exist")
        out[label] = p
    return out


def _add_plot(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="draw the paper's figures from training CSVs and evaluation logs",
        description=(
            "Draw the paper's figure set. --train gives Fig. 6-9 (rewards, steps per episode, "
            "time per step, total steps), --eval Fig. 10-15 (3-D helix, X/Y/Z tracks, errors, "
            "velocities), --accel Fig. 16-18 (accelerating helix). Each takes LABEL=PATH "
            "(a metrics.csv / log.npz or the folder holding it) and may repeat to overlay "
            "several algorithms or plants."
        ),
    )
    p.add_argument("--train", action="append", metavar="LABEL=PATH", help="training run")
    p.add_argument("--eval", action="append", metavar="LABEL=PATH", help="helix flight log")
    p.add_argument(
        "--accel", action="append", metavar="LABEL=PATH", help="accelerating-helix flight log"
    )
    p.add_argument("--format", default="png", choices=("png", "svg", "pdf"), help="default png")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("runs/figures"),
        help="output folder (default runs/figures)",
    )
    p.set_defaults(func=cmd_plot)


def cmd_plot(args: argparse.Namespace) -> int:
    from uav_track import plots

    train = _labelled(args.train, "training run")
    helix = _labelled(args.eval, "evaluation log")
    accel = _labelled(args.accel, "evaluation log")
    if not (train or helix or accel):
        raise CliError("nothing to plot: give --train, --eval and/or --accel")
    figs: dict = {}
    if train:
        figs.update(
            plots.training_figures({k: plots.read_metrics_csv(v) for k, v in train.items()})
        )
    if helix:
        figs.update(plots.tracking_figures({k: plots.read_log(v) for k, v in helix.items()}))
    if accel:
        figs.update(plots.accelerating_figures({k: plots.read_log(v) for k, v in accel.items()}))
    paths = plots.save_figures(figs, args.out, fmt=args.format)
    print(f"{len(paths)} figures written to {args.out}/")
    return 0


# ---------------------------------------------------------------------------- demo
DEMO_STEPS = 20_000


def _add_demo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="the main job: train CDDPG, fly the helix, write the video and the figures",
        description=(
            "Train CDDPG (default on the MuJoCo quadrotor), evaluate it and the reference "
            "controller on the paper's helix and accelerating helix, render the helix flight "
            "to mp4 and draw the paper's figures, all under --out."
        ),
    )
    p.add_argument("--algo", default="cddpg", choices=ALGOS, help="default cddpg")
    p.add_argument("--plant", default="quadrotor", choices=PLANTS, help="default quadrotor")
    p.add_argument(
        "--steps", type=int, default=DEMO_STEPS, help=f"training env steps (default {DEMO_STEPS})"
    )
    p.add_argument("--seed", type=int, default=0, help="default 0")
    p.add_argument("--fps", type=_positive_float, default=20.0, help="video fps (default 20)")
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="default runs/demo")
    p.add_argument("--no-video", action="store_true", help="skip the mp4")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    from uav_track import plots, training
    from uav_track.control import ReferenceController
    from uav_track.evaluation import evaluate

    if args.steps < 1:
        raise CliError(f"--steps must be >= 1, got {args.steps}")
    out: Path = args.out
    run_dir = out / f"train-{args.algo}"
    print(f"[1/4] training {args.algo.upper()} on the {args.plant} for {args.steps} steps")
    config = training.default_config(
        args.algo,
        "track",
        env={"plant": args.plant},
        total_steps=args.steps,
        seed=args.seed,
        run_dir=str(run_dir),
    )
    result = training.train(config)
    agent = result.agent

    print("[2/4] evaluating on the helix and the accelerating helix")
    logs: dict[str, dict] = {"helix": {}, "accelerating_helix": {}}
    table = []
    name = args.algo.upper()
    for policy, label in ((agent, name), (ReferenceController(), "reference")):
        for traj in logs:
            res = evaluate(policy, trajectory=traj, plant=args.plant, seed=args.seed)
            res.save(out / f"eval-{label.lower()}-{traj}")
            logs[traj][label] = res.log
            table.append((label, traj, res.metrics))
    for label, traj, m in table:
        print(format_metrics(m, f"{label} on {traj} ({args.plant})"))

    video = out / f"{args.algo}-helix-{args.plant}.mp4"
    if not args.no_video:
        print(f"[3/4] rendering the helix flight to {video}")
        from uav_track.render import record_video

        record_video(
            agent,
            str(video),
            trajectory="helix",
            plant=args.plant,
            fps=args.fps,
            label=f"{name} (after {args.steps} steps)",
            seed=args.seed,
        )
    print(f"[4/4] drawing the figures in {out / 'figures'}/")
    figs = plots.training_figures({name: plots.read_metrics_csv(run_dir / "metrics.csv")})
    figs.update(plots.tracking_figures(logs["helix"]))
    figs.update(plots.accelerating_figures(logs["accelerating_helix"]))
    plots.save_figures(figs, out / "figures")
    print(
        f"done: {out}/ holds the run, the logs, {'' if args.no_video else 'the video, '}"
        "and the figures"
    )
    return 0


# ---------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uav-track",
        description="Learn and evaluate UAV trajectory-tracking controllers "
        "(QAC, DDPG, CQAC, CDDPG) on a point mass or a MuJoCo quadrotor.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_train(sub)
    _add_eval(sub)
    _add_video(sub)
    _add_plot(sub)
    from uav_track import experiments  # light: torch and ray load only when a run starts

    experiments.add_cli_commands(sub)
    _add_demo(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (CliError, ValueError, OSError) as e:
        print(f"uav-track {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
