"""What a new user reads: one-line usage errors with a suggestion, figures whose series stay
apart, a training-reward figure that can be interpreted, frames that show the workspace box
and a colour key that matches the scene, and SB3's one-call thread fix."""

import argparse
import csv
import subprocess
import sys

import numpy as np
import pytest

import uav_track.cli as cli
from uav_track.viz import plots, reward_figure

# ------------------------------------------------------------------ usage errors

USAGE_ERRORS = [
    (["train", "--algo", "cdpg"], "uav-track train: error: argument --algo: invalid choice",
     "did you mean cddpg?"),
    (["trian"], "uav-track: error: argument COMMAND: invalid choice: 'trian'",
     "did you mean train?"),
    (["eval", "reference", "--plant", "quadrotr"], "uav-track eval: error: argument --plant",
     "did you mean quadrotor?"),
    (["video", "reference", "--camera", "overveiw"], "uav-track video: error:",
     "did you mean overview?"),
    (["compare", "--algos", "ddpg", "cdpg"], "uav-track compare: error: argument --algos",
     "did you mean cddpg?"),
    (["train", "--stesp", "10"], "uav-track train: error: unrecognized arguments: --stesp 10",
     "did you mean --steps?"),
    (["demo", "--plant", "point_mass", "--stpes=5"], "uav-track demo: error: unrecognized",
     "did you mean --steps?"),
    (["plot", "--format", "bmp"], "uav-track plot: error: argument --format: invalid choice",
     "(choose from 'png', 'svg', 'pdf')"),
    (["train", "--steps", "abc"], "uav-track train: error: argument --steps: invalid int",
     "`uav-track train --help` lists the arguments"),
    ([], "uav-track: error: the following arguments are required: COMMAND",
     "`uav-track --help`"),
]


@pytest.mark.parametrize(("argv", "start", "hint"), USAGE_ERRORS,
                         ids=[" ".join(a) or "no-command" for a, _, _ in USAGE_ERRORS])
