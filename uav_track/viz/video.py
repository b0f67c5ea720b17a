"""Real-time mp4 videos of a tracking flight, rendered headless (see
:mod:`uav_track.viz.render`)."""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np

from uav_track.atomic import atomic_path


def record_video(
    policy,
    path: str,
    *,
    trajectory="helix",
    fps: float = 20.0,
    size: tuple[int, int] = (640, 480),
    camera: str = "follow",
    label: str = "policy",
    seed: int = 0,
    progress: bool = True,
    **env_kwargs,
) -> dict:
    """Fly ``policy`` along ``trajectory`` and write an mp4 that plays in real time.

    Frame k shows the state at time k / fps (the latest agent step at or before it), so the
    60 s helix gives a 60 s video at any fps. Returns frame count, duration and render speed.
    """
    import imageio.v2 as imageio

    from uav_track.evaluation import as_policy, check_flight, flight_env
    from uav_track.progress import progress_bar
    from uav_track.viz.gl import check_render_backend

    check_video_args(path, fps)
    check_render_backend()  # a GL failure is one line before the progress bar, not after it
    env = flight_env(policy, trajectory, render_mode="rgb_array", render_size=tuple(size),
                     render_camera=camera, **env_kwargs)
    env.render_label = label
    act = as_policy(policy)
    obs, _ = env.reset(seed=seed)
    # The step ceiling of every flight, before a frame is drawn (a video records no errors,
    # so no settle window to check).
    check_flight(env.max_steps, env.dt, env.target.duration, 0.0)
    if callable(getattr(policy, "reset", None)):  # a stateful controller (PID) starts afresh
        policy.reset()
    n_frames = int(np.floor(env.max_steps * env.dt * fps + 1e-9)) + 1
    bar = progress_bar(n_frames, "video", "frame", disable=not progress)
    # Written beside the target and renamed when complete: a killed render never replaces a
    # good video with a torn one.
    with atomic_path(path) as tmp, contextlib.closing(imageio.get_writer(
            tmp, fps=fps, codec="libx264", quality=7, macro_block_size=2,
            output_params=["-preset", X264_PRESET])) as writer:
        render_s = _write_frames(env, act, obs, writer, n_frames, fps, bar)
    return {
        "frames": n_frames,
        "video_seconds": n_frames / fps,
        "render_fps": n_frames / max(render_s, 1e-9),
        "path": str(path),
    }


VIDEO_SUFFIXES = (".mp4",)
# x264's "veryfast" encodes these frames in half the CPU time of its default "medium" at the
# same size and 0.3 dB less PSNR (40.1 -> 39.9 dB on a 640 x 480 helix flight): the encoder
# runs beside the renderer, so on two cores its time is the renderer's.
X264_PRESET = "veryfast"


def check_video_args(path: str | Path, fps: float) -> None:
    """One-line errors for a video path or frame rate the writer cannot take."""
    if not (isinstance(fps, (int, float)) and np.isfinite(fps) and 1 <= fps <= 120):
        raise ValueError(f"fps must be in [1, 120], got {fps!r}")
    if Path(path).suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"video path {str(path)!r} must end in {', '.join(VIDEO_SUFFIXES)}")


def _write_frames(env, act, obs, writer, n_frames: int, fps: float, bar) -> float:
    """Step the flight and append its frames; returns the seconds spent rendering."""
    render_s, done = 0.0, False
    try:
        for k in range(n_frames):
            while not done and env.time + 1e-9 < k / fps:
                obs, _, terminated, truncated, _ = env.step(act(obs))
                done = terminated or truncated
            t0 = time.perf_counter()
            frame = env.render()
            render_s += time.perf_counter() - t0
            writer.append_data(frame)
            bar.update()
    finally:
        bar.close()
        env.close()
    return render_s
