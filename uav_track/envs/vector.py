"""TrackingVectorEnv: N tracking envs stepped together, a ``gymnasium.vector.VectorEnv``.

Rows behave like N independent :class:`~uav_track.envs.TrackingEnv` runs (same arguments,
env i seeded with ``seed + i`` or ``seed[i]``): observations, rewards, reward terms,
terminated/truncated and info keys agree exactly (tests/test_vector_env.py checks it). The
point mass is integrated for all envs in one numpy step; the quadrotor rungs hold one MuJoCo
model and data per env. Episodes reset automatically in the same step
(``autoreset_mode=AutoresetMode.SAME_STEP``, the default, as gymnasium's ``SyncVectorEnv``
does it): where an env ended, the returned observation and info are the new episode's first
ones, and ``info["final_obs"]`` / ``info["final_info"]`` hold the finished episode's last
ones. ``AutoresetMode.NEXT_STEP`` (what gymnasium's vector observation wrappers such as
``NormalizeObservation`` need) resets an ended env at the next call instead, ignoring its
action and returning reward 0. Every info key ``k`` comes with its mask ``info["_k"]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from uav_track.envs.core import TASK_ATTRIBUTES, TrackingCore
from uav_track.envs.tracking import check_actions, check_seed

_STEP_KEYS = ("time", "error", "distance", "velocity_error", "success")


class TrackingVectorEnv(VectorEnv):
    """``num_envs`` tracking envs in lock-step; the task arguments are TrackingEnv's (see
    :class:`~uav_track.envs.core.TrackingCore`), rendering aside. ``num_envs`` beyond
    :data:`~uav_track.envs.sizes.MAX_NUM_ENVS`, or more envs than half the machine's RAM
    holds, is a ``ValueError`` before any env is built."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}
    _MODES = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)

    def __init__(
        self,
        num_envs: int = 1,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
        **task: Any,
    ) -> None:
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in self._MODES:
            raise ValueError(f"autoreset_mode must be one of {[m.value for m in self._MODES]}, "
                             f"got {autoreset_mode!r}")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.core = c = TrackingCore(num_envs, **task)
        self.num_envs = c.num_envs
        for name in TASK_ATTRIBUTES:
            setattr(self, name, getattr(c, name))
        self.action_history = c.action_history
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.single_observation_space = spaces.Box(
            c.obs_low.astype(np.float32), c.obs_high.astype(np.float32), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._pending = np.zeros(self.num_envs, bool)  # NEXT_STEP: ended, reset at next call

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env: ``seed`` an int (env i gets ``seed + i``) or one seed per env;
        ``options["trajectory"]`` as in TrackingEnv."""
        n = self.num_envs
        if seed is not None:
            seeds = [seed + i for i in range(n)] if isinstance(seed, (int, np.integer)) \
                and not isinstance(seed, bool) else seed
            if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Sequence) \
                    or len(seeds) != n:
                raise ValueError(f"seed must be an int or a list of {n} ints, got {seed!r}")
            for s in seeds:
                check_seed(s)
            for i, s in enumerate(seeds):
                self.core.seed(i, int(s))
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {options!r}")
        traj = (options or {}).get("trajectory")
        draws = [self.core.reset_env(i, traj) for i in range(n)]
        self._pending[:] = False
        s = self.core.observe()
        return s["obs"], self._infos(s, reset_rows=np.ones(n, bool), draws=draws)

    def step(self, actions: np.ndarray):
        u = check_actions(actions, (self.num_envs, 3))
        if self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP:
            return self._step_next(u)
        s = self.core.step(u)
        obs = s["obs"]
        infos = self._infos(s, terms=s["terms"], plant_infos=s["plant_infos"])
        done = s["terminated"] | s["truncated"]
        if done.any():
            rows = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in rows:
                final_obs[i] = obs[i].copy()
            final_info = _masked(infos, done)
            draws = {int(i): self.core.reset_env(int(i)) for i in rows}
            fresh = self.core.observe(rows)
            obs = obs.copy()
            obs[rows] = fresh["obs"][rows]
            infos = self._infos(s, terms=s["terms"], plant_infos=s["plant_infos"],
                                reset_rows=done, fresh=fresh, draws=draws)
            infos.update(final_obs=final_obs, _final_obs=done, final_info=final_info,
                         _final_info=done)
        return obs, s["reward"], s["terminated"], s["truncated"], infos

    def _step_next(self, u: np.ndarray):
        """NEXT_STEP autoreset: envs that ended last call restart now; the others step."""
        pending = self._pending
        draws = {int(i): self.core.reset_env(int(i)) for i in np.flatnonzero(pending)}
        if pending.any():
            self.core.observe(pending)
        s = self.core.step(u, active=~pending if pending.any() else None)
        infos = self._infos(s, terms=s["terms"], plant_infos=s["plant_infos"],
                            reset_rows=pending.copy(),
                            fresh=s if pending.any() else None, draws=draws or None)
        self._pending = s["terminated"] | s["truncated"]
        return s["obs"], s["reward"], s["terminated"], s["truncated"], infos

    # ------------------------------------------------------------------ infos
    def _infos(self, s: dict[str, Any], *, terms: dict[str, np.ndarray] | None = None,
               plant_infos: list[dict[str, Any]] | None = None,
               reset_rows: np.ndarray | None = None, fresh: dict[str, Any] | None = None,
               draws: Any = None) -> dict[str, Any]:
        """The batched info dict: step keys for every env, reset rows overwritten by the new
        episode's first values; keys a reset row lacks are masked off there."""
        n = self.num_envs
        reset = np.zeros(n, bool) if reset_rows is None else reset_rows
        infos: dict[str, Any] = {}
        every = np.ones(n, bool)  # one mask array shared by the keys every env reports
        for key in _STEP_KEYS:
            value = s[key]
            if fresh is not None:
                value = value.copy()
                value[reset] = fresh[key][reset]
            infos[key], infos[f"_{key}"] = value, every
        failure = np.array(s["failure"], dtype=object)
        failure[reset] = None
        infos["failure"], infos["_failure"] = failure, every
        stepped = ~reset
        if terms is not None:
            infos["reward_terms"] = dict(terms)
            for k in terms:
                infos["reward_terms"][f"_{k}"] = stepped
            infos["_reward_terms"] = stepped
        if plant_infos and plant_infos[0]:
            for key in plant_infos[0]:
                infos[key] = np.array([pi[key] for pi in plant_infos])
                infos[f"_{key}"] = stepped
        if draws is not None:
            rows = dict(enumerate(draws)) if isinstance(draws, list) else draws
            params = np.full(n, None, dtype=object)
            for i, d in rows.items():
                params[i] = d
            infos["plant_params"], infos["_plant_params"] = params, reset.copy()
        return infos

    # ------------------------------------------------------------------ checkpointing
    def state_dict(self) -> dict[str, Any]:
        """The running episodes and RNGs, as copies: a fresh env built with the same arguments
        continues bit-identically after :meth:`load_state_dict`."""
        return self.core.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.core.load_state_dict(state)


def _masked(infos: dict[str, Any], rows: np.ndarray) -> dict[str, Any]:
    """A copy of ``infos`` whose masks are limited to ``rows``."""
    out: dict[str, Any] = {}
    for key, value in infos.items():
        if isinstance(value, dict):
            out[key] = _masked(value, rows)
        elif key.startswith("_"):
            out[key] = value & rows
        else:
            out[key] = value.copy()
    return out
