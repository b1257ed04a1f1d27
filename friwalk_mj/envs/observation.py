"""The learning environment's observation: the on-board computer's view as one bounded vector.

Both the environment (``friwalk_mj.envs.env``) and a learned policy running as a controller
(``friwalk_mj.envs.policy``) build it from the controller's ``Observation`` with
:func:`features`, so a policy sees the same numbers in training and in a ``friwalk run``.
Nothing in it is the plant's truth unless the scenario's estimator is ``oracle``: the pose is
the localisation the safety monitor accepted, wheel speeds and torques are the estimator's.

Each entry is clipped to its bounds (a NaN becomes 0): only a broken estimate reaches them, and
the guidance treats such an input as implausible anyway. The bounds are physical with room to
spare (a walker's wheel of 5 cm at 5 m/s turns at 100 rad/s; 100 N m on a wheel is a push of
1 kN at 10 cm). Within them :func:`to_observation` gives the controller's ``Observation`` back
exactly (the same float64 numbers), which is what lets the paper's law run over the vector.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from friwalk_mj.controllers.interface import Observation
from friwalk_mj.controllers.path import Path

LOOKAHEAD: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0)
"""Distances ahead of the closest path point where the path's curvature is given [m]."""

MAX_LENGTH = 1e4  # [m] arc length and path length: 10 km, hours of walking
MAX_LATERAL = 10.0  # [m] far outside any tunnel
MAX_SPEED = 10.0  # [m/s] body speed
MAX_WHEEL_SPEED = 100.0  # [rad/s] 5 m/s on a 5 cm wheel
MAX_TORQUE = 100.0  # [N m] 1 kN on a 10 cm wheel
MAX_YAW_RATE = 100.0  # [rad/s]
MAX_CURVATURE = 100.0  # [1/m] a 1 cm radius (the scenario schema's limit)
MAX_POSITION = 1e5  # [m] the scenario schema's coordinate limit
MAX_HEADING = 1e3  # [rad] an unwrapped heading of 160 turns


class Entry(NamedTuple):
    """One entry of the vector: name, bounds, unit, meaning."""

    name: str
    low: float
    high: float
    unit: str
    meaning: str


ENTRIES: tuple[Entry, ...] = (
    Entry("l", -MAX_LATERAL, MAX_LATERAL, "m", "lateral error, > 0 left of the path"),
    Entry("theta_tilde", -math.pi, math.pi, "rad", "heading error against the path"),
    Entry("s", 0.0, MAX_LENGTH, "m", "arc length of the closest path point"),
    Entry("path_length", 0.0, MAX_LENGTH, "m", "the path's length"),
    Entry("v", -MAX_SPEED, MAX_SPEED, "m/s", "forward speed of the estimated wheel speeds"),
    Entry("omega", -MAX_YAW_RATE, MAX_YAW_RATE, "rad/s", "yaw rate of the estimated wheel speeds"),
    Entry("wheel_speed_left", -MAX_WHEEL_SPEED, MAX_WHEEL_SPEED, "rad/s", "estimated"),
    Entry("wheel_speed_right", -MAX_WHEEL_SPEED, MAX_WHEEL_SPEED, "rad/s", "estimated"),
    Entry("tau_h_left", -MAX_TORQUE, MAX_TORQUE, "N m", "estimated human wheel torque"),
    Entry("tau_h_right", -MAX_TORQUE, MAX_TORQUE, "N m", "estimated human wheel torque"),
    Entry("tau_g_left", -MAX_TORQUE, MAX_TORQUE, "N m", "estimated gravity wheel torque"),
    Entry("tau_g_right", -MAX_TORQUE, MAX_TORQUE, "N m", "estimated gravity wheel torque"),
    *(
        Entry(
            f"curvature_{d:g}",
            -MAX_CURVATURE,
            MAX_CURVATURE,
            "1/m",
            f"path curvature {d:g} m ahead",
        )
        for d in LOOKAHEAD
    ),
    Entry("slip", 0.0, 1.0, "", "1 when the estimator finds the wheels slipping"),
    Entry("previous_left", 0.0, 1.0, "", "the previous action's left level"),
    Entry("previous_right", 0.0, 1.0, "", "the previous action's right level"),
    Entry("x", -MAX_POSITION, MAX_POSITION, "m", "localisation"),
    Entry("y", -MAX_POSITION, MAX_POSITION, "m", "localisation"),
    Entry("theta", -MAX_HEADING, MAX_HEADING, "rad", "localisation heading (unwrapped)"),
)
NAMES: tuple[str, ...] = tuple(e.name for e in ENTRIES)
INDEX: dict[str, int] = {name: i for i, name in enumerate(NAMES)}
LOW = np.array([e.low for e in ENTRIES])
HIGH = np.array([e.high for e in ENTRIES])
SIZE = len(ENTRIES)


def features(obs: Observation, path: Path, previous: Sequence[float]) -> np.ndarray:
    """The observation vector (float64, in the order of :data:`ENTRIES`) of the controller's
    ``obs`` on ``path``, with the previous action's levels ``previous``."""
    s = obs.s
    values = [
        obs.l, obs.theta_tilde, s, obs.path_length, obs.v, obs.omega,
        obs.wheel_speed_left, obs.wheel_speed_right, obs.tau_h_left, obs.tau_h_right,
        obs.tau_g_left, obs.tau_g_right,
        *(path.curvature(s + d) for d in LOOKAHEAD),
        1.0 if obs.slip else 0.0, previous[0], previous[1], obs.x, obs.y, obs.theta,
    ]  # fmt: skip
    vector = np.array(values, dtype=np.float64)
    np.minimum(vector, HIGH, out=vector)
    np.maximum(vector, LOW, out=vector)
    if math.isnan(vector.sum()):  # the ufuncs keep a NaN: rare, so tested on the sum
        vector[np.isnan(vector)] = 0.0
    return vector


def to_observation(vector: np.ndarray, t: float = 0.0) -> Observation:
    """The controller's ``Observation`` a vector of :func:`features` came from (``t`` [s] is not
    in the vector; ``curvature`` is the one at the closest point)."""
    v = vector.tolist()
    i = INDEX
    return Observation(
        t, v[i["x"]], v[i["y"]], v[i["theta"]],
        v[i["wheel_speed_left"]], v[i["wheel_speed_right"]],
        v[i["tau_h_left"]], v[i["tau_h_right"]], v[i["v"]], v[i["omega"]],
        v[i["s"]], v[i["l"]], v[i["theta_tilde"]], v[i["curvature_0"]], v[i["path_length"]],
        v[i["tau_g_left"]], v[i["tau_g_right"]], v[i["slip"]] > 0.5,
    )  # fmt: skip
