import csv
import json

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from uav_track.control import ReferenceController
from uav_track.evaluation import evaluate
from uav_track.viz.plots import (
    accelerating_figures,
    mean_band,
    read_log,
    read_metrics_csv,
    save_figures,
    student_t_quantile,
    tracking_figures,
    training_figures,
)

# t_{0.975, df} from a printed table (e.g. NIST/SEMATECH e-Handbook, 1.3.6.7.2), not from code
T975 = {1: 12.706204736, 2: 4.302652730, 3: 3.182446305, 4: 2.776445105, 9: 2.262157163,
        19: 2.093024054, 30: 2.042272456}


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


def _lines(fig):
    return [len(ax.get_lines()) for ax in fig.axes]


@pytest.fixture(scope="module")
def logs():
    fast = evaluate(ReferenceController(), trajectory="accelerating_helix").log
    slow = evaluate(ReferenceController(kp=1.0, kd=2.0), trajectory="accelerating_helix").log
    return {"fast": fast, "slow": slow}


def _fake_metrics(tmp_path, name, n):
    path = tmp_path / f"{name}.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "reward", "steps", "ms_per_step", "total_steps", "algo"])
        for i in range(n):
            w.writerow([i + 1, -10.0 / (i + 1), 100 - i, 0.5, 100 * (i + 1), name])
    return path


def test_training_figures_overlay_runs(tmp_path):
    runs = {
        name: read_metrics_csv(_fake_metrics(tmp_path, name, n))
        for name, n in (("ddpg", 5), ("cddpg", 8), ("qac", 3))
    }
    assert "algo" not in runs["ddpg"]  # text columns are skipped
    figs = training_figures(runs)
    assert sorted(figs) == [
        "fig06_episode_reward",
        "fig07_episode_steps",
        "fig08_time_per_step",
        "fig09_total_steps",
    ]
    for name, fig in figs.items():
        if name != "fig06_episode_reward":  # raw, average, marks: tests/test_readable_outputs
            assert _lines(fig) == [3]
    paths = save_figures(figs, tmp_path / "figs", fmt="svg")
    assert all(p.suffix == ".svg" and p.stat().st_size > 1000 for p in paths)


def test_tracking_figures_have_a_curve_per_log_plus_reference(logs, tmp_path):
    figs = tracking_figures(logs)
    assert _lines(figs["fig10_helix_3d"]) == [3]
    for axis in "xyz":
        assert _lines(figs[f"fig1{'xyz'.index(axis) + 1}_helix_{axis}"]) == [3]
    assert _lines(figs["fig14_helix_error"]) == [2, 2, 2, 2]
    assert _lines(figs["fig15_helix_velocity"]) == [3, 2] * 3
    figs.update(accelerating_figures(logs))
    assert _lines(figs["fig17_accel_error"]) == [2]
    assert _lines(figs["fig18_accel_z"]) == [3]
    paths = save_figures(figs, tmp_path)
    assert len(paths) == 9 and all(p.stat().st_size > 5000 for p in paths)


def test_log_round_trip_and_bad_inputs(logs, tmp_path):
    np.savez(tmp_path / "log.npz", **logs["fast"])
    back = read_log(tmp_path)
    np.testing.assert_array_equal(back["p"], logs["fast"]["p"])
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not an evaluation log"):
        read_log(tmp_path / "other.npz")
    with pytest.raises(ValueError, match="no evaluation logs"):
        tracking_figures({})
    with pytest.raises(ValueError, match="unknown figure format"):
        save_figures({}, tmp_path, fmt="bmp")
    (tmp_path / "empty.csv").write_text("episode,reward\n")
    with pytest.raises(ValueError, match="no episodes"):
        read_metrics_csv(tmp_path / "empty.csv")


