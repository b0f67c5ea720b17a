"""The Ray backend of :func:`~uav_track.experiments.runners.run_grid`: the same
:func:`~uav_track.experiments.run.run_one` as Ray tasks (``ray.remote`` / ``ray.wait`` /
``ray.get``) on a local instance or the cluster at ``address``.

Two checks come first, so a grid neither hangs nor loses runs: a ``HOST:PORT`` address must
answer within :data:`CONNECT_TIMEOUT_S` (Ray itself retries for minutes, printing C++
warnings), and every node must see the output folder (the driver writes a probe file there
and a task on each node reads it back), since the runs write their folders where they run and
the tables and figures read them on the driver. uav-track must be installed on every node.
Ray is imported only when a grid runs on it.
"""

from __future__ import annotations

import os
import socket
import uuid
from pathlib import Path

from uav_track.experiments.grid import RunSpec
from uav_track.experiments.records import RESULT_FILE
from uav_track.experiments.run import Done, crash_record, run_one, save_record

CONNECT_TIMEOUT_S = 10.0
"""How long a cluster address may take to accept a connection."""
PROBE_TIMEOUT_S = 60.0
"""How long the filesystem probe tasks may take (they wait for a free worker)."""
MAX_RETRIES = 3
"""Times Ray reruns a run whose worker process died (Ray's own default, made explicit); after
that the run comes back as a failed record naming the crash."""


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ImportError("backend='ray' needs Ray: pip install 'uav-track[ray]'") from None
    return ray


def check_address(address: str | None) -> None:
    """Raise ConnectionError unless ``address`` (else RAY_ADDRESS) answers, if it names a host.

    "auto", "local" and no address are left to Ray, which fails fast on them.
    """
    address = address or os.environ.get("RAY_ADDRESS")
    if not address or address in ("auto", "local"):
        return
    host, _, port = address.split("://", 1)[-1].rpartition(":")
    if not (host and port.isdigit()):
        raise ValueError(f"Ray address {address!r} is not HOST:PORT, ray://HOST:PORT or 'auto'")
    try:
        socket.create_connection((host.strip("[]"), int(port)), CONNECT_TIMEOUT_S).close()
    except OSError as e:
        reason = e.strerror or type(e).__name__
        raise ConnectionError(f"no Ray cluster answers at {address} ({reason}); check the "
                              "address, or start one with `ray start --head`") from None


def _read_probe(path: str) -> str | None:
    try:
        return Path(path).read_text()
    except OSError:
        return None


def check_shared_filesystem(ray, folder: Path) -> None:
    """Raise OSError unless a task on every alive node reads the probe file written here."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    folder.mkdir(parents=True, exist_ok=True)
    token = uuid.uuid4().hex
    probe = folder / f".ray_probe.{token}"
    probe.write_text(token)
    try:
        read = ray.remote(num_cpus=0)(_read_probe)
        nodes = {n["NodeID"]: n.get("NodeManagerAddress", n["NodeID"])
                 for n in ray.nodes() if n.get("Alive")}
        refs = {read.options(scheduling_strategy=NodeAffinitySchedulingStrategy(
            node_id, soft=False)).remote(str(probe)): host for node_id, host in nodes.items()}
        try:
            texts = ray.get(list(refs), timeout=PROBE_TIMEOUT_S)
        except ray.exceptions.GetTimeoutError:
            raise OSError(f"the Ray workers did not answer the filesystem probe within "
                          f"{PROBE_TIMEOUT_S:.0f} s (no free worker on some node?)") from None
        got = dict(zip(refs.values(), texts, strict=True))
    finally:
        probe.unlink(missing_ok=True)
    blind = sorted(host for host, text in got.items() if text != token)
    if blind:
        raise OSError(f"Ray node(s) {', '.join(blind)} do not see {folder}: put the output "
                      "folder on a filesystem every node mounts at the same path")


def _grid_folder(todo: list[RunSpec]) -> Path:
    return Path(os.path.commonpath([s.run_dir for s in todo]))


def run_ray(todo: list[RunSpec], workers: int | None, address: str | None, done: Done) -> None:
    """Run ``todo`` as Ray tasks, calling ``done`` with each record as it comes back."""
    ray = _import_ray()
    from ray.exceptions import RayError

    started = False
    if not ray.is_initialized():
        check_address(address)
        # address None: RAY_ADDRESS, a cluster started with `ray start`, else a local instance.
        ray.init(address=address, num_cpus=None if address else workers,
                 include_dashboard=False, log_to_driver=False)
        started = True
    try:
        check_shared_filesystem(ray, _grid_folder(todo))
        # num_cpus=1: Ray then also sets OMP_NUM_THREADS=1 in the worker (Ray's default).
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(run_one)
        refs = {task.remote(spec): spec for spec in todo}
        pending = list(refs)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    spec = refs[ref]
                    try:
                        record = ray.get(ref)
                    except RayError as e:  # the worker died, not the run
                        record = crash_record(spec, e)
                    if record.ok and not (Path(spec.run_dir) / RESULT_FILE).exists():
                        # The record came back even if the folder did not.
                        record = save_record(record)
                    done(spec, record)
        except BaseException:
            for ref in pending:
                ray.cancel(ref)
            raise
    finally:
        if started:
            ray.shutdown()
