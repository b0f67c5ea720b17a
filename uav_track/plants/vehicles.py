"""The plant ladder's quadrotor rungs as keyword sets of :class:`QuadrotorPlant`.

- ``quadrotor_ideal``: the ideal rigid body (the constructor's defaults; kept bit for bit for
  ablations): thrust within one physics step, no drag, inner loop tuned for that.
- ``quadrotor``: the credible airframe, the default. Rotor-speed dynamics with the identified
  time constant, thrust k_f w^2 within the rotor-speed limits, identified rotor-induced and
  parasitic drag, and the inner loop retuned for the motor lag (gains ``"motor_lag"``).
- ``quadrotor_mismatch``: ``quadrotor`` whose true mass, inertia, k_f and motor time
  constant are drawn per episode; the inner loop and the references keep the nominal ones.

Every number is the model's (``assets/quadrotor.xml``, sources in ``assets/README.md``),
except the mismatch ranges below, which are design choices stated with their reason.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

# Per-episode mismatch, uniform factors on the nominal value. Why these widths:
# - mass +-10 %: a battery or payload change (the 10 % heavier vehicle);
# - inertia: one common factor +-15 % (payload placement) times +-3 % per axis. The airframe
#   is flat (J_x + J_y = 4.6e-3 vs J_z = 4.3e-3 kg m^2), so independent per-axis factors
#   may not exceed high/low = 1.07 or the triangle inequality breaks; 1.03/0.97 = 1.062;
# - k_f +-10 %: propeller wear, air density, battery sag;
# - motor tau +-20 %: identification spread of a first-order fit.
MISMATCH = {
    "mass_scale_range": (0.9, 1.1),
    "inertia_common_scale_range": (0.85, 1.15),
    "inertia_scale_range": (0.97, 1.03),
    "thrust_coeff_scale_range": (0.9, 1.1),
    "motor_tau_scale_range": (0.8, 1.2),
}


@lru_cache(maxsize=1)
def _identified() -> dict[str, float]:
    from uav_track.plants.quadrotor import model_path, rotor_params
    from uav_track.viz.gl import import_mujoco

    mujoco = import_mujoco()

    p = rotor_params(mujoco.MjModel.from_xml_path(str(model_path())))
    return {"rotor_drag": p.rotor_drag, "parasitic_drag": p.parasitic_drag}


def rung_kwargs(name: str) -> dict[str, Any]:
    """:class:`QuadrotorPlant` keyword arguments of a quadrotor rung (a fresh dict)."""
    if name == "quadrotor_ideal":
        return {}
    realistic = {"rotor_dynamics": True, "attitude_gains": "motor_lag", **_identified()}
    if name == "quadrotor":
        return realistic
    if name == "quadrotor_mismatch":
        return {**realistic, **MISMATCH}
    raise ValueError(f"{name!r} is not a quadrotor rung")
