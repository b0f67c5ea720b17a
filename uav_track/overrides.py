"""One grammar for config overrides, shared by ``train``, ``compare`` and ``reproduce``.

An override is ``KEY=VALUE``. KEY is a TrainConfig field (``eval_every``), ``agent.<field>``
or ``env.<field>``. VALUE is read as JSON, else as a Python literal (so ``[64,64]``,
``(64, 64)``, ``3e-4``, ``true`` and ``True`` all work; lists become tuples), else kept as
text. The same key given twice is a grid axis for ``compare`` and an error for ``train``.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import json
from collections.abc import Iterable, Sequence
from typing import Any

SCOPES = ("agent", "env", "train")


def parse_value(text: str) -> Any:
    """An override value: JSON or a Python literal (lists become tuples), else the text."""
    for parse in (json.loads, ast.literal_eval):
        try:
            value = parse(text)
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            continue
        return _tuples(value)
    return text


def _tuples(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_tuples(v) for v in value)
    return value


def parse_overrides(items: Sequence[str] | None) -> dict[str, list[Any]]:
    """``["k=v", "k=w", "j=x"]`` -> ``{"k": [v, w], "j": [x]}``, keys checked against the
    config fields (an unknown one names the closest valid key)."""
    out: dict[str, list[Any]] = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set takes FIELD=VALUE (e.g. agent.actor_lr=3e-4), got {item!r}")
        value = parse_value(text.strip())
        if value in out.setdefault(key, []):
            raise ValueError(f"--set {key}={text} given twice")
        out[key].append(value)
    check_override_keys(out)
    return out


def split_key(key: str) -> tuple[str, str]:
    """(scope, field) of an override key: ``"agent.actor_lr"`` -> ``("agent", "actor_lr")``,
    a TrainConfig field's scope is ``"train"``. The one place a key is split."""
    scope, _, name = key.rpartition(".")
    return scope or "train", name


def scoped(flat: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Flat override keys grouped by :func:`split_key`: ``{"agent": {..}, "env": {..},
    "train": {..}}``."""
    out: dict[str, dict[str, Any]] = {scope: {} for scope in SCOPES}
    for key, value in flat.items():
        scope, name = split_key(key)
        out.setdefault(scope, {})[name] = value
    return out


def single_overrides(items: Sequence[str] | None) -> dict[str, dict[str, Any]]:
    """``--set`` items for one run: ``{"agent": {...}, "env": {...}, "train": {...}}``; a key
    given twice is an error (a grid axis needs ``compare``)."""
    parsed = parse_overrides(items)
    for key, values in parsed.items():
        if len(values) > 1:
            raise ValueError(f"--set {key} given {len(values)} times; one run takes one value "
                             "(use `uav-track compare` for a grid)")
    return scoped({key: values[0] for key, values in parsed.items()})


def config_fields() -> dict[str, dict[str, dataclasses.Field]]:
    """The override scopes and their fields: ``{"": TrainConfig, "agent.": ..., "env.": ...}``."""
    from uav_track.agents.config import AgentConfig
    from uav_track.training import EnvConfig, TrainConfig

    return {
        "": {f.name: f for f in dataclasses.fields(TrainConfig) if f.name not in SCOPES},
        "agent.": {f.name: f for f in dataclasses.fields(AgentConfig)},
        "env.": {f.name: f for f in dataclasses.fields(EnvConfig)},
    }


def check_override_keys(keys: Iterable[str]) -> None:
    """Raise ValueError for a key that is not a config field, suggesting the closest one."""
    fields = config_fields()
    valid = [prefix + name for prefix, names in fields.items() for name in names]
    owners = {"": "TrainConfig", "agent.": "AgentConfig", "env.": "EnvConfig"}
    for key in keys:
        scope, name = split_key(key)
        prefix = "" if scope == "train" else f"{scope}."
        if prefix not in fields:
            raise ValueError(f"--set {key}: prefix must be agent. or env. (or none), got "
                             f"{prefix[:-1]!r}")
        if name in fields[prefix]:
            continue
        close = difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown {owners[prefix]} fields: [{name!r}]{hint} "
                         "(`uav-track config --list` prints every field)")
