"""The tracking task once, for any number of envs: observation, reward terms, episode
starts and ends as array functions with a leading env axis, and the batched targets.

:class:`uav_track.envs.TrackingEnv` (one env) and :class:`uav_track.envs.TrackingVectorEnv`
(N envs) are thin adaptors over these pieces, so the two cannot drift apart.
"""

from uav_track.targets.batch import TargetBatch
from uav_track.task.episode import catch_start, classify_failures, track_start
from uav_track.task.observation import observation_bounds, observe, row_dot
from uav_track.task.reward import REWARD_TERMS, distance_cost, failure_penalty, reward_terms

__all__ = ["REWARD_TERMS", "TargetBatch", "catch_start", "classify_failures",
           "distance_cost", "failure_penalty", "observation_bounds", "observe", "reward_terms",
           "row_dot", "track_start"]
