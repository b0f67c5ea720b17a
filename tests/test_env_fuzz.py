"""Arbitrary floats into step and reset: a clear ValueError or a valid transition, never
anything else (no deep traceback, no NaN observation, no reward above 0)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uav_track.envs import TrackingEnv

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
actions = st.lists(any_float, min_size=0, max_size=5)
ENVS = {
    (task, obs, reward): TrackingEnv(task=task, obs_mode=obs, reward=reward)
    for task in ("catch", "track")
    for obs in ("paper", "error")
    for reward in ("paper", "dense")
}


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(sorted(ENVS)), seed=st.integers(0, 2**32 - 1),
       batch=st.lists(actions, min_size=1, max_size=8))
def test_step_takes_any_floats(key, seed, batch):
    env = ENVS[key]
    obs, _ = env.reset(seed=seed)
    assert np.isfinite(obs).all() and obs in env.observation_space
    for raw in batch:
        finite = len(raw) == 3 and all(math.isfinite(x) for x in raw)
        if not finite:
            with pytest.raises(ValueError, match="action"):
                env.step(np.array(raw))
            continue
        obs, reward, term, trunc, info = env.step(np.array(raw))
        assert obs in env.observation_space and np.isfinite(obs).all()
        assert math.isfinite(reward) and reward <= 0
        assert info["failure"] in (None, "out_of_bounds")
        if term or trunc:
            env.reset()


@settings(max_examples=300, deadline=None)
@given(seed=st.one_of(st.none(), st.integers(0, 2**63)),
       bad=st.sampled_from([1.5, "x", -1, True]))
def test_reset_seeds_and_rejects_bad_seeds(seed, bad):
    env = ENVS[("catch", "paper", "paper")]
    obs, info = env.reset(seed=seed)
    assert obs in env.observation_space and 1.0 - 1e-6 <= info["distance"] <= 4.0 + 1e-6
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        env.reset(seed=bad)
