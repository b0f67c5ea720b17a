"""The error-vs-speed sweep: its helices, its statistics and a real flight at two speeds."""

import math

import numpy as np
import pytest

from uav_track.control import make_reference
from uav_track.envs import EnvConfig
from uav_track.experiments import speed as sp
from uav_track.targets.aggressive import peaks


@pytest.mark.parametrize("v", [0.628, 3.0, 4.5])
def test_a_sweep_helix_flies_at_its_speed_inside_the_box(v):
    h = sp.sweep_helix(v)
    top_speed, top_acc, _ = peaks(h)
    assert h.duration == sp.DURATION
    assert top_speed == pytest.approx(v, rel=0.02)
    # Centripetal v^2 / R once at speed; the entry from rest adds at most 1.5 m/s^2 before.
    centripetal = (v * v - sp.CLIMB**2) / sp.RADIUS
    assert centripetal - 1e-6 <= top_acc < centripetal + 1.6
    pts = np.array([h.pos(t) for t in np.linspace(0.0, h.duration, 601)])
    assert pts.min() >= 1.4 and pts.max() <= 8.01


def test_a_bad_speed_is_refused():
    for bad in (0.0, sp.CLIMB, -1.0):
        with pytest.raises(ValueError, match="must be > the climb rate"):
            sp.sweep_helix(bad)


def test_failures_are_counted_and_runs_averaged_first():
    rows = [{"flyer": "a", "run": k, "speed": 1.0, "seed": s, "mean": m, "max": m,
             "chatter_accel": 0.1, "failure": f}
            for k, s, m, f in [(0, 0, 1.0, None), (0, 1, 3.0, None), (1, 0, 4.0, None),
                               (1, 1, 9.0, "out_of_bounds")]]
    s = sp.summarise(rows)[("a", 1.0)]
    assert s["mean"] == pytest.approx(3.0)  # runs 2.0 and 4.0: the failed flight left out
    assert s["n"] == 2 and s["failed"] == 1 and s["flights"] == 4
    assert sp.cell(s, scale=1.0).endswith("1 of 4 failed")
    lone = sp.summarise([r for r in rows if r["run"] == 0])[("a", 1.0)]
    assert lone["n"] == 2 and lone["mean"] == pytest.approx(2.0)  # a lone flyer: over seeds
    gone = sp.summarise([rows[-1]])[("a", 1.0)]
    assert sp.cell(gone) == "all 1 failed" and math.isnan(gone["mean"])


def test_pd_on_the_point_mass_loses_accuracy_with_speed(tmp_path):
    env = {"plant": "point_mass", "a_max": 8.0, "dt": EnvConfig.dt, "obs_mode": "error"}
    rows = sp.sweep({"PD+FF": [lambda: make_reference("pd", a_max=8.0)]}, env,
                    speeds=(0.628, 3.0), seeds=(0,))
    slow, fast = (r["mean"] for r in rows)
    assert all(r["failure"] is None for r in rows)
    assert 0.0 < slow < fast < 0.3
    page = sp.markdown(rows, "# t")
    assert "| PD+FF | " in page and "3 m/s" in page and "Chatter" in page
    png = sp.figure(rows, tmp_path / "f" / "speed.png", "t")
    assert png.stat().st_size > 10_000
