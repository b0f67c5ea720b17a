"""The actuator envelopes: the agent's action map and the references' bound are one set."""

import math

import numpy as np
import pytest

from uav_track.task.envelope import (
    BoxEnvelope,
    ThrustEnvelope,
    airframe_envelope,
    make_envelope,
)

G = 9.81


def cube(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1, 1, (n, 3))
    u[: n // 4] = np.sign(u[: n // 4])  # corners and faces too
    return u


def inside(env: ThrustEnvelope, a: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    f = a + np.array([0.0, 0.0, env.gravity])
    h = np.hypot(f[:, 0], f[:, 1])
    return ((f[:, 2] >= env.f_min - tol) & (np.linalg.norm(f, axis=1) <= env.f_max + tol)
            & (h <= f[:, 2] * math.tan(env.tilt_max) + tol))


def test_airframe_envelope_is_derived_from_the_model():
    e = airframe_envelope()
    # Blackbird: 4 rotors of 6.0 N, 0.752 kg; 80 % for the position loop; 40 deg tilt limit.
    assert e.f_max == pytest.approx(0.8 * 4 * 6.0 / 0.752, rel=1e-6)
    assert e.tilt_max == pytest.approx(math.radians(40.0), rel=1e-6)
    assert e.up_max == pytest.approx(15.72, abs=0.01)
    assert e.horizontal_max == pytest.approx(G * math.tan(math.radians(40.0)), rel=1e-6)
    assert make_envelope("airframe", a_max=2.0) == e


def test_every_action_is_flyable_and_maps_back_to_itself():
    e = airframe_envelope()
    u = cube(4000)
    u_disc = u.copy()
    r = np.hypot(u[:, 0], u[:, 1])
    u_disc[:, :2] /= np.maximum(r, 1.0)[:, None]
    a = e.command(u)
    assert inside(e, a).all()
    top = u[:, 2] == 1.0  # full climb: no horizontal reach left, so any u_xy gives a
    np.testing.assert_array_equal(a[top, :2], 0.0)
    np.testing.assert_allclose(e.normalise(a)[~top], u_disc[~top], atol=1e-9)
    np.testing.assert_array_equal(e.command(np.zeros(3)), np.zeros(3))  # u = 0 is hover
    np.testing.assert_allclose(e.command([0, 0, 1]), [0, 0, e.up_max])
    np.testing.assert_allclose(e.command([0, 0, -1]), [0, 0, -e.down_max])
    np.testing.assert_allclose(e.command([1, 0, 0]), [e.horizontal_max, 0, 0])


def test_saturation_keeps_altitude_first_then_the_horizontal_direction():
    e = airframe_envelope()
    rng = np.random.default_rng(1)
    a = rng.normal(0, 20, (4000, 3))
    s = e.saturate(a)
    assert inside(e, s).all()
    np.testing.assert_allclose(e.saturate(s), s, atol=1e-12)  # idempotent
    inner = e.command(cube(500, seed=2))
    np.testing.assert_allclose(e.saturate(inner), inner, atol=1e-12)  # the set is kept
    # The vertical part is clipped alone; the horizontal keeps its direction.
    np.testing.assert_allclose(s[:, 2], np.clip(a[:, 2], e.f_min - G, e.f_max - G))
    cos = np.sum(s[:, :2] * a[:, :2], axis=1) / (np.linalg.norm(s[:, :2], axis=1)
                                                 * np.linalg.norm(a[:, :2], axis=1) + 1e-300)
    moved = np.linalg.norm(s[:, :2], axis=1) > 1e-9
    np.testing.assert_allclose(cos[moved], 1.0, atol=1e-9)
    # 12 m/s^2 sideways at hover: cut to the 40 deg tilt, g tan 40 = 8.23 m/s^2.
    np.testing.assert_allclose(e.saturate([12.0, 0, 0]), [8.2316, 0, 0], atol=1e-4)


def test_the_box_is_the_paper_action():
    b = BoxEnvelope(2.0)
    u = cube(100)
    np.testing.assert_array_equal(b.command(u), u * 2.0)
    np.testing.assert_array_equal(b.command([3.0, -2.0, 0.5]), [2.0, -2.0, 1.0])
    np.testing.assert_allclose(b.normalise(b.saturate([5.0, 1.0, -9.0])), [1.0, 0.5, -1.0])


@pytest.mark.parametrize("kwargs, match", [
    ({"f_max": 5.0, "tilt_max": 0.5, "f_min": 1.0}, "contain hover"),
    ({"f_max": 20.0, "tilt_max": 1.6, "f_min": 1.0}, "tilt_max"),
    ({"f_max": 20.0, "tilt_max": 0.5, "f_min": -1.0}, "f_min"),
])
def test_bad_envelopes_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ThrustEnvelope(**kwargs)


def test_unknown_envelope_names_the_choices():
    with pytest.raises(ValueError, match="box, airframe"):
        make_envelope("cone", 2.0)


def test_the_agent_and_every_reference_share_one_envelope():
    from uav_track.control import PIDReferenceController, ReferenceController, make_reference
    from uav_track.envs import TrackingEnv

    env = TrackingEnv(plant="point_mass", envelope="airframe").unwrapped
    assert env.envelope is make_envelope("airframe", 2.0)  # one object, built once
    for cls in (ReferenceController, PIDReferenceController):
        assert cls.for_env(env).envelope is env.envelope
    for name in ("pd", "pid", "pid_drag_lag"):
        ref = make_reference(name, plant="point_mass", envelope="airframe")
        assert ref.envelope is env.envelope
    # On the box env the references keep their norm bound at a_max (no envelope object).
    assert ReferenceController.for_env(TrackingEnv(plant="point_mass")).envelope is None
    # A command the envelope cuts comes out as the action that maps onto the cut command.
    pd = make_reference("pd", envelope="airframe")
    obs = np.zeros(12, dtype=np.float32)
    obs[0] = 3.0  # 3 x POS_SCALE m of x error: kp e far beyond the 8.23 m/s^2 reach
    u = pd(obs)
    a = env.envelope.command(u)
    np.testing.assert_allclose(a, [env.envelope.horizontal_max, 0, 0], atol=1e-5)


def test_realistic_flight_defaults_to_the_airframe_envelope_and_older_rungs_keep_the_box():
    import gymnasium as gym

    import uav_track  # noqa: F401  (registers the ids)
    from uav_track.envs import EnvConfig, TrackingEnv
    from uav_track.task.envelope import BoxEnvelope, ThrustEnvelope

    assert EnvConfig(plant="quadrotor_realistic").envelope == "airframe"
    assert EnvConfig(plant="quadrotor_realistic", envelope="box").envelope == "box"
    for plant in ("point_mass", "quadrotor_ideal", "quadrotor", "quadrotor_mismatch"):
        assert EnvConfig(plant=plant).envelope == "box"
    env = gym.make("UavTrack/QuadrotorRealistic-v1").unwrapped
    assert isinstance(env.envelope, ThrustEnvelope) and env.envelope_name == "airframe"
    # A full horizontal command asks for the airframe's 8.2 m/s^2, not the box's 2.
    assert abs(env.envelope.command(np.array([1.0, 0.0, 0.0]))[0] - 8.23) < 0.01
    assert isinstance(TrackingEnv(plant="point_mass").envelope, BoxEnvelope)
