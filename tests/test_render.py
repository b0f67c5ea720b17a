"""Headless rendering: runs in CI on Mesa EGL (or OSMesa), no display."""

import imageio.v3 as iio
import numpy as np
import pytest
from gymnasium.wrappers import RecordVideo

from uav_track.control import ReferenceController
from uav_track.envs import TrackingEnv
from uav_track.viz.render import (
    KEY_MIN_HEIGHT,
    PATH_RGBA,
    TARGET_RGBA,
    TRAIL_RGBA,
    TrackingRenderer,
    burn_text,
    color_key,
    color_key_layout,
    key_entries,
    key_rgb,
)
from uav_track.viz.video import record_video
from uav_track.viz.viewer import TrackingViewer


@pytest.fixture(scope="module")
def overview():
    # no box: an edge behind the see-through target would tint it (the box's own tests are
    # in tests/test_readable_outputs.py)
    r = TrackingRenderer(320, 240, camera="overview", vehicle="marker", target_radius=0.35,
                         box=False)
    yield r
    r.close()


def test_target_is_drawn_where_it_projects(overview):
    for target in ([2.0, 3.0, 2.0], [7.0, 6.0, 5.0], [5.0, 8.0, 8.0]):
        frame = overview.render([5.0, 5.0, 1.0], target)
        u, v = overview.project(target)
        assert 0 <= u < 320 and 0 <= v < 240
        r, g, b = frame[int(round(v)), int(round(u))].astype(int)
        assert r > 120 and r > g + 50 and r > b + 50, (target, (r, g, b))


def test_frames_change_as_the_uav_moves(overview):
    a = overview.render([3.0, 3.0, 2.0], [5.0, 5.0, 5.0])
    b = overview.render([7.0, 7.0, 6.0], [5.0, 5.0, 5.0])
    assert a.shape == (240, 320, 3) and a.dtype == np.uint8
    assert np.abs(a.astype(int) - b).sum() > 1000


def test_text_is_burned_in():
    frame = np.zeros((120, 200, 3), np.uint8)
    out = burn_text(frame, ["CDDPG | quadrotor", "t = 1.0 s"])
    assert out.shape == frame.shape and out[:40, :150].max() == 255 and out[80:].max() == 0


def test_env_rgb_array_frames_and_record_video(tmp_path):
    env = TrackingEnv(
        task="track",
        trajectory="accelerating_helix",
        obs_mode="error",
        render_mode="rgb_array",
        render_size=(160, 120),
    )
    env = RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda ep: True, disable_logger=True
    )
    ctrl = ReferenceController()
    obs, _ = env.reset(seed=0)
    frames = []
    for _ in range(30):
        obs, *_ = env.step(ctrl(obs))
        frames.append(env.render())
    env.close()
    assert frames[0].shape == (120, 160, 3) and frames[0].dtype == np.uint8
    assert not np.array_equal(frames[0], frames[-1])
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_record_video_plays_in_real_time(tmp_path):
    out = tmp_path / "clip.mp4"
    info = record_video(
        ReferenceController(),
        str(out),
        trajectory="accelerating_helix",
        fps=4,
        size=(160, 120),
        progress=False,
        label="reference",
    )
    assert info["frames"] == 61  # 15 s at 4 fps, plus the first frame
    frames = iio.imread(out)
    assert frames.shape == (61, 120, 160, 3)
    assert np.abs(frames[0].astype(int) - frames[-1]).mean() > 0.5


def test_bad_render_arguments():
    with pytest.raises(ValueError, match="unknown camera"):
        TrackingRenderer(camera="sky")
    with pytest.raises(ValueError, match="width must be"):
        TrackingRenderer(width=5)
    with pytest.raises(ValueError, match="fps must be"):
        record_video(ReferenceController(), "x.mp4", fps=0)


