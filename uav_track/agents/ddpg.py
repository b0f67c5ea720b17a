"""DDPG (Lillicrap et al. 2016; the paper's Eq. 11-14) and, with the compensation
component, CDDPG (Eq. 15-19, Algorithm 1).

Per update, on a uniformly sampled mini-batch of X transitions:

- target (Eq. 11; Eq. 16 with compensation): y = R + gamma (1 - terminated) Q'(s', a'),
  a' = clip(A'(s') + beta_t C'(s'), -1, 1). Eq. 11 prints Q'(s_i, A'(s_i)); the next state
  s_{i+1} is meant (it is in the DDPG paper it cites).
- critic (Eq. 12/17): minimise mean (y - Q(s, a))^2 over the stored behaviour actions a.
- actor (Eq. 13): ascend Q(s, A(s) + beta_t C(s)) with C held fixed (``actor_through_comp``).
- target nets (Eq. 14): theta' <- eta theta + (1 - eta) theta' via ``torch._foreach_lerp_``.

TD3's devices (Fujimoto et al. 2018) are opt-in AgentConfig fields, off by default:
``twin_critics`` (y uses min(Q1', Q2')), ``target_noise`` (clipped Gaussian noise on a') and
``policy_delay`` (actor and target nets every d-th critic update). QAC/CQAC refuse them.
"""

from __future__ import annotations

from uav_track.agents.base import ActorCriticAgent
from uav_track.agents.buffer import Batch
from uav_track.agents.compensation import soft_update


class DDPGAgent(ActorCriticAgent):
    """DDPG; CDDPG when ``config.algo == "cddpg"`` (adds the C-Net component)."""

    uses_target_networks = True

    def _batch(self) -> Batch:
        return self.buffer.sample(self.config.batch_size, self.rng)

    def _after_update(self) -> None:
        soft_update(self.target_params, self.target_sources, self.config.tau)
        if self.comp is not None and self.beta > 0.0:
            self.comp.update_target(self.config.tau)
