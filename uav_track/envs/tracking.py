"""TrackingEnv: the paper's UAV trajectory-tracking MDP as one Gymnasium env (an adaptor of
one env over :class:`~uav_track.envs.core.TrackingCore`)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uav_track.envs.core import DEFAULT_TRAJECTORY, TASK_ATTRIBUTES, TrackingCore
from uav_track.names import check_name
from uav_track.targets.trajectories import Trajectory

_TRAIL_LENGTH = 200  # agent steps of UAV trail drawn in frames (10 s at dt = 0.05 s)

__all__ = ["DEFAULT_TRAJECTORY", "TrackingEnv", "check_actions", "check_seed", "step_info"]


class TrackingEnv(gym.Env):
    """A UAV follows a moving target inside a 10 x 10 x 10 m workspace.

    ## Description
    The paper's tracking MDP (Wu et al., Machines 2022, Sections 2.1 and 3). The agent
    commands a 3-D world-frame acceleration; a plant (the paper's point mass, or a MuJoCo
    rigid-body quadrotor whose attitude loop realises the command) moves the UAV; the target
    moves along an analytic trajectory. The env is the only place that knows both.

    Every argument defaults to :class:`~uav_track.envs.config.EnvConfig`'s field, so
    ``TrackingEnv(plant=p)`` (and ``gym.make`` of p's v1 id) is the env a default run on p
    trains on: task "track" on random helices, error observations, the "dense" reward,
    400-step episodes, the failure term at 0.95. ``obs_mode="state"``, ``task="catch"`` and
    ``reward="zero_inside"`` give the paper's MDP (the v0 ids keep 0.1's defaults).

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: commanded acceleration along x, y, z divided by ``a_max``
    (m/s^2). Out-of-range actions are clipped; NaN, inf or a wrong shape raise ``ValueError``.

    ## Observation Space
    ``obs_mode="state"`` (9-D, the paper's state; ``obs_mode="paper"`` in 0.1):

    | index | quantity                 | unit |
    |-------|--------------------------|------|
    | 0-2   | UAV position p           | m    |
    | 3-5   | UAV velocity v           | m/s  |
    | 6-8   | target position p*       | m    |

    ``obs_mode="error"`` (12-D, the default, see :mod:`uav_track.task.observation`):

    | index | quantity                 | unit  |
    |-------|--------------------------|-------|
    | 0-2   | p* - p                   | m     |
    | 3-5   | v* - v                   | m/s   |
    | 6-8   | target velocity v*       | m/s   |
    | 9-11  | target acceleration a*   | m/s^2 |

    ``obs_mode="error_integral"`` (15-D): ``error`` and the integral of p* - p (m s).

    ``action_history=k`` (0-10, default 0: none) appends to any layout the last k normalised
    actions the env applied (as clipped to [-1, 1]), newest first: entries ``d + 3j`` to
    ``d + 3j + 2`` hold the action of j + 1 steps ago (d the layout's size), zeros before
    the episode has had that many steps. With delayed sensing they show the commands the
    observation does not reflect yet.

    Bounds are finite but wide (positions within 20 m of the box, speeds below 50 m/s);
    observations are clipped to them, which only a step that ends the episode can reach.

    Observations read what the vehicle's estimator reports (``plant.observed_position`` /
    ``observed_velocity``): the truth on the point mass and by default; on the quadrotor
    with its sensing options, ``latency_steps`` physics steps (0.005 s each) old plus
    Gaussian noise of ``position_noise_std`` m and ``velocity_noise_std`` m/s. The target's
    quantities are never delayed. Errors, bounds, rewards and ``info`` use the truth.

    ## Rewards
    ``reward="zero_inside"`` (the paper's): 0 while the distance d = |p* - p| < r, else -d (m).
    ``reward="dense"`` (the default): -d - 0.1 |v* - v| - 0.01 |action|^2, so accuracy keeps
    paying inside
    r and the velocity is matched. ``reward="precise"``: "dense" - 0.05 log(1 + d / 0.02 m),
    whose slope at d = 0 is 3.5x the distance term's alone. ``reward="log"``: "dense" with
    -log(1 + d / 0.05 m) in place of -d, so centimetres span as much return as metres.
    All are <= 0. On a failure step (leaving the box, a crash) the term ``failure`` =
    -c / (1 - ``failure_penalty_gamma``) is added, c the step's distance cost (d; plus the
    precision term for "precise"; the log term for "log"): the return of staying at that
    distance forever at that discount, so with rewards <= 0 ending an episode early never
    pays an agent whose discount is at most it (its own loop need not add anything). Each
    term is in ``info["reward_terms"]`` and the terms sum exactly to the reward.

    ## Starting State
    ``task="catch"``: the UAV starts at rest 1-4 m (``catch_distance``) from the target's
    start, at a random direction, inside the box. ``task="track"``: the UAV starts at rest at
    the trajectory's start, plus Gaussian noise of ``init_pos_std`` m per axis (default 0.5;
    an evaluation flight starts on the path).

    ## Episode End
    Terminated: the UAV leaves the box [0, 10]^3 m (``info["failure"] = "out_of_bounds"``),
    the plant reports a fault (``info["failure"]`` names it), or, for ``task="catch"`` only,
    the UAV comes within r of the target (success: the paper's training episode, so steps per
    episode measure learning speed). Truncated: after ``time_limit`` steps (default
    ``max_episode_steps``, 400, i.e. 20 s) for either task, or at the end of the trajectory
    (1200 steps for the 60 s helix); with ``time_limit=None`` a "catch" episode is cut at
    ``max_episode_steps`` and a "track" one flies its whole trajectory.

    ## Info
    ``time`` (s), ``error`` = p* - p (m, (3,)), ``distance`` (m), ``velocity_error`` (m/s,
    (3,)), ``success`` (d < r), ``failure`` (None or a cause), ``reward_terms``, plus the
    plant's diagnostics (e.g. rotor saturation on the quadrotor). ``reset`` returns the same
    keys without ``reward_terms``, plus ``plant_params``: the plant's per-episode draws (mass,
    inertia, ... on ``quadrotor_mismatch`` and ``quadrotor_realistic``; empty otherwise).

    ## Arguments
    - ``plant``: a rung of the plant ladder, :data:`uav_track.names.PLANTS`: "point_mass",
      "quadrotor_ideal" (ideal rigid body), "quadrotor" (the credible airframe),
      "quadrotor_mismatch" (per-episode model mismatch) or "quadrotor_realistic" (noisy,
      delayed sensing, gusts and every effect of the source model).
    - ``task``: "catch" or "track" (default).
    - ``trajectory``: a name from :data:`uav_track.targets.trajectories.TRAJECTORIES` or a
      :class:`Trajectory`; default "random_helix"; None: the task's own, "random_helix" for
      catch, the paper's "helix" for track.
    - ``obs_mode``: "state", "error" (default) or "error_integral". ``reward``:
      "zero_inside", "dense" (default), "precise" or "log". (The 0.1 spellings "paper" are
      accepted for one release.) ``action_history``: past actions observed (above).
    - ``dt``: agent step (s, default 0.05), smaller than the trajectory's duration (reset
      refuses a target it cannot fly one whole step of). ``a_max``: action scale (m/s^2,
      default 2).
    - ``success_radius``: r (m, default 0.3). ``max_episode_steps``: catch time limit
      (default 400).
    - ``catch_distance``: (min, max) start distance for catch (m). ``init_pos_std`` (m).
    - ``plant_kwargs``: passed to the plant (e.g. ``noise_std`` in m/s^2 for the point mass).
    - ``time_limit``: steps after which every episode is truncated, "track" included (like
      gymnasium's ``TimeLimit``); default "max_episode_steps" (the same limit); None: the
      task's own limit only.
    - ``failure_penalty_gamma``: the discount of the failure term (default 0.95, the
      project's agents' ``gamma``, which its training loop passes); leaving never pays a
      learner whose discount is at most it (0.99 covers Stable-Baselines3's defaults, at a
      measured cost in accuracy: docs/learning.md); None turns the term off (the v0
      reward).
    - ``render_mode``: None, "rgb_array" or "human". "rgb_array": ``render()`` returns an
      RGB frame of ``render_size`` = (width, height) pixels, shape (height, width, 3), uint8,
      drawn by :class:`uav_track.viz.render.TrackingRenderer` (MuJoCo offscreen, EGL or OSMesa)
      with a colour key. "human": ``render()`` draws the state in MuJoCo's passive viewer
      (:class:`uav_track.viz.viewer.TrackingViewer`, opened at the first call; the plant's own
      model for the quadrotor rungs), paced to ``render_fps``, and returns None; without a
      display (``$DISPLAY`` unset, not macOS) the constructor raises ``RuntimeError``.
    - ``render_camera``: "follow" (keeps UAV and target in view), "overview", "chase"
      (behind the vehicle).

    ## Version History
    - v1: the failure term is part of the reward (on by default); the plant ladder; reset
      info carries ``plant_params``. Since 0.3 its defaults are the training env's
      (EnvConfig's: "track", "error", "dense", 400-step episodes; before: "catch", the
      9-D state, the paper's reward, 1000-step catch episodes).
    - v0: initial release (no failure term, 0.1's defaults; still registered).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 20}

    def __init__(
        self,
        *,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 480),
        render_camera: str = "follow",
        **task: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported; choose one of "
                f"{self.metadata['render_modes']} or None"
            )
        if render_mode == "human":
            from uav_track.viz.viewer import check_display

            check_display()  # one line now, not a GLFW error at the first render()
        render_camera = check_name("camera", render_camera, "render_camera")
        try:
            width, height = render_size
        except (TypeError, ValueError):
            width = height = None
        if not all(isinstance(x, int) and 16 <= x <= 4096 for x in (width, height)):
            raise ValueError(f"render_size must be (width, height) in pixels, got {render_size!r}")
        self.core = TrackingCore(1, batched=False, **task)
        c = self.core
        for name in TASK_ATTRIBUTES:
            setattr(self, name, getattr(c, name))
        self.action_history = c.action_history
        self.plant = c.plants.plants[0]
        self.render_mode = render_mode
        self.render_size = (width, height)
        self.render_camera = render_camera
        self.render_label = "policy"  # what frames name the flyer; the video command sets it
        self._renderer = None
        self._trail: list[np.ndarray] = []
        self._path: np.ndarray | None = None
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.dt}
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.observation_space = spaces.Box(c.obs_low.astype(np.float32),
                                            c.obs_high.astype(np.float32), dtype=np.float32)
        self.target: Trajectory | None = None

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode. ``options["trajectory"]`` may give a Trajectory to fly instead."""
        check_seed(seed)
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict (e.g. {{'trajectory': 'helix'}}) or None, "
                             f"got {options!r}")
        super().reset(seed=None if seed is None else int(seed))
        self.core.rngs[0] = self.np_random  # one generator: seeding the env seeds everything
        draws = self.core.reset_env(0, (options or {}).get("trajectory"))
        self.target = self.core.targets.trajectories[0]
        s = self.core.observe()
        info = step_info(s, 0)
        info["plant_params"] = draws
        if self.render_mode is not None:
            self._path = self.target.pos(np.linspace(0.0, self.target.duration, 600))
            self._trail = [self.plant.position]
        if self.render_mode == "human":  # gymnasium: human mode draws without being asked
            self.render()
        return s["obs"][0].copy(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.target is None:
            raise RuntimeError("call reset() before step()")
        u = check_actions(action, (3,))
        s = self.core.step(u[None])
        info = step_info(s, 0)
        info.update(s["plant_infos"][0])
        info["reward_terms"] = {k: float(v[0]) for k, v in s["terms"].items()}
        terminated, truncated = bool(s["terminated"][0]), bool(s["truncated"][0])
        if self.render_mode is not None:
            p = self.plant.position
            if np.isfinite(p).all():
                self._trail.append(p)
                del self._trail[:-_TRAIL_LENGTH]
            if self.render_mode == "human":
                self.render()
        return s["obs"][0].copy(), float(s["reward"][0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An RGB frame (height, width, 3) of the current state ("rgb_array"); "human" syncs
        the live viewer and returns None, as does an env without render_mode."""
        if self.render_mode is None:
            return None
        if self.target is None:
            raise RuntimeError("call reset() before render()")
        from uav_track.viz.render import TrackingRenderer, frame_label
        from uav_track.viz.viewer import TrackingViewer

        model, data = getattr(self.plant, "model", None), getattr(self.plant, "data", None)
        vehicle = "quadrotor" if model is not None else "marker"
        if self._renderer is None:
            if self.render_mode == "human":
                self._renderer = TrackingViewer(model, data, vehicle=vehicle,
                                                fps=self.metadata["render_fps"])
            else:
                width, height = self.render_size
                self._renderer = TrackingRenderer(width, height, self.render_camera,
                                                  model=model, data=data, vehicle=vehicle)
        tp = self.target.pos(self.time)
        p = self._trail[-1] if self._trail else self.plant.position
        text = frame_label(self.render_label, self.plant_name, self.time,
                           float(np.linalg.norm(tp - p)))
        draw = self._renderer.show if self.render_mode == "human" else self._renderer.render
        return draw(p, tp, path=self._path, trail=np.asarray(self._trail), text=text)

    def close(self) -> None:
        """Release the offscreen renderer or close the viewer window."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # GL contexts do not pickle; a copy makes its own
        return state

    # ------------------------------------------------------------------ read-outs
    @property
    def time(self) -> float:
        """Simulated time since reset (s)."""
        return float(self.core.steps[0] * self.dt)

    @property
    def max_steps(self) -> int:
        """Agent steps in the current episode at most (its truncation step)."""
        return int(self.core.max_steps[0])

    @property
    def target_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The target's position, velocity and acceleration now."""
        t = self.time
        return self.target.pos(t), self.target.vel(t), self.target.acc(t)


def check_seed(seed: Any) -> None:
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                             or seed < 0):
        raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")


