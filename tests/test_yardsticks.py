"""The yardstick tables: which flights, which seeds, and failures counted, never dropped."""

from uav_track.envs.config import EnvConfig
from uav_track.experiments import yardsticks as ys
from uav_track.plants.vehicles import rung_kwargs


def test_every_effect_of_the_realistic_rung_has_its_row():
    base, full = rung_kwargs("quadrotor"), rung_kwargs("quadrotor_realistic")
    added = {k for k, v in full.items() if base.get(k) != v}
    rows = dict(ys.effects())
    assert set().union(*(set(kw) for name, kw in rows.items()
                         if not name.startswith("all"))) == added
    assert set(rows["all (quadrotor_realistic)"]) == added
    assert rows["none (quadrotor)"] == {}
    assert ys.seeds_of("quadrotor", rows["gusts"]) == ys.RANDOM_SEEDS
    assert ys.seeds_of("quadrotor", rows["body-z drag"]) == (0,)
    assert ys.seeds_of("quadrotor_realistic") == ys.RANDOM_SEEDS


def test_targets_are_the_paper_helices_then_the_aggressive_heldout_family():
    labels = [label for label, _ in ys.targets()]
    assert labels[:2] == ["helix", "accelerating helix"]
    assert labels[2:] == ["vertical_eight", "banked_loop", "fast_spiral", "tight_helix",
                          "vertical_steps"]


def test_a_failed_flight_is_counted_not_averaged():
    rows = [{"mean": 0.010, "failure": None}, {"mean": 0.020, "failure": None},
            {"mean": 4.0, "failure": "out_of_bounds"}]
    assert ys.cell(rows) == "15 ± 63.5, 1 of 3 failed"  # t(0.975, 1) 12.7 x 7.07 / sqrt 2
    assert ys.cell(rows[:1]) == "10"
    assert ys.cell([{"mean": 1.8e-5, "failure": None}]) == "0.018"  # never rounded to 0
    assert ys.cell(rows[2:]) == "all 1 failed"


def test_one_flight_row_holds_its_numbers():
    env = {"a_max": EnvConfig.a_max, "dt": EnvConfig.dt, "obs_mode": "error", "envelope": "box"}
    row = ys.fly_one(("pd", "point_mass", {}, "helix", "helix", 0, env))
    assert row["failure"] is None and row["steps"] == 1201
    assert 0.002 < row["mean"] < 0.006 < row["max"]  # PD+FF on the point mass: 3.6 mm
