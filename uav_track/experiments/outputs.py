"""Where a grid writes: every output path checked before any run starts, and the grid's lock.

``compare`` and ``reproduce`` write their runs, tables, figures and ``reproduce.json`` into
``--out`` and the results page with its CSV and ``figures/`` where ``--docs`` says. A path
that cannot be written (a file where a folder is needed, a folder where the page goes, no
write permission, inside a training run's folder) is refused by :func:`check_outputs` before
anything is written anywhere, so a bad path never costs a grid's training, nor leaves half a
report behind. :class:`GridLock` then makes the grid folder one command's: a second
``compare``/``reproduce`` on the same ``--out`` fails at once, naming the pid that holds it.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Iterable
from pathlib import Path

LOCK_FILE = ".lock"
"""The lock file of a run folder (:class:`uav_track.training.RunLock`) and of a grid folder."""
_RUN_MARKERS = ("config.json", "result.json", "error.json")
"""Files that, beside a lock file, make a folder a run's (training or grid run)."""


# ------------------------------------------------------------------------------ the lock
class GridLock:
    """One ``compare`` or ``reproduce`` per grid folder: ``fcntl.flock`` on ``<out>/.lock``,
    which holds the owner's pid, the mechanism of :class:`uav_track.training.RunLock` (so the
    two exclude each other on one folder). The kernel drops the lock when its process dies,
    so a killed grid's folder is simply taken over. Written here rather than by importing
    RunLock: that module loads torch, which the grid's driver otherwise never needs."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> GridLock:
        import fcntl

        self.folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            owner = os.read(fd, 64).decode(errors="replace").strip() or "another process"
            os.close(fd)
            if e.errno not in (errno.EAGAIN, errno.EACCES):  # no flock on this filesystem
                raise OSError(e.errno, f"cannot lock {self.path}: {e.strerror}") from None
            raise RuntimeError(
                f"{self.folder} is in use by pid {owner} (another compare or reproduce on "
                "this output folder?); wait for it to finish or stop it, or give another "
                "--out") from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing drops the flock
            self._fd = None

    def __enter__(self) -> GridLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def lock_holder(folder: str | Path) -> str | None:
    """The pid holding ``folder``'s lock (a run or a grid writing there), else None. Reads
    only: a shared flock on a read-only descriptor conflicts with the holder's exclusive one
    and writes nothing."""
    import fcntl

    try:
        fd = os.open(Path(folder) / LOCK_FILE, os.O_RDONLY)
    except OSError:  # no lock file: nobody has ever locked it
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return os.read(fd, 64).decode(errors="replace").strip() or "another process"
        return None
    finally:
        os.close(fd)  # drops our shared lock, if we got it


# ------------------------------------------------------------------------------ the checks
def is_run_folder(folder: Path) -> bool:
    """A training run's or a grid run's folder (its lock and config or record, or a
    checkpoint)."""
    if (folder / "checkpoints" / "last.pt").is_file():
        return True
    return (folder / LOCK_FILE).is_file() and any((folder / m).is_file() for m in _RUN_MARKERS)


def _existing_ancestor(path: Path) -> Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_folder(path: Path, what: str) -> None:
    """Raise ValueError unless ``path`` is a folder, or one can be made there and written."""
    if path.exists() and not path.is_dir():
        raise ValueError(f"{what} {path} is a file, not a folder")
    base = _existing_ancestor(path)
    if not base.is_dir():
        raise ValueError(f"{what} {path} cannot be made: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {path} cannot be written: no write permission on {base}")


def check_file(path: Path, what: str) -> None:
    """Raise ValueError unless a file can be (re)written at ``path``."""
    if path.is_dir():
        raise ValueError(f"{what} {path} is a folder, not a file")
    check_folder(path.parent, f"the folder of {what}")


def check_not_in_a_run(path: Path, what: str, own_runs: Iterable[Path] = ()) -> None:
    """Raise ValueError if ``path`` is, or is inside, a run's folder: an existing training
    or grid run's, or one of ``own_runs`` (this grid's, made or not yet)."""
    for run in own_runs:
        if path == run or run in path.parents:
            raise ValueError(f"{what} {path} is inside the grid's run folder {run}; put it "
                             "outside the runs")
    for folder in (path, *path.parents):
        if folder.is_dir() and is_run_folder(folder):
            where = "is a run's folder" if folder == path else f"is inside the run folder {folder}"
            raise ValueError(f"{what} {path} {where}; give a folder outside any run")


def check_outputs(out: str | Path, run_dirs: Iterable[str | Path], *,
                  files: Iterable[Path] = (), folders: Iterable[Path] = ()) -> None:
    """Check every path a grid writes before it runs (raises ValueError, writes nothing):
    ``out`` and the run folders, and the report's ``files`` and ``folders`` (absolute, or
    from the working directory). Outside ``out``, a folder another grid or run holds now is
    refused too: its page would be overwritten under it."""
    out = Path(out).resolve()
    runs = [Path(d).resolve() for d in run_dirs]
    check_folder(out, "the output folder")
    check_not_in_a_run(out, "the output folder")
    for run in runs:
        check_folder(run, "the run folder")
    for kind, paths in ((check_file, files), (check_folder, folders)):
        for path in paths:
            path = Path(path).resolve()
            what = "the file" if kind is check_file else "the folder"
            kind(path, what)
            check_not_in_a_run(path, what, runs)
            home = path.parent if kind is check_file else path
            if home != out and out not in home.parents:
                owner = lock_holder(home)
                if owner is not None:
                    raise ValueError(f"{what} {path} is in a folder in use by pid {owner}; "
                                     "wait for it to finish or write elsewhere")