# ------------------------------------------------------------------ seeds, bands, ranges
def _flight(seed, n=301, dt=0.05, noise=0.05, crash=False):
    """A synthetic flight log: a climbing circle, the UAV on it plus seed noise; a crash
    stops at a third of the flight after its states blow up."""
    t = np.arange(n) * dt
    w = 0.4
    target_p = np.stack([5 + 2 * np.cos(w * t), 5 + 2 * np.sin(w * t), 1 + 0.2 * t], axis=1)
    target_v = np.stack([-2 * w * np.sin(w * t), 2 * w * np.cos(w * t), 0.2 + 0 * t], axis=1)
    rng = np.random.default_rng(seed)
    p = target_p + rng.normal(0.0, noise, (n, 3))
    v = target_v + rng.normal(0.0, noise, (n, 3))
    if crash:
        k = n // 3
        t, target_p, target_v, p, v = t[:k], target_p[:k], target_v[:k], p[:k], v[:k]
        p[-10:] += np.logspace(0, 3, 10)[:, None]  # off to 1 km: must not set any range
        v[-10:] += np.logspace(0, 4, 10)[:, None]
    return {"t": t, "p": p, "v": v, "target_p": target_p, "target_v": target_v,
            "action": np.zeros_like(p)}


def _metrics(seed, n):
    rng = np.random.default_rng(seed)
    ep = np.arange(1, n + 1, dtype=float)
    steps = rng.integers(50, 150, n).astype(float)
    return {"episode": ep, "reward": -10.0 / ep + rng.normal(0, 1, n), "steps": steps,
            "ms_per_step": 0.5 + rng.random(n), "total_steps": np.cumsum(steps)}


def _bands(ax):
    return [c for c in ax.collections if isinstance(c, PolyCollection)]


def _line(ax, label):
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return line


