"""A live window of a tracking flight: MuJoCo's passive viewer (``render_mode="human"``),
where a display exists."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Sequence

import numpy as np

from uav_track.viz.render import (
    _VEHICLE_GROUP,
    KeyEntry,
    decorate_scene,
    frame_box,
    key_entries,
    scene_model,
)

# The viewer draws the key as text: how each entry looks in its scene.
_KEY_WORDS = {"target path": "blue line", "target": "red sphere", "trail": "orange line",
              "workspace box": "grey lines"}


def has_display() -> bool:
    """Whether a window can open: macOS always has one; elsewhere an X display ($DISPLAY)."""
    return sys.platform == "darwin" or bool(os.environ.get("DISPLAY"))


def check_display() -> None:
    """A one-line RuntimeError where no window can open (before GLFW prints its own)."""
    if not has_display():
        raise RuntimeError(
            "render_mode='human' needs a display, but $DISPLAY is not set (no X server); "
            "use render_mode='rgb_array' for headless frames, or run under xvfb-run"
        )


def _key_text(entries: Sequence[KeyEntry]) -> str:
    """The key's lines; the vehicle is named only as the point mass's white sphere (the
    quadrotor is the model itself)."""
    words = [(_KEY_WORDS.get(label), label) for label, _, _ in entries]
    words += [("white sphere", label) for label, _, shape in entries
              if label == "vehicle" and shape == "disc"]
    return "\n".join(f"{w}: {label}" for w, label in words if w)


class TrackingViewer:
    """The tracking scene live in MuJoCo's passive viewer (``mujoco.viewer.launch_passive``).

    With a plant's ``model``/``data`` the viewer shows that very simulation; without them it
    keeps its own copy of the quadrotor model, posed from ``position`` (the point mass draws
    a marker sphere instead). Target, path and trail are drawn into the viewer's ``user_scn``
    in the offscreen renderer's colours; :meth:`show` syncs the window and, given ``fps``,
    waits so the flight plays in real time. On macOS the script must run under ``mjpython``.
    """

    def __init__(self, model=None, data=None, *, vehicle: str = "quadrotor",
                 target_radius: float = 0.08, fps: float | None = None) -> None:
        if vehicle not in ("quadrotor", "marker"):
            raise ValueError(f"vehicle must be 'quadrotor' or 'marker', got {vehicle!r}")
        check_display()
        import mujoco
        import mujoco.viewer

        self._mj = mujoco
        model, data, self._own_data = scene_model(mujoco, model, data)
        self.model, self.data = model, data
        self.vehicle = vehicle
        self.target_radius = float(target_radius)
        self.period = 0.0 if fps is None else 1.0 / float(fps)
        self._last = 0.0
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "quadrotor")
        self._qadr = int(model.jnt_qposadr[model.body_jntadr[body]])
        self._handle = mujoco.viewer.launch_passive(model, data, show_left_ui=False,
                                                    show_right_ui=False)
        h = self._handle
        with h.lock():
            if vehicle == "marker":
                h.opt.geomgroup[_VEHICLE_GROUP] = 0
            # the offscreen overview's view of the box, for a 4:3 window (wider ones still
            # hold it all)
            frame_box(h.cam, 4.0 / 3.0, float(model.vis.global_.fovy))
        self._key = _key_text(key_entries(vehicle, model))

    def is_running(self) -> bool:
        return self._handle is not None and self._handle.is_running()

    def show(self, position: np.ndarray, target: np.ndarray, *,
             quaternion: np.ndarray | None = None, path: np.ndarray | None = None,
             trail: np.ndarray | None = None, text: Sequence[str] = ()) -> None:
        """Draw the current state and sync the window (a closed window is left closed)."""
        if not self.is_running():
            return
        mj, h = self._mj, self._handle
        with h.lock():
            if self._own_data:
                q = self.data.qpos
                q[self._qadr : self._qadr + 3] = position
                q[self._qadr + 3 : self._qadr + 7] = (
                    (1, 0, 0, 0) if quaternion is None else quaternion)
                mj.mj_kinematics(self.model, self.data)
            scn = h.user_scn
            scn.ngeom = 0
            decorate_scene(mj, scn, np.asarray(position, dtype=np.float64),
                           np.asarray(target, dtype=np.float64), path=path, trail=trail,
                           marker=self.vehicle == "marker", target_radius=self.target_radius)
            if hasattr(h, "set_texts"):  # overlay text arrived in MuJoCo 3.3
                h.set_texts([(None, mj.mjtGridPos.mjGRID_TOPLEFT, "\n".join(text), ""),
                             (None, mj.mjtGridPos.mjGRID_BOTTOMLEFT, self._key, "")])
        wait = self._last + self.period - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        h.sync()
        self._last = time.perf_counter()

    def close(self) -> None:
        handle, self._handle = getattr(self, "_handle", None), None
        if handle is not None:
            handle.close()

    def __enter__(self) -> TrackingViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
