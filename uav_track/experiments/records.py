"""Typed run records: what one run of a grid produced, as written to its ``result.json``.

A :class:`RunRecord` holds the run's :class:`~uav_track.experiments.grid.RunSpec`, its status
("ok", "failed" or "missing"), its :class:`TrainSummary` (None for the reference controller)
and its :class:`Flight` per plant and trajectory: as the agent flies them (the hybrid action
A(s) + beta C(s) of CQAC/CDDPG) and, for a compensated agent, as its actor alone flies them
(beta = 0, the learned policy: what the claims judge). ``to_json``/``from_json`` keep the file
format of earlier versions, so existing run folders stay readable; a compensated run of a
version before the actor-alone numbers reads as "actor alone not measured".
"""

from __future__ import annotations

import dataclasses
import json
import traceback as _traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uav_track import atomic
from uav_track.experiments.grid import ACCURACY_RADIUS, RunSpec
from uav_track.names import COMPENSATED

RESULT_FILE = "result.json"
"""A finished run's record, written last: the run's completion marker."""
ERROR_FILE = "error.json"
"""A failed run's record (message and traceback); the next grid call retries the run."""

STATUSES = ("ok", "failed", "missing")
POLICIES = ("actor", "hybrid")
"""What flew: the actor alone (beta = 0) or the agent's action A(s) + beta C(s)."""
BETA_FADED = 0.05
"""Compensation weight at or below which the C-Net counts as faded: the training episodes
after it are the learned policy's (plus exploration noise), not the tutor's."""
EPISODE_BINS = 20
"""Training episodes are summed per 1/20 of the budget (by start step), enough to cut off the
episodes flown before the C-Net faded without storing every episode in result.json."""


def atomic_write_json(path: Path, data: Any) -> None:
    """Strict JSON (:func:`uav_track.atomic.dumps_json`: a non-finite float is written as
    null and named in a ``"nonfinite"`` field, which :func:`load_record` reads back)."""
    # Readers (a rerun, another grid) see the old file or the whole new one, never half.
    atomic.write_text(path, atomic.dumps_json(data, indent=2, default=str) + "\n")