def _swatch_centre(frame, box):
    x0, y0, x1, y1 = box
    return tuple(int(c) for c in frame[(y0 + y1 - 1) // 2, (x0 + x1 - 1) // 2])


def test_frames_carry_a_colour_key_in_the_renderers_colours(overview):
    entries = key_entries("marker")
    assert [e[0] for e in entries] == ["target path", "target", "trail", "workspace box",
                                       "vehicle"]
    assert [key_rgb(e[1]) for e in entries[:3]] == [(51, 128, 255), (229, 38, 26),
                                                    (255, 153, 26)]
    np.testing.assert_array_equal(entries[0][1], PATH_RGBA)
    np.testing.assert_array_equal(entries[1][1], TARGET_RGBA)
    np.testing.assert_array_equal(entries[2][1], TRAIL_RGBA)
    path = np.stack([np.linspace(2, 8, 50), np.full(50, 5.0), np.full(50, 5.0)], axis=1)
    frame = overview.render([5.0, 5.0, 1.0], [5.0, 5.0, 5.0], path=path, trail=path[:10])
    (bx0, by0, bx1, by1), rows = color_key_layout(frame.shape, overview.key)
    assert 0 <= bx0 < bx1 <= 160 and 120 <= by0 < by1 <= 240  # bottom-left quarter
    for (label, rgba, _), (swatch, _) in zip(overview.key, rows, strict=True):
        assert _swatch_centre(frame, swatch) == key_rgb(rgba), label
    # the key box darkens the scene behind it and has white label text
    assert frame[by0:by1, bx0:bx1].max() == 255
    plain = TrackingRenderer(320, 240, camera="overview", vehicle="marker",
                             target_radius=0.35, key=False, box=False)
    try:
        bare = plain.render([5.0, 5.0, 1.0], [5.0, 5.0, 5.0], path=path, trail=path[:10])
    finally:
        plain.close()
    assert np.array_equal(bare[:, bx1 + 1:], frame[:, bx1 + 1:])  # the key touches only its box
    assert not np.array_equal(bare[by0:by1, bx0:bx1], frame[by0:by1, bx0:bx1])


def test_quadrotor_key_uses_the_airframe_colour_and_small_frames_skip_it():
    import mujoco

    from uav_track.plants.quadrotor import model_path

    model = mujoco.MjModel.from_xml_path(str(model_path()))
    label, rgba, _ = key_entries("quadrotor", model)[-1]
    mat = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, "frame")
    assert label == "vehicle" and np.allclose(rgba, model.mat_rgba[mat])
    frame = color_key(np.zeros((KEY_MIN_HEIGHT, 300, 3), np.uint8), key_entries("quadrotor",
                                                                             model))
    _, rows = color_key_layout(frame.shape, key_entries("quadrotor", model))
    assert _swatch_centre(frame, rows[-1][0]) == key_rgb(rgba)  # the body; its rotors:
    # tests/test_readable_outputs.py
    with TrackingRenderer(160, 120, camera="overview", vehicle="marker") as small:
        f = small.render([5.0, 5.0, 1.0], [5.0, 5.0, 5.0])
    with TrackingRenderer(160, 120, camera="overview", vehicle="marker", key=False) as small:
        g = small.render([5.0, 5.0, 1.0], [5.0, 5.0, 5.0])
    assert np.array_equal(f, g)


def test_human_render_mode_without_a_display_is_one_clear_line(monkeypatch):
    import uav_track.viz.viewer as viewer

    assert "human" in TrackingEnv.metadata["render_modes"]
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    for make in (lambda: TrackingEnv(task="track", render_mode="human"),
                 lambda: TrackingEnv(plant="quadrotor", task="track", render_mode="human"),
                 lambda: TrackingViewer()):
        with pytest.raises(RuntimeError, match="needs a display") as err:
            make()
        message = str(err.value)
        assert "\n" not in message and "DISPLAY" in message and "rgb_array" in message
    with pytest.raises(ValueError, match="render_mode 'window' is not supported"):
        TrackingEnv(render_mode="window")
