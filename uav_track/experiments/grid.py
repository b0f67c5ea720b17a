"""A grid of runs: :class:`RunSpec` (what one run trains and flies, and where its folder is),
:func:`make_grid` (algos x plants x seeds x override combinations) and the run's TrainConfig."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uav_track import overrides as _overrides
from uav_track.experiments import reference as _reference
from uav_track.names import ALGORITHMS, PLANTS, PRESETS, is_quadrotor

EVAL_TRAJECTORIES = ("helix", "accelerating_helix")
"""Flown by every final policy on its own plant."""
CROSS_TRAJECTORY = "helix"
"""Flown on the other plants (the cross-plant table)."""
EVAL_SEED = 0
"""Env seed of every final evaluation flight (paired comparison: same process noise)."""
EVAL_POINTS = 20
"""Periodic evaluations per run by default (eval_every = total_steps // EVAL_POINTS)."""
ACCURACY_RADIUS = 0.3
"""m: the paper's tracking accuracy r (Section 3.1); the accuracy criterion's threshold."""
MAX_GRID_RUNS = 10_000
"""Ceiling of a grid's trained runs (so of its seeds too): every run is a folder of >= 2 MB
and, at the default 30k steps, minutes of CPU, so 1e4 runs are >= 20 GB and weeks on one
core; beyond it a seed range is a typo, refused before the grid's specs are built."""
MAX_STEPS = 10**9
"""Ceiling of a run's total_steps: uav_track.training.config.MAX_TOTAL_STEPS (not imported:
that module loads torch, and the grid stays light)."""

_FORBIDDEN_KEYS = {
    "seed": "use the seeds of the grid", "run_dir": "each run has its own folder",
    "total_steps": "use the grid's step budget", "progress": "the grid decides",
    "torch_threads": "one thread per run", "agent.algo": "use the algos of the grid",
    "env.plant": "use the plants of the grid", "agent.obs_mode": "set env.obs_mode",
}


def default_cross_plant(plant: str) -> str:
    """The plant a one-plant grid flies its policies on as well: the point mass for every
    quadrotor rung, the quadrotor for the point mass."""
    return "point_mass" if is_quadrotor(plant) else "quadrotor"


@dataclass(frozen=True)
class RunSpec:
    """One run of a grid: what to train and evaluate, and where its folder is."""

    algo: str
    """An agent of :data:`~uav_track.names.ALGORITHMS`, or a reference controller
    ("reference": PD + feed-forward, "reference-pid"; not trained)."""
    plant: str
    """Training (and first evaluation) plant."""
    seed: int
    """Training seed (env and agent); the evaluation flights always use :data:`EVAL_SEED`."""
    total_steps: int
    """Env steps to train for."""
    run_dir: str
    """Absolute folder of the run."""
    preset: str = "tracking"
    """Training preset of :func:`uav_track.training.default_config`."""
    overrides: tuple[tuple[str, Any], ...] = ()
    """Config overrides ("agent.actor_lr", "env.a_max", "eval_every", ...) and their values."""
    eval_every: int = 0
    """Periodic evaluation interval (steps) unless an override sets "eval_every"."""
    cross_plants: tuple[str, ...] = ()
    """Other plants the final policy flies the :data:`CROSS_TRAJECTORY` on."""

    @property
    def trained(self) -> bool:
        return _reference.is_trained(self.algo)

    @property
    def tag(self) -> str:
        return override_tag(self.overrides)

    @property
    def name(self) -> str:
        """The run's folder relative to the grid's output folder."""
        parts = [self.plant, self.algo] + ([f"seed{self.seed}"] if self.trained else [])
        return "/".join(parts + ([self.tag] if self.tag else []))

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunSpec:
        """The spec of a result.json (older files said ``cross_eval``: fly the other plant)."""
        data = dict(data)
        if "cross_eval" in data:
            data["cross_plants"] = ([default_cross_plant(data["plant"])]
                                    if data.pop("cross_eval") else [])
        return cls(**{**data, "overrides": tuple((k, _tuples(v)) for k, v in data["overrides"]),
                      "cross_plants": tuple(data.get("cross_plants", ()))})

    def identity(self) -> dict[str, Any]:
        """What must match for a finished run to count as this run (the folder may move)."""
        d = self.to_dict()
        d.pop("run_dir")
        return d


def _format_value(value: Any) -> str:
    if isinstance(value, (tuple, list)):
        return "x".join(_format_value(v) for v in value)
    text = repr(value) if isinstance(value, float) else str(value)
    return "".join(c if c.isalnum() or c in "._-+" else "_" for c in text)


def override_tag(overrides: Sequence[Sequence[Any]]) -> str:
    """Folder-safe tag of a set of overrides: ``key=value,key=value`` (hashed when long)."""
    tag = ",".join(f"{k}={_format_value(v)}" for k, v in overrides)
    if len(tag) > 120:
        tag = tag[:100] + "-" + hashlib.sha1(tag.encode()).hexdigest()[:10]
    return tag


def check_grid_override_keys(keys: Iterable[str]) -> None:
    """Raise ValueError for a key the grid decides itself, or that is not a config field."""
    keys = list(keys)
    for key in keys:
        if key in _FORBIDDEN_KEYS:
            raise ValueError(f"override {key!r} is not allowed: {_FORBIDDEN_KEYS[key]}")
    _overrides.check_override_keys(keys)


def _check_names(what: str, items: Sequence[str], allowed: Sequence[str]) -> None:
    if not items:
        raise ValueError(f"give at least one {what}")
    for item in items:
        if item not in allowed:
            raise ValueError(f"unknown {what} {item!r}; choose from {', '.join(allowed)}")
    if len(set(items)) != len(items):
        raise ValueError(f"repeated {what}s in {list(items)}")


def make_grid(
    out_dir: str | Path,
    algos: Sequence[str] = ALGORITHMS,
    plants: Sequence[str] = ("point_mass",),
    seeds: Sequence[int] = (0,),
    total_steps: int = 30_000,
    *,
    overrides: Mapping[str, Sequence[Any]] | None = None,
    preset: str = "tracking",
    eval_every: int | None = None,
    cross_eval: bool = True,
    reference: bool = True,
    references: Sequence[str] = _reference.GRID_REFERENCES,
) -> list[RunSpec]:
    """The runs of algos x plants x seeds x (cartesian product of the override values).

    ``overrides`` maps a config key to the list of values to try (one value: fixed for every
    run). With ``reference`` the controllers named in ``references`` (default PD+FF and
    PID+FF; any of ``uav_track.names.REFERENCES``) are added once per plant (and per
    combination of ``env.*`` overrides, the only ones it depends on). With ``cross_eval``
    every policy also flies the helix on the grid's other plants (a one-plant grid: on
    :func:`default_cross_plant`).
    """
    out = Path(out_dir).resolve()  # Ray workers do not share our working directory
    _check_names("algo", algos, ALGORITHMS)
    _check_names("plant", plants, PLANTS)
    ref_algos = _reference.reference_algos(list(references))
    if not seeds:
        raise ValueError("give at least one seed")
    n_combos = math.prod(len(v) if isinstance(v, Sequence) else 1
                         for v in (overrides or {}).values())
    n_runs = len(plants) * len(algos) * len(seeds) * n_combos
    if n_runs > MAX_GRID_RUNS:
        raise ValueError(f"the grid has {n_runs} runs ({len(plants)} plants x {len(algos)} "
                         f"algos x {len(seeds)} seeds x {n_combos} override combinations), "
                         f"more than {MAX_GRID_RUNS}; give fewer seeds or values")
    for s in seeds:
        if not (isinstance(s, int) and not isinstance(s, bool) and s >= 0):
            raise ValueError(f"seeds must be ints >= 0, got {s!r}")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"repeated seeds in {list(seeds)}")
    if not (isinstance(total_steps, int) and total_steps > 0):
        raise ValueError(f"total_steps must be a positive int, got {total_steps!r}")
    if total_steps > MAX_STEPS:
        raise ValueError(f"total_steps={total_steps} is more than {MAX_STEPS:_} env steps; "
                         "choose a smaller value")
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    if eval_every is None:
        eval_every = max(1, total_steps // EVAL_POINTS)
    if not (isinstance(eval_every, int) and eval_every >= 0):
        raise ValueError(f"eval_every must be an int >= 0, got {eval_every!r}")
    overrides = dict(overrides or {})
    for key, values in overrides.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise ValueError(f"override {key!r} needs a non-empty list of values, got {values!r}")
    check_grid_override_keys(overrides)

    keys = sorted(overrides)
    combos = [tuple(zip(keys, vals, strict=True))
              for vals in itertools.product(*(_tuples(list(overrides[k])) for k in keys))]
    specs = []
    for plant in plants:
        cross = tuple(p for p in plants if p != plant) or (default_cross_plant(plant),)
        runs = [(ref, EVAL_SEED, 0, combo, 0) for ref in ref_algos
                for combo in (_reference.env_combos(combos) if reference else ())]
        runs += [(algo, seed, total_steps, combo, eval_every)
                 for algo, seed, combo in itertools.product(algos, seeds, combos)]
        for algo, seed, steps, combo, every in runs:
            spec = RunSpec(algo, plant, seed, steps, "", preset, combo, every,
                           cross if cross_eval else ())
            specs.append(dataclasses.replace(spec, run_dir=str(out / spec.name)))
    return specs


def _tuples(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_tuples(v) for v in value)
    return value


def build_config(spec: RunSpec) -> Any:
    """The :class:`~uav_track.training.TrainConfig` of an agent run."""
    from uav_track.training import default_config

    agent: dict[str, Any] = {}
    env: dict[str, Any] = {"plant": spec.plant}
    train: dict[str, Any] = {"eval_every": spec.eval_every}
    for key, value in spec.overrides:
        if key.startswith("agent."):
            agent[key[6:]] = value
        elif key.startswith("env."):
            env[key[4:]] = value
        else:
            train[key] = value
    return default_config(spec.algo, spec.preset, agent=agent, env=env,
                          total_steps=spec.total_steps, seed=spec.seed, run_dir=spec.run_dir,
                          progress=False, torch_threads=1, **train)
