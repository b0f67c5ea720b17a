"""Time the Quickstart's main job (``uav-track demo``) on this machine and write the figure
the README quotes.

Runs ``uav-track demo`` in a fresh temporary folder (the install step is not timed), then
once more on the finished demo (what a rerun costs), writes
runs/bench/quickstart.json and replaces the text between ``<!-- quickstart-minutes -->`` and
``<!-- /quickstart-minutes -->`` in README.md with the measured minutes.

    python scripts/time_quickstart.py            # time it and update README.md
    python scripts/time_quickstart.py --no-readme
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def write_readme_figure(marker: str, text: str) -> int:
    """Put ``text`` between ``<!-- marker -->`` and ``<!-- /marker -->`` in README.md (also
    used by install_size.py); 1 if the README has no such marker."""
    readme = ROOT / "README.md"
    body = readme.read_text()
    mark = re.compile(f"(<!-- {marker} -->)(.*?)(<!-- /{marker} -->)", re.S)
    if not mark.search(body):
        print(f"README.md has no {marker} marker; left alone", file=sys.stderr)
        return 1
    readme.write_text(mark.sub(lambda m: m.group(1) + text + m.group(3), body))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--no-readme", action="store_true", help="do not update README.md")
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "quickstart.json")
    p.add_argument("--keep", type=Path, default=None,
                   help="copy the demo's folder here (video, figures, logs)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        demo = Path(tmp) / "demo"
        walls = []
        for _ in range(2):  # the first run, then a rerun of the finished demo
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "uav_track.cli", "demo", "--out", str(demo)],
                           check=True, cwd=tmp, env={**os.environ, "PYTHONUNBUFFERED": "1"})
            walls.append(time.perf_counter() - t0)
        if args.keep is not None:  # to look at the video and figures
            shutil.rmtree(args.keep, ignore_errors=True)
            shutil.copytree(demo, args.keep)
    wall, rerun = walls
    result = {"command": "uav-track demo", "wall_s": wall, "rerun_s": rerun,
              "cpus": os.cpu_count(), "machine": platform.processor() or platform.machine(),
              "python": platform.python_version()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    minutes = f"about {round(wall / 60)} minutes on {os.cpu_count()} CPU cores"
    print(f"uav-track demo: {wall:.0f} s ({minutes}); a rerun of the finished demo: "
          f"{rerun:.0f} s")
    return 0 if args.no_readme else write_readme_figure("quickstart-minutes", minutes)


if __name__ == "__main__":
    sys.exit(main())
