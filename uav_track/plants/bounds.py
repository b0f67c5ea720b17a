"""Physical upper bounds on the plants' noise scales and sensor latency, and their check.

Beyond these a value is no harsher test of a controller, only a meaningless one (and a
std of 1e300 turns the state to inf within a step), so the plant constructors refuse it.
The numbers behind the reasons: the [0, 10]^3 m workspace, and the quadrotor model's full
thrust of 4 x 6 N on 0.752 kg (31.9 m/s^2, 22.1 m/s^2 net of gravity; ``assets/README.md``).
"""

from __future__ import annotations

import math
import numbers

MAX_PROCESS_NOISE_STD = 100.0
"""Process (acceleration) noise std, m/s^2 per axis (``noise_std``): about 10 g, three times
the most the quadrotor's rotors can push (3.25 g), so beyond it no vehicle could fly."""

MAX_POSITION_NOISE_STD = 10.0
"""Position sensor noise std, m per axis: the workspace's side; a larger error leaves the
reading no information about where in the workspace the vehicle is."""

MAX_VELOCITY_NOISE_STD = 20.0
"""Velocity sensor noise std, m/s per axis: about the fastest the quadrotor can fly inside
the workspace (from rest at full net thrust across its side: sqrt(2 x 22.1 x 10) = 21 m/s)."""

MAX_LATENCY = 1.0
"""Sensor latency, s: within it the quadrotor at full thrust crosses the workspace
(0.5 x 22.1 m/s^2 x 1 s^2 = 11 m); real position estimates lag 10-200 ms."""


def check_bounded(name: str, value: float, high: float, unit: str, bound: str) -> float:
    """``value`` as a float if it is a number in [0, ``high``], else a one-line ValueError
    naming the argument, the value, the range and the constant ``bound`` that says why."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and 0 <= value <= high):
        raise ValueError(
            f"{name} must be >= 0 and <= {high:g} {unit} "
            f"(uav_track.plants.bounds.{bound}), got {value!r}"
        )
    return float(value)
