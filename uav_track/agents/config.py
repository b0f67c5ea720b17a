"""Agent configuration: one frozen dataclass, built by :func:`default_agent_config`.

Every gap the paper leaves open in the compensation component is a field here, so it can be
ablated from the config alone (see docs/algorithms.md, "Gap-closing decisions").
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

from uav_track.config_checks import check_field_types, check_known_fields
from uav_track.envs.config import EnvConfig
from uav_track.names import OBS_MODES, canonical
from uav_track.task.observation import OBS_DIMS

ALGOS = ("qac", "ddpg", "cqac", "cddpg")
COMPENSATED = ("cqac", "cddpg")
ACT_DIM = 3  # a commanded acceleration
MEMORY_SHARE = 0.5
"""Largest share of the machine's RAM an agent's estimated size may take (see
:func:`check_sizes`): beyond it the run would swap or be killed part-way, so it is refused
before anything is allocated."""

DEFAULT_OMITTED = ("twin_critics", "target_noise", "target_noise_clip", "policy_delay",
                   "lr_decay_steps", "lr_end_factor", "action_smoothness")
"""Fields a checkpoint leaves out while at their defaults (see ``ActorCriticAgent.state_dict``):
options added after checkpoints and the seeded hashes (tests/data/golden.json) were
stored, so an agent without them saves what it saved before they existed."""

_CHOICES = {
    "algo": ALGOS,
    "obs_mode": OBS_MODES,
    "noise": ("ou", "gaussian", "none"),
    "comp_decay": ("linear", "exponential", "constant"),
    "comp_mix": ("add", "convex"),
    "cnet_objective": ("target_difference", "q_gradient"),
    "tcnet_update": ("soft", "copy"),
    "obs_norm": ("none", "box", "error_log"),
    "update_backend": ("fast", "autograd"),
}


@dataclass(frozen=True)
class AgentConfig:
    """Hyperparameters of one agent (networks, learning, exploration, compensation)."""

    algo: str = "cddpg"
    """Algorithm: "qac", "ddpg", "cqac" (QAC + C-Net) or "cddpg" (DDPG + C-Net)."""
    obs_mode: str = EnvConfig.obs_mode
    """Observation layout the agent is fed ("state" 9-D, "error" 12-D or "error_integral"
    15-D); checked against the observation space and used by the C-Net's target
    (``uav_track.task.observation``). Default: the env's; in a TrainConfig always
    env.obs_mode, which is where config.json and checkpoints store it."""
    obs_norm: str = "none"
    """Input scaling: "box" maps the finite bounds of the observation space to [-1, 1];
    "none" (default) feeds it raw: TrackingEnv's bounds are loose safety limits, so "box"
    would squash the useful range to a few percent of [-1, 1]. "error_log" (the
    ``error`` and ``error_integral`` layouts) feeds each position and velocity error as
    sign(x) log(1 + |x| / s), with s = 0.05 m and 0.1 m/s: slope 1/s near zero, so
    centimetres are resolved (:class:`~uav_track.agents.networks.ErrorLog`)."""

    actor_hidden: tuple[int, ...] = (64, 64, 64)
    """Actor hidden layer widths (Section 3.1: fully connected, tanh output)."""
    critic_state_hidden: tuple[int, ...] = (128, 128)
    """Critic state-branch widths (the first hidden layers, state only)."""
    critic_action_hidden: tuple[int, ...] = ()
    """Critic action-branch widths; () feeds the raw action to the joint layer."""
    critic_joint_hidden: int = 128
    """Width of the critic's last hidden layer, where the two branches are joined."""
    cnet_hidden: tuple[int, ...] = (64, 64, 64)
    """C-Net hidden layer widths (Section 3.1: three fully connected layers)."""

    actor_lr: float = 3e-4
    """Actor Adam learning rate."""
    critic_lr: float = 1e-3
    """Critic Adam learning rate."""
    cnet_lr: float = 1e-3
    """C-Net Adam learning rate (epsilon in Eq. 19)."""
    lr_decay_steps: int = 0
    """Env steps (``agent.steps``, as the noise and beta schedules count) over which every
    learning rate (actor, critic, critic 2, C-Net) decays linearly from its value to
    ``lr_end_factor`` x its value, and stays there; 0 keeps them constant (see
    :func:`lr_factor`)."""
    lr_end_factor: float = 1.0
    """Share of each learning rate left after ``lr_decay_steps``, in (0, 1]; 1 (or
    ``lr_decay_steps`` 0) is no schedule."""
    gamma: float = 0.95
    """Discount factor (Eq. 11)."""
    tau: float = 0.005
    """Soft target update rate eta (Eq. 14): theta' <- eta theta + (1 - eta) theta'."""
    batch_size: int = 256
    """Replay mini-batch size X (Eq. 12); QAC ignores it."""
    buffer_size: int = 200_000
    """Replay capacity in transitions; QAC ignores it."""
    learning_starts: int = 1_000
    """Env steps before the first update (the buffer warms up with behaviour actions)."""
    train_freq: int = 1
    """Env steps between update rounds."""
    gradient_steps: int = 1
    """Updates per round (update ratio = gradient_steps / train_freq)."""
    reward_scale: float = 0.1
    """Rewards are multiplied by this before they are stored (keeps Q values O(10))."""
    actor_starts: int = 2_000
    """Critic-only updates before the actor (and a q_gradient C-Net) starts to learn."""
    grad_clip: float = 0.0
    """Max global gradient norm per network; 0 disables clipping."""
    qac_window: int = 1
    """QAC only: number of newest transitions each online update uses (1 = textbook)."""

    twin_critics: bool = False
    """TD3's clipped double Q (Fujimoto et al. 2018): a second critic (and target critic);
    the TD target uses the smaller of the two target critics, both critics regress on it,
    the actor (and a q_gradient C-Net) ascend critic 1 only. DDPG/CDDPG only."""
    target_noise: float = 0.0
    """TD3's target policy smoothing: std of the Gaussian noise (normalised action units),
    clipped to +-``target_noise_clip``, added to the target action a' in the TD target
    before a' is clipped to [-1, 1]; drawn from the agent's seeded torch generator. 0 = off.
    DDPG/CDDPG only."""
    target_noise_clip: float = 0.5
    """Bound on each component of the target-smoothing noise (TD3: 0.5)."""
    policy_delay: int = 1
    """TD3's delayed policy update: the actor (and a q_gradient C-Net) and the target nets
    move on every ``policy_delay``-th critic update only (the 2nd, 4th, ... for 2, as in
    TD3); a target_difference C-Net, a regression, still learns every update. 1 = every
    update (DDPG). DDPG/CDDPG only."""
    action_smoothness: float = 0.0
    """Weight lambda of a temporal smoothness term in the actor's loss, lambda mean_batch
    |A(s) - A(s')|^2 over the replayed transitions (s, s'): the actor alone, both outputs
    differentiated (CAPS' temporal term, Mysore et al. 2021). Against chatter: consecutive
    states should get close actions. 0 = off."""

    noise: str = "gaussian"
    """Exploration noise: "ou" (the paper's Ornstein-Uhlenbeck), "gaussian" or "none"."""
    noise_sigma: float = 0.3
    """Noise scale in normalised action units (OU sigma or Gaussian std)."""
    noise_theta: float = 0.15
    """OU mean-reversion rate per step."""
    noise_sigma_end: float = 0.1
    """Noise scale reached after ``noise_decay_steps`` (linear); equal to sigma disables."""
    noise_decay_steps: int = 40_000
    """Env steps over which the noise scale decays linearly to ``noise_sigma_end``."""

    comp_weight_start: float = 1.0
    """Compensation weight beta at step 0 (a_t = A(s) + beta_t C(s) + noise)."""
    comp_weight_end: float = 0.0
    """Compensation weight after the decay; 0 makes the RL policy alone act at the end."""
    comp_decay_steps: int = 20_000
    """Env steps over which beta decays from start to end (Section 1: C fades)."""
    comp_mix: str = "convex"
    """How C is weighted into the action: "add" A + beta C (Eq. 15, Algorithm 1) or "convex"
    (1 - beta) A + beta C (the actor's share grows as the C-Net fades)."""
    comp_decay: str = "linear"
    """Shape of the beta decay: "linear", "exponential" (geometric to end) or "constant"."""
    cnet_objective: str = "target_difference"
    """C-Net loss: "target_difference" regresses onto the observed error (Section 3.1);
    "q_gradient" ascends Q(s, A + beta C) through C (Eq. 18 read literally)."""
    cnet_gain: float = 2.0
    """Target-difference gain k_p on the position error p* - p (normalised action per m)."""
    cnet_vel_gain: float = 1.0
    """Gain k_d on the velocity error v* - v (normalised action per m/s); with obs_mode
    "state" v* is not observed and the term damps the UAV's own velocity (-v)."""
    tcnet_update: str = "soft"
    """TC-Net update: "soft" (Eq. 14's eta) or "copy" (Eq. 19 read literally; see docs)."""
    actor_through_comp: bool = True
    """Actor loss uses Q(s, A(s) + beta C(s)) with C detached (True) or Q(s, A(s)) (False)."""

    update_backend: str = "fast"
    """How updates are computed, with the same bits: "fast" (hand-written backward passes;
    autograd where this torch fails the start-up check) or "autograd" (uav_track.agents.update).
    Both implement every option above, the TD3 ones included."""

    def __post_init__(self) -> None:
        check_field_types(self)
        object.__setattr__(self, "obs_mode", canonical("obs_mode", self.obs_mode))  # 0.1 names
        for name, options in _CHOICES.items():
            value = getattr(self, name)
            if value not in options:
                raise ValueError(f"AgentConfig.{name}={value!r}; choose one of {options}")
        for name in ("actor_lr", "critic_lr", "cnet_lr", "batch_size", "buffer_size",
                     "train_freq", "gradient_steps", "qac_window", "critic_joint_hidden",
                     "noise_decay_steps", "comp_decay_steps", "policy_delay",
                     "target_noise_clip"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"AgentConfig.{name} must be positive, got {value!r}")
        for name in ("learning_starts", "actor_starts", "reward_scale", "grad_clip",
                     "noise_sigma", "noise_sigma_end", "noise_theta", "comp_weight_start",
                     "comp_weight_end", "cnet_gain", "cnet_vel_gain", "target_noise",
                     "lr_decay_steps", "action_smoothness"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"AgentConfig.{name} must be >= 0, got {value!r}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"AgentConfig.gamma must lie in [0, 1], got {self.gamma!r}")
        if not 0.0 < self.lr_end_factor <= 1.0:
            raise ValueError("AgentConfig.lr_end_factor must lie in (0, 1] (a share of each "
                             f"learning rate), got {self.lr_end_factor!r}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"AgentConfig.tau (eta) must lie in (0, 1], got {self.tau!r}")
        for name in ("actor_hidden", "critic_state_hidden", "critic_action_hidden",
                     "cnet_hidden"):
            widths = getattr(self, name)
            empty_ok = name == "critic_action_hidden"
            if (len(widths) == 0 and not empty_ok) or any(int(w) != w or w <= 0 for w in widths):
                raise ValueError(f"AgentConfig.{name} must be positive ints, got {widths!r}")
        if self.comp_weight_end > self.comp_weight_start:
            raise ValueError(
                f"AgentConfig.comp_weight_end={self.comp_weight_end} exceeds comp_weight_start="
                f"{self.comp_weight_start}; the compensation weight may only decay"
            )
        if self.comp_mix == "convex" and self.comp_weight_start > 1.0:
            raise ValueError("AgentConfig.comp_mix='convex' needs comp_weight_start <= 1, got "
                             f"{self.comp_weight_start}")
        if self.comp_decay == "exponential" and self.comp_weight_end <= 0.0:
            raise ValueError(
                "AgentConfig.comp_decay='exponential' needs comp_weight_end > 0 "
                "(geometric decay never reaches 0); use 'linear' or set e.g. 0.01"
            )
        if self.obs_norm == "error_log" and self.obs_mode == "state":
            raise ValueError("AgentConfig.obs_norm='error_log' reads error coordinates: use it "
                             "with obs_mode 'error' or 'error_integral', not 'state'")
        td3 = [f for f, off in (("twin_critics", False), ("target_noise", 0.0),
                                 ("policy_delay", 1)) if getattr(self, f) != off]
        if td3 and self.algo not in ("ddpg", "cddpg"):
            # TD3's devices act on target networks and a replay critic; QAC has neither.
            raise ValueError(f"AgentConfig.{td3[0]} (a TD3 option) needs target networks: "
                             f"use it with ddpg/cddpg, not the online {self.algo}")

        check_sizes(self)

    @property
    def compensated(self) -> bool:
        """Whether this agent carries the C-Net compensation component."""
        return self.algo in COMPENSATED

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AgentConfig:
        return cls(**check_known_fields(cls, data))


def saved_fields(config: AgentConfig) -> dict[str, Any]:
    """The config an agent's ``state_dict`` carries: every field but ``update_backend`` (how
    this process computes updates, not what the agent is: both backends give the same bits),
    the options in :data:`DEFAULT_OMITTED` only when not at their defaults."""
    data = config.to_dict()
    del data["update_backend"]
    for name in DEFAULT_OMITTED:
        if data[name] == AgentConfig.__dataclass_fields__[name].default:
            del data[name]
    return data


def lr_factor(config: AgentConfig, steps: int) -> float:
    """The share of each configured learning rate in use after ``steps`` env steps: 1 at
    step 0, linear to ``lr_end_factor`` at ``lr_decay_steps``, then constant.

    Exactly 1.0 when off and exactly ``lr_end_factor`` at the end (no rounding of
    1 - (1 - f)), so "off" and "reached the end" are the configured bits."""
    if config.lr_decay_steps == 0 or steps <= 0:
        return 1.0
    if steps >= config.lr_decay_steps:
        return config.lr_end_factor
    return 1.0 - (1.0 - config.lr_end_factor) * (steps / config.lr_decay_steps)


def machine_memory() -> int | None:
    """Physical RAM in bytes (None where the platform does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def _mlp_params(widths: list[int]) -> int:
    return sum((a + 1) * b for a, b in zip(widths, widths[1:], strict=False))


SIZE_FIELDS = ("buffer_size", "qac_window", "batch_size", "actor_hidden", "critic_state_hidden",
               "critic_action_hidden", "critic_joint_hidden", "cnet_hidden", "twin_critics")
"""The fields that set how much memory an agent takes."""


def estimated_bytes(c: Any) -> dict[str, int]:
    """Rough memory of an agent (an :class:`AgentConfig` or anything with its fields), in
    bytes: {"replay buffer", "networks", "mini-batch"}.

    float32 everywhere. The buffer holds capacity x (2 obs_dim + act_dim + 3) numbers
    (QAC's capacity is ``qac_window``); a network costs its parameter count x 4 bytes x 4
    (weights, gradients, Adam's two moments), x 5 with a target copy; a mini-batch holds,
    per sample, every layer's activations forward and backward (x 3). ``twin_critics``
    counts the critic (its copies and activations) twice.
    """
    obs, act = OBS_DIMS[c.obs_mode], ACT_DIM
    online = c.algo in ("qac", "cqac")
    compensated = c.algo in COMPENSATED
    copies = 4 if online else 5
    a_out = c.critic_action_hidden[-1] if c.critic_action_hidden else act
    critics = 2 if c.twin_critics else 1
    critic = (_mlp_params([obs, *c.critic_state_hidden])
              + _mlp_params([act, *c.critic_action_hidden])
              + _mlp_params([c.critic_state_hidden[-1] + a_out, c.critic_joint_hidden, 1]))
    params = (_mlp_params([obs, *c.actor_hidden, act]) + critics * critic
              + (_mlp_params([obs, *c.cnet_hidden, act]) if compensated else 0))
    row = 2 * obs + act + 3
    critic_width = (sum(c.critic_state_hidden) + sum(c.critic_action_hidden)
                    + c.critic_joint_hidden)
    width = (sum(c.actor_hidden) + critics * critic_width
             + (sum(c.cnet_hidden) if compensated else 0) + row)
    capacity = c.qac_window if online else c.buffer_size
    batch = c.qac_window if online else c.batch_size
    return {"replay buffer": capacity * row * 4, "networks": params * 4 * copies,
            "mini-batch": batch * width * 4 * 3}


def _human(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000:
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"


def check_sizes(c: AgentConfig, memory: int | None = None) -> None:
    """Refuse an agent whose estimated memory (:func:`estimated_bytes`) exceeds
    :data:`MEMORY_SHARE` of the machine's RAM (``memory`` bytes; default: this machine's),
    before anything is allocated. The error names the field that, put back to its default,
    shrinks the estimate most, and gives the estimate."""
    memory = machine_memory() if memory is None else memory
    if not memory:
        return
    parts = estimated_bytes(c)
    total = sum(parts.values())
    if total <= MEMORY_SHARE * memory:
        return
    values = {f.name: getattr(c, f.name) for f in dataclasses.fields(c)}
    defaults = {f.name: f.default for f in dataclasses.fields(c)}

    def without(field: str) -> int:
        view = SimpleNamespace(**{**values, field: defaults[field]})
        return sum(estimated_bytes(view).values())

    culprit = min((f for f in SIZE_FIELDS if values[f] != defaults[f]), key=without,
                  default=None)
    what = f"AgentConfig.{culprit}={values[culprit]!r}" if culprit else "this AgentConfig"
    parts_text = ", ".join(f"{k} {_human(v)}" for k, v in parts.items())
    raise ValueError(
        f"{what} needs about {_human(total)} of memory ({parts_text}), more than "
        f"{MEMORY_SHARE:.0%} of this machine's {_human(memory)} of RAM; choose a smaller value")


# Per-algorithm defaults that differ from the dataclass defaults.
_ALGO_DEFAULTS: dict[str, dict[str, Any]] = {
    # Online updates from single transitions: smaller actor steps, no warm-up.
    "qac": {"learning_starts": 1, "actor_lr": 1e-4},
    "cqac": {"learning_starts": 1, "actor_lr": 1e-4},
    "ddpg": {},
    "cddpg": {},
}


def default_agent_config(algo: str = "cddpg", **overrides: Any) -> AgentConfig:
    """The tuned defaults for ``algo``, with ``overrides`` applied (validated)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; choose one of {', '.join(ALGOS)}")
    overrides = check_known_fields(AgentConfig, overrides)
    return AgentConfig(**{"algo": algo, **_ALGO_DEFAULTS[algo], **overrides})
