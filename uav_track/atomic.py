"""Atomic file writes: a temp file beside the target, renamed over it only when complete.

A kill at any moment leaves the old file or the new one, never a torn one; a failure (a full
disk, an exception while writing) removes the temp file and keeps the old one.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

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


def strict_json(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None, so ``json.dumps(...,
    allow_nan=False)`` writes valid JSON (no ``Infinity``/``NaN``); :func:`nonfinite_keys`
    says which were replaced."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict_json(v) for v in obj]
    if hasattr(obj, "item") and getattr(obj, "ndim", None) == 0:  # numpy scalars
        return strict_json(obj.item())
    return obj


def nonfinite_keys(obj: Any, prefix: str = "") -> dict[str, str]:
    """Dotted keys of ``obj`` holding a non-finite float, each with its value spelled out
    ("inf", "-inf", "nan"): what :func:`strict_json` turned into null."""
    out: dict[str, str] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(nonfinite_keys(v, f"{prefix}{k}."))
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            out.update(nonfinite_keys(v, f"{prefix}{i}."))
    else:
        if hasattr(obj, "item") and getattr(obj, "ndim", None) == 0:
            obj = obj.item()
        if isinstance(obj, float) and not math.isfinite(obj):
            out[prefix.rstrip(".")] = repr(obj)
    return out


def dumps_json(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``obj``: non-finite floats become null and, for a dict, a
    ``"nonfinite"`` field names each one and its value, so a reader knows why it is null."""
    bad = nonfinite_keys(obj)
    clean = strict_json(obj)
    if bad and isinstance(clean, dict):
        clean = {**clean, "nonfinite": bad}
    return json.dumps(clean, allow_nan=False, **kwargs)


def write_json(path: str | Path, obj: Any, indent: int | None = 2) -> None:
    """:func:`dumps_json` of ``obj`` written atomically to ``path`` (with a final newline)."""
    write_text(path, dumps_json(obj, indent=indent) + "\n")
