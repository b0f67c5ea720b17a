"""Atomic file writes: a temp file beside the target, renamed over it only when complete.

A kill at any moment leaves the old file or the new one, never a torn one; a failure (a full
disk, an exception while writing) removes the temp file and keeps the old one.
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterator
from pathlib import Path

# The temp name of atomic_path: ".<stem>.<writer pid>.tmp<suffix>".
_TEMP_NAME = re.compile(r"\..+\.(\d+)\.tmp(\.[^.]+)?")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temp path with ``path``'s suffix (writers that pick a format by it still work),
    renamed over ``path`` (fsynced) when the block succeeds and removed when it fails."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def temp_writer(path: Path) -> int | None:
    """The pid that wrote ``path`` if it is a temp file of :func:`atomic_path`."""
    m = _TEMP_NAME.fullmatch(path.name)
    return int(m.group(1)) if m else None


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (OSError, OverflowError):  # another user's process, or a pid we cannot check
        return True
    return True


def remove_stale_temps(folder: str | Path, own: bool = False) -> list[Path]:
    """Remove the temp files of :func:`atomic_path` in ``folder`` (not below it) whose writer
    is dead: a SIGKILL mid-write leaves one behind, as large as the file it was writing.
    With ``own`` this process's temps go too (a caller that holds the folder's lock and has
    not written yet: a pid reused after a kill would otherwise keep the file forever).
    Returns the removed paths."""
    removed = []
    try:
        entries = list(Path(folder).iterdir())
    except (FileNotFoundError, NotADirectoryError):
        return removed
    for path in entries:
        pid = temp_writer(path)
        if pid is None or not path.is_file() or (pid_alive(pid) and
                                                 not (own and pid == os.getpid())):
            continue
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed.append(path)
    return removed


def remove_stale_temps_below(folder: str | Path) -> list[Path]:
    """:func:`remove_stale_temps` in ``folder`` and every folder below it (a run's eval/
    flights, a report's figures/)."""
    removed = []
    for here, _, _ in os.walk(folder):
        removed += remove_stale_temps(here)
    return removed


def fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # platforms without directory handles
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_text(path: str | Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