def test_a_usage_error_is_one_line_with_exit_status_2(argv, start, hint, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    assert exit_.value.code == 2
    out, err = capsys.readouterr()
    assert out == "" and err.endswith("\n") and "\n" not in err[:-1], err
    assert err.startswith(start) and hint in err and "usage:" not in err, err


def test_no_suggestion_without_a_close_choice(capsys):
    with pytest.raises(SystemExit):
        cli.main(["train", "--algo", "xyz"])
    err = capsys.readouterr().err
    assert "invalid choice: 'xyz'" in err and "did you mean" not in err


def test_the_console_script_prints_one_line():
    res = subprocess.run([sys.executable, "-m", "uav_track.cli", "train", "--algo", "cdpg"],
                         capture_output=True, text=True)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.splitlines() == [
        "uav-track train: error: argument --algo: invalid choice: 'cdpg' (choose from 'qac', "
        "'ddpg', 'cqac', 'cddpg'); did you mean cddpg?"]


def test_help_is_what_argparse_prints(monkeypatch, capsys):
    ours = cli.build_parser()
    monkeypatch.setattr(cli, "Parser", argparse.ArgumentParser)
    plain = cli.build_parser()
    assert type(plain) is argparse.ArgumentParser
    assert ours.format_help() == plain.format_help()
    assert sorted(ours.commands) == sorted(plain.commands)
    for name, parser in plain.commands.items():
        assert ours.commands[name].format_help() == parser.format_help(), name
    monkeypatch.undo()
    with pytest.raises(SystemExit) as exit_:
        cli.main(["train", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out == ours.commands["train"].format_help()


# ------------------------------------------------------------------ series styles

def _flight(seed, n=301, dt=0.05, noise=0.0):
    t = np.arange(n) * dt
    target_p = np.stack([5 + 2 * np.cos(0.4 * t), 5 + 2 * np.sin(0.4 * t), 1 + 0.2 * t], axis=1)
    target_v = np.gradient(target_p, dt, axis=0)
    p = target_p + np.random.default_rng(seed).normal(0.0, noise, (n, 3))
    return {"t": t, "p": p, "v": target_v.copy(), "target_p": target_p, "target_v": target_v}


@pytest.fixture
def close_figures():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


def _series_style(line):
    """(dash pattern, marker, markevery) as drawn (matplotlib keeps the pattern unscaled)."""
    offset, dashes = line._unscaled_dash_pattern
    return tuple(dashes or ()), line.get_marker(), line.get_markevery()


def test_series_that_overlap_have_distinct_styles(close_figures):
    # identical flights, as PD+FF and PID+FF nearly are: only their styles tell them apart
    labels = ["PD+FF", "PID+FF", "CDDPG", "DDPG"]
    logs = {label: _flight(0) for label in labels}
    figs = plots.tracking_figures(logs)
    figs.update(plots.accelerating_figures(logs))
    for name, fig in figs.items():
        fig.canvas.draw()  # markevery in display space must draw, in 3-D too
        for ax in fig.axes:
            lines = {ln.get_label(): ln for ln in ax.get_lines() if ln.get_label() in labels}
            assert sorted(lines) == sorted(labels), name
            styles = [_series_style(lines[label]) for label in labels]
            assert len({s[0] for s in styles}) == len(labels), (name, styles)  # dashes
            assert len({s[1] for s in styles}) == len(labels), (name, styles)  # markers
            assert len({s[2] for s in styles}) == len(labels), (name, styles)  # offsets
            assert all(s[1] not in ("", "None", None) for s in styles), name
            for ln in (ln for ln in ax.get_lines() if ln.get_label() == "target path"):
                # the target keeps its own even dash and no marker
                assert ln.get_marker() in ("None", None, "")
                assert all(_series_style(ln)[0] != s[0] for s in styles), name


def test_series_style_cycles_stay_distinct():
    seen = {(str(s["linestyle"]), s["marker"]) for s in
            (plots.series_style(k, 35) for k in range(35))}
    assert len(seen) == 35


# ------------------------------------------------------------------ Fig. 6

def _metrics_csv(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "reward", "steps", "ms_per_step", "total_steps", "success",
                    "final_distance", "mean_distance", "beta", "noise_sigma"])
        total = 0
        for k, (reward, steps, success) in enumerate(rows, 1):
            total += steps
            w.writerow([k, reward, steps, 0.5, total, success, 0.1, 0.2, 0.0, 0.3])
    return path


def _training_rows(n=60, seed=0):
    """Episodes of 400 steps at about -2 per step and failures of 100-300 steps, with (at
    n = 60: rows 10, 25, 40, 50) a 1-step episode (-60: its failure term), a failure after 3
    steps, a success after 5 and a 1-step success."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n):
        steps = 400 if k % 7 else int(rng.integers(100, 300))
        rows.append((steps * (-2.0 + k / n + rng.normal(0, 0.2)), steps, int(steps == 400)))
    rows[n // 6] = (-60.0, 1, 0)  # one step
    rows[5 * n // 12] = (-45.0, 3, 0)  # a failure within 5 % of the longest, 400 steps
    rows[2 * n // 3] = (-4.0, 5, 1)  # short, but a success: usual
    rows[5 * n // 6] = (-1.0, 1, 1)  # one step, whatever its outcome
    return rows


def _gid(ax, gid):
    (line,) = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    return line


def test_reward_figure_is_reward_per_step_with_the_unusual_episodes_marked(tmp_path,
                                                                          close_figures):
    rows = _training_rows()
    m = plots.read_metrics_csv(_metrics_csv(tmp_path / "metrics.csv", rows))
    fig = plots.training_figures({"CDDPG": m})["fig06_episode_reward"]
    ax = fig.axes[0]
    reward = np.array([r[0] for r in rows])
    steps = np.array([r[1] for r in rows], dtype=float)
    per_step = reward / steps
    raw = _gid(ax, "raw:CDDPG")
    np.testing.assert_allclose(raw.get_xdata(), np.arange(1, len(rows) + 1))
    np.testing.assert_allclose(raw.get_ydata(), per_step)
    assert raw.get_alpha() < 0.5  # faint
    # exactly the unusual episodes: 1 step (11, 51) and the 3-step failure (26)
    odd = _gid(ax, "unusual:CDDPG")
    np.testing.assert_array_equal(odd.get_xdata(), [11, 26, 51])
    assert odd.get_marker() == reward_figure.UNUSUAL_MARKER["marker"]
    assert odd.get_linestyle() == "None"
    lo, hi = ax.get_ylim()
    np.testing.assert_allclose(odd.get_ydata(), np.clip(per_step[[10, 25, 50]], lo, hi))
    assert lo > -10  # -60 and -15 per step do not set the range: on its edge, value written
    notes = [t.get_text() for t in ax.texts]
    assert "-60" in notes and "-15" in notes
    # the smoothed curve: a centred moving average of the usual episodes only
    window = reward_figure.smoothing_window(len(rows))
    keep = np.ones(len(rows), bool)
    keep[[10, 25, 50]] = False
    want = [per_step[max(0, i - window // 2):i + window // 2 + 1][
        keep[max(0, i - window // 2):i + window // 2 + 1]].mean() for i in range(len(rows))]
    smooth = _gid(ax, "smooth:CDDPG")
    np.testing.assert_allclose(smooth.get_ydata(), want)
    assert smooth.get_label() == f"CDDPG\n(moving average of {window} episodes)"
    assert window == 7 and smooth.get_linewidth() > raw.get_linewidth()
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any(t.startswith("unusual episode") for t in legend) and "each episode" in legend
    assert "per step" in ax.get_ylabel()


def test_reward_figure_over_seeds_and_without_a_success_column(close_figures):
    seeds = []
    for s in range(3):
        rows = _training_rows(40, seed=s)
        seeds.append({"episode": np.arange(1.0, 41), "reward": np.array([r[0] for r in rows]),
                      "steps": np.array([r[1] for r in rows], float),
                      "success": np.array([r[2] for r in rows], float),
                      "ms_per_step": np.full(40, 0.5),
                      "total_steps": np.cumsum([r[1] for r in rows]).astype(float)})
    ax = plots.training_figures({"DDPG": seeds})["fig06_episode_reward"].axes[0]
    window = reward_figure.smoothing_window(40)
    per_seed = [reward_figure.moving_average(m["reward"] / m["steps"], window,
                                     ~reward_figure.unusual_episodes(m)) for m in seeds]
    np.testing.assert_allclose(_gid(ax, "smooth:DDPG").get_ydata(), np.mean(per_seed, axis=0))
    assert len(ax.collections) == 1  # the 95 % band of the averages
    assert len(_gid(ax, "unusual:DDPG").get_xdata()) == 3 * 3  # every seed's, at its value
    # no success column: only the one-step episodes are unusual
    m = {k: v for k, v in seeds[0].items() if k != "success"}
    np.testing.assert_array_equal(np.flatnonzero(reward_figure.unusual_episodes(m)), [6, 33])


def test_moving_average_and_window():
    y = np.array([1.0, 2.0, 30.0, 4.0, 5.0])
    keep = np.array([True, True, False, True, True])
    np.testing.assert_allclose(reward_figure.moving_average(y, 3, keep), [1.5, 1.5, 3.0, 4.5, 4.5])
    assert np.isnan(reward_figure.moving_average(y, 1, keep)[2])
    assert [reward_figure.smoothing_window(n) for n in (2, 3, 40, 193, 5000)] == [1, 3, 5, 19, 51]


# ------------------------------------------------------------------ frames


@pytest.fixture(scope="module")
def mujoco_model():
    import mujoco

    import uav_track  # noqa: F401  (selects the GL backend first)
    from uav_track.plants.quadrotor import model_path

    return mujoco.MjModel.from_xml_path(str(model_path()))


@pytest.mark.parametrize("size", [(320, 240), (160, 90), (90, 160)])
def test_the_overview_camera_frames_the_whole_box(size):
    from uav_track.viz.render import TrackingRenderer, box_corners

    width, height = size
    with TrackingRenderer(width, height, camera="overview", vehicle="marker") as r:
        r.render([5.0, 5.0, 1.0], [5.0, 5.0, 5.0])
        uv = np.array([r.project(c) for c in box_corners()])
    assert (uv >= 0).all() and (uv[:, 0] <= width).all() and (uv[:, 1] <= height).all()
    span = (uv.max(axis=0) - uv.min(axis=0)) / (width, height)
    assert span.max() > 0.9, span  # it fills the frame along its tighter dimension
    centre = 0.5 * (uv.max(axis=0) + uv.min(axis=0)) / (width, height)
    np.testing.assert_allclose(centre, 0.5, atol=0.02)


def test_box_edges_are_drawn_where_they_project():
    from uav_track.viz.render import BOX_RGBA, TrackingRenderer, box_edges, key_rgb

    kw = dict(camera="overview", vehicle="marker", key=False)
    with TrackingRenderer(320, 240, **kw) as with_box, \
            TrackingRenderer(320, 240, box=False, **kw) as bare:
        a = with_box.render([5.0, 5.0, 5.0], [5.0, 5.0, 5.0])
        b = bare.render([5.0, 5.0, 5.0], [5.0, 5.0, 5.0])
        mids = [with_box.project(0.5 * (p + q)) for p, q in box_edges()]
    grey = np.array(key_rgb(BOX_RGBA))
    for u, v in mids:
        patch = (slice(int(v) - 1, int(v) + 2), slice(int(u) - 1, int(u) + 2))
        assert np.abs(a[patch].astype(int) - b[patch]).max() > 40, (u, v)
        px = a[patch].reshape(-1, 3).astype(int)
        best = px[np.argmax(px.sum(axis=1))]
        assert np.ptp(best) < 40 and best.min() > 0.5 * grey.min(), best  # light grey


def test_the_key_draws_each_symbol_as_the_scene_draws_it(mujoco_model):
    import mujoco

    from uav_track.viz.render import (
        ARM_RGBA,
        MARKER_RGBA,
        PROPELLER_RGBA,
        color_key,
        color_key_layout,
        key_entries,
        key_rgb,
    )

    for name, rgba in (("propeller", PROPELLER_RGBA), ("arm", ARM_RGBA)):
        mat = mujoco.mj_name2id(mujoco_model, mujoco.mjtObj.mjOBJ_MATERIAL, name)
        np.testing.assert_allclose(mujoco_model.mat_rgba[mat], rgba, atol=1e-6)
    frame = np.full((480, 640, 3), 100, np.uint8)
    dark = 100 * 3 // 10  # the key box darkens what it covers
    # the point mass's marker is a white sphere: a white disc, not a square
    entries = key_entries("marker")
    assert entries[-1][0] == "vehicle" and entries[-1][2] == "disc"
    out = color_key(frame, entries)
    _, rows = color_key_layout(frame.shape, entries)
    x0, y0, x1, y1 = rows[-1][0]
    assert tuple(out[(y0 + y1) // 2, (x0 + x1) // 2]) == key_rgb(MARKER_RGBA)
    assert tuple(out[y0, x0]) == (dark,) * 3  # a disc leaves its box's corners
    # the quadrotor: rotor discs in the propeller colour round a body in the frame colour
    entries = key_entries("quadrotor", mujoco_model)
    assert entries[-1][2] == "quadrotor"
    out = color_key(frame, entries)
    _, rows = color_key_layout(frame.shape, entries)
    x0, y0, x1, y1 = rows[-1][0]
    cx, cy, h = (x0 + x1 - 1) // 2, (y0 + y1 - 1) // 2, (x1 - x0 - 1) // 2
    r = max(2, 2 * h // 5)
    assert tuple(out[cy, cx]) == key_rgb(entries[-1][1])
    for sx in (-1, 1):
        for sy in (-1, 1):
            assert tuple(out[cy + sy * (h - r), cx + sx * (h - r)]) == key_rgb(PROPELLER_RGBA)
    swatch = out[y0:y1, x0:x1].reshape(-1, 3)
    assert not (swatch == 200).all(axis=1).any()  # the old outlined square is gone
    labels = [e[0] for e in entries]
    assert labels == ["target path", "target", "trail", "workspace box", "vehicle"]


def _pil_key(frame, entries):
    """The colour key as drawn by PIL on the whole frame (the reference the fast path must
    equal pixel for pixel)."""
    from PIL import Image, ImageDraw

    from uav_track.viz.render import _draw_swatch, _key_font, color_key_layout

    (bx0, by0, bx1, by1), rows = color_key_layout(frame.shape, entries)
    out = frame.copy()
    region = out[max(by0, 0):by1, max(bx0, 0):bx1]
    region[:] = (region.astype(np.uint16) * 3 // 10).astype(np.uint8)
    img = Image.fromarray(out).convert("RGBA")
    draw = ImageDraw.Draw(img)
    for (_, rgba, shape), (swatch, _) in zip(entries, rows, strict=True):
        _draw_swatch(draw, shape, rgba, swatch)
    img = img.convert("RGB")
    draw = ImageDraw.Draw(img)
    for (label, _, _), (_, origin) in zip(entries, rows, strict=True):
        draw.text(origin, label, fill=(255, 255, 255), font=_key_font(frame.shape[0])[0])
    return np.asarray(img)


def _pil_text(frame, lines):
    from PIL import Image, ImageDraw

    from uav_track.viz.render import _text_font

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    font, text = _text_font(frame.shape[0]), "\n".join(lines)
    box = draw.multiline_textbbox((8, 6), text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(0, 0, 0))
    draw.multiline_text((8, 6), text, fill=(255, 255, 255), font=font)
    return np.asarray(img)


@pytest.mark.parametrize("shape", [(480, 640, 3), (240, 320, 3), (200, 90, 3)])
def test_the_fast_overlays_equal_pil_pixel_for_pixel(shape, mujoco_model):
    from uav_track.viz.render import burn_text, color_key, key_entries

    frame = np.random.default_rng(shape[0]).integers(0, 256, shape, dtype=np.uint8)
    for entries in (key_entries("marker"), key_entries("quadrotor", mujoco_model)):
        np.testing.assert_array_equal(color_key(frame, entries), _pil_key(frame, entries))
    for lines in (["CDDPG | quadrotor", "t =  15.0 s   error =   2.4 cm"], ["gjpq"]):
        np.testing.assert_array_equal(burn_text(frame, lines), _pil_text(frame, lines))
    assert burn_text(frame, ["x"]) is not frame


def test_project_follows_the_follow_camera():
    from uav_track.viz.render import TrackingRenderer

    with TrackingRenderer(160, 120, camera="follow", vehicle="marker", target_radius=0.3,
                          key=False) as r:
        target = np.array([6.0, 5.0, 3.0])
        frame = r.render([4.0, 5.0, 3.0], target)
        u, v = r.project(target)
    red, green, blue = frame[int(round(v)), int(round(u))].astype(int)
    assert red > 120 and red > green + 50 and red > blue + 50


# ------------------------------------------------------------------ SB3 threads

def test_small_net_threads_sets_and_returns_the_count():
    pytest.importorskip("stable_baselines3", reason="needs the sb3 extra")
    import torch

    from uav_track.sb3 import small_net_threads

    before = torch.get_num_threads()
    try:
        assert small_net_threads() == before and torch.get_num_threads() == 1
        assert small_net_threads(2) == 1 and torch.get_num_threads() == 2
        for bad in (0, 1.5, True):
            with pytest.raises(ValueError, match="integer >= 1"):
                small_net_threads(bad)
    finally:
        torch.set_num_threads(before)
