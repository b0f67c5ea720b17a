"""Plant bugs, each pinned by a test that failed before its fix.

- B1: sensor noise without latency froze the observation at the reset state.
- B2: a thrust coefficient drawn above nominal did not raise the thrust cap (MuJoCo clamped
  the control to the nominal actuator ctrlrange).
- B3: noise scales and latency had no physical upper bound.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from uav_track.plants import make_plant
from uav_track.plants.bounds import (
    MAX_LATENCY,
    MAX_POSITION_NOISE_STD,
    MAX_PROCESS_NOISE_STD,
    MAX_VELOCITY_NOISE_STD,
)
from uav_track.plants.point_mass import PointMassPlant
from uav_track.plants.quadrotor import QuadrotorPlant

G = 9.81
START = np.array([5.0, 5.0, 5.0])
KF = 1.562522e-6  # N/(rad/s)^2, assets/README.md
W_MAX = 1959.578  # rad/s
T_MAX = 6.0  # N, the model's nominal ctrlrange
MASS = 0.752  # kg
SIGMA_P, SIGMA_V = 0.01, 0.05  # m, m/s


# ------------------------------------------------------------------ B1: noise without latency
def test_noise_without_latency_follows_the_moving_vehicle():
    """The reproduction: 20 steps of 1 m/s^2 along x from (5, 5, 5) move x by 0.355 m."""
    plant = make_plant("quadrotor", 0.05, position_noise_std=SIGMA_P)
    plant.reset(START, np.zeros(3), np.random.default_rng(0))
    for _ in range(20):
        plant.step(np.array([1.0, 0.0, 0.0]))
    assert plant.position[0] - START[0] > 0.3  # it really moved
    # Before the fix the observation stayed at the reset state (x 4.996 vs true 5.355).
    assert abs(plant.observed_position[0] - plant.position[0]) < 5 * SIGMA_P


@pytest.mark.parametrize("noisy", [False, True], ids=["noiseless", "noisy"])
@pytest.mark.parametrize("k", [0, 1, 3, 10])
def test_observation_is_the_delayed_truth_plus_fresh_noise(k, noisy):
    """One physics step per agent step, so the truth of every physics step is recorded:
    the observation after step i is exactly the truth after step i - k (the reset state
    before that) plus the noise the plant's rng draws next (the rung draws nothing else)."""
    sp, sv = (SIGMA_P, SIGMA_V) if noisy else (0.0, 0.0)
    plant = make_plant("quadrotor", 0.005, latency_steps=k, position_noise_std=sp,
                       velocity_noise_std=sv)
    assert plant.n_substeps == 1
    plant.reset(START, np.zeros(3), np.random.default_rng(7))
    replica = np.random.default_rng(7)

    def noise(std: float) -> np.ndarray:
        return replica.normal(0.0, std, 3) if std else np.zeros(3)

    truth = [(START.copy(), np.zeros(3))]
    obs = [(plant.observed_position, plant.observed_velocity)]
    expected = [(START + noise(sp), np.zeros(3) + noise(sv))]
    cmds = np.random.default_rng(1).uniform(-3, 3, (200, 3)) + (2.0, -2.0, 1.0)
    for a in cmds:
        plant.step(a)
        truth.append((plant.position, plant.velocity))
        obs.append((plant.observed_position, plant.observed_velocity))
        p, v = truth[max(len(truth) - 1 - k, 0)]
        expected.append((p + noise(sp), v + noise(sv)))
    for (op, ov), (ep, ev) in zip(obs, expected, strict=True):
        np.testing.assert_array_equal(op, ep)
        np.testing.assert_array_equal(ov, ev)
    moved = np.linalg.norm(truth[-1][0] - START)
    assert moved > 0.5, moved  # the truth moved far beyond the noise


