"""The run folder's files: CSV rows, atomic writes, the checkpoint and the writer's lock."""

from __future__ import annotations

import csv
import errno
import os
from pathlib import Path
from typing import Any

import torch

from uav_track.atomic import atomic_path, remove_stale_temps

CHECKPOINT_FORMAT = 2
"""2: one payload for any number of envs (the vector env's whole state), the run's config
with the agent. 1 (before 0.2) held either an env RNG or a vector env's arrays."""


def append_csv(path: Path, fields: tuple[str, ...], row: dict[str, Any]) -> None:
    new = not path.exists()
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        if new:
            w.writeheader()
        w.writerow(row)


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """Rows of a metrics CSV as dicts of strings (empty list if the file is missing)."""
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def truncate_csv(path: Path, fields: tuple[str, ...], n_rows: int) -> None:
    rows = read_csv(path)[:n_rows]
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def atomic_torch_save(obj: Any, path: Path) -> None:
    """``torch.save`` through :func:`atomic_path`; a full disk is a one-line OSError and the
    last good file stays."""
    try:
        with atomic_path(path) as tmp:
            torch.save(obj, tmp)
    except (OSError, RuntimeError) as e:
        full = isinstance(e, OSError) and e.errno == errno.ENOSPC or "No space" in str(e) \
            or "enforce fail" in str(e)
        why = "the disk is full" if full else f"{type(e).__name__}: {str(e).splitlines()[0]}"
        raise OSError(errno.ENOSPC if full else errno.EIO,
                      f"cannot write {path} ({why}); the previous checkpoint is kept") from None


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoints" / "last.pt"
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        # Our own file with numpy RNG states and arrays inside, so not weights_only.
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # torch raises many types for a torn or foreign file
        raise ValueError(f"{path} is not a readable uav-track checkpoint (truncated or "
                         f"corrupt?): {type(e).__name__}: {str(e).splitlines()[0]}") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        found = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        if isinstance(found, int) and found < CHECKPOINT_FORMAT:
            raise ValueError(f"{path} is a checkpoint of format {found}, written by uav-track "
                             f"before 0.2; this version reads format {CHECKPOINT_FORMAT} only "
                             "(retrain, or load it with uav-track 0.1)")
        raise ValueError(f"{path} is not a uav-track checkpoint of format {CHECKPOINT_FORMAT} "
                         f"(found {found!r})")
    return ckpt


class RunLock:
    """One writer per run folder: an OS lock (``fcntl.flock``) on ``.lock``, which holds
    the owner's pid. The kernel drops the lock when its process dies, so a stale lock file
    from a killed run is simply taken over, and so are the temp files a writer killed
    mid-save left behind (removed on acquisition when their writer is dead)."""

    def __init__(self, run_dir: Path) -> None:
        self.path = Path(run_dir) / ".lock"
        self._fd: int | None = None

    def acquire(self) -> RunLock:
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            owner = os.read(fd, 64).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise RuntimeError(f"run folder {self.path.parent} is in use by pid {owner}; wait "
                               "for it to finish or stop it") from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._fd = fd
        for folder in (self.path.parent, self.path.parent / "checkpoints"):
            remove_stale_temps(folder, own=True)
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing drops the flock
            self._fd = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()