def check_actions(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """Real, finite actions of ``shape`` as float64 clipped to [-1, 1], else ValueError."""
    try:
        raw = np.asarray(action) if not isinstance(action, (str, bytes, dict)) else None
    except (TypeError, ValueError):  # ragged nesting
        raw = None
    # Only real numbers: a complex, bool or string action is a caller's bug, not a command.
    what = "3 real numbers" if shape == (3,) else f"real numbers of shape {shape}"
    if raw is None or raw.dtype.kind not in "iuf":
        raise ValueError(f"action must be {what} (int or float dtype), got {action!r}")
    a = raw.astype(np.float64)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got shape {a.shape}: {action!r}")
    if not np.isfinite(a).all():
        bad = {(int(i[0]) if len(i) == 1 else tuple(int(x) for x in i)): float(a[tuple(i)])
               for i in np.argwhere(~np.isfinite(a))}
        raise ValueError(f"action has non-finite values at index: value {bad}; got "
                         f"{a.tolist()}")
    return np.clip(a, -1.0, 1.0)


def step_info(s: dict[str, Any], i: int) -> dict[str, Any]:
    """Env i's info dict from a core's arrays (the keys both adaptors report)."""
    return {
        "time": float(s["time"][i]),
        "error": s["error"][i].copy(),
        "distance": float(s["distance"][i]),
        "velocity_error": s["velocity_error"][i].copy(),
        "success": bool(s["success"][i]),
        "failure": s["failure"][i],
    }
