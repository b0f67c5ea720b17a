import json

import numpy as np
import pytest

from uav_track.control import ReferenceController
from uav_track.evaluation import evaluate, tracking_metrics
from uav_track.viz.plots import read_log


def test_log_shapes_and_save_round_trip(tmp_path):
    res = evaluate(ReferenceController(), trajectory="accelerating_helix")
    n = 15.0 / 0.05 + 1
    assert res.log["t"].shape == (n,)
    for key in ("p", "v", "target_p", "target_v", "action"):
        assert res.log[key].shape == (n, 3)
    res.save(tmp_path)
    back = read_log(tmp_path / "log.npz")
    for key, arr in res.log.items():
        np.testing.assert_array_equal(back[key], arr)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["metrics"]["pos_err_mean"] == res.metrics["pos_err_mean"]
    header = (tmp_path / "log.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "p_x", "p_y", "p_z"] and len(header) == 16


def test_metrics_on_a_known_log():
    t = np.arange(11.0)
    p = np.zeros((11, 3))
    target = np.zeros((11, 3))
    target[:, 0] = 0.4  # 0.4 m error along x, after 5 s too
    target[10, 1] = 0.3  # one sample with a y error: composite 0.5 m
    log = {"t": t, "p": p, "v": p, "target_p": target, "target_v": p}
    m = tracking_metrics(log, settle_time=5.0, success_radius=0.45)
    assert m["n_samples"] == 6
    assert m["pos_err_max"] == pytest.approx(0.5)
    assert m["pos_err_mean"] == pytest.approx((5 * 0.4 + 0.5) / 6)
    assert m["pos_err_mean_x"] == pytest.approx(0.4)
    assert m["pos_err_max_y"] == pytest.approx(0.3)
    assert m["frac_within_r"] == pytest.approx(5 / 6)
    assert m["vel_err_mean"] == 0.0


def test_any_callable_policy_and_obs_mode_conflicts():
    m = evaluate(lambda obs: np.zeros(3), trajectory="accelerating_helix").metrics
    assert m["pos_err_mean"] > 0.5  # doing nothing does not track
    with pytest.raises(ValueError, match="obs_mode='error'"):
        evaluate(ReferenceController(), obs_mode="paper")
    with pytest.raises(ValueError, match="task 'track'"):
        evaluate(ReferenceController(), task="catch")
    with pytest.raises(TypeError, match="policy must be callable"):
        evaluate(42)


def test_chatter_is_the_mean_step_to_step_jump_of_the_applied_command():
    from uav_track.evaluation import chatter_metrics
    from uav_track.task.envelope import BoxEnvelope, airframe_envelope

    t = np.arange(11) * 0.5
    flip = np.zeros((11, 3))
    flip[:, 0] = [(-1) ** k * 3.0 for k in range(11)]  # clipped to +-1 as the env applies it
    log = {"t": t, "action": flip}
    m = chatter_metrics(log, 0.0, BoxEnvelope(2.0))
    assert m["chatter"] == pytest.approx(2 / 3) and m["chatter_accel"] == pytest.approx(4 / 3)
    # The airframe's horizontal reach at hover is 8.2 m/s^2: the same u jumps 4x further.
    m = chatter_metrics(log, 0.0, airframe_envelope())
    assert m["chatter_accel"] == pytest.approx(2 * 8.23 / 3, rel=1e-3)
    # Only the flight after settle_time counts: from t = 3 s the action holds still.
    flip[6:, 0] = 1.0
    assert chatter_metrics(log, 3.0, BoxEnvelope(2.0))["chatter"] == 0.0
    assert chatter_metrics({"t": t, "action": np.ones((11, 3))}, 0.0,
                           BoxEnvelope(2.0))["chatter"] == 0.0
