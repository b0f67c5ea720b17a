"""Hashes of seeded training results, to prove a refactor changed no numbers.

Trains a fixed set of small configurations (every agent, both presets, both plants, one env
and parallel envs) and hashes what each run produced: the per-episode and evaluation metrics
(wall-clock columns left out) and every parameter of the final agent. ``--write`` stores them
as the "seed_hashes" of this machine's build in tests/data/golden.json (where every pinned
digest of the tests lives, keyed by build, read through tests/conftest.py); without it the
script compares against the hashes stored for this build.

    python scripts/seed_hashes.py --write   # on the reference code
    python scripts/seed_hashes.py           # on the new code: prints a table, exits 1 on a change

The parallel-env cases (``-x4``) were re-stored once, after 0.1: each env now draws from its
own generator (as N independent TrackingEnvs do), which changed their numbers by design.
The paper-preset cases were re-stored once more when that preset took the paper's OU noise.
All were re-stored on the library versions a fresh install resolves (:func:`build`), after
the code of the last landed version was shown to give the same hashes as the new code
there: the old store's versions gave other bits for the same code. On a build the file holds
no hashes for, the script compares with another build's and says so.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

from uav_track.training import WALL_CLOCK_FIELDS, default_config, train

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from conftest import GOLDEN_FILE, golden, golden_build, golden_builds, store_golden  # noqa: E402

# The evaluation columns the hashes were first stored with (later columns, such as the
# actor-alone ones, are additions and left out).
EVAL_COLUMNS = ("step", "pos_err_mean", "pos_err_rms", "pos_err_max", "pos_err_mean_x",
                "pos_err_mean_y", "pos_err_mean_z", "vel_err_mean", "frac_within_r",
                "completed")

SECTION = "seed_hashes"
"""The section of tests/data/golden.json these hashes live in."""
_FAST = {"learning_starts": 200, "actor_starts": 300, "batch_size": 32}

# name -> (algo, preset, env overrides, train overrides)
CASES: dict[str, tuple[str, str, dict, dict]] = {
    **{f"{algo}-track": (algo, "tracking", {}, {}) for algo in ("qac", "ddpg", "cqac", "cddpg")},
    **{f"{algo}-paper": (algo, "paper", {}, {}) for algo in ("ddpg", "cddpg")},
    "cddpg-track-quadrotor": ("cddpg", "tracking", {"plant": "quadrotor_ideal"},
                              {"total_steps": 500}),
    "ddpg-track-x4": ("ddpg", "tracking", {}, {"num_envs": 4, "total_steps": 1600}),
    "cddpg-paper-x4": ("cddpg", "paper", {}, {"num_envs": 4, "total_steps": 1600}),
}


def _digest(obj: object) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


def run_case(name: str, root: Path) -> dict[str, str]:
    algo, preset, env, extra = CASES[name]
    train_kw = {"total_steps": 900, "eval_every": 450, "checkpoint_every": 400, **extra}
    cfg = default_config(algo, preset, agent=_FAST, env={"max_episode_steps": 150, **env},
                         seed=3, run_dir=str(root / name), progress=False, **train_kw)
    res = train(cfg)
    episodes = [{k: v for k, v in row.items() if k not in WALL_CLOCK_FIELDS}
                for row in res.episodes]
    h = hashlib.sha256()
    state = res.agent.state_dict(include_buffer=False)
    if state.get("num_envs") == 1:  # before 0.2 a one-env agent said None: same run
        state["num_envs"] = None
    if state["config"].get("obs_mode") == "state":  # 0.1 called the paper's layout "paper"
        state["config"] = {**state["config"], "obs_mode": "paper"}
    for key, value in sorted(state.items()):
        _update(h, key, value)
    evals = [{k: row[k] for k in EVAL_COLUMNS} for row in res.evals]
    return {"episodes": _digest(episodes), "evals": _digest(evals),
            "weights": h.hexdigest()[:16], "n_episodes": str(len(episodes))}


def _update(h, key: str, value: object) -> None:
    h.update(key.encode())
    if isinstance(value, torch.Tensor):
        h.update(value.detach().contiguous().numpy().tobytes())
    elif isinstance(value, np.ndarray):
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, dict):
        for k, v in sorted(value.items(), key=lambda kv: str(kv[0])):
            _update(h, f"{key}.{k}", v)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _update(h, f"{key}[{i}]", v)
    else:
        h.update(repr(value).encode())


def build() -> dict[str, str]:
    """What seeded bits depend on: torch's version and the CPU kernels it picks (another
    instruction set reduces in another order), numpy's and mujoco's versions."""
    import mujoco

    return {"torch": torch.__version__, "cpu": torch.backends.cpu.get_cpu_capability(),
            "numpy": np.__version__, "mujoco": mujoco.__version__}


class _StoreView:
    """This build's stored hashes as ``json.loads(STORE.read_text())`` gives them to
    tests/test_training.py: the build's fields (:func:`build`) and ``cases``; without hashes
    for this build, only an empty ``cases``, so that the test checks two runs agree."""

    def read_text(self) -> str:
        cases = golden(SECTION)
        return json.dumps({"cases": {}} if cases is None else {**build(), "cases": cases})


STORE = _StoreView()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="store the hashes (reference code)")
    p.add_argument("--only", nargs="*", choices=sorted(CASES), help="cases to run")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    names = args.only or list(CASES)
    with tempfile.TemporaryDirectory() as tmp:
        got = {name: run_case(name, Path(tmp)) for name in names}
    mine = golden_build()
    if args.write:  # --only updates those cases and keeps the others
        cases = {**(golden(SECTION) or {}), **got} if args.only else got
        store_golden(SECTION, cases)
        print(f"wrote {len(got)} cases for {mine} to {GOLDEN_FILE}")
        return 0
    stored = golden(SECTION)
    if stored is None:
        others = [b for b in golden_builds() if golden(SECTION, b) is not None]
        if not others:
            print(f"no seed hashes stored in {GOLDEN_FILE}: run with --write on the reference "
                  "code", file=sys.stderr)
            return 1
        stored = golden(SECTION, others[0])
        print(f"note: no hashes are stored for this build ({mine}); comparing with those of "
              f"{others[0]}: a difference may be the libraries', not the code's")
    bad = 0
    print(f"{'case':28s} {'episodes':>9s} {'evals':>6s} {'weights':>8s}")
    for name, h in got.items():
        ok = {k: name in stored and h[k] == stored[name][k]
              for k in ("episodes", "evals", "weights")}
        bad += not all(ok.values())
        print(f"{name:28s} " + " ".join(f"{'same' if v else 'DIFF':>8s}" for v in ok.values()))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
