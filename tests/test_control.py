import numpy as np
import pytest

from uav_track.control import ReferenceController
from uav_track.envs import TrackingEnv
from uav_track.evaluation import evaluate
from uav_track.task.observation import POS_SCALE


def test_reference_tracks_noiseless_helix():
    m = evaluate(ReferenceController(), plant_kwargs={"noise_std": 0.0}).metrics
    assert m["completed"]
    assert m["pos_err_mean"] < 0.02
    assert m["pos_err_max"] < 0.02
    assert m["frac_within_r"] == 1.0


def test_reference_tracks_helix_with_default_noise():
    m = evaluate(ReferenceController(), seed=1).metrics
    assert m["completed"]
    assert m["pos_err_mean"] < 0.05
    # the noise is really there: the error is well above the noiseless one
    assert m["pos_err_mean"] > 1e-3


def test_reference_tracks_accelerating_helix():
    m = evaluate(ReferenceController(), trajectory="accelerating_helix").metrics
    assert m["completed"] and m["pos_err_mean"] < 0.05


def test_saturation_keeps_direction_and_bounds():
    c = ReferenceController(a_max=2.0)
    obs = np.zeros(12, dtype=np.float32)
    obs[0:3] = [30.0, 40.0, 0.0]  # far away: the PD term saturates
    a = c(obs)
    assert np.linalg.norm(a) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(a[:2] / np.linalg.norm(a[:2]), [0.6, 0.8], atol=1e-6)
    batch = np.stack([obs, np.zeros(12, np.float32)])
    assert c(batch).shape == (2, 3)
    np.testing.assert_array_equal(c(batch)[1], 0.0)


def test_controller_refuses_paper_observations():
    with pytest.raises(ValueError, match="obs_mode='error'"):
        ReferenceController.for_env(TrackingEnv(obs_mode="paper"))
    with pytest.raises(ValueError, match="12-D"):
        ReferenceController()(np.zeros(9))
    with pytest.raises(ValueError, match="kp must be a positive"):
        ReferenceController(kp=0)


# ------------------------------------------------------------------ PID + feed-forward
def test_references_by_name():
    from uav_track.control import REFERENCES, PIDReferenceController, make_reference

    assert REFERENCES == ("pd", "pid")
    assert type(make_reference("pd", 3.0)) is ReferenceController
    pid = make_reference("pid", 3.0, dt=0.02, ki=2.0)
    assert isinstance(pid, PIDReferenceController) and pid.dt == 0.02 and pid.ki == 2.0
    with pytest.raises(ValueError, match="choose one of pd, pid"):
        make_reference("lqr")
    env = TrackingEnv(obs_mode="error", dt=0.05)
    assert PIDReferenceController.for_env(env).dt == env.dt


def test_pid_integrates_with_anti_windup_and_resets():
    from uav_track.control import PIDReferenceController

    c = PIDReferenceController(a_max=2.0, dt=0.1, kp=1.0, kd=1.0, ki=1.0, integral_limit=0.5)
    obs = np.zeros(12, dtype=np.float32)
    obs[0] = 0.1 / POS_SCALE  # constant 0.1 m error on x: the integral grows
    first = c(obs)[0]
    for _ in range(40):
        a = c(obs)
    assert a[0] > first  # the integral adds up
    assert c._integral[0] == pytest.approx(0.1 * 0.1 * 41)
    for _ in range(10_000):
        a = c(obs)
    # Clamped: ki I <= integral_limit, so the command settles at kp e + 0.5 = 0.6 m/s^2.
    assert c._integral[0] * c.ki == pytest.approx(0.5)
    np.testing.assert_allclose(a, [0.6 / 2.0, 0, 0], atol=1e-6)
    c.reset()
    assert c(obs)[0] == first  # a fresh episode starts from zero
    # Saturated in the error's direction: no integration (conditional anti-windup).
    c.reset()
    far = np.zeros(12, dtype=np.float32)
    far[0] = 10.0 / POS_SCALE
    c(far)
    assert c._integral[0] == 0.0


def test_pid_removes_the_steady_error_of_a_heavier_quadrotor():
    from uav_track.control import PIDReferenceController

    env = dict(trajectory="helix", plant="quadrotor", plant_kwargs={"mass_scale_range": (1.1, 1.1)})
    pd = evaluate(ReferenceController(), **env).metrics
    pid = evaluate(PIDReferenceController(), **env).metrics
    assert pd["completed"] and pid["completed"]
    # 10 % heavier: PD sags by about 0.1 g / kp = 0.11 m; PID integrates it away.
    assert pd["pos_err_mean_z"] > 0.08
    assert pid["pos_err_mean_z"] < 0.2 * pd["pos_err_mean_z"]
