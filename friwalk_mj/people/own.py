"""A person of your own: ``person.kind = "path/to/file.py:factory"`` (or ``package.module:factory``).

The factory is called once per run with a :class:`PersonContext` and returns an object whose
``step(truth)`` gives the person's :class:`~friwalk_mj.plant.HandleForces` for the walker's
:class:`~friwalk_mj.plant.GroundTruth` at the start of each control period. It sees the truth
(a person sees and feels the walker); what it does with it is its own: its own model of gait,
intent or reaction. The loop puts the push through the faults onto the handles, as a built-in
person's. Like a controller it is named, not pickled, so a sweep's worker processes and a Dask
cluster build the same one; its parameters are ``person.params`` (``--set person.params.NAME=V``)
and it may read any other field of ``person`` (``person.gains.v_d``, ``person.push_max``, ...).
``examples/my_person.py`` is one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from friwalk_mj.controllers.path import Path
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.controllers.walker import WalkerParams
from friwalk_mj.people.params import PersonParams
from friwalk_mj.plant import GroundTruth, HandleForces
from friwalk_mj.plugins import load_factory


class PersonModel(Protocol):
    """Who pushes the walker, as the closed loop steps it: a built-in
    :class:`~friwalk_mj.people.person.Person` or a person of your own."""

    def step(self, truth: GroundTruth) -> HandleForces:
        """The handle forces for the walker's state at the start of the control period."""
        ...


@dataclass(frozen=True)
class PersonContext:
    """What a person of your own is made with.

    Attributes:
        name: its ``person.kind``, the factory's name.
        path: the path the person walks [m].
        walker: the walker as it is (payload included): what the person feels.
        dt: the control period it pushes for [s].
        rng: its own seeded generator (the scenario's person stream).
        s0: where on the path the walk starts [m] (``Path.project_start`` of the initial pose).
        slope: the floor's slope, downhill towards world +x [rad].
        person: the scenario's whole ``person`` group (``gains.v_d``, ``push_max``, ...).
        params: ``person.params``, its own parameters.
    """

    name: str
    path: Path
    walker: WalkerParams
    dt: float
    rng: np.random.Generator
    s0: float
    slope: float
    person: PersonParams
    params: dict[str, float | str | bool]


class OwnPerson:
    """A user's person behind the loop's person interface: its ``step`` checked each tick, its
    errors naming it and the tick."""

    batch_from = None
    """Stepped one by one in a batched engine (its class is the user's)."""

    def __init__(self, context: PersonContext) -> None:
        """The person ``context.name``'s factory called with ``context``.

        Raises:
            InvalidParameter: its module or file does not import, its factory is missing,
                raises, or returns what has no ``step(truth)``, naming it.
        """
        self.name = context.name
        factory = load_factory(context.name, "person")
        try:
            self._person = factory(context)
        except Exception as error:
            raise InvalidParameter(
                f"person {context.name!r}: its factory raised {type(error).__name__}: {error} (a "
                f"bug in the factory, or a value in person.params {context.params!r} that it "
                "does not accept)"
            ) from error
        if not callable(getattr(self._person, "step", None)):
            raise InvalidParameter(
                f"person {context.name!r}: its factory returned {self._person!r}, which has no "
                "step(truth) method"
            )

    def step(self, truth: GroundTruth) -> HandleForces:
        """The user's person's push for ``truth``, checked: HandleForces of finite forces and a
        lean down >= 0.

        Raises:
            InvalidParameter: it raised, or returned anything else (naming it and the tick).
        """
        try:
            push = self._person.step(truth)
        except Exception as error:
            raise InvalidParameter(
                f"person {self.name!r} at t = {truth.t:.2f} s raised {type(error).__name__}: "
                f"{error}"
            ) from error
        if not isinstance(push, HandleForces) or not _valid(push):
            raise InvalidParameter(
                f"person {self.name!r} at t = {truth.t:.2f} s returned {push!r}; return "
                "HandleForces(left=(F_x, F_y), right=(F_x, F_y), down=W) in newtons, finite, "
                "with W >= 0"
            )
        return push


def _valid(push: HandleForces) -> bool:
    try:
        values = (*push.left, *push.right, push.down)
        return (
            len(push.left) == len(push.right) == 2
            and all(math.isfinite(v) for v in values)
            and push.down >= 0.0
        )
    except TypeError:
        return False
