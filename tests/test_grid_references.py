"""A grid flies the classical references it is told to, once per plant."""

import pytest

from uav_track.experiments.grid import make_grid


def _refs(specs):
    return [(s.plant, s.algo) for s in specs if not s.trained]


def test_a_grid_flies_the_default_references_once_per_plant(tmp_path):
    specs = make_grid(tmp_path, ["ddpg"], ["point_mass", "quadrotor"], [0, 1], 100)
    assert _refs(specs) == [("point_mass", "reference"), ("point_mass", "reference-pid"),
                            ("quadrotor", "reference"), ("quadrotor", "reference-pid")]
    assert sum(s.trained for s in specs) == 4


def test_a_grid_flies_the_named_references_and_none_when_told(tmp_path):
    specs = make_grid(tmp_path, ["ddpg"], ["quadrotor_realistic"], [0], 100,
                      references=["pid_drag_lag", "mpc", "pd"])
    assert _refs(specs) == [("quadrotor_realistic", "reference-pid-drag-lag"),
                            ("quadrotor_realistic", "reference-mpc"),
                            ("quadrotor_realistic", "reference")]
    assert _refs(make_grid(tmp_path, ["ddpg"], ["point_mass"], [0], 100, references=[])) == []


@pytest.mark.parametrize("refs, message", [(["lqr"], "unknown reference 'lqr'"),
                                           (["pd", "pd"], "repeated references")])
def test_bad_references_are_one_line_errors(tmp_path, refs, message):
    with pytest.raises(ValueError, match=message):
        make_grid(tmp_path, ["ddpg"], ["point_mass"], [0], 100, references=refs)


def test_compare_cli_takes_references(tmp_path, capsys):
    from uav_track.cli import main

    assert main(["compare", "--algos", "ddpg", "--steps", "40", "--references", "pid_drag_lag",
                 "--plants", "point_mass", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "point_mass" / "reference-pid-drag-lag").is_dir()
    assert not (tmp_path / "point_mass" / "reference").exists()
