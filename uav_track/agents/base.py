"""What the four agents share: spaces, actor and critic, noise, counters, RNGs, checkpoints.

Subclasses (``DDPGAgent``, ``QACAgent``) only say which transitions an update uses and how
target nets follow. A compensated algorithm (CQAC, CDDPG) is its base agent holding a
:class:`Compensation` component. ``agent.backend`` computes the gradient steps
(``uav_track.agents.update``): "fast" or "autograd", the same bits.

The training loop drives an agent with three calls::

    agent.episode_start()                   # Algorithm 1: initialise the noise process
    action = agent.act(obs, explore=True)   # float32 in [-1, 1]^act_dim
    agent.observe(obs, action, reward, next_obs, terminated, truncated)  # store + update

Randomness: one numpy Generator (buffer sampling) and one spawned for the noise, one
``torch.Generator`` (weight init, then ``target_noise``); torch's global RNG is never used,
so runs in the same process do not disturb each other.

TD3's options (``twin_critics``, ``target_noise``, ``policy_delay``; DDPG/CDDPG only, see
:class:`AgentConfig`) are a second critic held here, noise in the backend's TD target, and
the update schedule in :meth:`ActorCriticAgent.update`. The learning-rate schedule
(``lr_decay_steps``, ``lr_end_factor``) is set there too, on every optimiser's param group,
which both backends read at each step.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from uav_track.agents.buffer import Batch, ReplayBuffer
from uav_track.agents.compensation import Compensation, make_adam
from uav_track.agents.config import AgentConfig, lr_factor, saved_fields
from uav_track.agents.fast import FastUpdate, usable
from uav_track.agents.networks import Actor, Critic, ErrorLog, ObsScaler
from uav_track.agents.noise import make_noise
from uav_track.agents.update import AutogradUpdate, UpdateBackend
from uav_track.task.observation import OBS_DIMS, action_history_of


def _check_spaces(obs_space: gym.Space, act_space: gym.Space, config: AgentConfig) -> None:
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise ValueError(f"agents need a 1-D Box observation space, got {obs_space}")
    if not isinstance(act_space, gym.spaces.Box) or len(act_space.shape) != 1:
        raise ValueError(f"agents need a 1-D Box action space, got {act_space}")
    if not (np.all(act_space.low == -1.0) and np.all(act_space.high == 1.0)):
        raise ValueError(f"agents emit normalised actions in [-1, 1]; action space {act_space}")
    want = OBS_DIMS[config.obs_mode]
    # The layout, optionally followed by the env's past actions (EnvConfig.action_history).
    if action_history_of(config.obs_mode, obs_space.low, obs_space.high) is None:
        raise ValueError(
            f"AgentConfig.obs_mode={config.obs_mode!r} expects a {want}-D observation but the "
            f"observation space is {obs_space.shape[0]}-D; make the agent's obs_mode match the "
            "env's"
        )


class ActorCriticAgent:
    """Deterministic actor + Q critic + exploration noise (+ optional compensation)."""

    uses_target_networks: bool = True

    def __init__(self, obs_space: gym.Space, act_space: gym.Space, config: AgentConfig,
                 seed: int = 0) -> None:
        _check_spaces(obs_space, act_space, config)
        self.config = config
        self.obs_dim, self.act_dim = int(obs_space.shape[0]), int(act_space.shape[0])
        self.obs_low = np.asarray(obs_space.low, np.float32).copy()
        self.obs_high = np.asarray(obs_space.high, np.float32).copy()
        self.seed = int(seed)
        seeds = np.random.SeedSequence(self.seed)
        rng_seed, noise_seed, torch_seed = seeds.spawn(3)
        self.rng = np.random.default_rng(rng_seed)
        self.torch_gen = torch.Generator().manual_seed(int(torch_seed.generate_state(1)[0]))

        if config.obs_norm == "box":
            scaler = ObsScaler(self.obs_low, self.obs_high)
        elif config.obs_norm == "error_log":
            scaler = ErrorLog()
        else:
            scaler = ObsScaler(dim=self.obs_dim)
        c = config
        self.actor = Actor(self.obs_dim, self.act_dim, c.actor_hidden, scaler, self.torch_gen)
        self.critic = Critic(self.obs_dim, self.act_dim, c.critic_state_hidden,
                             c.critic_action_hidden, c.critic_joint_hidden, scaler,
                             self.torch_gen)
        self.actor_target: Actor | None = None
        self.critic_target: Critic | None = None
        if self.uses_target_networks:
            self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
            self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_params = list(self.actor.parameters())
        self.critic_params = list(self.critic.parameters())
        self.target_params: list[torch.Tensor] = []  # critic', actor' (, critic2')
        if self.uses_target_networks:
            self.target_params = (list(self.critic_target.parameters())
                                  + list(self.actor_target.parameters()))
        self.actor_opt = make_adam(self.actor_params, c.actor_lr)
        self.critic_opt = make_adam(self.critic_params, c.critic_lr)
        self.comp: Compensation | None = None
        if c.compensated:
            self.comp = Compensation(self.obs_dim, self.act_dim, c, scaler, self.torch_gen,
                                     use_target=self.uses_target_networks)
        # TD3's second critic, drawn last so the other nets start as without it.
        self.critic2: Critic | None = None
        self.critic2_target: Critic | None = None
        self.critic2_opt: torch.optim.Adam | None = None
        self.critic2_params: list[torch.Tensor] = []
        if c.twin_critics:
            self.critic2 = Critic(self.obs_dim, self.act_dim, c.critic_state_hidden,
                                  c.critic_action_hidden, c.critic_joint_hidden, scaler,
                                  self.torch_gen)
            self.critic2_target = copy.deepcopy(self.critic2).requires_grad_(False)
            self.critic2_params = list(self.critic2.parameters())
            self.critic2_opt = make_adam(self.critic2_params, c.critic_lr)
            self.target_params += list(self.critic2_target.parameters())
        # Every optimiser and the configured learning rate its schedule scales.
        self.lr_groups: list[tuple[torch.optim.Adam, float]] = [
            (self.actor_opt, c.actor_lr), (self.critic_opt, c.critic_lr)]
        if self.critic2_opt is not None:
            self.lr_groups.append((self.critic2_opt, c.critic_lr))
        if self.comp is not None:
            self.lr_groups.append((self.comp.optimizer, c.cnet_lr))
        # What each of target_params follows (Eq. 14), in the same order.
        self.target_sources = ((self.critic_params + self.actor_params + self.critic2_params)
                               if self.uses_target_networks else [])
        # "fast" unless this torch fails the fast path's start-up check (run once, warns once).
        use_fast = c.update_backend == "fast" and usable()
        self.backend: UpdateBackend = (FastUpdate if use_fast else AutogradUpdate)(
            c, self.actor, self.critic, self.actor_opt, self.critic_opt, self.comp,
            self.actor_target, self.critic_target, critic2=self.critic2,
            critic2_opt=self.critic2_opt, critic2_target=self.critic2_target,
            generator=self.torch_gen)
        self.noise = make_noise(c.noise, self.act_dim, c.noise_sigma, c.noise_theta,
                                np.random.default_rng(noise_seed))
        self.buffer = ReplayBuffer(self._buffer_capacity(), self.obs_dim, self.act_dim)
        self.steps = 0  # env steps observed: drives beta_t, the noise decay, update timing
        self.updates = 0
        self.last_losses: dict[str, float] = {}

    # -- subclass hooks -------------------------------------------------------------------
    def _buffer_capacity(self) -> int:
        return self.config.buffer_size

    def _batch(self) -> Batch:
        raise NotImplementedError

    def _after_update(self) -> None:
        """Target-network updates (Eq. 14, 19); nothing for QAC."""

    # -- acting ---------------------------------------------------------------------------
    @property
    def beta(self) -> float:
        """Current compensation weight beta_t (0 for uncompensated agents)."""
        return self.comp.weight(self.steps) if self.comp is not None else 0.0

    def episode_start(self, envs: np.ndarray | None = None) -> None:
        """Algorithm 1: "Initialize a noise function" at the start of every episode; with
        parallel envs, ``envs`` lists the ones that started a new episode (None: all)."""
        self.noise.reset(envs)

    def set_num_envs(self, n: int | None) -> None:
        """Explore in ``n`` parallel envs: ``act`` then draws one noise row per env.
        ``None`` (the default) is one env and one (act_dim,) action."""
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
            raise ValueError(f"num_envs must be a positive int or None, got {n!r}")
        self.noise.resize(n)

    @property
    def num_envs(self) -> int | None:
        """The parallel envs :meth:`set_num_envs` sized the noise for (None: one env)."""
        return self.noise.shape[0] if len(self.noise.shape) == 2 else None

    def _checked(self, x: Any, dim: int, what: str) -> np.ndarray:
        """``x`` as float32 of trailing size ``dim``, or a ValueError (never NaN into a net)."""
        try:
            arr = np.asarray(x, dtype=np.float32)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{what} must be numeric, got {x!r}") from e
        if arr.ndim not in (1, 2) or arr.shape[-1] != dim:
            raise ValueError(f"{what} must have shape ({dim},) (or (batch, {dim})), got "
                             f"{arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{what} contains non-finite values: {arr.tolist()}")
        return arr

    @torch.inference_mode()
    def act(self, obs: np.ndarray, explore: bool = False, compensate: bool = True) -> np.ndarray:
        """Normalised action mix(A(s), beta_t C(s)) (+ noise if exploring), clipped to [-1, 1].

        ``compensate=False`` gives the actor alone (the RL policy without the C-Net)."""
        obs = self._checked(obs, self.obs_dim, "observation")
        if explore and obs.shape[:-1] != self.noise.shape[:-1]:
            raise ValueError(
                f"exploring on observations of shape {obs.shape} needs set_num_envs("
                f"{obs.shape[0] if obs.ndim == 2 else None}) first (the noise draws "
                f"{self.noise.shape})")
        return self._act(obs, explore, compensate)

    def _act(self, obs: np.ndarray, explore: bool, compensate: bool = True) -> np.ndarray:
        action = self.backend.policy(torch.from_numpy(obs), self.beta if compensate else 0.0)
        action = action.numpy().astype(np.float64)
        if explore:
            action = action + self.noise()
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    @torch.inference_mode()
    def explore_env(self, obs: np.ndarray) -> np.ndarray:
        """``act(obs, explore=True)`` for the training loop, on the (n, dim) observations of the
        env it trains on: those are finite by the env's contract, so the checks ``act`` makes
        for any caller are skipped (they cost as much as the env step's arithmetic)."""
        return self._act(obs.astype(np.float32), True)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.act(obs, explore=False)

    # -- learning -------------------------------------------------------------------------
    def observe(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray,
                terminated: bool, truncated: bool) -> dict[str, float] | None:
        """Store one transition, advance the counters and run the scheduled updates.

        Non-finite or wrong-shape inputs raise ValueError: nothing garbage reaches the buffer.
        """
        obs = self._checked(obs, self.obs_dim, "obs")
        next_obs = self._checked(next_obs, self.obs_dim, "next_obs")
        action = self._checked(action, self.act_dim, "action")
        if not (isinstance(reward, (int, float, np.floating, np.integer))
                and np.isfinite(reward)):
            raise ValueError(f"reward must be a finite number, got {reward!r}")
        self.buffer.add(obs, action, reward * self.config.reward_scale, next_obs, terminated,
                        truncated)
        return self._advance(1)

    def observe_batch(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                      next_obs: np.ndarray, terminated: np.ndarray,
                      truncated: np.ndarray) -> dict[str, float] | None:
        """:meth:`observe` for one step of n parallel envs (leading axis n, env order).

        The update schedule counts env steps, so n envs at ``train_freq`` f run n / f update
        rounds per call: the update ratio is the same as with one env.
        """
        obs = self._checked(obs, self.obs_dim, "obs")
        n = obs.shape[0] if obs.ndim == 2 else 0
        if n > 1 and not self.uses_target_networks:
            raise ValueError(f"{self.config.algo.upper()} is an online learner from one stream "
                             "of transitions (no replay): observe one env at a time")
        next_obs = self._checked(next_obs, self.obs_dim, "next_obs")
        actions = self._checked(actions, self.act_dim, "actions")
        try:
            rewards = np.asarray(rewards, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"rewards must be numeric, got {rewards!r}") from e
        if not np.all(np.isfinite(rewards)):
            raise ValueError(f"rewards contain non-finite values: {rewards.tolist()}")
        flags = [np.asarray(x) for x in (terminated, truncated)]
        if (obs.ndim != 2 or next_obs.shape != obs.shape or actions.shape != (n, self.act_dim)
                or any(f.shape != (n,) for f in flags) or np.shape(rewards) != (n,)):
            raise ValueError(
                f"observe_batch needs (n, dim) obs/next_obs/actions and (n,) rewards and flags; "
                f"got obs {obs.shape}, actions {actions.shape}, next_obs {next_obs.shape}, "
                f"rewards {np.shape(rewards)}, flags {[f.shape for f in flags]}")
        self.buffer.add_batch(obs, actions, rewards * self.config.reward_scale,
                              next_obs, *flags)
        return self._advance(n)

    def observe_env(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                    next_obs: np.ndarray, terminated: np.ndarray,
                    truncated: np.ndarray) -> dict[str, float] | None:
        """:meth:`observe_batch` for the training loop: the env's own finite arrays and the
        actions :meth:`explore_env` gave, stored without re-checking them."""
        n = len(obs)
        if n > 1 and not self.uses_target_networks:
            raise ValueError(f"{self.config.algo.upper()} is an online learner from one stream "
                             "of transitions (no replay): observe one env at a time")
        self.buffer.add_batch(obs, actions, rewards * self.config.reward_scale, next_obs,
                              terminated, truncated)
        return self._advance(n)

    def _advance(self, n: int) -> dict[str, float] | None:
        """Count ``n`` new env steps, anneal the noise, run the update rounds now due (one per
        multiple of train_freq reached, from learning_starts on)."""
        c = self.config
        first = max(self.steps + 1, c.learning_starts)
        self.steps += n
        frac = min(1.0, self.steps / c.noise_decay_steps)
        self.noise.sigma = c.noise_sigma + (c.noise_sigma_end - c.noise_sigma) * frac
        rounds = max(0, self.steps // c.train_freq - (first - 1) // c.train_freq)
        if rounds == 0:
            return None
        for _ in range(rounds * c.gradient_steps):
            self.update()
        return self.last_losses

    def td_target(self, batch: Batch, beta: float) -> torch.Tensor:
        """y = R + gamma (1 - terminated) Q'(s', a') (Eq. 11 / Eq. 16), without gradients."""
        return self.backend.td_target(batch, beta)

    def update(self) -> dict[str, float]:
        """One update of critic (Eq. 12/17), actor (Eq. 13/18), C-Net and target nets.

        With ``policy_delay`` d the actor (once ``actor_starts`` updates have run) and the
        target nets move on updates d, 2d, ... only (TD3 counts from 1); ``updates`` is the
        counter, so checkpoints resume the delay where it was. With ``lr_decay_steps`` the
        learning rates are first set for ``steps`` (:meth:`set_learning_rates`)."""
        c = self.config
        if c.lr_decay_steps:  # off, the optimisers keep the lr they were built with
            self.set_learning_rates()
        policy_turn = (self.updates + 1) % c.policy_delay == 0
        self.last_losses = self.backend.update(self._batch(), self.beta,
                                               policy_turn and self.updates >= c.actor_starts)
        if policy_turn:
            self._after_update()
        self.updates += 1
        return self.last_losses

    def set_learning_rates(self) -> None:
        """Every optimiser's lr = its configured lr x ``lr_factor(config, steps)``.

        A function of ``steps`` alone, so n parallel envs and a resumed run see the lrs an
        uninterrupted one-env run would at the same env step, and nothing extra is saved."""
        factor = lr_factor(self.config, self.steps)
        for opt, lr in self.lr_groups:
            for group in opt.param_groups:
                group["lr"] = lr * factor

    # -- checkpoints ----------------------------------------------------------------------
    def state_dict(self, include_buffer: bool = True) -> dict[str, Any]:
        """Everything needed to continue identically (networks, optimisers, noise, RNGs).

        The config (:func:`~uav_track.agents.config.saved_fields`) leaves out
        ``update_backend``: how this process computes updates, not what the agent is (both
        backends give the same bits), so a loaded agent uses the default, or what its
        caller's config says. Options in ``DEFAULT_OMITTED`` are saved only when not at
        their defaults (loading fills the defaults back in)."""
        state: dict[str, Any] = {
            "config": saved_fields(self.config),
            "seed": self.seed,
            "obs_low": self.obs_low, "obs_high": self.obs_high, "act_dim": self.act_dim,
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            # Deep copies: Optimizer.load_state_dict may keep these very tensors, so a clone
            # built from an in-memory state would share (and mutate) Adam's moments.
            "actor_opt": copy.deepcopy(self.actor_opt.state_dict()),
            "critic_opt": copy.deepcopy(self.critic_opt.state_dict()),
            "noise": self.noise.state_dict(),
            "rng": copy.deepcopy(self.rng.bit_generator.state),
            "torch_gen": self.torch_gen.get_state(),
            "steps": self.steps, "updates": self.updates, "num_envs": self.num_envs,
        }
        if self.uses_target_networks:
            state["actor_target"] = self.actor_target.state_dict()
            state["critic_target"] = self.critic_target.state_dict()
        if self.critic2 is not None:
            state["critic2"] = self.critic2.state_dict()
            state["critic2_opt"] = copy.deepcopy(self.critic2_opt.state_dict())
            state["critic2_target"] = self.critic2_target.state_dict()
        if self.comp is not None:
            state["comp"] = self.comp.state_dict()
        if include_buffer:
            state["buffer"] = self.buffer.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["config"]["algo"] != self.config.algo:
            raise ValueError(
                f"checkpoint is for algo {state['config']['algo']!r}, agent is "
                f"{self.config.algo!r}"
            )
        theirs = (len(state["obs_low"]), int(state["act_dim"]), state["config"]["obs_mode"])
        ours = (self.obs_dim, self.act_dim, self.config.obs_mode)
        if theirs != ours:
            raise ValueError(
                f"checkpoint has (obs_dim, act_dim, obs_mode) = {theirs}, this agent {ours}"
            )
        if ("critic2" in state) != self.config.twin_critics:
            raise ValueError(f"checkpoint has twin_critics={'critic2' in state}, this agent "
                             f"{self.config.twin_critics}")
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        if self.uses_target_networks:
            self.actor_target.load_state_dict(state["actor_target"])
            self.critic_target.load_state_dict(state["critic_target"])
        if self.critic2 is not None:
            self.critic2.load_state_dict(state["critic2"])
            self.critic2_opt.load_state_dict(state["critic2_opt"])
            self.critic2_target.load_state_dict(state["critic2_target"])
        if self.comp is not None:
            self.comp.load_state_dict(state["comp"])
        self.set_num_envs(state.get("num_envs"))  # the noise's shape, before its state
        self.noise.load_state_dict(state["noise"])
        self.rng.bit_generator.state = copy.deepcopy(state["rng"])
        self.torch_gen.set_state(state["torch_gen"])
        self.steps, self.updates = int(state["steps"]), int(state["updates"])
        # Adam's state_dict carries the lr of the checkpoint's last update; this agent's
        # config and step count say which lr it steps with (the same bits when they agree).
        self.set_learning_rates()
        if "buffer" in state:
            self.buffer.load_state_dict(state["buffer"])
