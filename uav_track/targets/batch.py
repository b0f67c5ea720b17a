"""The targets of N envs: one :class:`Trajectory` per env, evaluated together."""

from __future__ import annotations

import numpy as np

from uav_track.targets.trajectories import Helix, Trajectory, check_sample, describe

# From this many envs on, helices are evaluated from stacked parameters in one numpy call;
# below it, each trajectory's own scalar path is faster. Both give the same bits (numpy's
# float64 cos/sin are the C library's), which tests/test_task.py checks.
_STACK_FROM = 4
_HELIX_FIELDS = ("cx", "cy", "radius", "omega", "climb", "z0", "phase", "z_accel")


class TargetBatch:
    """``pos``, ``vel`` and ``acc`` of every env's target at each env's own time."""

    def __init__(self, num_envs: int) -> None:
        self.trajectories: list[Trajectory | None] = [None] * num_envs
        self._helix = np.zeros((len(_HELIX_FIELDS), num_envs))
        self._all_helices = False

    def set(self, i: int, trajectory: Trajectory) -> None:
        self.trajectories[i] = trajectory
        if isinstance(trajectory, Helix):
            h = trajectory
            self._helix[:, i] = (h.center[0], h.center[1], h.radius, h.omega, h.climb, h.z0,
                                 h.phase, h.z_accel)
        self._all_helices = all(isinstance(t, Helix) for t in self.trajectories)

    def duration(self, i: int) -> float:
        return float(self.trajectories[i].duration)

    def state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pos, vel, acc), each (N, 3), of env i's target at time ``t[i]`` (s).

        A value that is not a finite array of shape (3,) is a one-line ``ValueError``
        naming the env and its trajectory (one ``np.isfinite`` over all of them per call).
        """
        n = len(self.trajectories)
        if self._all_helices and n >= _STACK_FROM:
            out = self._helix_state(np.asarray(t, dtype=np.float64))
        else:
            out = np.empty((3, n, 3))
            for i, traj in enumerate(self.trajectories):
                ti = float(t[i])
                try:
                    p, v, a = traj.pos(ti), traj.vel(ti), traj.acc(ti)
                except Exception as e:  # a custom trajectory's own failure, named
                    msg = str(e).splitlines()[0] if str(e) else ""
                    raise ValueError(f"env {i}'s trajectory {describe(traj)} failed at "
                                     f"t={ti:g}: {type(e).__name__}: {msg}") from e
                # ndarray of shape (3,) is the fast path; anything else (a list, a scalar
                # numpy would broadcast, a wrong shape) is looked at closely.
                for k, value in enumerate((p, v, a)):
                    if type(value) is not np.ndarray or value.shape != (3,):
                        self._check(i, k, ti, value)
                    out[k, i] = value
        if not np.isfinite(out).all():
            for i in range(n):
                for k in range(3):
                    if not np.isfinite(out[k, i]).all():
                        self._check(i, k, float(t[i]), out[k, i])
        return out[0], out[1], out[2]

    def _check(self, i: int, k: int, t: float, value: object) -> None:
        name = f"env {i}'s trajectory {describe(self.trajectories[i])}"
        check_sample(name, ("pos", "vel", "acc")[k], t, value)

    def _helix_state(self, t: np.ndarray) -> np.ndarray:
        # The same expressions, in the same order, as Helix.pos/vel/acc, written into one
        # (3, N, 3) array so that one isfinite call checks them all.
        cx, cy, r, w, climb, z0, phase, za = self._helix
        out = np.empty((3, len(t), 3))
        th = w * t + phase
        c, s = np.cos(th), np.sin(th)
        np.stack((cx + r * c, cy + r * s, z0 + climb * t + 0.5 * za * t * t), axis=-1,
                 out=out[0])
        rw = r * w
        np.stack((-rw * s, rw * c, climb + za * t), axis=-1, out=out[1])
        rw2 = r * w**2
        np.stack((-rw2 * c, -rw2 * s, za), axis=-1, out=out[2])
        return out