@pytest.mark.parametrize("k", [0, 10, 20])
def test_noisy_observation_tracks_the_truth_statistically(k):
    """Agent steps of 0.05 s (10 physics steps), latency k physics steps = k / 10 agent
    steps: observed minus the truth of k / 10 steps earlier has mean ~0 and the configured
    std, while the vehicle flies a 1 m circle (so a frozen reading would be off by metres)."""
    plant = make_plant("quadrotor", 0.05, latency_steps=k, position_noise_std=SIGMA_P,
                       velocity_noise_std=SIGMA_V)
    lag = k // plant.n_substeps
    plant.reset(START, np.zeros(3), np.random.default_rng(0))
    truth_p, truth_v, ep, ev = [], [], [], []
    n = 2000
    for i in range(n):
        t = i * plant.dt
        plant.step(np.array([-math.cos(t), -math.sin(t), 0.0]))  # r 1 m circle, 1 rad/s
        truth_p.append(plant.position)
        truth_v.append(plant.velocity)
        if i >= lag:
            ep.append(plant.observed_position - truth_p[i - lag])
            ev.append(plant.observed_velocity - truth_v[i - lag])
    ep, ev = np.array(ep), np.array(ev)
    assert np.ptp(np.array(truth_p)[:, 0]) > 1.0  # it really flew
    # ~6000 samples each: the std estimate is within 3 %, the mean within 0.1 std (>= 7
    # standard errors), with overwhelming probability.
    assert ep.std() == pytest.approx(SIGMA_P, rel=0.03), ep.std()
    assert ev.std() == pytest.approx(SIGMA_V, rel=0.03), ev.std()
    assert np.abs(ep.mean(0)).max() < 0.1 * SIGMA_P, ep.mean(0)
    assert np.abs(ev.mean(0)).max() < 0.1 * SIGMA_V, ev.mean(0)


# ------------------------------------------------------------------ B2: the drawn k_f's cap
def _full_thrust(scale: float, steps: int = 20) -> tuple[QuadrotorPlant, dict]:
    """Full collective thrust for 1 s (30 rotor time constants): the rotors reach w_max."""
    plant = make_plant("quadrotor", 0.05, thrust_coeff_scale_range=(scale, scale))
    plant.reset(np.array([5.0, 5.0, 2.0]), np.zeros(3), np.random.default_rng(0))
    for _ in range(steps):
        info = plant.step(np.array([0.0, 0.0, 100.0]))
    return plant, info


@pytest.mark.parametrize("scale", [1.1, 0.9])
def test_a_rotor_at_full_speed_gives_the_drawn_thrust(scale):
    plant, info = _full_thrust(scale)
    kf = KF * scale
    assert "failure" not in info
    np.testing.assert_allclose(info["rotor_speed"], W_MAX, rtol=1e-8)
    full = kf * W_MAX**2  # 6.6000 N at 1.1, 5.4000 N at 0.9
    np.testing.assert_allclose(info["rotor_thrust"], full, rtol=1e-8)
    # What MuJoCo applies, not just what the plant computed: before the fix 6.0 N at 1.1.
    # (The model's w_max is sqrt(T_max / k_f) to 7 digits: k_f w_max^2 = T_max (1 + 1.2e-9).)
    np.testing.assert_allclose(plant.data.actuator_force, full, rtol=1e-8)
    # The body's vertical acceleration in that physics step (MuJoCo's qacc, level body):
    # 4 T / m - g plus the drag force. At 1.1: 4 x 6.6 / 0.752 = 35.11 m/s^2 of thrust
    # (before the fix capped at 31.91).
    acc_z = float(plant.data.qacc[plant._vadr + 2])
    drag_z = float(plant.data.xfrc_applied[plant._body][2])
    assert acc_z == pytest.approx((4 * full + drag_z) / MASS - G, rel=1e-8)
    assert acc_z - drag_z / MASS + G == pytest.approx(4 * T_MAX * scale / MASS, rel=1e-6)


