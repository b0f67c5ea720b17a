"""Type checks shared by the config dataclasses (AgentConfig, EnvConfig, TrainConfig), and
what this machine offers (RAM, cores) for the checks that size a run against it.

A config read from JSON or ``--set`` can carry any type; each field must have the type of its
default before the value checks run, so a wrong type is a one-line ``ValueError`` naming the
field and never a ``TypeError`` from deep inside training.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from typing import Any


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


# The exact type of a field's default -> (test a value must pass, how the error names it).
_CHECKS: dict[type, tuple[Callable[[Any], bool], str]] = {
    bool: (lambda v: isinstance(v, bool), "true/false"),
    int: (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
    float: (lambda v: _is_number(v) and math.isfinite(v), "a finite number"),
    str: (lambda v: isinstance(v, str), "a string"),
    tuple: (lambda v: isinstance(v, tuple) and all(_is_number(x) for x in v),
            "a list of numbers"),
    dict: (lambda v: isinstance(v, dict), "a mapping"),
}


def check_field_types(obj: Any) -> None:
    """Raise ValueError if a field's value does not have the type of the field's default."""
    for f in dataclasses.fields(obj):
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            continue
        check = _CHECKS.get(type(default))
        value = getattr(obj, f.name)
        if check is not None and not check[0](value):
            raise ValueError(f"{type(obj).__name__}.{f.name} must be {check[1]}, got "
                             f"{value!r} ({type(value).__name__})")


def check_known_fields(cls: type, data: Any) -> dict[str, Any]:
    """``data`` as a dict of ``cls`` fields (JSON lists as tuples), or a ValueError naming
    what is wrong."""
    if not isinstance(data, dict):
        raise ValueError(f"{cls.__name__} must be a mapping of fields, got "
                         f"{type(data).__name__}")
    unknown = set(data) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise ValueError(f"unknown {cls.__name__} fields: {sorted(unknown)}")
    return {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}


MEMORY_SHARE = 0.5
"""Largest share of the machine's RAM one part of a run (the agent, the envs) may take:
beyond it the run would swap or be killed part-way, so it is refused before allocating."""


def machine_memory() -> int | None:
    """Physical RAM in bytes (None where the platform does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def machine_cores() -> int:
    """The cores this process may run on (its CPU affinity where the platform has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
