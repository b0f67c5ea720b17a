"""The reward presets' terms (uav_track.task.reward)."""

from __future__ import annotations

import numpy as np
import pytest

from uav_track.envs import TrackingEnv
from uav_track.task.reward import REWARD_TERMS, reward_terms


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


@pytest.mark.parametrize("preset", sorted(REWARD_TERMS))
def test_every_preset_reports_its_terms_and_they_sum_to_the_reward(preset):
    env = TrackingEnv(reward=preset, task="track", obs_mode="error", init_pos_std=0.5)
    env.reset(seed=1)
    for k in range(20):
        _, r, _, _, info = env.step(np.full(3, 0.3 * (-1) ** k))
        terms = info["reward_terms"]
        assert set(terms) == {*REWARD_TERMS[preset], "failure"}
        assert r == sum(terms.values()) and r <= 0
