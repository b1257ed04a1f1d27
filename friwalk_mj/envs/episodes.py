"""The environment's episode family: a scenario varied from one random generator.

Every episode is a valid ``Scenario`` (so it is built by ``friwalk_mj.assembly`` like any run)
drawn from the base scenario with the environment's ``np_random``, in this fixed order:

1. the run seed, uniform in [0, 2^63): the person's random parts (disturbances, lapses, a
   population's draw), the sensor noise and the faults, as for any run;
2. the path: ``legs`` straight legs from (0, 0) heading +x, each ``leg_length`` long, each
   corner turning by an angle uniform in [-max_turn, max_turn] and rounded by one
   ``corner_radius`` (all uniform in their ranges);
3. the start pose: at the path's start, moved sideways by up to ``start_offset`` and turned by
   up to ``start_heading`` (uniform), at rest;
4. the person: its desired speed ``gains.v_d`` uniform in ``speed``, and its kind drawn from
   ``kinds`` (the base scenario's kind when empty).

A range (a, b) with a == b fixes the value. Within the ranges every path is a valid one: legs
of at least 2 corner radii leave room for the rounding arcs of turns up to 90 degrees.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from friwalk_mj.controllers.validation import InvalidParameter, in_range
from friwalk_mj.people.params import PERSON_KINDS
from friwalk_mj.plugins import absolute, is_factory_name
from friwalk_mj.scenarios.scenario import PathSpec, Scenario

SEED_HIGH = 2**63


@dataclass(frozen=True)
class EpisodeFamily:
    """The ranges episodes are drawn from (see the module docstring).

    Attributes:
        legs: (fewest, most) straight legs of the path.
        leg_length: (shortest, longest) leg [m].
        max_turn: largest turn at a corner [rad], at most pi/2.
        corner_radius: (smallest, largest) corner radius [m].
        start_offset: largest sideways start offset from the path's start [m].
        start_heading: largest start heading error [rad].
        speed: (slowest, fastest) desired speed of the person [m/s].
        kinds: the person kinds drawn from (uniform), built-in or one's own
            (``path/to/file.py:factory``); empty keeps the base scenario's.
    """

    legs: tuple[int, int] = (2, 3)
    leg_length: tuple[float, float] = (4.0, 7.0)
    max_turn: float = math.pi / 2
    corner_radius: tuple[float, float] = (1.0, 2.0)
    start_offset: float = 1.0
    start_heading: float = math.pi / 2
    speed: tuple[float, float] = (0.4, 0.9)
    kinds: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        _range("legs", self.legs, 1, 20)
        if not all(isinstance(n, int) for n in self.legs):
            raise InvalidParameter(f"episodes.legs must be whole numbers, got {self.legs!r}")
        _range("leg_length", self.leg_length, 0.5, 100.0)
        in_range("episodes", "max_turn", self.max_turn, 0.0, math.pi / 2, "rad")
        _range("corner_radius", self.corner_radius, 0.1, 10.0)
        if self.leg_length[0] < 2.0 * self.corner_radius[1]:
            raise InvalidParameter(
                f"episodes.leg_length starts at {self.leg_length[0]} m, shorter than two of the "
                f"largest corner_radius ({self.corner_radius[1]} m): the arcs would not fit"
            )
        in_range("episodes", "start_offset", self.start_offset, 0.0, 5.0, "m")
        in_range("episodes", "start_heading", self.start_heading, 0.0, math.pi, "rad")
        _range("speed", self.speed, 0.1, 2.0)
        if isinstance(self.kinds, str):  # its letters would be taken for kinds
            raise InvalidParameter(
                f"episodes.kinds must be a sequence of person kinds, got the string "
                f"{self.kinds!r}: give ({self.kinds!r},)"
            )
        unknown = [k for k in self.kinds if k not in PERSON_KINDS and not is_factory_name(k)]
        if unknown:
            raise InvalidParameter(
                f"episodes.kinds has {unknown}; person kinds are {', '.join(PERSON_KINDS)}, or a "
                "person of your own as package.module:factory or path/to/file.py:factory"
            )
        # A person file as an absolute path: the episodes are the same wherever they are drawn.
        object.__setattr__(self, "kinds", tuple(absolute(k) for k in self.kinds))

    def draw(self, base: Scenario, rng: np.random.Generator) -> Scenario:
        """One episode's scenario from ``base``, drawn with ``rng`` (module docstring)."""
        seed = int(rng.integers(0, SEED_HIGH))
        legs = int(rng.integers(self.legs[0], self.legs[1] + 1))
        lengths = rng.uniform(*self.leg_length, size=legs)
        turns = rng.uniform(-self.max_turn, self.max_turn, size=legs - 1)
        radius = float(rng.uniform(*self.corner_radius))
        offset = float(rng.uniform(-self.start_offset, self.start_offset))
        heading_error = float(rng.uniform(-self.start_heading, self.start_heading))
        speed = float(rng.uniform(*self.speed))
        kind = self.kinds[int(rng.integers(len(self.kinds)))] if self.kinds else base.person.kind

        points, heading = [(0.0, 0.0)], 0.0
        for i, length in enumerate(lengths):
            if i:
                heading += float(turns[i - 1])
            x, y = points[-1]
            points.append(
                (x + float(length) * math.cos(heading), y + float(length) * math.sin(heading))
            )
        person = dataclasses.replace(
            base.person,
            kind=kind,
            gains=dataclasses.replace(base.person.gains, v_d=speed),
        )
        return dataclasses.replace(
            base,
            path=PathSpec(waypoints=tuple(points), corner_radius=radius),
            initial_pose=(0.0, offset, heading_error),
            person=person,
            seed=seed,
        )


def _range(name: str, pair: tuple[float, float], low: float, high: float) -> None:
    if not (isinstance(pair, tuple) and len(pair) == 2):
        raise InvalidParameter(f"episodes.{name} must be a (low, high) pair, got {pair!r}")
    for value in pair:
        in_range("episodes", name, value, low, high, "")
    if pair[0] > pair[1]:
        raise InvalidParameter(f"episodes.{name} must have low <= high, got {pair!r}")
