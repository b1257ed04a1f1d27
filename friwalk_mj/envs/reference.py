"""The paper's law as a policy over the environment's observation vector.

``reference_policy(env)`` (after ``env.reset()``: the path is the episode's) runs
``controllers.guidance.PaperController`` with the scenario's guidance parameters on the
``Observation`` that ``friwalk_mj.envs.observation.to_observation`` gives back from each vector.
Driven by it, an episode is the run that ``friwalk run`` makes of the same scenario and seed
(the holding brake excepted: the action has none, so ``stop_and_release`` does not apply).
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np

from friwalk_mj.controllers.guidance import PaperController
from friwalk_mj.controllers.interface import as_action
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.envs.observation import to_observation


class ReferencePolicy:
    """``policy(observation) -> action``: the paper's law for the episode ``env`` is in."""

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray]) -> None:
        unwrapped = env.unwrapped
        loop = getattr(unwrapped, "loop", None)
        if loop is None:
            raise InvalidParameter("reference_policy needs a BrakeGuidanceEnv after reset()")
        scenario = unwrapped.scenario  # type: ignore[attr-defined]
        if scenario.guidance.policy != "best_effort":
            raise InvalidParameter(
                "reference_policy: the action has no holding brake, so only the best_effort "
                f"guidance applies; the scenario's is {scenario.guidance.policy!r}"
            )
        context = dataclasses.replace(loop.onboard.context, name="paper", params=scenario.guidance)
        self._controller = PaperController(context)
        self._dt = context.dt
        self._ticks = 0

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        obs = to_observation(observation, self._ticks * self._dt)
        self._ticks += 1
        action = as_action("paper", obs, self._controller.step(obs))
        return np.array([action.level_left, action.level_right])


def reference_policy(env: gym.Env[np.ndarray, np.ndarray]) -> ReferencePolicy:
    """The paper's law over ``env``'s observations, for its current episode."""
    return ReferencePolicy(env)
