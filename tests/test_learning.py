"""The learning report's curve callback (uav_track.experiments.learning.LearningCurve)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from uav_track.experiments import learning


def chunk_ends(num_envs: int, every: int, total: int) -> list[int]:
    """Where the report's own loop (before the package's loop ran it) put its curve points:
    after ceil(min(every, left) / num_envs) vector steps each."""
    done, ends = 0, []
    while done < total:
        done += num_envs * -(-min(every, total - done) // num_envs)
        ends.append(done)
    return ends


def fake_loop(total: int) -> SimpleNamespace:
    actor = SimpleNamespace(state_dict=lambda: {"w": loop.step})
    loop = SimpleNamespace(config=SimpleNamespace(total_steps=total), step=0,
                           agent=SimpleNamespace(comp=None, actor=actor))
    return loop


def fly_through(curve: learning.LearningCurve, num_envs: int, total: int) -> None:
    loop = fake_loop(total)
    curve.on_start(loop)
    while loop.step < total:
        loop.step += num_envs
        curve.on_step(loop)


@pytest.mark.parametrize(("num_envs", "every", "total"),
                         [(16, 200, 400), (16, 1000, 2000), (1, 400, 1000), (16, 5000, 20_000),
                          (4, 7, 50), (16, 10_000, 200_000), (3, 100, 100)])
def test_the_curve_points_fall_where_the_reports_own_loop_put_them(
        monkeypatch, num_envs, every, total):
    monkeypatch.setattr(learning, "fly", lambda *a: {"mean": 1.0, "failure": None})
    curve = learning.LearningCurve(every, {})
    fly_through(curve, num_envs, total)
    assert [c["steps"] for c in curve.curve] == chunk_ends(num_envs, every, total)
    assert all(c["wall_s"] >= 0 for c in curve.curve) and curve.wall >= curve.curve[-1]["wall_s"]


def test_the_curve_keeps_the_earliest_actor_of_the_lowest_validation_error(monkeypatch):
    monkeypatch.setattr(learning, "fly", lambda *a: {"mean": 1.0, "failure": "out_of_bounds"})
    scores = iter([0.5, 0.2, 0.3, 0.2, 0.4])
    monkeypatch.setattr(learning, "validate", lambda *a: next(scores))
    curve = learning.LearningCurve(10, {}, select=True)
    fly_through(curve, 10, 50)
    assert [c["validation"] for c in curve.curve] == [0.5, 0.2, 0.3, 0.2, 0.4]
    assert curve.best == (0.2, 20, {"w": 20})
    assert curve.curve[0]["actor_helix_failure"] == "out_of_bounds"


def test_the_curve_needs_a_period():
    with pytest.raises(ValueError, match="every"):
        learning.LearningCurve(0, {})
