"""The two policies a trained agent can fly (docs/glossary.md), built in one place.

The **actor alone** is the policy that was learned: the actor without the C-Net (beta = 0).
The **hybrid** is what a compensated agent (CQAC, CDDPG) flies while it trains, actor +
beta x C-Net (the paper's Eq. 10); QAC and DDPG have none, their actor alone is the agent.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

ACTOR_ALONE, HYBRID = "actor alone", "hybrid"


class ActorAlone:
    """An agent's actor without the C-Net (beta = 0): the learned policy alone."""

    def __init__(self, agent: Any) -> None:
        self.agent, self.obs_mode = agent, agent.config.obs_mode

    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        return self.agent.act(obs, explore=False, compensate=False)


@dataclass(frozen=True)
class PolicyPair:
    """``actor``: the actor alone (the agent itself when it has no C-Net); ``hybrid``: the
    agent as it acts, for a compensated agent only (else None)."""

    actor: Any
    hybrid: Any = None

    @classmethod
    def of(cls, agent: Any) -> PolicyPair:
        if getattr(agent, "comp", None) is None:
            return cls(agent)
        return cls(ActorAlone(agent), agent)

    @property
    def beta(self) -> float:
        """The hybrid's compensation weight (0 without one)."""
        return float(self.hybrid.beta) if self.hybrid is not None else 0.0

    def flights(self, spent_hybrid: bool = True) -> Iterator[tuple[str, Any]]:
        """(name, policy): the actor alone, then the hybrid when there is one. Without
        ``spent_hybrid`` a hybrid whose beta has decayed to 0 is left out: it flies exactly
        as the actor alone."""
        yield ACTOR_ALONE, self.actor
        if self.hybrid is not None and (spent_hybrid or self.beta > 0):
            yield HYBRID, self.hybrid
