"""Running a grid: :func:`run_one` (train, fly, record) and :func:`run_grid` over a backend.

``"local"`` is a process pool (``spawn`` context, one worker per core, one torch thread each;
``workers=0`` runs in this process, for debugging); ``"ray"`` submits the same function as Ray
tasks (:mod:`uav_track.experiments.ray_backend`). Finished runs (result.json) are skipped, a
run cut mid-training continues from its checkpoint, a failed one is retried. Ctrl-C (or any
error in the driver) kills the local workers at once: the runs in flight stop at their last
checkpoint and the next call resumes them, to the records an uninterrupted grid writes.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from uav_track.experiments.grid import RunSpec
from uav_track.experiments.records import RunRecord, load_record
from uav_track.experiments.run import Done, crash_record, run_one

BACKENDS = ("local", "ray")
STOP_TIMEOUT_S = 5.0
"""How long a stopped grid waits for each killed worker to be gone (SIGKILL: at once)."""


# ------------------------------------------------------------------------------ local pool
def _worker_init(driver: int) -> None:
    # Before torch is imported in the worker: one thread per run, no oversubscription.
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"
    # Ctrl-C reaches the whole process group: the driver handles it, not each worker with a
    # traceback of its own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # tqdm's default lock is a named semaphore, which a worker the driver kills (Ctrl-C)
    # cannot unlink: Python then warns of a leak after "interrupted". A worker's bars are
    # off, so a thread lock does.
    from tqdm import tqdm

    tqdm.set_lock(threading.RLock())
    _die_with_parent(driver)


def _die_with_parent(driver: int) -> None:
    """Linux: the kernel kills this worker when the driver (pid ``driver``) dies, even by
    SIGKILL, so no orphan keeps training into a run folder another grid may write next."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the pool's own shutdown has to do
        return
    # The driver's pid comes from the driver: one read here could already be the reaper's,
    # had the driver died while this worker started, and prctl would then watch the reaper.
    if os.getppid() != driver:  # the driver died before prctl took effect
        os._exit(1)


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored in this block (main thread only; elsewhere Python delivers none)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _stop(pool: Any) -> None:
    """Stop the pool now: cancel the runs not started and kill the workers, so the runs in
    flight end at their last checkpoint (the next call resumes them) instead of the pool's
    own shutdown waiting for each to finish. A second Ctrl-C must not cut this short."""
    with _sigint_ignored():
        # The workers are the pool's private field: Python 3.11 has no public way to end
        # them (3.14's kill_workers).
        workers = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in workers:
            proc.kill()  # SIGKILL: checkpoints and records are atomic, a rerun resumes
        for proc in workers:
            proc.join(STOP_TIMEOUT_S)


def _run_local(todo: list[RunSpec], workers: int, done: Done) -> None:
    if workers == 0:
        for spec in todo:
            done(spec, run_one(spec))
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: a fresh interpreter per worker, so no torch thread pool inherited from a fork.
    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)),
                               mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=(os.getpid(),))
    try:
        # The workers start in submit(): with SIGINT ignored from birth, a Ctrl-C to the
        # process group while they import is the driver's alone, as it is once they run.
        with _sigint_ignored():
            futures = {pool.submit(run_one, spec): spec for spec in todo}
        for fut in as_completed(futures):
            spec = futures[fut]
            try:
                record = fut.result()
            except Exception as e:  # a worker died (e.g. BrokenProcessPool)
                record = crash_record(spec, e)
            done(spec, record)
    except BaseException:  # Ctrl-C, or the driver's own error: no run goes on without it
        _stop(pool)
        raise
    pool.shutdown()


# ------------------------------------------------------------------------------ a grid
@dataclass
class GridResult:
    """Records of every run of a grid (in grid order) and what this call did."""

    specs: list[RunSpec]
    records: list[RunRecord]
    executed: list[str] = field(default_factory=list)
    """Names of the runs this call ran (the others were already finished)."""
    skipped: list[str] = field(default_factory=list)

    @property
    def failed(self) -> list[RunRecord]:
        return [r for r in self.records if not r.ok]


def run_grid(
    specs: Sequence[RunSpec],
    *,
    backend: str = "local",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = False,
    retry_failed: bool = True,
) -> GridResult:
    """Run every unfinished run of ``specs`` and return all their records.

    ``workers``: local pool size (default one per core; 0 runs in this process) or the CPUs
    of a Ray instance started here. Finished runs (``result.json`` present) are skipped;
    failed ones (``error.json``) are run again unless ``retry_failed`` is False.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if workers is not None and not (isinstance(workers, int) and workers >= 0):
        raise ValueError(f"workers must be an int >= 0, got {workers!r}")
    if workers == 0 and backend == "ray":
        raise ValueError("workers=0 (run in this process) needs backend='local'")
    if ray_address is not None and backend != "ray":
        raise ValueError("ray_address needs backend='ray'")
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ValueError("the grid has duplicate runs")
    records = {s.name: load_record(s) for s in specs}
    todo = [s for s in specs if records[s.name].status == "missing"
            or (retry_failed and records[s.name].status == "failed")]
    result = GridResult(list(specs), [], skipped=[s.name for s in specs if s not in todo])

    from uav_track.progress import progress_bar

    bar = progress_bar(len(specs), "runs", "run", disable=not progress,
                       initial=len(specs) - len(todo))
    n_failed = 0

    def done(spec: RunSpec, record: RunRecord) -> None:
        nonlocal n_failed
        records[spec.name] = record
        result.executed.append(spec.name)
        n_failed += not record.ok
        bar.set_postfix_str(f"failed={n_failed}", refresh=False)
        bar.update(1)

    try:
        if todo:
            if backend == "local":
                _run_local(todo, default_workers() if workers is None else workers, done)
            else:
                from uav_track.experiments.ray_backend import run_ray

                run_ray(todo, workers, ray_address, done)
    finally:
        bar.close()
    result.records = [records[s.name] for s in specs]
    return result
