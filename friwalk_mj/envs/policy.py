"""A small learned brake policy: linear in a few mirrored features, stored as an ``.npz`` file.

The walker is left-right symmetric, so one weight vector w serves both brakes: the left level is
w . f clipped to [0, 1], the right level w . f' clipped, with f the features of the observation
(``friwalk_mj.envs.observation``) and f' those of its mirror image (the walker reflected in its
path: l, theta~, omega, the thrust difference and the curvatures change sign, the two previous
levels swap). The features, each divided by a typical magnitude of its own so that the weights
are of order one:

    l / 1 m, theta~ / 1 rad, omega / 1 rad/s, v / 1 m/s,
    (tau_r - tau_l) / 1 N m  (thrust, tau = tau_h + tau_g),
    curvature at 0, 0.5, 1, 2 m ahead x 1 m,
    previous level of this brake, previous level of the other, 1 (the bias).

As a controller for ``friwalk run`` / ``friwalk league``: ``friwalk_mj.envs.policy:controller``
with the weights file as ``controller_params.weights`` (``--set controller_params.weights=FILE``);
it builds the same observation vector from the controller's ``Observation`` as the environment
does, so the policy meets in a run what it met in training.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from friwalk_mj.controllers.interface import BrakeAction, ControllerContext, Observation
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.envs.observation import INDEX, LOOKAHEAD, features

FEATURES: tuple[str, ...] = (
    "l",
    "theta_tilde",
    "omega",
    "v",
    "thrust_difference",
    *(f"curvature_{d:g}" for d in LOOKAHEAD),
    "previous_own",
    "previous_other",
    "bias",
)
SIZE = len(FEATURES)
_CURVATURES = [INDEX[f"curvature_{d:g}"] for d in LOOKAHEAD]


def brake_features(vector: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The features (:data:`FEATURES`) of the left brake and of the right (the mirror image)
    from an observation vector."""
    i = INDEX
    thrust = (
        vector[i["tau_h_right"]]
        + vector[i["tau_g_right"]]
        - vector[i["tau_h_left"]]
        - vector[i["tau_g_left"]]
    )
    odd = np.array(
        [vector[i["l"]], vector[i["theta_tilde"]], vector[i["omega"]], 0.0, thrust]
        + [vector[k] for k in _CURVATURES]
    )
    v = vector[i["v"]]
    left_prev, right_prev = vector[i["previous_left"]], vector[i["previous_right"]]
    left = np.concatenate([odd, [left_prev, right_prev, 1.0]])
    right = np.concatenate([-odd, [right_prev, left_prev, 1.0]])
    left[3] = right[3] = v
    return left, right


@dataclass(frozen=True)
class LinearPolicy:
    """Brake levels linear in the mirrored features (module docstring).

    Attributes:
        weights: one weight per feature of :data:`FEATURES`.
    """

    weights: np.ndarray

    def __post_init__(self) -> None:
        w = np.asarray(self.weights, dtype=np.float64)
        if w.shape != (SIZE,) or not np.all(np.isfinite(w)):
            raise InvalidParameter(
                f"policy weights must be {SIZE} finite numbers ({', '.join(FEATURES)}), "
                f"got shape {w.shape}"
            )
        object.__setattr__(self, "weights", w)

    def __call__(self, vector: np.ndarray) -> np.ndarray:
        """The action (left, right levels in [0, 1]) for an observation vector."""
        left, right = brake_features(np.asarray(vector, dtype=np.float64))
        w = self.weights
        return np.clip(np.array([w @ left, w @ right]), 0.0, 1.0)

    def save(self, file: str | os.PathLike[str]) -> None:
        """Write the weights (and the feature names) to an ``.npz`` file."""
        np.savez(file, weights=self.weights, features=np.array(FEATURES))

    @classmethod
    def load(cls, file: str | os.PathLike[str]) -> LinearPolicy:
        """The policy of an ``.npz`` file :meth:`save` wrote.

        Raises:
            InvalidParameter: the file is missing or holds other features.
        """
        path = Path(file)
        if not path.is_file():
            raise InvalidParameter(f"policy weights file {str(path)!r} does not exist")
        with np.load(path) as data:
            if "weights" not in data or "features" not in data:
                raise InvalidParameter(f"{path} holds no policy weights and feature names")
            names = tuple(str(n) for n in data["features"])
            if names != FEATURES:
                raise InvalidParameter(f"{path} is a policy over {names}, not over {FEATURES}")
            return cls(data["weights"])


class PolicyController:
    """A :class:`LinearPolicy` as a controller; the previous levels are its own last output."""

    def __init__(self, context: ControllerContext, policy: LinearPolicy) -> None:
        self.path = context.path
        self.policy = policy
        self.previous = (0.0, 0.0)

    def reset(self) -> None:
        self.previous = (0.0, 0.0)

    def step(self, obs: Observation) -> BrakeAction:
        levels = self.policy(features(obs, self.path, self.previous))
        self.previous = (float(levels[0]), float(levels[1]))
        return BrakeAction(*self.previous)


def controller(context: ControllerContext) -> PolicyController:
    """The controller ``friwalk_mj.envs.policy:controller``: the linear policy of the file
    ``context.params["weights"]`` (the scenario's ``controller_params.weights``)."""
    params = context.params
    file = params.get("weights") if isinstance(params, dict) else None
    if not isinstance(file, str):
        raise InvalidParameter(
            "the learned policy needs its weights file: --set controller_params.weights=FILE.npz"
        )
    return PolicyController(context, LinearPolicy.load(file))
