"""Named training presets: complete, measured deltas on :class:`TrainConfig` (env, agent and
loop fields), in the spirit of the RL Zoo's tuned hyperparameter files.

A preset is data: ``uav-track train --preset NAME`` and :func:`default_config` apply it,
``uav-track config --presets`` lists it, and every report and ablation starts from one
instead of restating its fields. ``train`` without ``--preset`` takes
:func:`default_preset`: the best measured preset for the algorithm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from uav_track.names import PRESETS

# Fig. 7 shows early catch episodes of tens of thousands of steps, so the paper preset adds
# no cap of its own (a former 1000-step cap restarted them near the target): an episode ends
# on a catch, a failure, or with its target (the training helices last 60 s, 1200 steps).
PAPER_EPISODE_CAP = 50_000
QUICK_STEPS = 90_000


@dataclass(frozen=True)
class Preset:
    """One named recipe: the fields it sets over the defaults, and where its numbers come
    from."""

    doc: str
    """What it is, in one line."""
    measured: str
    """The measured run behind it: the page and the figures a user can regenerate."""
    env: dict[str, Any] = field(default_factory=dict)
    """EnvConfig fields."""
    agent: dict[str, Any] = field(default_factory=dict)
    """AgentConfig fields."""
    train: dict[str, Any] = field(default_factory=dict)
    """TrainConfig's own fields (num_envs, total_steps, ...)."""
    online: dict[str, Any] = field(default_factory=dict)
    """TrainConfig fields that replace ``train``'s for QAC and CQAC, which learn online from
    one stream of transitions (no replay, so one env)."""

    def train_fields(self, algo: str) -> dict[str, Any]:
        """The TrainConfig fields for ``algo`` (QAC and CQAC take ``online``'s)."""
        return {**self.train, **(self.online if algo in _ONLINE else {})}

    def agent_fields(self, algo: str) -> dict[str, Any]:
        """The AgentConfig fields for ``algo``: an online learner updates every step, so
        it takes no train_freq."""
        return {k: v for k, v in self.agent.items() if not (algo in _ONLINE
                                                            and k == "train_freq")}


_ONLINE = ("qac", "cqac")


# The recipe that learned best in docs/learning.md: a training family that covers the task,
# 16 envs with one update per 4 env steps, the log reward (-log(1 + d / 0.05 m), so a return
# resolves centimetres), log-magnified error inputs and a mild temporal smoothness term.
_LOG_FAMILY = {"env": {"trajectory": "train_family", "reward": "log"},
               "agent": {"train_freq": 4, "obs_norm": "error_log"},
               "train": {"num_envs": 16, "total_steps": 200_000},
               "online": {"num_envs": 1}}

PRESET_TABLE: dict[str, Preset] = {
    "tracking": Preset(
        doc="the 0.2 defaults: random paper-rate helices, the dense reward, error "
            "observations, one env, 30k steps",
        measured="docs/tracking/results.md (python scripts/reproduce.py --preset tracking "
                 "--docs docs/tracking/results.md)"),
    # The paper's protocol (Section 3.1): catch a moving target, 0 reward inside r, paper
    # state; episodes end on success, so steps per episode measure learning speed. Section
    # 3.1 names an Ornstein-Uhlenbeck process and no parameters: read as DDPG's (Lillicrap et
    # al. 2016, Section 7: theta 0.15, sigma 0.2, per step), constant, since the paper decays
    # only the C-Net's weight.
    "paper": Preset(
        doc="the paper's protocol: catch episodes, 0 reward inside r, the 9-D paper state, "
            "OU noise",
        measured="docs/results.md (python scripts/reproduce.py)",
        env={"task": "catch", "reward": "zero_inside", "obs_mode": "state",
             "max_episode_steps": PAPER_EPISODE_CAP},
        agent={"noise": "ou", "noise_theta": 0.15, "noise_sigma": 0.2,
               "noise_sigma_end": 0.2}),
    "log_reward": Preset(
        doc="training family, log reward, log-magnified error inputs, smoothness 0.3, 16 "
            "envs, 200k steps",
        measured="docs/learning.md, recipe log_reward: its goal table and its point_mass "
                 "and quadrotor_mismatch sections, report seeds 3-7 (python "
                 "scripts/learning_report.py)",
        env=_LOG_FAMILY["env"], agent={**_LOG_FAMILY["agent"], "action_smoothness": 0.3},
        train=_LOG_FAMILY["train"], online=_LOG_FAMILY["online"]),
    "log_smooth1": Preset(
        doc="log_reward with smoothness 1.0: far less chatter on the quadrotor, at some "
            "cost in accuracy",
        measured="docs/learning.md, recipe log_smooth1: its goal table and sections "
                 "(python scripts/learning_report.py)",
        env=_LOG_FAMILY["env"], agent={**_LOG_FAMILY["agent"], "action_smoothness": 1.0},
        train=_LOG_FAMILY["train"], online=_LOG_FAMILY["online"]),
    # The demo's budget: 90k steps are about two and a half minutes of training on 2 cores,
    # and the learning rates decay to a tenth over them, so the last policy is a settled one
    # (at a constant rate the helix error still swings by 2x between evaluations late in a
    # run). Chosen on tuning seeds 0-2 on the quadrotor, actor alone on the paper helix: 90k
    # gave 0.0142, 0.0216, 0.0202 m; 100k 0.0112 (seed 1) and 0.0333 (seed 2), no better; 120k
    # 0.0164 and 0.0134 (seeds 0, 1) but a demo over 4 minutes.
    # The last 3 actions in the observation: under realistic flight's 20 ms latency the
    # vehicle's response to commands the agent cannot yet see is in them. On
    # quadrotor_realistic, tuning seeds 0-2, the paper helix as train's final evaluation
    # prints it: without, 0.0521, 0.0599, 0.0620 m; with, 0.0175, 0.0194, 0.0222 m. Smoothness
    # 1.0 on top cut the chatter from about 0.52 to 0.32 m/s^2 per step but flew the helix at
    # 0.0245-0.0269 m (eval seeds 0-4) and lost 12 of 75 aggressive held-out flights (the
    # history alone: 1 of 75).
    "quick": Preset(
        doc="log_reward in 90k steps, the learning rates decayed to a tenth over them, the "
            "last 3 actions observed",
        measured="docs/quick/results.md (python scripts/quick_report.py): the actor alone "
                 "on the default rung, report seeds 3-7, beside every classical reference",
        env={**_LOG_FAMILY["env"], "action_history": 3},
        agent={**_LOG_FAMILY["agent"], "action_smoothness": 0.3,
               "lr_decay_steps": QUICK_STEPS, "lr_end_factor": 0.1},
        train={**_LOG_FAMILY["train"], "total_steps": QUICK_STEPS},
        online=_LOG_FAMILY["online"]),
}
assert tuple(PRESET_TABLE) == PRESETS

# QAC and CQAC learn under no preset yet (their flights leave the box under every one in
# docs/learning.md), so they keep the plain defaults; DDPG and CDDPG get what beat them.
_BEST = {"qac": "tracking", "cqac": "tracking", "ddpg": "log_reward", "cddpg": "log_reward"}


def default_preset(algo: str) -> str:
    """The best measured preset for ``algo``: what ``train`` uses without ``--preset``."""
    return _BEST[algo]


def preset_env(name: str) -> dict[str, Any]:
    """The EnvConfig fields preset ``name`` sets."""
    return dict(PRESET_TABLE[name].env)
