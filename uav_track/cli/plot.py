"""``uav-track plot``: the paper's figures from training CSVs and flight logs."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from uav_track.cli.common import CliError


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


def add_plot_args(p: argparse.ArgumentParser) -> None:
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


def cmd_plot(args: argparse.Namespace) -> int:
    from uav_track.viz import plots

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
