"""The person's parameters: who walks with the walker (docs/method.md, 9).

One frozen, validated type, :class:`PersonParams`, with a group per concept (perception, gait,
fatigue) and the kinds' own fields flat, as the scenario overrides address them:
``person.kind``, ``person.gains.v_d``, ``person.perception.delay``, ``person.gait.amplitude``,
``person.resistance``, ``person.fatigue.rate``, ``person.population``. Every default is the
paper's person (the true state seen at once, a smooth push, yielding to the brakes, no fatigue).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from friwalk_mj.controllers.following import FollowingGains
from friwalk_mj.controllers.validation import (
    InvalidParameter,
    each,
    finite,
    free_params,
    in_range,
    non_negative,
    one_of,
    positive,
    within,
)
from friwalk_mj.people.corners import MAX_LOOKAHEAD
from friwalk_mj.people.fatigue import FatigueParams
from friwalk_mj.people.gait import GaitParams
from friwalk_mj.people.perception import PerceptionParams
from friwalk_mj.plugins import absolute, check_name

PersonKind = Literal[
    "cooperative", "uncooperative", "steady", "drifting", "corner_cutting", "stop_and_go"
]
PERSON_KINDS: tuple[str, ...] = (
    "cooperative",
    "uncooperative",
    "steady",
    "drifting",
    "corner_cutting",
    "stop_and_go",
)
# The kinds that walk the path as the cooperative person does, each with its own twist (they
# also carry the cooperative person's push variations).
COOPERATIVE_KINDS = frozenset({"cooperative", "drifting", "corner_cutting", "stop_and_go"})

PopulationName = Literal["none", "older-adults", "rollator-users"]

# Ranges of the paper person's fields: torques within what hands give a wheel through the
# handles (10 N m is 100 N on a 0.1 m wheel), frequencies below 5 Hz (faster than any step),
# an angle within a half turn, forces within 1000 N (more than a person leans or pushes).
_LIMITS = {
    "disturbance_amplitude": (0.0, 10.0, "N m"),
    "disturbance_frequency": (0.0, 5.0, "Hz"),
    "push_amplitude": (0.0, 10.0, "N m"),
    "push_frequency": (0.0, 5.0, "Hz"),
    "divergence_angle": (0.0, math.pi, "rad"),
    "steady_force": (-1000.0, 1000.0, "N"),
    "push_max": (0.0, 1000.0, "N"),
    "pull_max": (0.0, 1000.0, "N"),
    "lean_force": (0.0, 1000.0, "N"),
}
POPULATION_NAMES: tuple[str, ...] = ("none", "older-adults", "rollator-users")

MAX_EPISODE_TIME = 3600.0  # [s]: a lapse, a walk or a rest longer than an hour is not one


def _default_person_gains() -> FollowingGains:
    # A person steers more lazily than the guidance (smaller heading and yaw-rate gains, the
    # smallest approach angle allowed), which is why the guidance brakes even without disturbance.
    return FollowingGains(k3=0.8, k4=2.0, k5=1.0, k_delta=3 * math.pi / 8, v_d=0.6)


@dataclass(frozen=True)
class PersonParams:
    """A scripted person.

    Attributes:
        kind: ``cooperative``, ``uncooperative``, ``steady``, ``drifting`` (a cooperative
            person whose attention lapses: it stops steering for a few seconds at random times),
            ``corner_cutting`` (steers at a point ahead on the path) or ``stop_and_go`` (stops
            to rest at random times); or a person of your own, its factory named as
            ``package.module:factory`` or ``path/to/file.py:factory``
            (``friwalk_mj.people.own``).
        gains: the person's own eq. 7 gains and desired speed ``gains.v_d`` [m/s].
        disturbance_amplitude: the cooperative kinds: amplitude of the quadrature sinusoids
            added to the wheel torques [N m].
        disturbance_frequency: their frequency [Hz].
        push_amplitude: uncooperative: largest turning torque away from the path A [N m].
        push_frequency: uncooperative: frequency f of the push bound's swing [Hz].
        divergence_angle: uncooperative: the heading it wants, relative to the path [rad].
        steady_force: steady: forward force on each handle [N].
        push_max: largest forward force per handle [N].
        pull_max: largest backward force per handle [N].
        lean_force: vertical load on each handle from leaning on the walker [N]. The paper's
            person has none (0); rollator users typically put 10-20 % of their weight on it.
        perception: reaction delay and misjudgement of the walker's pose.
        gait: the push's oscillation with the steps.
        resistance: how the person answers the brakes, from 0 (yields: keeps its push and
            slows down) to 1 (resists: pushes harder by the drag it feels, up to ``push_max``).
        fatigue: the decay of the force limits with the effort spent.
        lapse_interval: drifting: mean attentive time between lapses [s].
        lapse_duration: drifting: mean length of a lapse [s] (each within +-50 %).
        lookahead: corner_cutting: how far ahead on the path it aims [m], in (0, 20].
        walk_time: stop_and_go: mean time walking between stops [s] (each within +-50 %).
        stop_time: stop_and_go: mean length of a stop [s] (each within +-50 %).
        population: ``none`` (this person as given) or a population the person is drawn from
            per seed (``older-adults``, ``rollator-users``: ``friwalk_mj.people.population``);
            the draw replaces the fields the population samples.
        params: a person of your own's parameters (names to numbers, text or booleans), which
            its factory gets in its context; a built-in kind reads the fields above and leaves
            them (as the built-in controllers leave ``controller_params``), so one ``--set``
            serves a sweep or an episode family over both.
    """

    kind: str = "cooperative"
    gains: FollowingGains = field(default_factory=_default_person_gains)
    disturbance_amplitude: float = 0.1
    disturbance_frequency: float = 0.5
    push_amplitude: float = 0.2
    push_frequency: float = 0.1
    divergence_angle: float = math.pi / 4
    steady_force: float = 5.0
    push_max: float = 40.0
    pull_max: float = 20.0
    lean_force: float = 0.0
    perception: PerceptionParams = field(default_factory=PerceptionParams)
    gait: GaitParams = field(default_factory=GaitParams)
    resistance: float = 0.0
    fatigue: FatigueParams = field(default_factory=FatigueParams)
    lapse_interval: float = 20.0
    lapse_duration: float = 3.0
    lookahead: float = 1.5
    walk_time: float = 15.0
    stop_time: float = 5.0
    population: PopulationName = "none"
    params: dict[str, float | str | bool] = field(default_factory=dict)

    @property
    def is_own(self) -> bool:
        """Whether the person is a user's own (``kind`` names its factory), not a built-in."""
        return self.kind not in PERSON_KINDS

    def __post_init__(self) -> None:
        check_name(self.kind, "person.kind", PERSON_KINDS)
        # A person file as an absolute path: the run is the same wherever it is run again.
        object.__setattr__(self, "kind", absolute(self.kind))
        object.__setattr__(self, "params", free_params("person", "params", self.params))
        if self.is_own and self.population != "none":
            raise InvalidParameter(
                f"person.population draws the built-in people's fields; a person of your own "
                f"({self.kind}) takes its own person.params, not population {self.population!r}"
            )
        for name, cls in (
            ("gains", FollowingGains),
            ("perception", PerceptionParams),
            ("gait", GaitParams),
            ("fatigue", FatigueParams),
        ):
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise InvalidParameter(
                    f"person.{name} must be {cls.__name__}, got {type(value).__name__}"
                )
        each(
            "person",
            non_negative,
            self,
            "disturbance_amplitude",
            "disturbance_frequency",
            "push_amplitude",
            "push_frequency",
            "divergence_angle",
            "push_max",
            "pull_max",
            "lean_force",
        )
        finite("person", "steady_force", self.steady_force)
        within("person", self, _LIMITS)
        in_range("person", "resistance", self.resistance, 0.0, 1.0)
        for name in ("lapse_interval", "lapse_duration", "walk_time", "stop_time"):
            in_range(
                "person",
                name,
                positive("person", name, getattr(self, name)),
                0.0,
                MAX_EPISODE_TIME,
                "s",
            )
        in_range(
            "person",
            "lookahead",
            positive("person", "lookahead", self.lookahead),
            0.0,
            MAX_LOOKAHEAD,
            "m",
        )
        one_of("person", "population", self.population, POPULATION_NAMES)