def test_the_thrust_cap_follows_every_draw_and_the_controller_stays_nominal():
    plant = make_plant("quadrotor_mismatch", 0.05)
    rng = np.random.default_rng(3)
    caps = []
    for _ in range(50):
        kf = plant.reset(START, np.zeros(3), rng)["thrust_coeff"]
        cap = plant.model.actuator_ctrlrange[list(plant._act), 1]
        # Set again at every reset: a draw below the last one lowers it back.
        np.testing.assert_allclose(cap, T_MAX * kf / KF, rtol=1e-12)
        assert cap[0] == pytest.approx(kf * W_MAX**2, rel=1e-8)  # the rotors' own limit
        caps.append(cap[0])
    assert min(caps) < T_MAX < max(caps)
    assert plant.controller.thrust_max == T_MAX  # the mixer keeps its model
    # A pickled plant keeps its episode's cap (it lives in the copied model).
    copy = pickle.loads(pickle.dumps(plant))
    np.testing.assert_array_equal(copy.model.actuator_ctrlrange, plant.model.actuator_ctrlrange)
    # A nominal plant keeps the model's ctrlrange bit for bit.
    nominal = make_plant("quadrotor", 0.05)
    nominal.reset(START, np.zeros(3), rng)
    np.testing.assert_array_equal(nominal.model.actuator_ctrlrange[:, 1], T_MAX)


# ------------------------------------------------------------------ B3: physical bounds
BAD = [float("nan"), float("inf"), -float("inf"), -1e-3, 1e300]


def test_bounds_are_physical():
    assert MAX_PROCESS_NOISE_STD == 100.0  # m/s^2, ~10 g
    assert MAX_POSITION_NOISE_STD == 10.0  # m, the workspace's side
    assert MAX_VELOCITY_NOISE_STD == 20.0  # m/s
    assert MAX_LATENCY == 1.0  # s
    assert QuadrotorPlant().max_latency_steps == 200  # 1 s of 0.005 s physics steps


@pytest.mark.parametrize("value", [*BAD, MAX_PROCESS_NOISE_STD * 1.001])
def test_point_mass_noise_std_is_bounded(value):
    with pytest.raises(ValueError, match=r"noise_std must be >= 0 and <= 100 m/s\^2") as e:
        PointMassPlant(noise_std=value)
    assert repr(value) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ValueError, match="noise_std"):
        make_plant("point_mass", 0.05, noise_std=value)  # what --noise-std builds


def test_point_mass_accepts_the_bounds_themselves():
    assert PointMassPlant(noise_std=0.0).noise_std == 0.0
    assert PointMassPlant(noise_std=MAX_PROCESS_NOISE_STD).noise_std == MAX_PROCESS_NOISE_STD


@pytest.mark.parametrize(
    ("name", "high", "unit"),
    [
        ("noise_std", MAX_PROCESS_NOISE_STD, "m/s^2"),
        ("position_noise_std", MAX_POSITION_NOISE_STD, "m"),
        ("velocity_noise_std", MAX_VELOCITY_NOISE_STD, "m/s"),
    ],
)
def test_quadrotor_noise_stds_are_bounded(name, high, unit):
    for value in [*BAD, high * 1.001]:
        with pytest.raises(ValueError, match=rf"{name} must be >= 0 and <= {high:g} ") as e:
            QuadrotorPlant(**{name: value})
        msg = str(e.value)
        assert repr(value) in msg and unit in msg and "\n" not in msg
    assert getattr(QuadrotorPlant(**{name: high}), name) == high


def test_quadrotor_latency_is_bounded():
    for value in (-1, 201, 10**9, 1.5, float("nan"), True):
        with pytest.raises(ValueError, match=r"latency_steps must be an integer in \[0, 200\]"):
            QuadrotorPlant(latency_steps=value)
    assert QuadrotorPlant(latency_steps=200).latency_steps == 200
    assert QuadrotorPlant(latency_steps=np.int64(3)).latency_steps == 3
