"""How many parallel envs one process may hold: a ceiling and the machine's memory, checked
before any env is built (an oversized request would otherwise allocate for a minute and end
in a MemoryError)."""

from __future__ import annotations

from uav_track.config_checks import MEMORY_SHARE, machine_memory

MAX_NUM_ENVS = 10_000
"""Ceiling of num_envs: the env is built one env at a time, so 1e4 point masses already take
seconds to build (and more envs per step only add to the same batch)."""
ENV_BYTES = {"point_mass": 4 << 10, "quadrotor": 8 << 20}
"""Memory per parallel env, measured with ``ru_maxrss`` over 1 to 200 envs and rounded up:
~2.5 KB for the point mass, ~7 MB for every quadrotor rung (a MuJoCo model and data each)."""


def check_env_sizes(num_envs: int, plant: str, memory: int | None = None,
                    name: str = "num_envs") -> None:
    """Refuse ``num_envs`` beyond :data:`MAX_NUM_ENVS`, or whose envs (:data:`ENV_BYTES`)
    would take more than MEMORY_SHARE of the machine's RAM (``memory`` bytes; default: this
    machine's), before any env is built. ``name`` is how the error names the value (a
    config says ``TrainConfig.num_envs``)."""
    if num_envs > MAX_NUM_ENVS:
        raise ValueError(f"{name}={num_envs} is more than {MAX_NUM_ENVS} parallel envs; "
                         "choose a smaller value")
    memory = machine_memory() if memory is None else memory
    need = num_envs * ENV_BYTES["point_mass" if plant == "point_mass" else "quadrotor"]
    if memory and need > MEMORY_SHARE * memory:
        raise ValueError(f"{name}={num_envs}: {num_envs} {plant} envs need about "
                         f"{need / 2**30:.1f} GB of memory, more than {MEMORY_SHARE:.0%} of "
                         f"this machine's {memory / 2**30:.1f} GB of RAM; choose fewer envs")
