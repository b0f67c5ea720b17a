"""The classical references, the yardsticks every learned agent is compared with.

- ``"pd"``: :class:`ReferenceController`, PD + feed-forward of the target's acceleration.
- ``"pid"``: :class:`PIDReferenceController`, the same plus an integral with anti-windup.
- ``"pid_drag_lag"``: :class:`DragLagPIDController`, PID + feed-forward of the nominal drag
  and the vehicle's lag (:mod:`uav_track.control.feedforward`).
- ``"mpc"``: :class:`MPCReference`, nonlinear MPC on the nominal translational model through
  CasADi and IPOPT (the optional extra ``uav-track[mpc]``; :mod:`uav_track.control.mpc`).

All read ``obs_mode="error"`` observations (the errors, v* and a*), know the vehicle only
through its nominal model (:mod:`uav_track.control.nominal`), and return the normalised
action ``a / a_max`` with ``a`` saturated in norm at ``a_max``. The stateful ones (all but
PD) must be reset at every episode start; ``uav_track.evaluation.evaluate`` does so.
"""

from __future__ import annotations

from typing import Any

from uav_track.control.feedforward import DragLagPIDController
from uav_track.control.nominal import NominalModel, nominal_model, plant_model
from uav_track.control.pid import (
    DEFAULT_KD,
    DEFAULT_KI,
    DEFAULT_KP,
    PIDReferenceController,
    ReferenceController,
    split_obs,
)
from uav_track.envs.config import EnvConfig
from uav_track.names import REFERENCES

MODEL_BASED = ("pid_drag_lag", "mpc")
"""The references that fly on the plant's nominal model, so need to know the plant."""


def __getattr__(name: str) -> Any:
    # The MPC's module is light, but keep CasADi's import where it is needed.
    if name == "MPCReference":
        from uav_track.control.mpc import MPCReference

        return MPCReference
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_reference(name: str, a_max: float = EnvConfig.a_max, dt: float = EnvConfig.dt,
                   plant: str | None = None, plant_kwargs: dict[str, Any] | None = None,
                   envelope: str = EnvConfig.envelope, **gains: Any):
    """A classical reference by name (:data:`REFERENCES`); ``dt`` is the agent step (s).
    The defaults are the env's (EnvConfig), so a PD or PID reference fits the default env.

    The model-based ones (:data:`MODEL_BASED`) read the nominal model of rung ``plant`` built
    with ``plant_kwargs``; they have no default plant, since a wrong one would silently fly a
    wrong model. ``envelope`` is the env's (:data:`uav_track.task.envelope.ENVELOPES`, or
    "auto": the env's default on ``plant``): on
    "box" a reference bounds its command in norm at ``a_max``; on "airframe" it saturates in
    the same thrust envelope the agent's action maps into. ``gains`` go to the controller's
    constructor (a ``model=`` replaces the plant's nominal model)."""
    from uav_track.task.envelope import BoxEnvelope, auto_envelope, make_envelope

    bound = make_envelope(auto_envelope(plant) if envelope == "auto" else envelope, a_max)
    gains.setdefault("envelope", None if isinstance(bound, BoxEnvelope) else bound)
    if name == "pd":
        return ReferenceController(a_max=a_max, **gains)
    if name == "pid":
        return PIDReferenceController(a_max=a_max, dt=dt, **gains)
    if name in MODEL_BASED:
        if "model" not in gains:
            if plant is None:
                raise ValueError(f"reference {name!r} flies on the nominal model of its plant: "
                                 f"give plant= (one of the rungs of uav_track.names.PLANTS)")
            gains["model"] = plant_model(plant, dt, plant_kwargs)
        if name == "pid_drag_lag":
            return DragLagPIDController(a_max=a_max, dt=dt, **gains)
        from uav_track.control.mpc import MPCReference

        return MPCReference(a_max=a_max, dt=dt, **gains)
    raise ValueError(f"unknown reference {name!r}; choose one of {', '.join(REFERENCES)}")


def reference_for_env(name: str, env: dict[str, Any]):
    """Reference ``name`` built for the flight env ``env`` (:meth:`EnvConfig.env_kwargs`):
    its a_max, dt, rung, plant_kwargs and actuator envelope."""
    return make_reference(name, a_max=env["a_max"], dt=env["dt"], plant=env["plant"],
                          plant_kwargs=env.get("plant_kwargs"), envelope=env["envelope"])


def installed_references() -> list[str]:
    """The references this install can fly: the MPC needs the extra uav-track[mpc] (CasADi)."""
    import importlib.util

    return [r for r in REFERENCES if r != "mpc" or importlib.util.find_spec("casadi")]


__all__ = ["DEFAULT_KD", "DEFAULT_KI", "DEFAULT_KP", "MODEL_BASED", "REFERENCES",
           "DragLagPIDController", "MPCReference", "NominalModel", "PIDReferenceController",
           "ReferenceController", "installed_references", "make_reference", "nominal_model",
           "plant_model", "reference_for_env", "split_obs"]