def _legend_texts(fig):
    return [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def test_student_t_quantile_matches_the_printed_table():
    for df, t in T975.items():
        assert student_t_quantile(0.975, df) == pytest.approx(t, rel=1e-9)
    assert 1.959964 < student_t_quantile(0.975, 10_000) < 1.9603  # just above the normal
    with pytest.raises(ValueError, match="df must be"):
        student_t_quantile(0.975, 0)
    mean, half = mean_band(np.ones((1, 4)))
    assert half is None and np.array_equal(mean, np.ones(4))


def test_training_band_is_mean_plus_minus_t_s_over_sqrt_n():
    seeds = [_metrics(s, 20 + 3 * s) for s in range(5)]  # unequal episode counts
    figs = training_figures({"DDPG": seeds, "QAC": [_metrics(9, 12)], "TD3": _metrics(7, 15)})
    ax = figs["fig08_time_per_step"].axes[0]  # Fig. 6 averages per seed first: its own test
    # independent of the module: the common 20 episodes, sample std, the table's t
    y = np.stack([m["ms_per_step"][:20] for m in seeds])
    mean = y.mean(axis=0)
    half = T975[4] * y.std(axis=0, ddof=1) / np.sqrt(5)
    np.testing.assert_allclose(_line(ax, "DDPG (n=5)").get_ydata(), mean)
    (band,) = _bands(ax)  # one band: QAC (n=1) and TD3 (one run) are lines alone
    v = band.get_paths()[0].vertices
    x = np.arange(1, 21)
    # fill_between's polygon: (x0, hi0), then (x, lo) forward, (xN, hi_N), (x, hi) backward
    np.testing.assert_allclose(v[1:21], np.stack([x, mean - half], axis=1))
    np.testing.assert_allclose(v[22:42], np.stack([x[::-1], (mean + half)[::-1]], axis=1))
    assert _line(ax, "QAC (n=1)") and _line(ax, "TD3")
    assert _legend_texts(figs["fig08_time_per_step"]) == ["DDPG (n=5)", "QAC (n=1)", "TD3"]
    # the log axis keeps the band above zero
    steps_ax = figs["fig07_episode_steps"].axes[0]
    assert _bands(steps_ax)[0].get_paths()[0].vertices[:, 1].min() > 0


def test_tracking_band_per_seed_error_and_target_on_top():
    seeds = [_flight(s) for s in range(4)]
    figs = tracking_figures({"CDDPG": seeds, "PD": _flight(11, noise=0.2)})
    figs.update(accelerating_figures({"CDDPG": seeds, "PD": _flight(11, noise=0.2)}))
    ax = figs["fig14_helix_error"].axes[0]  # composite error: |e| per seed, then the mean
    e = np.stack([np.linalg.norm(f["target_p"] - f["p"], axis=1) for f in seeds])
    half = T975[3] * e.std(axis=0, ddof=1) / 2.0
    np.testing.assert_allclose(_line(ax, "CDDPG (n=4)").get_ydata(), e.mean(axis=0))
    v = _bands(ax)[0].get_paths()[0].vertices
    np.testing.assert_allclose(v[1:302, 1], e.mean(axis=0) - half)
    for name, fig in figs.items():
        for ax in fig.axes:
            targets = [ln for ln in ax.get_lines() if ln.get_label() == "target path"]
            if not targets:
                continue
            (target,) = targets
            assert target.get_linestyle() == "--", name
            others = [a for a in ax.get_children()
                      if a is not target and hasattr(a, "get_zorder")
                      and (a in ax.get_lines() or a in ax.collections)]
            assert others and target.get_zorder() > max(a.get_zorder() for a in others), name
    assert "target path" in _legend_texts(figs["fig15_helix_velocity"])


def test_a_crashed_flight_is_drawn_but_does_not_set_the_range():
    logs = {"TD3": [_flight(s) for s in range(3)], "crash": _flight(5, crash=True)}
    figs = tracking_figures(logs)
    figs.update(accelerating_figures(logs))
    for name, fig in figs.items():
        assert "crash (ended early)" in _legend_texts(fig), name
        for ax in fig.axes:
            labels = [ln.get_label() for ln in ax.get_lines()]
            assert "crash (ended early)" in labels, name  # still drawn
            lims = [ax.get_ylim()] + ([ax.get_xlim(), ax.get_zlim()] if name.endswith("3d")
                                      else [])
            for lo, hi in lims:
                assert -5 < lo < hi < 15, (name, lo, hi)  # the blow-up reaches 1e3-1e4
    # a full-length flight with a recorded failure is also "ended early"; so is one seed of
    # a list, which then leaves the mean to the others
    failed = {**_flight(6), "failure": np.array("out_of_bounds")}
    figs = tracking_figures({"TD3": [_flight(1), _flight(2), _flight(3, crash=True)],
                             "SAC": failed})
    texts = _legend_texts(figs["fig11_helix_x"])
    assert texts == ["target path", "TD3 (n=2)", "TD3 (ended early, n=1)",
                     "SAC (ended early)"]


def test_read_log_takes_the_failure_from_metrics_json(tmp_path):
    np.savez(tmp_path / "log.npz", **_flight(0, crash=True))
    (tmp_path / "metrics.json").write_text(json.dumps(
        {"metrics": {"failure": "out_of_bounds"}, "meta": {}}))
    assert str(read_log(tmp_path)["failure"]) == "out_of_bounds"
    (tmp_path / "metrics.json").write_text(json.dumps({"metrics": {"failure": None}}))
    assert str(read_log(tmp_path)["failure"]) == ""
    (tmp_path / "metrics.json").write_text("{torn")
    assert "failure" not in read_log(tmp_path)


def test_legends_sit_outside_every_axes():
    figs = training_figures({"DDPG": [_metrics(s, 10) for s in range(3)]})
    logs = {"CDDPG": [_flight(s) for s in range(3)], "PD": _flight(9)}
    figs.update(tracking_figures(logs))
    figs.update(accelerating_figures(logs))
    for name, fig in figs.items():
        fig.canvas.draw()
        assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes), name
        box = fig.legends[0].get_window_extent()
        fig_box = fig.bbox
        assert fig_box.x0 <= box.x0 and box.x1 <= fig_box.x1 + 1, name  # not cut off
        for ax in fig.axes:
            assert not box.overlaps(ax.get_window_extent()), name


def test_bad_seed_lists():
    with pytest.raises(ValueError, match="empty list"):
        tracking_figures({"DDPG": []})
    with pytest.raises(ValueError, match="list of them"):
        training_figures({"DDPG": "runs/ddpg/metrics.csv"})
