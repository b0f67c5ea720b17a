"""``uav-track eval`` and ``uav-track video``: fly a policy on the env it was trained on."""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_track.cli.common import (
    CliError,
    add_env_options,
    format_metrics,
    name_of,
    non_negative_float,
    positive_float,
    resolve_flight,
)
from uav_track.names import CAMERAS
from uav_track.targets.trajectories import TRAJECTORIES


def _add_flight_args(p) -> None:
    p.add_argument("policy", help="'reference' or a checkpoint file (.pt) or run folder")
    p.add_argument("--trajectory", default="helix", choices=sorted(TRAJECTORIES),
                   help="trajectory to fly (default: the paper's 60 s helix)")
    add_env_options(p)
    p.add_argument("--seed", type=int, default=0, help="env seed (default 0)")


def add_eval_args(p: argparse.ArgumentParser) -> None:
    _add_flight_args(p)
    p.add_argument("--settle-time", type=non_negative_float, default=5.0,
                   help="seconds excluded from the error statistics (default 5)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: runs/eval-<run>-<trajectory>-<plant>)")


def cmd_eval(args: argparse.Namespace) -> int:
    from uav_track.evaluation import evaluate

    flight = resolve_flight(args)
    print(flight.describe())
    for note in flight.notes:
        print(note)
    plant = flight.env["plant"]
    result = evaluate(flight.policy, trajectory=args.trajectory, seed=args.seed,
                      settle_time=args.settle_time, **flight.env)
    out = args.out or Path("runs") / f"eval-{flight.name}-{args.trajectory}-{plant}"
    result.save(out)
    title = f"{flight.name} on {args.trajectory} ({plant}), {measured_window(result)}"
    if flight.actor_alone is not None:
        title += f", actor + C-Net (beta {flight.policy.beta:.2f})"
    print(format_metrics(result.metrics, title))
    if flight.actor_alone is not None:
        alone = evaluate(flight.actor_alone, trajectory=args.trajectory, seed=args.seed,
                         settle_time=args.settle_time, **flight.env)
        alone.save(out, prefix="actor-")
        title = f"{flight.name}, actor alone (no C-Net)"
        if alone.meta["measured_from"] != args.settle_time:
            title += f", {measured_window(alone)}"
        print(format_metrics(alone.metrics, title))
    print(f"log and metrics written to {out}/")
    return 0


def measured_window(result) -> str:
    """What a flight's error statistics cover, for its table's title: "after 5 s", or the
    whole flight when it ended (left the box) before the settle time."""
    settle = result.meta["settle_time"]
    if result.meta["measured_from"] == settle:
        return f"after {settle:g} s"
    return (f"over all {result.log['t'][-1]:g} s it flew (it ended before the {settle:g} s "
            "settle time)")


def add_video_args(p: argparse.ArgumentParser) -> None:
    _add_flight_args(p)
    p.add_argument("--fps", type=positive_float, default=20.0, help="frames per second (20)")
    p.add_argument("--width", type=int, default=640, help="frame width in pixels (640)")
    p.add_argument("--height", type=int, default=480, help="frame height in pixels (480)")
    p.add_argument("--camera", default="follow", choices=CAMERAS, type=name_of("camera"),
                   help="follow: keeps UAV and target in view (default); overview: the box")
    p.add_argument("--out", type=Path, default=None,
                   help="mp4 path (default: runs/video-<run>-<trajectory>-<plant>.mp4)")


def cmd_video(args: argparse.Namespace) -> int:
    from uav_track.viz.gl import check_render_backend
    from uav_track.viz.video import check_video_args, record_video

    if args.out is not None:
        check_video_args(args.out, args.fps)
    check_render_backend()  # before any output: a machine that cannot render says so first
    flight = resolve_flight(args)
    print(flight.describe())
    for note in flight.notes:
        print(note)
    plant = flight.env["plant"]
    out = args.out or Path("runs") / f"video-{flight.name}-{args.trajectory}-{plant}.mp4"
    if out.is_dir():
        raise CliError(f"--out {out} is a folder; give the mp4 file's path")
    info = record_video(flight.policy, str(out), trajectory=args.trajectory, fps=args.fps,
                        size=(args.width, args.height), camera=args.camera, label=flight.name,
                        seed=args.seed, **flight.env)
    print(f"{info['frames']} frames ({info['video_seconds']:.1f} s of video) rendered at "
          f"{info['render_fps']:.1f} frames/s, written to {out}")
    return 0
