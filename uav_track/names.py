"""Every name a user can pick, in one torch-free module: algorithms, plants, tasks, rewards,
observation layouts, presets, cameras.

Other modules import these tuples and :func:`check_name`; nothing else spells the lists.
"""

from __future__ import annotations

ALGORITHMS = ("qac", "ddpg", "cqac", "cddpg")
COMPENSATED = ("cqac", "cddpg")

# The plant ladder, least to most realistic. "quadrotor_ideal" is the ideal rigid body kept
# for ablations; "quadrotor" the credible airframe, kept bit for bit so its runs keep their
# meaning; "quadrotor_mismatch" draws mass, inertia, thrust coefficient and motor lag per
# episode; "quadrotor_realistic" (the default) adds every modelled effect, a mild parameter
# spread, Dryden gusts and motion-capture sensing (noise, latency).
PLANTS = ("point_mass", "quadrotor_ideal", "quadrotor", "quadrotor_mismatch",
          "quadrotor_realistic")
QUADROTOR_PLANTS = PLANTS[1:]
# The rung `train` and `demo` fly without --plant: realistic flight, what a real drone senses
# and meets.
DEFAULT_PLANT = "quadrotor_realistic"

TASKS = ("catch", "track")
# "zero_inside": the paper's reward, 0 inside the success radius, else minus the distance.
# "precise": "dense" plus a log term whose slope at zero error is 2.5x the distance term's,
# so the last centimetres still pay (uav_track.task.reward).
# "log": "dense" with the distance term -log(1 + d / 0.05 m): a return that spans centimetres
# as widely as metres, so a critic can resolve the last ones.
REWARDS = ("zero_inside", "dense", "precise", "log")
# "state": the paper's 9-D state (p, v, p*); "error": error coordinates; "error_integral":
# those plus the integral of the position error (what PID control integrates).
OBS_MODES = ("state", "error", "error_integral")
# Named training recipes (uav_track.training.presets): "tracking", the 0.2 defaults; "paper",
# the paper's protocol; "log_reward", what learned best (the train default for DDPG and
# CDDPG); "log_smooth1", the same with a stronger smoothness term; "quick", log_reward at
# the demo's budget.
PRESETS = ("tracking", "paper", "log_reward", "log_smooth1", "quick")
CAMERAS = ("follow", "overview", "chase")
# The classical references (uav_track.control): PD + FF, PID + FF, PID + FF with the nominal
# drag and lag feed-forward, and the nonlinear MPC (the extra uav-track[mpc]).
REFERENCES = ("pd", "pid", "pid_drag_lag", "mpc")

# Spellings of uav-track 0.1, accepted for one release: there "paper" named an observation
# layout, a reward and a preset, and "track" a task, a preset and a camera.
ALIASES = {
    "obs_mode": {"paper": "state"},
    "reward": {"paper": "zero_inside"},
    "preset": {"track": "tracking"},
    "camera": {"track": "chase"},
}

_KINDS = {
    "algo": ALGORITHMS,
    "plant": PLANTS,
    "task": TASKS,
    "reward": REWARDS,
    "obs_mode": OBS_MODES,
    "preset": PRESETS,
    "camera": CAMERAS,
}


def canonical(kind: str, name: object) -> object:
    """``name`` with a 0.1 spelling (:data:`ALIASES`) replaced by today's."""
    return ALIASES.get(kind, {}).get(name, name) if isinstance(name, str) else name


def check_name(kind: str, name: object, what: str | None = None) -> str:
    """The canonical ``name`` if it is a valid ``kind`` ("plant", "algo", ...; old spellings
    accepted), else a one-line ValueError listing the choices (``what`` names the argument
    in the message; default ``kind``)."""
    choices = _KINDS[kind]
    name = canonical(kind, name)
    if not isinstance(name, str) or name not in choices:
        raise ValueError(f"unknown {what or kind} {name!r}; choose one of {', '.join(choices)}")
    return name


def is_quadrotor(plant: str) -> bool:
    """Whether ``plant`` is one of the MuJoCo quadrotor rungs."""
    return plant in QUADROTOR_PLANTS
