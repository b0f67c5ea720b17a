"""The reward presets' terms (uav_track.task.reward)."""

from __future__ import annotations

import numpy as np
import pytest

from uav_track.envs import TrackingEnv
from uav_track.task.reward import REWARD_TERMS, distance_cost, failure_penalty, reward_terms


def test_precise_adds_a_log_term_that_sharpens_the_tip():
    d = np.array([0.0, 0.01, 0.02, 1.0])
    zero = np.zeros(4)
    dense, precise = (reward_terms(p, d, zero, zero, 0.3) for p in ("dense", "precise"))
    assert set(precise) == {*dense, "precision"}
    for k in dense:
        np.testing.assert_array_equal(dense[k], precise[k])
    np.testing.assert_allclose(precise["precision"],
                               [0.0, -0.05 * np.log(1.5), -0.05 * np.log(2.0),
                                -0.05 * np.log(51.0)])
    # Slope of the whole reward at zero error: 1 (distance) + 0.05 / 0.02 (log term).
    h = 1e-7
    total = sum(reward_terms("precise", np.array([h]), zero[:1], zero[:1], 0.3).values())
    assert -total[0] / h == pytest.approx(3.5, rel=1e-5)


def test_log_replaces_the_distance_cone_with_a_log_of_it():
    d = np.array([0.0, 0.01, 0.05, 0.6, 1.0])
    ev, a = np.full(5, 0.04), np.full(5, 0.25)
    dense, log = (reward_terms(p, d, ev, a, 0.3) for p in ("dense", "log"))
    assert set(log) == {"log_distance", "velocity", "action"}
    np.testing.assert_array_equal(log["velocity"], dense["velocity"])
    np.testing.assert_array_equal(log["action"], dense["action"])
    np.testing.assert_allclose(log["log_distance"], -np.log1p(d / 0.05))
    # 1 cm vs 5 cm: 0.51 apart (the cone: 0.04), about as far as 0.6 m and 1 m.
    gap_small = log["log_distance"][1] - log["log_distance"][2]
    assert gap_small == pytest.approx(np.log(2.0 / 1.2), rel=1e-12)
    assert gap_small == pytest.approx(log["log_distance"][3] - log["log_distance"][4], rel=0.1)


@pytest.mark.parametrize("preset", sorted(REWARD_TERMS))
def test_every_preset_reports_its_terms_and_they_sum_to_the_reward(preset):
    env = TrackingEnv(reward=preset, task="track", obs_mode="error", init_pos_std=0.5)
    env.reset(seed=1)
    for k in range(20):
        _, r, _, _, info = env.step(np.full(3, 0.3 * (-1) ** k))
        terms = info["reward_terms"]
        assert set(terms) == {*REWARD_TERMS[preset], "failure"}
        assert r == sum(terms.values()) and r <= 0


@pytest.mark.parametrize("preset", ["dense", "precise", "log"])
def test_the_failure_penalty_is_staying_at_that_distance_forever_under_each_preset(preset):
    d = np.array([0.3, 1.0, 4.0])
    zero = np.zeros(3)
    terms = reward_terms(preset, d, zero, zero, 0.3)
    per_step = sum(v for k, v in terms.items() if k in ("distance", "precision",
                                                          "log_distance"))
    pen = failure_penalty(distance_cost(terms, d), np.ones(3, bool), 0.95)
    np.testing.assert_allclose(pen * (1 - 0.95), per_step, rtol=1e-12)
