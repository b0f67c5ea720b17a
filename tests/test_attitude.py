"""The inner loop and mixer, without MuJoCo (uav_track.plants.attitude is pure numpy)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from uav_track.plants.attitude import (
    NOT_SATURATED,
    AttitudeController,
    AttitudeGains,
    VehicleParams,
    allocation_matrix,
)

# The numbers of assets/quadrotor.xml (Agilicious airframe), restated so this file needs no
# MuJoCo; test_quadrotor.py checks that the model reads back to the same values.
PARAMS = VehicleParams(
    mass=0.752,
    inertia=(0.0025, 0.0021, 0.0043),
    rotor_xy=((0.075, 0.1), (0.075, -0.1), (-0.075, -0.1), (-0.075, 0.1)),
    yaw_coeff=(0.022, -0.022, 0.022, -0.022),
    thrust_max=6.0,
)
GAINS = AttitudeGains(natural_frequency=(30.0, 30.0, 8.0), damping_ratio=(0.8, 0.8, 0.8))
IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
ZERO = (0.0, 0.0, 0.0)
HOVER = PARAMS.mass * PARAMS.gravity / 4


@pytest.fixture
def ctrl() -> AttitudeController:
    return AttitudeController(PARAMS, GAINS)


def rot_x(phi: float) -> tuple[float, ...]:
    c, s = math.cos(phi), math.sin(phi)
    return (1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)


def test_module_does_not_import_mujoco():
    code = "import sys, uav_track.plants.attitude; sys.exit('mujoco' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_allocation_matrix_rows():
    a = allocation_matrix(PARAMS.rotor_xy, PARAMS.yaw_coeff)
    # Rotor 1 (front left, x=0.075, y=0.1): rolls right-side-up (+Mx), pitches nose down (-My).
    np.testing.assert_array_equal(a[:, 0], [1.0, 0.1, -0.075, 0.022])
    np.testing.assert_array_equal(a[0], np.ones(4))


@settings(max_examples=200, deadline=None)
@given(
    f=st.floats(0.5, 20.0),
    mx=st.floats(-0.2, 0.2),
    my=st.floats(-0.2, 0.2),
    mz=st.floats(-0.02, 0.02),
)
@example(f=0.5, mx=0.05, my=1.97e-178, mz=0.0)  # rotor 2 exactly at 0 N
def test_mixer_inverts_allocation_exactly(f, mx, my, mz):
    ctrl = AttitudeController(PARAMS, GAINS)
    w = np.array([f, mx, my, mz])
    t = ctrl.mix(w)
    np.testing.assert_allclose(ctrl.allocation @ t, w, rtol=0, atol=1e-12)
    # Inside with a margin: at a limit the unrolled fast path and the matrix product round
    # differently (a rotor at 0 N can come out -1e-178 in one, 0 in the other).
    if np.all(t >= 1e-9) and np.all(t <= PARAMS.thrust_max - 1e-9):
        t_sat, sat = ctrl.mix_saturated(f, mx, my, mz)
        assert sat == NOT_SATURATED
        np.testing.assert_allclose(ctrl.allocation @ np.array(t_sat), w, rtol=0, atol=1e-12)


def test_hover_command_gives_equal_thrusts(ctrl):
    ctrl.set_command(0.0, 0.0, 0.0)
    thrusts, sat = ctrl.update(IDENTITY, ZERO)
    np.testing.assert_allclose(thrusts, [HOVER] * 4, rtol=0, atol=1e-12)
    assert HOVER == pytest.approx(1.84428, abs=1e-12)
    assert sat == NOT_SATURATED


def test_vertical_command_scales_collective(ctrl):
    ctrl.set_command(0.0, 0.0, 1.5)
    thrusts, _ = ctrl.update(IDENTITY, ZERO)
    np.testing.assert_allclose(thrusts, [PARAMS.mass * (PARAMS.gravity + 1.5) / 4] * 4, atol=1e-12)


@pytest.mark.parametrize("a", [(1.0, 0.0, 0.0), (0.0, -2.0, 1.0), (1.5, 1.5, -2.0)])
def test_desired_attitude_realises_small_commands(ctrl, a):
    ctrl.set_command(*a)
    rd = ctrl.desired_rotation
    np.testing.assert_allclose(rd.T @ rd, np.eye(3), atol=1e-12)
    assert np.linalg.det(rd) == pytest.approx(1.0, abs=1e-12)
    want = PARAMS.mass * (np.array(a) + [0, 0, PARAMS.gravity])
    np.testing.assert_allclose(rd[:, 2] * np.linalg.norm(want), want, atol=1e-12)
    # Yaw held at 0: b1d is e_x projected on the plane normal to b3d (Lee et al. 2010).
    b3 = rd[:, 2]
    proj = np.array([1.0, 0, 0]) - b3[0] * b3
    np.testing.assert_allclose(rd[:, 0], proj / np.linalg.norm(proj), atol=1e-12)


@pytest.mark.parametrize("a", [(50.0, 0.0, 0.0), (-30.0, 40.0, 2.0), (0.0, 9.0, -5.0)])
def test_tilt_limit_holds(ctrl, a):
    ctrl.set_command(*a)
    assert ctrl.desired_tilt == pytest.approx(GAINS.tilt_max, abs=1e-9)
    # The vertical component is kept (altitude has priority), the horizontal one shrinks.
    assert ctrl.force[2] == pytest.approx(PARAMS.mass * (a[2] + PARAMS.gravity), rel=1e-12)
    direction = np.array(ctrl.force[:2]) / np.linalg.norm(ctrl.force[:2])
    np.testing.assert_allclose(direction, np.array(a[:2]) / np.linalg.norm(a[:2]), atol=1e-12)


def test_downward_command_floors_thrust_but_stays_upright(ctrl):
    ctrl.set_command(0.0, 0.0, -50.0)
    assert ctrl.desired_tilt == 0.0
    thrusts, sat = ctrl.update(IDENTITY, ZERO)
    assert thrusts == (0.0,) * 4 and sat == (True,) * 4
    # Tilted and commanded below free fall: no thrust to spare, yet the roll torque is kept.
    thrusts, sat = ctrl.update(rot_x(0.3), ZERO)
    wrench = ctrl.allocation @ np.array(thrusts)
    wn = GAINS.natural_frequency[0]
    assert wrench[1] == pytest.approx(-PARAMS.inertia[0] * wn**2 * math.sin(0.3), abs=1e-12)
    assert min(thrusts) == 0.0 and any(sat)


def test_roll_error_gives_restoring_torque(ctrl):
    ctrl.set_command(0.0, 0.0, 0.0)
    phi = 0.2
    thrusts, sat = ctrl.update(rot_x(phi), ZERO)
    wrench = ctrl.allocation @ np.array(thrusts)
    wn = GAINS.natural_frequency[0]
    # e_R = sin(phi) e_x exactly for a pure roll; f = F . b3 = m g cos(phi).
    np.testing.assert_allclose(
        wrench,
        [
            PARAMS.mass * PARAMS.gravity * math.cos(phi),
            -PARAMS.inertia[0] * wn**2 * math.sin(phi),
            0,
            0,
        ],
        atol=1e-12,
    )
    assert sat == NOT_SATURATED


def test_rate_damping_and_gyroscopic_term(ctrl):
    ctrl.set_command(0.0, 0.0, 0.0)
    w = (0.5, -0.3, 0.2)
    thrusts, _ = ctrl.update(IDENTITY, w)
    wrench = ctrl.allocation @ np.array(thrusts)
    j = np.array(PARAMS.inertia)
    kw = 2 * np.array(GAINS.damping_ratio) * np.array(GAINS.natural_frequency) * j
    want = -kw * w + np.cross(w, j * w)
    np.testing.assert_allclose(wrench[1:], want, atol=1e-12)


def test_thrust_clipping_and_saturation_flags(ctrl):
    t_max = PARAMS.thrust_max
    # Far beyond the collective limit: every rotor at T_max and flagged.
    thrusts, sat = ctrl.mix_saturated(100.0, 0.0, 0.0, 0.0)
    assert thrusts == (t_max,) * 4
    assert sat == (True,) * 4
    # Negative collective: every rotor at 0 and flagged.
    thrusts, sat = ctrl.mix_saturated(-5.0, 0.0, 0.0, 0.0)
    assert thrusts == (0.0,) * 4
    assert sat == (True,) * 4
    # Near-full collective with a roll torque: roll kept exactly, collective shifted down,
    # and only the rotors that the raw mix pushed past T_max are flagged.
    f, mx = 23.5, 0.1
    raw = ctrl.mix([f, mx, 0.0, 0.0])
    thrusts, sat = ctrl.mix_saturated(f, mx, 0.0, 0.0)
    assert sat == tuple(bool(x > t_max) for x in raw) and any(sat) and not all(sat)
    wrench = ctrl.allocation @ np.array(thrusts)
    assert wrench[1] == pytest.approx(mx, abs=1e-12)
    # Each left rotor carries mx / (4 * 0.1 m) extra, so the collective drops to 4 T_max - 1 N.
    assert wrench[0] == pytest.approx(4 * t_max - mx / 0.1, abs=1e-12)
    assert max(thrusts) == pytest.approx(t_max, abs=1e-12)


def test_yaw_gives_way_before_roll_and_pitch(ctrl):
    # At hover a yaw torque this large needs thrust differences beyond 0..T_max.
    f, mx, my, mz = 4 * HOVER, 0.05, -0.03, 0.5
    thrusts, sat = ctrl.mix_saturated(f, mx, my, mz)
    t = np.array(thrusts)
    assert any(sat)
    assert np.all(t >= 0) and np.all(t <= PARAMS.thrust_max)
    wrench = ctrl.allocation @ t
    np.testing.assert_allclose(wrench[1:3], [mx, my], atol=1e-12)
    assert 0 < wrench[3] < mz  # yaw scaled down to what fits, same sign


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(-1e3, 1e3), min_size=4, max_size=4),
)
def test_mixer_output_always_in_range(w):
    ctrl = AttitudeController(PARAMS, GAINS)
    thrusts, sat = ctrl.mix_saturated(*w)
    t = np.array(thrusts)
    assert np.all(t >= 0) and np.all(t <= PARAMS.thrust_max)
    raw = ctrl.mix(w)
    assert sat == tuple(bool(x < 0 or x > PARAMS.thrust_max) for x in raw)


def test_invalid_parameters_raise():
    inline = VehicleParams(
        mass=1.0,
        inertia=(0.01, 0.01, 0.02),
        rotor_xy=((0.1, 0.0), (0.2, 0.0), (-0.1, 0.0), (-0.2, 0.0)),
        yaw_coeff=(0.02, -0.02, 0.02, -0.02),
        thrust_max=5.0,
    )
    with pytest.raises(ValueError, match="singular allocation"):
        AttitudeController(inline)
    with pytest.raises(ValueError, match="tilt_max"):
        AttitudeController(PARAMS, AttitudeGains(tilt_max=2.0))
    with pytest.raises(ValueError, match="4 rotor positions"):
        allocation_matrix(((0.1, 0.1),) * 3, (0.02,) * 3)
