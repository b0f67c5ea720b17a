"""``uav-track train`` and ``uav-track config``."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import json
import re
from pathlib import Path
from typing import Any

from uav_track.cli.common import CliError, format_metrics, name_of
from uav_track.names import ALGORITHMS, DEFAULT_PLANT, OBS_MODES, PLANTS, PRESETS, REWARDS
from uav_track.overrides import scoped, single_overrides, split_key

# flag -> the config key it sets; a flag and a --set (or --config) of the same key conflict.
_FLAG_KEYS = {"algo": "agent.algo", "plant": "env.plant", "obs_mode": "env.obs_mode",
              "reward": "env.reward", "seed": "seed", "steps": "total_steps",
              "num_envs": "num_envs", "out": "run_dir"}
_DEFAULTS = {"algo": "cddpg", "plant": DEFAULT_PLANT, "seed": 0}


def add_train_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--algo", default=None, choices=ALGORITHMS, help="default cddpg")
    p.add_argument("--plant", default=None, choices=PLANTS, help=f"default {DEFAULT_PLANT}")
    p.add_argument("--preset", default=None, choices=PRESETS, type=name_of("preset"),
                   help="named training recipe (`uav-track config --presets` lists them; "
                        "default: the best measured one for --algo, log_reward for DDPG and "
                        "CDDPG); flags and --set apply on top")
    p.add_argument("--seed", type=int, default=None, help="seeds env and agent (default 0)")
    p.add_argument("--seeds", type=seed_spec, default=None, metavar="SPEC",
                   help="train K seeds of one configuration in one process, their agents "
                        "updated together in one batch: SPEC 0-4 (0 to 4) or 0,2,5. Each seed "
                        "writes its own ordinary run folder, runs/<algo>-<plant>-seed<k> (with "
                        "--out DIR: DIR/seed<k>), with the files and numbers its solo run "
                        "(--seed k) writes, the ms_per_step column aside; every algorithm "
                        "batches, QAC and CQAC too. No batched resume: each folder continues "
                        "alone with --resume DIR. Not with --seed or --resume")
    p.add_argument("--steps", type=int, default=None,
                   help="env steps to train (default: the preset's)")
    p.add_argument("--obs-mode", choices=OBS_MODES, default=None, type=name_of("obs_mode"),
                   help="observation layout (default: the preset's)")
    p.add_argument("--reward", choices=REWARDS, default=None, type=name_of("reward"),
                   help="reward preset (default: the preset's)")
    p.add_argument("--num-envs", type=int, default=None,
                   help="parallel envs stepped together (default: the preset's; DDPG/CDDPG)")
    p.add_argument("--set", action="append", metavar="FIELD=VALUE",
                   help="override any config field (repeatable)")
    p.add_argument("--config", type=Path, default=None, metavar="FILE",
                   help="start from this config.json (flags and --set apply on top)")
    p.add_argument("--out", type=Path, default=None,
                   help="run folder (default runs/<algo>-<plant>-seed<seed>; with --seeds "
                        "the folder of the seeds' folders DIR/seed<k>)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a run already in --out (default: refuse)")
    p.add_argument("--resume", type=Path, metavar="RUN_DIR", default=None,
                   help="continue the run in RUN_DIR with its own config (no other options)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def build_config(args: argparse.Namespace) -> Any:
    """The TrainConfig the flags, --config and --set describe (each key set once)."""
    from uav_track import training

    over = single_overrides(args.set)
    base: dict[str, Any] = {}
    if args.config is not None:
        base = _read_config_file(args.config)
    flat = {f"{scope}.{k}" if scope != "train" else k: v
            for scope, kv in over.items() for k, v in kv.items()}
    for flag, key in _FLAG_KEYS.items():
        value = getattr(args, flag)
        if value is not None and key in flat:
            raise CliError(f"--{flag.replace('_', '-')} and --set {key} both set {key}; give "
                           "it once")
        if value is not None:
            flat[key] = str(value) if flag == "out" else value
    if args.steps is not None and args.steps < 1:
        raise CliError(f"--steps must be >= 1, got {args.steps}")
    if base:
        data = base
        data.setdefault("agent", {})
        data.setdefault("env", {})
        for key, value in flat.items():
            scope, name = split_key(key)
            (data if scope == "train" else data[scope])[name] = value
        if args.preset is not None:
            raise CliError("--preset and --config both choose the env; give one")
        data["run_dir"] = flat.get("run_dir") or data.get("run_dir") or "runs/train"
        data["progress"] = not args.no_progress
        return training.TrainConfig.from_dict(data)
    algo = flat.pop("agent.algo", _DEFAULTS["algo"])
    groups = scoped(flat)
    env, agent, train = groups["env"], groups["agent"], groups["train"]
    env.setdefault("plant", _DEFAULTS["plant"])
    train.setdefault("seed", _DEFAULTS["seed"])
    train.setdefault("run_dir", str(Path("runs") / f"{algo}-{env['plant']}-seed{train['seed']}"))
    train["progress"] = not args.no_progress
    preset = args.preset or training.default_preset(algo)
    return training.default_config(algo, preset, agent=agent, env=env, **train)


def _read_config_file(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CliError(f"--config {path}: cannot read a JSON config ({e})") from None
    if not isinstance(data, dict):
        raise CliError(f"--config {path}: expected a JSON object of config fields")
    return data


def check_out_is_free(run_dir: Path, overwrite: bool) -> None:
    """Refuse to train into a folder that holds something, unless asked to replace it."""
    if run_dir.exists() and not run_dir.is_dir():
        raise CliError(f"--out {run_dir} is a file, not a folder")
    from uav_track.training.files import is_run_folder

    if not (run_dir.is_dir() and any(p.name != ".lock" for p in run_dir.iterdir())):
        return
    if not is_run_folder(run_dir):
        raise CliError(f"{run_dir} holds files but is not a uav-track run folder (no valid "
                       "config.json); choose another --out (--overwrite replaces only a run)")
    if not overwrite:
        raise CliError(f"{run_dir} already holds a run; continue it with --resume {run_dir}, "
                       "replace it with --overwrite, or choose another --out")


def seed_spec(text: str) -> list[int]:
    """``--seeds``: ``A-B`` (A to B inclusive) or ``A,B,C``, distinct non-negative ints."""
    spec = text.strip()
    form = "give seeds as A-B (A to B inclusive, e.g. 0-4) or A,B,C (e.g. 0,2,5)"
    bounds = re.fullmatch(r"(\d+)\s*-\s*(\d+)", spec)
    if bounds:
        lo, hi = int(bounds.group(1)), int(bounds.group(2))
        if lo > hi:
            raise argparse.ArgumentTypeError(f"the range {spec} is empty (a range runs "
                                             f"upward: {hi}-{lo})")
        return list(range(lo, hi + 1))
    parts = [p.strip() for p in spec.split(",")]
    if not all(p.isdigit() for p in parts):
        raise argparse.ArgumentTypeError(f"{form}, got {text!r}")
    seeds = [int(p) for p in parts]
    repeated = sorted({s for s in seeds if seeds.count(s) > 1})
    if repeated:
        raise argparse.ArgumentTypeError(f"{text!r} repeats seed "
                                         f"{', '.join(map(str, repeated))} (a repeated seed "
                                         "repeats a run)")
    return seeds


def cmd_train(args: argparse.Namespace) -> int:
    from uav_track import training

    if args.seeds is not None:
        return _train_seeds(args)
    if args.resume is not None:
        given = [f"--{k.replace('_', '-')}" for k in (*_FLAG_KEYS, "preset", "config")
                 if getattr(args, k) is not None] + (["--set"] if args.set else []) \
            + (["--overwrite"] if args.overwrite else [])
        if given:
            raise CliError(f"--resume continues a run with its own config; drop "
                           f"{', '.join(given)} (or start a new run)")
        if not (args.resume / "config.json").is_file():
            raise CliError(f"{args.resume} is not a run folder (no config.json)")
        result = training.resume(args.resume)
    else:
        config = build_config(args)
        check_out_is_free(Path(config.run_dir), args.overwrite)
        if config.effective_steps != config.total_steps:
            print(f"note: {config.total_steps} steps over {config.num_envs} envs run to "
                  f"{config.effective_steps} (every vector step takes one step in each env)")
        result = training.train(config)
    print(f"trained {len(result.episodes)} episodes; run folder {result.run_dir}/")
    print(final_summary(result))
    return 0


def _train_seeds(args: argparse.Namespace) -> int:
    from uav_track.training.many import seed_run_dirs, train_many

    if args.resume is not None:
        raise CliError("--seeds starts new runs and --resume continues one; give one (the "
                       "folders of --seeds resume one by one: --resume DIR)")
    train_sets = single_overrides(args.set).get("train", {})
    if args.seed is not None or "seed" in train_sets:
        raise CliError(f"--seeds and {'--seed' if args.seed is not None else '--set seed'} "
                       "both choose the seed; give one")
    config = build_config(args)
    out = args.out if args.out is not None else train_sets.get("run_dir")
    algo, plant = config.agent.algo, config.env.plant
    dirs = seed_run_dirs(out, args.seeds) if out is not None else [
        Path("runs") / f"{algo}-{plant}-seed{k}" for k in args.seeds]
    for run_dir in dirs:
        check_out_is_free(run_dir, args.overwrite)
    if config.effective_steps != config.total_steps:
        print(f"note: {config.total_steps} steps over {config.num_envs} envs run to "
              f"{config.effective_steps} (every vector step takes one step in each env)")
    results = train_many(config, args.seeds, dirs, overwrite=args.overwrite)
    for seed, result in zip(args.seeds, results, strict=True):
        print(seed_line(seed, result))
    return 0


def seed_line(seed: int, result: Any) -> str:
    """One seed of ``--seeds`` in one line: episodes, folder, the final helix evaluation."""
    head = f"seed {seed}: trained {len(result.episodes)} episodes; run folder {result.run_dir}/"
    final, agent = result.final_eval, result.agent
    if not final:
        return f"{head}; no final evaluation (the run stopped before its end)"

    def flight(prefix: str) -> str:
        text = (f"mean error {final[prefix + 'pos_err_mean']:.4f} m, RMS "
                f"{final[prefix + 'pos_err_rms']:.4f} m, within r "
                f"{100 * final[prefix + 'frac_within_r']:.1f}%")
        return text + ("" if final.get(prefix + "completed", 1) else ", LEFT THE BOX")

    line = f"{head}; helix, the actor alone: {flight('actor_')}"
    if agent.comp is not None and agent.beta > 0:
        line += f"; the agent as it acts (beta {agent.beta:.3g}): {flight('')}"
    return line


def final_summary(result: Any) -> str:
    """The final helix evaluation, labelled: the actor alone (the learned policy) first, then
    the hybrid a compensated agent flies (with its beta), and flights that left the box."""
    final, agent = result.final_eval, result.agent
    if not final:
        return "no final evaluation (the run stopped before its end)"
    name = result.run_dir.name
    actor = {k[6:]: v for k, v in final.items() if k.startswith("actor_")}
    blocks = [_flight(actor, f"final helix evaluation ({name}): the actor alone, the "
                             "learned policy")]
    if agent.comp is not None:
        if agent.beta == 0:
            blocks.append(f"beta (the C-Net's weight) reached 0 by step {agent.steps}: the "
                          "agent flies the actor alone")
        else:
            blocks.append(_flight(final, f"the agent as it acts: actor + beta x C-Net, beta = "
                                         f"{agent.beta:.3g}"))
    return "\n".join(blocks)


def _flight(metrics: dict[str, Any], title: str) -> str:
    text = format_metrics(metrics, title)
    if not metrics.get("completed", 1):
        text += "\nthis flight LEFT THE BOX before the helix ended (errors up to there)"
    return text


# ---------------------------------------------------------------------------- config
def add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--list", action="store_true", help="print the fields (the default)")
    p.add_argument("--presets", action="store_true",
                   help="print the named presets: what each sets and its measured run")
    p.add_argument("--json", action="store_true", help="as JSON")


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each dataclass field (the convention of the config classes)."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs = {}
    for node, nxt in zip(body, body[1:], strict=False):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)):
            docs[node.target.id] = " ".join(str(nxt.value.value).split())
    return docs


def config_rows() -> list[dict[str, str]]:
    from uav_track.agents.config import AgentConfig
    from uav_track.training import EnvConfig, TrainConfig
    from uav_track.training.config import DERIVED_AGENT_FIELDS

    rows = []
    for prefix, cls in (("", TrainConfig), ("agent.", AgentConfig), ("env.", EnvConfig)):
        docs, default = field_docs(cls), cls()
        for f in dataclasses.fields(cls):
            if f.name in ("agent", "env") or (cls is AgentConfig
                                              and f.name in DERIVED_AGENT_FIELDS):
                continue  # a run's agent reads env.obs_mode
            value = getattr(default, f.name)
            rows.append({"key": prefix + f.name, "type": type(value).__name__,
                         "default": json.dumps(value), "doc": docs.get(f.name, "")})
    return rows


def preset_rows() -> list[dict[str, Any]]:
    from uav_track.names import ALGORITHMS
    from uav_track.training import PRESET_TABLE, default_preset

    rows = []
    for name, p in PRESET_TABLE.items():
        sets = {**{f"env.{k}": v for k, v in p.env.items()},
                **{f"agent.{k}": v for k, v in p.agent.items()}, **p.train}
        rows.append({"name": name, "doc": p.doc, "sets": sets, "qac_cqac": p.online,
                     "default_for": [a for a in ALGORITHMS if default_preset(a) == name],
                     "measured": p.measured})
    return rows


def cmd_config(args: argparse.Namespace) -> int:
    if args.presets:
        rows = preset_rows()
        if args.json:
            print(json.dumps(rows, indent=2))
            return 0
        for r in rows:
            default = f" (the default for {', '.join(r['default_for'])})" \
                if r["default_for"] else ""
            print(f"{r['name']}{default}: {r['doc']}")
            sets = ", ".join(f"{k}={json.dumps(v)}" for k, v in r["sets"].items())
            print(f"  sets: {sets or 'nothing (the defaults)'}")
            if r["qac_cqac"]:
                print(f"  QAC/CQAC: {', '.join(f'{k}={v}' for k, v in r['qac_cqac'].items())}")
            print(f"  measured: {r['measured']}")
        return 0
    rows = config_rows()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    width = max(len(r["key"]) for r in rows)
    for r in rows:
        print(f"{r['key']:<{width}}  {r['type']:<6} {r['default']:<14} {r['doc']}")
    return 0
