"""The classical reference controller as one kind of run: flown, never trained.

Everything the grid does differently for it is decided here: it is deterministic given the
evaluation seed and depends only on the env overrides, so a grid flies it once per plant and
env combination (no seed, no budget); it has no training numbers; and its labels. Elsewhere
the package asks only :attr:`RunSpec.trained <uav_track.experiments.grid.RunSpec.trained>`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from uav_track.names import canonical

REFERENCE = "reference"
"""The ``algo`` of the runs of the PD + feed-forward controller (the yardstick)."""
REFERENCE_PID = "reference-pid"
"""The ``algo`` of the runs of the PID + feed-forward controller."""
REFERENCE_PID_DRAG_LAG = "reference-pid-drag-lag"
"""The ``algo`` of the runs of PID + feed-forward with the nominal drag and lag."""
REFERENCE_MPC = "reference-mpc"
"""The ``algo`` of the runs of the nonlinear MPC (needs the extra ``uav-track[mpc]``)."""
ALL_REFERENCES = {REFERENCE: "pd", REFERENCE_PID: "pid", REFERENCE_PID_DRAG_LAG: "pid_drag_lag",
                  REFERENCE_MPC: "mpc"}  # algo -> uav_track.control name, every reference run
REFERENCES = {algo: ALL_REFERENCES[algo] for algo in (REFERENCE, REFERENCE_PID)}
"""The references a grid flies unless told (``references=``). The model-based ones are not
among them: the MPC needs the extra uav-track[mpc] and spends milliseconds a step solving."""
GRID_REFERENCES = tuple(REFERENCES.values())


def reference_algos(names: Sequence[str]) -> dict[str, str]:
    """The reference runs' algos for control names (``uav_track.names.REFERENCES``), in
    ``names``' order; a one-line ValueError for an unknown or repeated name."""
    by_name = {name: algo for algo, name in ALL_REFERENCES.items()}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise ValueError(f"unknown reference {unknown[0]!r}; choose from {', '.join(by_name)}")
    if len(set(names)) != len(names):
        raise ValueError(f"repeated references in {list(names)}")
    return {by_name[n]: n for n in names}

LABELS = {REFERENCE: "PD+FF reference", REFERENCE_PID: "PID+FF reference",
          REFERENCE_PID_DRAG_LAG: "PID+FF+drag/lag reference", REFERENCE_MPC: "MPC reference"}
FIGURE_LABEL = LABELS[REFERENCE]  # not "reference": plots uses that for the target path


def is_trained(algo: str) -> bool:
    """Whether runs of ``algo`` train a policy (every agent) or fly a fixed one (reference)."""
    return algo not in ALL_REFERENCES


def env_combos(combos: Sequence[tuple[tuple[str, Any], ...]]) -> list[tuple[tuple[str, Any], ...]]:
    """The distinct ``env.*`` parts of the override combinations (all the reference reads)."""
    unique = {}
    for combo in combos:
        env = tuple((k, v) for k, v in combo if k.startswith("env."))
        unique[json.dumps(json.loads(json.dumps(env)))] = env
    return list(unique.values())


def table_label(algo: str) -> str:
    return algo.upper() if is_trained(algo) else LABELS[algo]


def group_label(algo: str, tag: str) -> str:
    """A figure label for all seeds of ``algo`` with overrides ``tag``."""
    if not is_trained(algo):
        return LABELS[algo]
    return f"{algo.upper()} [{tag}]" if tag else algo.upper()


def setup(spec: Any) -> tuple[Any, Any, float]:
    """The reference's policy, env config and settle time for ``spec`` (a reference RunSpec)."""
    from uav_track.control import make_reference
    from uav_track.training import PRESETS, EnvConfig, TrainConfig

    env = {k[len("env."):]: v for k, v in spec.overrides}
    env_cfg = EnvConfig(**{**PRESETS[canonical("preset", spec.preset)], **env,
                           "plant": spec.plant})
    policy = make_reference(ALL_REFERENCES[spec.algo], a_max=env_cfg.a_max, dt=env_cfg.dt,
                            plant=env_cfg.plant, plant_kwargs=env_cfg.plant_kwargs,
                            envelope=env_cfg.envelope)
    return policy, env_cfg, TrainConfig.eval_settle_time