# ------------------------------------------------------------------------------ training
@dataclass(frozen=True)
class TrainSummary:
    """Efficiency numbers of a trained run (None: never reached, or nothing to time)."""

    episodes: int
    episode_steps: float
    """Env steps inside finished episodes."""
    train_wall_s: float
    """Training seconds of those episodes (periodic evaluations excluded)."""
    ms_per_step: float | None
    steps_to_first_success: float | None
    wall_to_first_success_s: float | None
    steps_to_criterion: float | None
    wall_to_criterion_s: float | None
    n_evals: int
    # Added with the actor-alone numbers; a record of an earlier version reads the defaults.
    actor_steps_to_criterion: float | None = None
    """The accuracy criterion on the ``actor_*`` columns of eval_metrics.csv (beta = 0)."""
    actor_wall_to_criterion_s: float | None = None
    actor_measured: bool = False
    """eval_metrics.csv had the actor-alone columns (False: a run of an earlier version)."""
    faded_step: float | None = None
    """Env step from which every finished episode had beta <= :data:`BETA_FADED` (0 without a
    C-Net; None: never within the budget, or no beta column)."""
    episode_bins: tuple[tuple[int, float], ...] = ()
    """(finished episodes, their env steps) per :data:`EPISODE_BINS`-th of the budget, by the
    step the episode started at; () if not recorded."""
    longest_episode: float | None = None
    """Env steps of the longest finished training episode (None: none finished)."""

    def to_json(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["episode_bins"] = [list(b) for b in self.episode_bins]
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TrainSummary:
        kw = {f.name: data[f.name] for f in dataclasses.fields(cls) if f.name in data}
        for f in dataclasses.fields(cls):  # older files: the fields they predate
            if f.name not in kw and f.default is dataclasses.MISSING:
                kw[f.name] = None
        kw["episode_bins"] = tuple((int(n), float(st)) for n, st in kw.get("episode_bins") or ())
        kw["actor_measured"] = bool(kw.get("actor_measured", False))
        return cls(**kw)


def _wall_at_step(episodes: Sequence[Mapping[str, float]], step: float) -> float:
    """Training seconds spent up to env step ``step`` (from the per-episode ms_per_step)."""
    wall, prev = 0.0, 0.0
    for ep in episodes:
        end = ep["total_steps"]
        if step <= end:
            return wall + (step - prev) * ep["ms_per_step"] / 1e3
        wall += ep["steps"] * ep["ms_per_step"] / 1e3
        prev = end
    last = episodes[-1]["ms_per_step"] if episodes else 0.0
    return wall + (step - prev) * last / 1e3  # inside the final, unfinished episode


def _criterion(evals: Sequence[Mapping[str, float]], prefix: str, radius: float
               ) -> Mapping[str, float] | None:
    return next((ev for ev in evals if ev[f"{prefix}completed"] >= 0.5
                 and ev[f"{prefix}pos_err_mean"] < radius), None)


def _faded_step(episodes: Sequence[Mapping[str, float]]) -> float | None:
    if not episodes or any("beta" not in ep for ep in episodes):
        return None
    late = [ep["total_steps"] for ep in episodes if ep["beta"] > BETA_FADED]
    if not late:
        return 0.0
    # beta only decays: after the last episode that ended above the line, every one is below.
    return None if episodes[-1]["beta"] > BETA_FADED else float(max(late))


def _episode_bins(episodes: Sequence[Mapping[str, float]], budget: int | None,
                  num_envs: int) -> tuple[tuple[int, float], ...]:
    if not budget:
        return ()
    bins = [[0, 0.0] for _ in range(EPISODE_BINS)]
    for ep in episodes:
        # total_steps counts every env's steps: an episode of k steps spans k * num_envs.
        start = max(0.0, ep["total_steps"] - ep["steps"] * num_envs)
        k = min(EPISODE_BINS - 1, int(start * EPISODE_BINS // budget))
        bins[k][0] += 1
        bins[k][1] += float(ep["steps"])
    return tuple((n, st) for n, st in bins)


def training_summary(episodes: Sequence[Mapping[str, float]], evals: Sequence[Mapping[str, float]],
                     radius: float = ACCURACY_RADIUS, *, budget: int | None = None,
                     num_envs: int = 1) -> TrainSummary:
    """Efficiency numbers of a run from its metrics.csv and eval_metrics.csv rows; ``budget``
    (the run's total_steps) and ``num_envs`` place the episodes in :data:`EPISODE_BINS`."""
    steps = sum(ep["steps"] for ep in episodes)
    wall = sum(ep["steps"] * ep["ms_per_step"] / 1e3 for ep in episodes)
    first = next((ep for ep in episodes if ep["success"] >= 0.5), None)
    crit = _criterion(evals, "", radius)
    actor_measured = all("actor_pos_err_mean" in ev and "actor_completed" in ev for ev in evals)
    actor = _criterion(evals, "actor_", radius) if actor_measured else None
    return TrainSummary(
        episodes=len(episodes), episode_steps=steps, train_wall_s=wall,
        ms_per_step=1e3 * wall / steps if steps else None,
        steps_to_first_success=None if first is None else first["total_steps"],
        wall_to_first_success_s=None if first is None else
        _wall_at_step(episodes, first["total_steps"]),
        steps_to_criterion=None if crit is None else crit["step"],
        wall_to_criterion_s=None if crit is None else _wall_at_step(episodes, crit["step"]),
        n_evals=len(evals),
        actor_steps_to_criterion=None if actor is None else actor["step"],
        actor_wall_to_criterion_s=None if actor is None else
        _wall_at_step(episodes, actor["step"]),
        actor_measured=actor_measured, faded_step=_faded_step(episodes),
        episode_bins=_episode_bins(episodes, budget, num_envs),
        longest_episode=max((float(ep["steps"]) for ep in episodes), default=None),
    )


# ------------------------------------------------------------------------------ flights
@dataclass(frozen=True)
class Flight:
    """One evaluation flight: the metrics of :func:`uav_track.evaluation.evaluate`, or the
    error that kept it from flying."""

    metrics: Mapping[str, Any] = field(default_factory=dict)
    error: str | None = None

    @property
    def completed(self) -> bool:
        """Flew the whole trajectory inside the box."""
        return bool(self.metrics.get("completed"))

    def get(self, key: str) -> float | None:
        value = self.metrics.get(key)
        return None if value is None else float(value)

    def to_json(self) -> dict[str, Any]:
        return {"error": self.error} if self.error is not None else dict(self.metrics)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Flight:
        if "error" in data:
            return cls(error=data["error"])
        return cls(dict(data))


Flights = dict[str, dict[str, Flight]]
"""plant -> trajectory -> flight."""


# ------------------------------------------------------------------------------ a run
@dataclass
class RunRecord:
    """What one run produced (or why it did not)."""

    spec: RunSpec
    status: str
    """"ok" (result.json), "failed" (error.json) or "missing" (not run yet)."""
    train: TrainSummary | None = None
    """None for a policy that is not trained (the reference controller) or a failed run."""
    flights: Flights = field(default_factory=dict)
    """As the agent flies them: the hybrid A(s) + beta C(s) for CQAC/CDDPG."""
    config: dict[str, Any] | None = None
    """The run's TrainConfig as a dict (agents only)."""
    error: str | None = None
    traceback: str | None = None
    wall_time_s: float | None = None
    actor_flights: Flights = field(default_factory=dict)
    """A compensated agent's actor alone (beta = 0) on the same flights; {} for the others,
    whose actor is the agent."""

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"run status {self.status!r}; one of {', '.join(STATUSES)}")

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def compensated(self) -> bool:
        """Has a C-Net, so its actor alone and its hybrid action differ."""
        return self.spec.algo in COMPENSATED

    @property
    def actor_measured(self) -> bool:
        """The actor-alone numbers exist: no C-Net, or a record of this version."""
        if not self.compensated:
            return True
        return bool(self.actor_flights) and (self.train is None or self.train.actor_measured)

    def flight(self, plant: str, trajectory: str, policy: str = "hybrid") -> Flight | None:
        """The flight as ``policy`` ("actor" alone or the agent's "hybrid" action) flew it;
        both are the agent's flight for an agent without a C-Net (and the reference)."""
        if policy not in POLICIES:
            raise ValueError(f"policy {policy!r}; one of {', '.join(POLICIES)}")
        flights = self.actor_flights if policy == "actor" and self.compensated else self.flights
        return flights.get(plant, {}).get(trajectory)

    @classmethod
    def failed(cls, spec: RunSpec, e: BaseException, wall_time_s: float | None = None
               ) -> RunRecord:
        return cls(spec, "failed", error=f"{type(e).__name__}: {e}".strip(),
                   traceback="".join(_traceback.format_exception(type(e), e, e.__traceback__)),
                   wall_time_s=wall_time_s)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"status": self.status, "spec": self.spec.to_dict()}
        if self.ok:
            if self.config is not None:
                out["config"] = self.config
            out["train"] = None if self.train is None else self.train.to_json()
            out["eval"] = _flights_json(self.flights)
            if self.actor_flights:
                out["eval_actor"] = _flights_json(self.actor_flights)
        else:
            out["error"] = self.error
            if self.traceback is not None:
                out["traceback"] = self.traceback
        if self.wall_time_s is not None:
            out["wall_time_s"] = self.wall_time_s
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> RunRecord:
        train = data.get("train")
        return cls(
            RunSpec.from_dict(data["spec"]), data["status"],
            train=None if train is None else TrainSummary.from_json(train),
            flights=_flights_from_json(data.get("eval")),
            config=data.get("config"), error=data.get("error"),
            traceback=data.get("traceback"), wall_time_s=data.get("wall_time_s"),
            actor_flights=_flights_from_json(data.get("eval_actor")))

    def save(self) -> None:
        """Write result.json (and drop a stale error.json), or error.json if not ok."""
        run_dir = Path(self.spec.run_dir)
        if self.ok:
            (run_dir / ERROR_FILE).unlink(missing_ok=True)
            atomic_write_json(run_dir / RESULT_FILE, self.to_json())  # last: the marker
        else:
            atomic_write_json(run_dir / ERROR_FILE, self.to_json())


def _flights_json(flights: Flights) -> dict[str, Any]:
    return {plant: {traj: f.to_json() for traj, f in by_traj.items()}
            for plant, by_traj in flights.items()}


def _flights_from_json(data: Mapping[str, Any] | None) -> Flights:
    return {plant: {traj: Flight.from_json(m) for traj, m in by_traj.items()}
            for plant, by_traj in (data or {}).items()}


def as_record(record: RunRecord | Mapping[str, Any]) -> RunRecord:
    """A :class:`RunRecord`, given one or its JSON form (a result.json's content)."""
    return record if isinstance(record, RunRecord) else RunRecord.from_json(record)


def as_records(records: Sequence[RunRecord | Mapping[str, Any]]) -> list[RunRecord]:
    return [as_record(r) for r in records]


def load_record(spec: RunSpec) -> RunRecord:
    """The run's record: result.json, else error.json, else status "missing".

    A file that is not a record of this run (not JSON, a field of the wrong type, another
    run's spec) is a ValueError naming the file: it is never read as a finished run with
    numbers missing, nor retried over, which would overwrite it.
    """
    run_dir = Path(spec.run_dir)
    for name, status in ((RESULT_FILE, "ok"), (ERROR_FILE, "failed")):
        path = run_dir / name
        if path.exists():
            return read_record(path, spec, status)
    return RunRecord(spec, "missing", error="not run (yet)")


def read_record(path: Path, spec: RunSpec, status: str) -> RunRecord:
    """The record in ``path`` (result.json: ``status`` "ok"; error.json: "failed") of the
    run ``spec``, checked against the record's schema (see :func:`check_record`)."""
    again = "; delete it to run the run again"
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise ValueError(f"{path} is not a readable run record ({type(e).__name__}: "
                         f"{str(e).splitlines()[0] if str(e) else ''}){again}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not a run record: it holds a JSON "
                         f"{_JSON_TYPES.get(type(data), type(data).__name__)}, not an "
                         f"object{again}")
    if _identity(data.get("spec")) != spec.identity():
        raise ValueError(
            f"{path} belongs to a different run ({data.get('spec')}); use another "
            f"output folder or delete {spec.run_dir}"
        )
    try:
        restore_nonfinite(data)
        check_record(data, status, spec)
    except InvalidRecord as e:
        raise ValueError(f"{path} is not a valid run record: {e}{again}") from None
    return RunRecord.from_json(data)


def _identity(data: Any) -> dict[str, Any] | None:
    try:
        return RunSpec.from_dict(data).identity()
    except (TypeError, KeyError, ValueError):  # not a spec of this version or an older one
        return None


# ------------------------------------------------------------------------------ the schema
class InvalidRecord(Exception):
    """A record field that is missing or of the wrong type: where, and what it should be."""


_JSON_TYPES = {list: "array", str: "string", int: "number", float: "number", bool: "boolean",
               type(None): "null", dict: "object"}


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _is_bin(v: Any) -> bool:
    return (isinstance(v, list) and len(v) == 2 and isinstance(v[0], int)
            and not isinstance(v[0], bool) and _is_number(v[1]))


_KINDS = {
    "an int": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "a number": _is_number,
    "a number or null": lambda v: v is None or _is_number(v),
    "true or false": lambda v: isinstance(v, bool),
    "a string": lambda v: isinstance(v, str),
    "a string or null": lambda v: v is None or isinstance(v, str),
    "an object": lambda v: isinstance(v, dict),
    "an object or null": lambda v: v is None or isinstance(v, dict),
    "a list of [episodes, steps] pairs": lambda v: isinstance(v, list) and all(map(_is_bin, v)),
}
_MISSING = object()
_TRAIN_KINDS = {"episodes": "an int", "n_evals": "an int", "episode_steps": "a number",
                "train_wall_s": "a number", "actor_measured": "true or false",
                "episode_bins": "a list of [episodes, steps] pairs"}
"""The TrainSummary fields that are not "a number or null"."""
_FLIGHT_KINDS = {"completed": "true or false", "failure": "a string or null"}
"""The flight metrics that are not "a number or null" (every other one is a number)."""


def _expect(data: dict[str, Any], key: str, kind: str, where: str = "",
            required: bool = False) -> None:
    value = data.get(key, _MISSING)
    if value is _MISSING:
        if required:
            raise InvalidRecord(f"{where}{key} is missing")
        return
    if not _KINDS[kind](value):
        shown = json.dumps(value, default=str)
        shown = shown if len(shown) <= 40 else shown[:37] + "..."
        raise InvalidRecord(f"{where}{key} is {shown}, not {kind}")


def _check_flights(data: dict[str, Any], key: str, required: bool) -> None:
    _expect(data, key, "an object", required=required)
    for plant, by_traj in data.get(key, {}).items():
        _expect(data[key], plant, "an object", f"{key}.")
        for traj in by_traj:
            where = f"{key}.{plant}."
            _expect(by_traj, traj, "an object", where)
            flight = by_traj[traj]
            where += f"{traj}."
            if "error" in flight:  # a flight that could not fly: its error only
                _expect(flight, "error", "a string", where)
                continue
            for metric in flight:
                _expect(flight, metric, _FLIGHT_KINDS.get(metric, "a number or null"), where)


def check_record(data: dict[str, Any], status: str, spec: RunSpec) -> None:
    """Raise :class:`InvalidRecord` unless ``data`` is a record of status ``status`` with
    every field the tables, figures and claims read of the type they read it as (a missing
    optional field is what an earlier version did not write, and reads as its default)."""
    _expect(data, "status", "a string", required=True)
    if data["status"] != status:
        raise InvalidRecord(f"status is {data['status']!r}, not {status!r}")
    _expect(data, "wall_time_s", "a number or null")
    if status != "ok":
        _expect(data, "error", "a string or null")
        _expect(data, "traceback", "a string or null")
        return
    _expect(data, "config", "an object or null")
    _expect(data, "train", "an object" if spec.trained else "an object or null",
            required=spec.trained)
    train = data.get("train") or {}
    for f in dataclasses.fields(TrainSummary):
        _expect(train, f.name, _TRAIN_KINDS.get(f.name, "a number or null"), "train.")
    _check_flights(data, "eval", required=True)
    _check_flights(data, "eval_actor", required=False)


def restore_nonfinite(data: dict[str, Any]) -> None:
    """Put back the non-finite floats that :func:`atomic_write_json` wrote as null (named in
    the record's ``"nonfinite"`` field, which is removed), so a record reads as it was."""
    named = data.pop("nonfinite", None)
    if named is None:
        return
    if not (isinstance(named, dict) and all(v in ("inf", "-inf", "nan") for v in
                                            named.values())):
        raise InvalidRecord('nonfinite is not an object of field: "inf", "-inf" or "nan"')
    for key, text in named.items():
        if not _put(data, key.split("."), float(text)):
            raise InvalidRecord(f"nonfinite names {key}, which is not a null field of the "
                                "record")


def _put(node: Any, parts: list[str], value: float) -> bool:
    """Set the null at the dotted path ``parts`` below ``node`` to ``value`` (a key may hold
    dots itself: the longest key that matches is tried first)."""
    if isinstance(node, list):
        if not parts[0].isdigit() or int(parts[0]) >= len(node):
            return False
        i = int(parts[0])
        if len(parts) == 1:
            if node[i] is not None:
                return False
            node[i] = value
            return True
        return _put(node[i], parts[1:], value)
    if not isinstance(node, dict):
        return False
    for n in range(len(parts), 0, -1):
        key = ".".join(parts[:n])
        if key not in node:
            continue
        if n == len(parts):
            if node[key] is not None:
                return False
            node[key] = value
            return True
        if _put(node[key], parts[n:], value):
            return True
    return False
