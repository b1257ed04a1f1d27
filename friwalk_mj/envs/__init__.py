"""Gymnasium environments of brake guidance (the ``gym`` extra: ``pip install 'friwalk-mj[gym]'``).

Importing this package registers ``friwalk/BrakeGuidance-v0`` (and ``BrakeGuidance-v0``, so that
``gymnasium.make("friwalk_mj.envs:BrakeGuidance-v0")`` works too)::

    import gymnasium
    import friwalk_mj.envs

    env = gymnasium.make("friwalk/BrakeGuidance-v0", scenario="paper-uncooperative")
    vec = gymnasium.make_vec(
        "friwalk/BrakeGuidance-v0", num_envs=8, vectorization_mode="vector_entry_point"
    )  # BrakeGuidanceVectorEnv: the batched engine's physics (friwalk_mj.envs.vector)

See docs/gym.md: the observation, the reward, termination, the episode family, rendering.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as error:  # pragma: no cover - the extra is part of dev
    raise ImportError(
        "friwalk_mj.envs needs Gymnasium 1.x: pip install 'friwalk-mj[gym]'"
    ) from error

from friwalk_mj.envs.env import BrakeGuidanceEnv
from friwalk_mj.envs.episodes import EpisodeFamily
from friwalk_mj.envs.reference import ReferencePolicy, reference_policy
from friwalk_mj.envs.reward import RewardTerms, RewardWeights
from friwalk_mj.envs.vector import BrakeGuidanceVectorEnv

ENV_ID = "friwalk/BrakeGuidance-v0"
ENTRY_POINT = "friwalk_mj.envs.env:BrakeGuidanceEnv"
VECTOR_ENTRY_POINT = "friwalk_mj.envs.vector:BrakeGuidanceVectorEnv"

for _id in (ENV_ID, "BrakeGuidance-v0"):
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT)

__all__ = [
    "ENV_ID",
    "BrakeGuidanceEnv",
    "BrakeGuidanceVectorEnv",
    "EpisodeFamily",
    "ReferencePolicy",
    "RewardTerms",
    "RewardWeights",
    "reference_policy",
]
