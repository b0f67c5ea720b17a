"""Reading back what runs and flights write: a run's metrics.csv and a flight's log.npz (with
the failure its metrics.json records), as arrays for the figures."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np


def read_metrics_csv(path: str | Path) -> dict[str, np.ndarray]:
    """A training ``metrics.csv`` as columns of floats."""
    path = Path(path)
    if path.is_dir():
        path = path / "metrics.csv"
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    # A run killed mid-write can leave a torn last row: drop it rather than draw garbage.
    while rows and (None in rows[-1].values() or None in rows[-1]):
        rows.pop()
    if not rows:
        raise ValueError(f"{path} has no episodes (no complete rows)")
    out = {}
    for key in rows[0]:
        try:
            out[key] = np.array([float(r[key]) for r in rows])
        except (TypeError, ValueError):
            continue  # a text column
    return out


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """An evaluation log (``log.npz``, or a folder holding one).

    When the ``metrics.json`` that :meth:`EvalResult.save` writes beside it is there, its
    ``failure`` (the cause, "" for a completed flight) is added as ``log["failure"]`` so the
    figures can tell a crashed flight from a completed one.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "log.npz"
    try:
        with np.load(path) as data:
            log = {k: data[k] for k in data.files}
    except OSError:
        raise
    except Exception as e:  # a torn .npz raises zip, EOF or value errors
        raise ValueError(f"{path} is not a readable flight log (truncated?): "
                         f"{type(e).__name__}") from None
    missing = {"t", "p", "v", "target_p", "target_v"} - set(log)
    if missing:
        raise ValueError(f"{path} is not an evaluation log: it lacks {sorted(missing)}")
    if "failure" not in log and path.name.endswith("log.npz"):
        failure = _recorded_failure(path.with_name(path.name[: -len("log.npz")] +
                                                   "metrics.json"))
        if failure is not None:
            log["failure"] = np.array(failure)
    return log


def _recorded_failure(path: Path) -> str | None:
    """The failure cause in a metrics.json ("" for none), or None when it says nothing."""
    try:
        failure = json.loads(path.read_text())["metrics"]["failure"]
    except (OSError, ValueError, KeyError, TypeError):
        return None  # absent, unreadable or silent: the log's length still tells
    return "" if failure is None else str(failure)
