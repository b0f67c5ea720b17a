"""The MuJoCo quadrotor: model, plant, faults, realism options and the env on top of it."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import uav_track  # noqa: F401  (registers the env ids)
from uav_track import TrackingEnv
from uav_track.control import ReferenceController
from uav_track.evaluation import FLIGHT_TASK
from uav_track.plants import make_plant
from uav_track.plants.quadrotor import (
    ACTUATORS,
    BODY,
    FAILURES,
    QuadrotorPlant,
    model_path,
    vehicle_params,
)

G = 9.81
START = np.array([5.0, 5.0, 5.0])
# Measured 0.095 s for x and y (2nd-order attitude loop, wn = 30 rad/s, zeta = 0.8) and one
# 5 ms physics step for z (thrust acts at once); asserted with margin, see assets/README.md.
RISE_TIME_90 = {0: 0.12, 1: 0.12, 2: 0.01}


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(model_path()))


def warnings_total(data: mujoco.MjData) -> int:
    return int(data.warning.number.sum())


# ------------------------------------------------------------------ the MJCF model
def test_model_numbers_match_readme(model):
    body = model.body(BODY)
    assert body.mass[0] == pytest.approx(0.752)
    np.testing.assert_allclose(body.inertia, [0.0025, 0.0021, 0.0043])
    assert model.opt.timestep <= 0.005
    gears = np.array([model.actuator(a).gear for a in ACTUATORS])
    np.testing.assert_array_equal(gears[:, :5], [[0, 0, 1, 0, 0]] * 4)
    k = gears[:, 5]
    # Diagonal pairs (1-3, 2-4) share a sign, the two pairs cancel.
    assert k[0] == k[2] > 0 and k[1] == k[3] < 0 and k.sum() == 0
    t_max = np.array([model.actuator(a).ctrlrange[1] for a in ACTUATORS])
    twr = t_max.sum() / (body.mass[0] * G)
    assert 2.0 <= twr <= 4.0, twr
    hover = model.key("hover")
    assert hover.ctrl.sum() == pytest.approx(body.mass[0] * G, abs=1e-9)
    for name in ("body_gyro", "body_linacc", "body_quat"):
        model.sensor(name)  # raises KeyError when missing
    for name in ("chase", "overview"):
        model.camera(name)


def test_vehicle_params_read_by_name(model):
    params, gains = vehicle_params(model)
    assert params.rotor_xy == ((0.075, 0.1), (0.075, -0.1), (-0.075, -0.1), (-0.075, 0.1))
    assert params.yaw_coeff == (0.022, -0.022, 0.022, -0.022)
    assert params.thrust_max == 6.0 and params.gravity == pytest.approx(G)
    assert gains.natural_frequency == (30.0, 30.0, 8.0)
    assert gains.tilt_max == pytest.approx(math.radians(40), abs=1e-7)


def test_overview_camera_sees_whole_workspace(model):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = model.camera("overview").id
    pos, mat = data.cam_xpos[cam], data.cam_xmat[cam].reshape(3, 3)
    half = math.tan(math.radians(model.cam_fovy[cam]) / 2)
    for corner in np.array(np.meshgrid([0, 10], [0, 10], [0, 10])).T.reshape(-1, 3):
        x, y, z = mat.T @ (corner - pos)  # camera frame: looks along -z
        assert z < 0
        # Vertical fov binds; any render aspect >= 1 widens the horizontal one.
        assert abs(y / z) < half and abs(x / z) < half, corner


def test_random_controls_for_one_second_without_warnings(model):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange.T
    for _ in range(round(1.0 / model.opt.timestep)):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    assert warnings_total(data) == 0
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert data.time == pytest.approx(1.0)


def test_hover_keyframe_holds_altitude_open_loop(model):
    """Open loop: the keyframe's ctrl held for 5 s, no controller."""
    data = mujoco.MjData(model)
    key = model.key("hover")
    mujoco.mj_resetDataKeyframe(model, data, key.id)
    z = []
    for _ in range(round(5.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        z.append(data.qpos[2])
    assert np.max(np.abs(np.array(z) - key.qpos[2])) < 0.01
    np.testing.assert_allclose(data.qpos[:2], key.qpos[:2], atol=1e-6)


def test_hover_with_inner_loop_at_zero_command():
    plant = QuadrotorPlant()
    plant.reset(START, np.zeros(3), np.random.default_rng(0))
    z = []
    for _ in range(100):  # 5 s
        info = plant.step(np.zeros(3))
        assert "failure" not in info and not info["saturated"]
        z.append(plant.position[2])
    assert np.max(np.abs(np.array(z) - START[2])) < 0.01
    np.testing.assert_allclose(info["rotor_thrust"], plant.hover_ctrl, atol=1e-9)
    assert info["tilt"] < 1e-9


# ------------------------------------------------------------------ plant behaviour
def test_dt_must_be_a_multiple_of_the_timestep():
    assert QuadrotorPlant(dt=0.015).n_substeps == 3
    assert QuadrotorPlant(dt=0.05).n_substeps == 10
    for bad in (0.052, 0.0, -0.05, 0.001):
        with pytest.raises(ValueError, match="dt"):
            QuadrotorPlant(dt=bad)


def test_make_plant_builds_the_quadrotor():
    plant = make_plant("quadrotor_ideal", 0.05, noise_std=0.1)
    assert isinstance(plant, QuadrotorPlant) and plant.noise_std == 0.1
    assert not plant.rotor_dynamics and plant.drag_coeff == 0 and plant.motor_tau is None


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        QuadrotorPlant().step(np.zeros(3))


def test_reset_places_the_body_level_at_hover():
    plant = QuadrotorPlant()
    plant.reset(np.array([1.0, 2.0, 3.0]), np.array([0.5, -0.2, 0.1]), np.random.default_rng(0))
    np.testing.assert_array_equal(plant.position, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(plant.velocity, [0.5, -0.2, 0.1])
    np.testing.assert_array_equal(plant.quaternion, [1, 0, 0, 0])
    np.testing.assert_array_equal(plant.angular_velocity, [0, 0, 0])
    np.testing.assert_allclose(plant.data.ctrl, plant.hover_ctrl)
    # mj_forward ran: derived quantities match the new state.
    np.testing.assert_allclose(plant.data.xpos[plant.model.body(BODY).id], [1.0, 2.0, 3.0])


def step_response(axis: int, motor_tau: float | None = None, seconds: float = 1.0):
    """Achieved world acceleration after a 1 m/s^2 step command, one sample per 5 ms."""
    plant = QuadrotorPlant(dt=0.005, motor_tau=motor_tau)
    plant.reset(START, np.zeros(3), np.random.default_rng(0))
    cmd = np.zeros(3)
    cmd[axis] = 1.0
    acc, v0 = [], plant.velocity
    for _ in range(round(seconds / 0.005)):
        info = plant.step(cmd)
        assert "failure" not in info
        v1 = plant.velocity
        acc.append((v1 - v0) / 0.005)  # semi-implicit Euler: exactly the step's acceleration
        v0 = v1
    return np.array(acc), plant


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_acceleration_step_response(axis):
    acc, plant = step_response(axis)
    rise = (np.argmax(acc[:, axis] >= 0.9) + 1) * 0.005
    assert acc[:, axis].max() >= 0.9
    assert rise <= RISE_TIME_90[axis], rise
    assert acc[:, axis].max() < 1.1  # overshoot below 10 %
    np.testing.assert_allclose(acc[-20:, axis], 1.0, atol=2e-3)  # settled after 1 s
    others = np.delete(acc, axis, axis=1)
    assert np.abs(others).max() < 0.05  # little cross-coupling (altitude held while tilting)
    if axis < 2:
        # Tilted towards the command: a small rotation about y for x, about -x for y.
        q = plant.quaternion
        assert (q[2] if axis == 0 else -q[1]) > 0
        assert plant.data.qpos[3:7] @ plant.data.qpos[3:7] == pytest.approx(1.0)


def test_motor_lag_slows_the_vertical_response():
    acc, _ = step_response(2, motor_tau=0.033, seconds=0.3)
    # First-order lag: 63 % after one time constant (7 physics steps of 5 ms ~ 0.033 s).
    assert acc[0, 2] < 0.2
    assert 0.55 < acc[6, 2] < 0.72
    np.testing.assert_allclose(acc[-1, 2], 1.0, atol=0.01)


def rollout(seed: int, steps: int = 60, **kwargs) -> np.ndarray:
    plant = QuadrotorPlant(**kwargs)
    rng = np.random.default_rng(seed)
    plant.reset(START, np.zeros(3), rng)
    cmd_rng = np.random.default_rng(100)
    out = []
    for _ in range(steps):
        plant.step(cmd_rng.uniform(-2, 2, 3))
        out.append(np.concatenate((plant.position, plant.velocity, plant.quaternion)))
    return np.array(out)


def test_seeded_rollouts_identical():
    kwargs = dict(
        noise_std=0.3,
        motor_tau=0.033,
        drag_coeff=0.2,
        wind=(1.0, 0.0, 0.0),
        gust_std=0.5,
        mass_scale_range=(0.8, 1.2),
        inertia_scale_range=(0.97, 1.03),
        inertia_common_scale_range=(0.8, 1.2),
    )
    a, b = rollout(7, **kwargs), rollout(7, **kwargs)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - rollout(8, **kwargs)).max() > 1e-3  # the seed matters


def test_noise_is_an_acceleration_disturbance_held_over_the_step():
    quiet, noisy = QuadrotorPlant(), QuadrotorPlant(noise_std=0.5)
    quiet.reset(START, np.zeros(3), np.random.default_rng(3))
    noisy.reset(START, np.zeros(3), np.random.default_rng(3))
    noisy.step(np.zeros(3))
    quiet.step(np.zeros(3))
    noise = np.random.default_rng(3).normal(0.0, 0.5, 3)  # the plant's first draw
    # The force m * noise acts at the centre of mass: no torque, so only velocity shifts.
    np.testing.assert_allclose(noisy.velocity - quiet.velocity, noise * 0.05, atol=1e-12)
    np.testing.assert_allclose(noisy.quaternion, quiet.quaternion, atol=1e-12)


def test_wind_drags_the_vehicle_to_the_wind_speed():
    plant = QuadrotorPlant(drag_coeff=0.5, wind=(2.0, -1.0, 0.0))
    plant.reset(START, np.zeros(3), np.random.default_rng(0))
    tau = plant.mass / 0.5  # 1.5 s
    for _ in range(round(10 * tau / 0.05)):
        plant.step(np.zeros(3))
    np.testing.assert_allclose(plant.velocity, [2.0, -1.0, 0.0], atol=2e-3)
    with pytest.raises(ValueError, match="drag_coeff"):
        QuadrotorPlant(wind=(1.0, 0.0, 0.0))


def test_mass_randomisation_is_per_episode_and_unknown_to_the_inner_loop():
    plant = QuadrotorPlant(
        mass_scale_range=(1.25, 1.25),
        inertia_scale_range=(0.97, 1.03),
        inertia_common_scale_range=(0.5, 2.0),
    )
    draws = plant.reset(START, np.zeros(3), np.random.default_rng(0))
    body = plant.model.body(BODY).id
    assert plant.mass == pytest.approx(0.752 * 1.25) and draws["mass"] == plant.mass
    np.testing.assert_array_equal(draws["inertia"], plant.model.body_inertia[body])
    assert plant.model.body_mass[body] == pytest.approx(0.752 * 1.25)
    inertia = plant.model.body_inertia[body].copy()
    assert np.all(inertia >= 0.5 * 0.97 * plant._nominal_inertia) and np.any(
        inertia != plant._nominal_inertia
    )
    v0 = plant.velocity[2]
    plant.step(np.zeros(3))
    # Nominal hover thrust on a 25 % heavier body: a = g (1 / 1.25 - 1) downwards.
    assert (plant.velocity[2] - v0) / 0.05 == pytest.approx(G * (1 / 1.25 - 1), rel=1e-3)
    plant.reset(START, np.zeros(3), np.random.default_rng(1))
    assert np.any(plant.model.body_inertia[body] != inertia)  # a new draw each episode


# ------------------------------------------------------------------ faults and limits
def test_extreme_commands_saturate_rather_than_diverge():
    plant = QuadrotorPlant()
    plant.reset(START, np.zeros(3), np.random.default_rng(0))
    tilts, saturated = [], []
    for _ in range(40):  # 2 s
        info = plant.step(np.array([50.0, -50.0, 50.0]))
        assert "failure" not in info
        tilts.append(info["tilt"])
        saturated.append(info["saturated"])
        assert np.all(info["rotor_thrust"] >= 0) and np.all(info["rotor_thrust"] <= 6.0)
    assert all(saturated)
    assert max(tilts) < plant.gains.tilt_max + math.radians(3)  # the tilt limit holds
    assert np.abs(plant.angular_velocity).max() < 0.5  # settled at the limit attitude
    # Full thrust along a 40 degree tilt: vertical acceleration 4 T_max cos(40 deg) / m - g.
    v0 = plant.velocity
    plant.step(np.array([50.0, -50.0, 50.0]))
    az = (plant.velocity[2] - v0[2]) / 0.05
    assert az == pytest.approx(24.0 * math.cos(plant.gains.tilt_max) / 0.752 - G, rel=0.02)


def test_falling_command_saturates_at_zero_and_crashes():
    plant = QuadrotorPlant()
    plant.reset(np.array([5.0, 5.0, 2.0]), np.zeros(3), np.random.default_rng(0))
    info = plant.step(np.array([0.0, 0.0, -50.0]))
    assert info["saturated"] and np.all(info["rotor_thrust"] == 0.0)
    for _ in range(40):
        info = plant.step(np.array([0.0, 0.0, -50.0]))
        if "failure" in info:
            break
    assert info["failure"] == "crash"
    # Free fall from 2 m reaches the floor after sqrt(2 h / g) = 0.64 s (the geoms are
    # 3 cm below the centre of mass).
    assert plant.data.time == pytest.approx(math.sqrt(2 * 1.97 / G), abs=0.03)
    plant.reset(START, np.zeros(3), np.random.default_rng(0))
    assert "failure" not in plant.step(np.zeros(3))


def test_flip_is_reported():
    plant = QuadrotorPlant()
    plant.reset(START, np.zeros(3), np.random.default_rng(0))
    plant.data.qvel[3] = 60.0  # rad/s: the full roll torque (480 rad/s^2) stops it after 3.7 rad
    info = plant.step(np.zeros(3))
    assert info["failure"] == "flipped"
    assert info["tilt"] > math.pi / 2


def test_instability_is_reported_and_reset_recovers(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the warning to ./MUJOCO_LOG.TXT
    plant = QuadrotorPlant()
    plant.reset(START, np.zeros(3), np.random.default_rng(0))
    plant.data.qvel[0] = np.nan
    info = plant.step(np.zeros(3))
    assert info["failure"] == "unstable"
    plant.reset(START, np.zeros(3), np.random.default_rng(0))
    assert warnings_total(plant.data) == 0
    info = plant.step(np.zeros(3))
    assert "failure" not in info
    np.testing.assert_allclose(plant.position, START, atol=1e-3)


def test_random_actions_and_resets_never_raise():
    plant = QuadrotorPlant(noise_std=0.5, motor_tau=0.033)
    rng = np.random.default_rng(42)
    failures, steps, episodes = [], 0, 0
    while steps < 600:
        episodes += 1
        # Starts down to 2 cm above the floor, commands up to 10 a_max (below free fall too).
        z0 = rng.uniform(0.02, 0.5) if rng.random() < 0.3 else rng.uniform(0.5, 10)
        plant.reset(np.array([*rng.uniform(0, 10, 2), z0]), rng.uniform(-2, 2, 3), rng)
        bias = rng.uniform(-20, 20, 3) if rng.random() < 0.5 else np.zeros(3)
        for _ in range(50):
            info = plant.step(bias + rng.uniform(-2, 2, 3))
            steps += 1
            assert set(info) >= {"saturated", "rotor_thrust", "tilt"}
            assert np.all(np.isfinite(info["rotor_thrust"]))
            if "failure" in info:
                failures.append(info["failure"])
                break
            assert np.all(np.isfinite(plant.position))
    assert "crash" in failures, "the fuzz must exercise faults"
    assert set(failures) <= set(FAILURES)
    assert warnings_total(plant.data) == 0 or failures[-1] == "unstable"


# ------------------------------------------------------------------ the env on top
@pytest.mark.parametrize("env_id", ["UavTrack/QuadrotorIdeal-v1", "UavTrack/Quadrotor-v1",
                                    "UavTrack/QuadrotorMismatch-v1", "UavTrack/Quadrotor-v0"])
def test_check_env_on_quadrotor(strict_checker, env_id):
    env = gym.make(env_id).unwrapped
    strict_checker(env)


def test_reference_controller_tracks_the_paper_helix():
    env = TrackingEnv(plant="quadrotor_ideal", trajectory="helix", obs_mode="error",
                      **FLIGHT_TASK)  # the whole helix from its start
    controller = ReferenceController.for_env(env)
    obs, info = env.reset(seed=0)
    errors, times = [], []
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(controller(obs))
        errors.append(info["distance"])
        times.append(info["time"])
    assert not terminated, info["failure"]
    errors, times = np.array(errors), np.array(times)
    assert times[-1] == pytest.approx(60.0)
    settled = errors[times > 5.0]
    assert settled.mean() < 0.05
    assert settled.max() < 0.005  # measured 3.1e-4 m: guards the inner loop against regressions
