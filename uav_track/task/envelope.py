"""Actuator envelopes: which accelerations a command may ask for, one object for all flyers.

An envelope maps the agent's normalised action ``u`` in ``[-1, 1]^3`` to a commanded
acceleration (:meth:`command`), and gives a classical controller the same bound
(:meth:`saturate`, then :meth:`normalise` to hand the env a normalised action), so an agent and
a reference can ask for exactly the same set of accelerations.

- :class:`BoxEnvelope`: ``a = a_max u``, each axis clipped on its own (the paper's action).
  Its box reaches ``sqrt(3) a_max`` in norm diagonally; the references of the box env keep
  their own norm bound at ``a_max``, as they always have.
- :class:`ThrustEnvelope`: what a quadrotor can fly. The specific thrust
  ``f = a + g e_z`` has a vertical part in ``[f_min, f_max]`` and tilts at most ``tilt_max``
  from vertical, within ``|f| <= f_max``. Saturation keeps the vertical part first, then
  shrinks the horizontal part in its direction: altitude before position, as the inner
  loop does (:mod:`uav_track.plants.attitude`) and as PX4's position controller does.
  :func:`airframe_envelope` derives it from the vehicle model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_track.plants.attitude import GRAVITY

# The share of the rotors' thrust the position loop may ask for: the rest keeps the attitude
# loop's torque authority at full collective (a rotor at its limit cannot add roll torque).
THRUST_MARGIN = 0.8
# The least collective the position loop may ask for (of hover): rotors cannot pull down and
# a free-falling vehicle has no attitude authority.
MIN_THRUST_FRACTION = 0.3
ENVELOPES = ("box", "airframe")
# The rungs whose default envelope is the airframe's: realistic flight flies all of it; the
# older rungs keep the paper's box, bit for bit.
FULL_ENVELOPE_PLANTS = ("quadrotor_realistic",)


@dataclass(frozen=True)
class BoxEnvelope:
    """``a = a_max u`` with ``u`` clipped to ``[-1, 1]`` per axis."""

    a_max: float

    def __post_init__(self) -> None:
        _positive("a_max", self.a_max)

    def command(self, u: np.ndarray) -> np.ndarray:
        return np.clip(u, -1.0, 1.0) * self.a_max

    def saturate(self, a: np.ndarray) -> np.ndarray:
        return np.clip(a, -self.a_max, self.a_max)

    def normalise(self, a: np.ndarray) -> np.ndarray:
        return np.asarray(a, dtype=np.float64) / self.a_max

    @property
    def horizontal_max(self) -> float:
        """The largest horizontal acceleration along one axis with zero vertical (m/s^2)."""
        return self.a_max


@dataclass(frozen=True)
class ThrustEnvelope:
    """Specific thrust ``f = a + g e_z`` with ``f_min <= f_z``, ``|f| <= f_max`` and a tilt of
    at most ``tilt_max`` (rad) from vertical.

    The normalised action: ``u_z`` sets the vertical acceleration, linear on each side of 0
    (``u_z = 1``: ``f_max - g`` up; ``u_z = -1``: ``f_min - g``, down), and ``u_xy`` (clipped
    to the unit disc) a fraction of the horizontal reach left at that vertical command. So
    ``u = 0`` is hover, every ``u`` is flyable, and every flyable acceleration has one ``u``
    (at full climb, ``u_z = 1``, no horizontal reach is left and every ``u_xy`` gives 0).
    """

    f_max: float
    tilt_max: float
    f_min: float
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        for name in ("f_max", "f_min", "gravity"):
            _positive(name, getattr(self, name))
        if not 0 < self.tilt_max < math.pi / 2:
            raise ValueError(f"tilt_max must be in (0, pi/2) rad, got {self.tilt_max!r}")
        if not self.f_min < self.gravity < self.f_max:
            raise ValueError(f"the envelope must contain hover: f_min {self.f_min} < g "
                             f"{self.gravity} < f_max {self.f_max} (m/s^2)")

    @property
    def up_max(self) -> float:
        return self.f_max - self.gravity

    @property
    def down_max(self) -> float:
        return self.gravity - self.f_min

    @property
    def horizontal_max(self) -> float:
        """The horizontal reach at zero vertical acceleration (m/s^2)."""
        return float(self._reach(np.float64(self.gravity)))

    def _reach(self, fz: np.ndarray) -> np.ndarray:
        """The largest horizontal specific thrust at vertical part ``fz``."""
        return np.minimum(fz * math.tan(self.tilt_max),
                          np.sqrt(np.maximum(self.f_max ** 2 - fz ** 2, 0.0)))

    def command(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=np.float64)
        uz = np.clip(u[..., 2], -1.0, 1.0)
        az = np.where(uz >= 0, uz * self.up_max, uz * self.down_max)
        uxy = u[..., :2]
        r = np.sqrt(np.sum(uxy * uxy, axis=-1))
        uxy = uxy / np.maximum(r, 1.0)[..., None]
        axy = uxy * self._reach(az + self.gravity)[..., None]
        return np.concatenate([axy, az[..., None]], axis=-1)

    def saturate(self, a: np.ndarray) -> np.ndarray:
        a = np.asarray(a, dtype=np.float64)
        fz = np.clip(a[..., 2] + self.gravity, self.f_min, self.f_max)
        h = np.sqrt(np.sum(a[..., :2] * a[..., :2], axis=-1))
        scale = np.minimum(1.0, self._reach(fz) / np.maximum(h, 1e-12))
        return np.concatenate([a[..., :2] * scale[..., None], (fz - self.gravity)[..., None]],
                              axis=-1)

    def normalise(self, a: np.ndarray) -> np.ndarray:
        """The ``u`` whose :meth:`command` is ``a`` (``a`` inside the envelope: saturate it
        first)."""
        a = np.asarray(a, dtype=np.float64)
        az = a[..., 2]
        uz = np.where(az >= 0, az / self.up_max, az / self.down_max)
        reach = self._reach(az + self.gravity)
        uxy = a[..., :2] / np.maximum(reach, 1e-12)[..., None]
        return np.concatenate([uxy, uz[..., None]], axis=-1)


def airframe_envelope(xml_path: str | None = None, margin: float = THRUST_MARGIN,
                      min_fraction: float = MIN_THRUST_FRACTION) -> ThrustEnvelope:
    """The thrust envelope of the quadrotor model's nominal airframe.

    ``f_max = margin * 4 T_max / m`` (what the rotors give, less the attitude loop's share),
    ``tilt_max`` the inner loop's commanded-tilt limit, ``f_min = min_fraction * g``.
    """
    from uav_track.plants.model import model_path, vehicle_params
    from uav_track.viz.gl import import_mujoco

    mujoco = import_mujoco()
    model = mujoco.MjModel.from_xml_path(str(xml_path or model_path()))
    params, gains = vehicle_params(model)
    if not 0 < margin <= 1 or not 0 < min_fraction < 1:
        raise ValueError(f"margin must be in (0, 1] and min_fraction in (0, 1), got "
                         f"{margin!r}, {min_fraction!r}")
    f_max = margin * len(params.rotor_xy) * params.thrust_max / params.mass
    return ThrustEnvelope(f_max=f_max, tilt_max=gains.tilt_max,
                          f_min=min_fraction * GRAVITY)


def auto_envelope(plant: str | None) -> str:
    """The envelope an env config's ``"auto"`` means on ``plant`` (None: the box)."""
    return "airframe" if plant in FULL_ENVELOPE_PLANTS else "box"


def make_envelope(name: str, a_max: float) -> BoxEnvelope | ThrustEnvelope:
    """An envelope by name (:data:`ENVELOPES`): "box" scales by ``a_max``; "airframe" is the
    quadrotor model's :func:`airframe_envelope` (``a_max`` unused)."""
    if name == "box":
        return BoxEnvelope(a_max)
    if name == "airframe":
        return _cached_airframe()
    raise ValueError(f"unknown envelope {name!r}; choose one of {', '.join(ENVELOPES)}")


_AIRFRAME: list[ThrustEnvelope] = []


def _cached_airframe() -> ThrustEnvelope:
    if not _AIRFRAME:
        _AIRFRAME.append(airframe_envelope())
    return _AIRFRAME[0]


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
