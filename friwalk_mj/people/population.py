"""Populations of walker users: a person drawn per seed from documented distributions.

``person.population`` names one of :data:`POPULATIONS`; each run then meets the person drawn
from its seed (:func:`sample`, from the first generator spawned from the person's generator),
the same for every controller given the same seed. A draw sets, in this order from one
generator (part of the seeded contract):

- **age** [years], uniform over the population's range, and **sex** (women with the
  population's share);
- **preferred walking speed** v_d [m/s]: normal about the mean of the age band and sex on foot,
  times the slowing of walking with a wheeled walker, with the population's spread, clipped to
  its range. Older adults on foot (Bohannon and Andrews, Physiotherapy 2011, Table 2, 23 111
  healthy adults walking at their normal pace): men 1.339, 1.262, 0.968 m/s and women 1.241,
  1.132, 0.943 m/s in their sixties, seventies and from 80. With a wheeled walker geriatric
  patients (median age 84.5) walked 1.07 m/s against 1.12 m/s without it on the level, and 0.79
  m/s uphill (Lindemann, Schwenk, Schmitt, Weyrich, Schlicht and Becker, Z Gerontol Geriatr
  2017): the factor 1.07 / 1.12 = 0.955 for walking with the walker. Spread: 0.20 m/s about a
  stratum's mean (an assumption: the meta-analysis reports means; community-dwelling adults over
  60 spread 0.28 m/s with age and sex together, Kasovic, Stefan and Stefan, Clin Interv Aging
  2021);
- **reaction delay** [s]: 0.2 s, the steering lag of human locomotion (Arechavaleta et al.,
  Autonomous Robots 2008), plus 0.5 ms per year beyond 20, the slowing of simple reaction time
  with age (Fozard et al., J Gerontol 1994, the Baltimore Longitudinal Study of Aging), with a
  spread of 0.03 s between people (an assumption), within [0.1, 0.5] s;
- **push limits** [N per handle]: 40 N forward for a man of 65 (the paper person's limit; no
  measured push limit of rollator users was found), less 13.5 % per decade beyond (strength
  falls 12 to 15 % per decade from the fifth to the eighth decade, Hurley, J Gerontol A 1995),
  times 0.65 for a woman (an assumption), times a log-normal spread of 20 %, within [10, 60] N;
  the pull limit half of it (the paper person's ratio);
- **gait**: the fore-aft share a uniform in [0.2, 0.5] and the sway share uniform in [0, 0.15]
  (no measured amplitude was found; docs/method.md, section 9, derives the range), the step
  frequency from the speed through the walk ratio (``people.gait.step_frequency``);
- **steering laziness**: the heading gain k3 log-uniform between the lazy person's 0.3 /s and
  the guidance's 1.5 /s, the yaw-rate gain k4 = 2.5 k3 (the paper person's ratio): no
  measurement of how firmly people steer a walker was found;
- **compliance**: ``resistance`` uniform in [0, 1], from yielding to resisting (no measurement
  found);
- **leaning** (rollator users only): a share of a 70 kg body weight uniform in [0.1, 0.2], split
  over the two handles.

The misjudgement of the walker's pose is the same for everyone (0.03 m and 0.03 rad with a
correlation time of 1 s: an assumption). Everything else (the kind, the push variations, the
kinds' own parameters, fatigue) is the scenario's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from friwalk_mj.controllers.walker import GRAVITY
from friwalk_mj.people.gait import GaitParams, step_frequency
from friwalk_mj.people.params import PersonParams
from friwalk_mj.people.perception import PerceptionParams

# Reaction delay: Arechavaleta et al. 2008 (locomotion), Fozard et al. 1994 (slowing with age).
BASE_DELAY = 0.2  # [s]
DELAY_PER_YEAR = 0.0005  # [s/year] beyond DELAY_REFERENCE_AGE
DELAY_REFERENCE_AGE = 20.0  # [years]
DELAY_SPREAD = 0.03  # [s]
DELAY_RANGE = (0.1, 0.5)  # [s]

# Push limits: 40 N at 65 (a man), -13.5 %/decade (Hurley 1995), women 0.65 (assumed).
REFERENCE_PUSH = 40.0  # [N per handle]
REFERENCE_AGE = 65.0  # [years]
STRENGTH_LOSS_PER_YEAR = 0.0135
WOMEN_STRENGTH = 0.65
STRENGTH_SPREAD = 0.2  # log-normal sigma
PUSH_RANGE = (10.0, 60.0)  # [N]
PULL_SHARE = 0.5

GAIT_AMPLITUDE_RANGE = (0.2, 0.5)
GAIT_SWAY_RANGE = (0.0, 0.15)
K3_RANGE = (0.3, 1.5)  # [1/s], log-uniform
K4_PER_K3 = 2.5
PERCEPTION = PerceptionParams(
    delay=BASE_DELAY, position_noise=0.03, heading_noise=0.03, noise_time_constant=1.0
)
BODY_MASS = 70.0  # [kg]


@dataclass(frozen=True)
class Population:
    """A population of walker users.

    Attributes:
        name: its name (``person.population``).
        description: one line.
        ages: the age range [years], drawn uniformly.
        women: the share of women.
        speed_on_foot: (from age [years], men [m/s], women [m/s]) rows, by increasing age: the
            preferred speed on foot from that age on.
        walker_factor: the speed with a walker over the speed on foot.
        speed_spread: the standard deviation about a stratum's mean [m/s].
        speed_range: the drawn speed is clipped into it [m/s].
        lean_share: the share of the body weight put on the handles, drawn uniformly.
    """

    name: str
    description: str
    ages: tuple[float, float]
    women: float
    speed_on_foot: tuple[tuple[float, float, float], ...]
    walker_factor: float
    speed_spread: float
    speed_range: tuple[float, float]
    lean_share: tuple[float, float] = (0.0, 0.0)

    def mean_speed(self, age: float, woman: bool) -> float:
        """The mean preferred speed with the walker [m/s] of a person of ``age`` and sex."""
        row = self.speed_on_foot[0]
        for candidate in self.speed_on_foot:
            if age >= candidate[0]:
                row = candidate
        return (row[2] if woman else row[1]) * self.walker_factor


# Bohannon and Andrews 2011, Table 2 [cm/s -> m/s]: 60-69, 70-79, 80-99 years.
_OLDER_ADULTS_ON_FOOT = ((60.0, 1.339, 1.241), (70.0, 1.262, 1.132), (80.0, 0.968, 0.943))
_WALKER_FACTOR = 1.07 / 1.12  # Lindemann et al. 2017, with and without a wheeled walker

POPULATIONS: dict[str, Population] = {
    "older-adults": Population(
        name="older-adults",
        description="community-dwelling adults of 60 to 90 years, pushing the walker",
        ages=(60.0, 90.0),
        women=0.5,
        speed_on_foot=_OLDER_ADULTS_ON_FOOT,
        walker_factor=_WALKER_FACTOR,
        speed_spread=0.2,
        speed_range=(0.4, 1.8),
    ),
    "rollator-users": Population(
        name="rollator-users",
        description="geriatric patients of 70 to 95 years who walk with a rollator and lean on it",
        ages=(70.0, 95.0),
        women=0.5,
        # Lindemann et al. 2017: 1.12 m/s on foot, 1.07 m/s with the walker (median age 84.5).
        speed_on_foot=((0.0, 1.12, 1.12),),
        walker_factor=_WALKER_FACTOR,
        speed_spread=0.25,
        speed_range=(0.4, 1.6),
        lean_share=(0.1, 0.2),
    ),
}


class SampledPerson(NamedTuple):
    """A person drawn from a population: who (age [years], sex) and how it walks."""

    population: str
    age: float
    woman: bool
    params: PersonParams
    """The person's parameters, ``population`` set to ``none`` (the draw, made concrete)."""


def _clip(value: float, bounds: tuple[float, float]) -> float:
    return min(max(value, bounds[0]), bounds[1])


def sample(params: PersonParams, rng: np.random.Generator) -> SampledPerson:
    """The person of ``params.population`` that ``rng`` draws, on ``params``' other fields."""
    population = POPULATIONS[params.population]
    age = float(rng.uniform(*population.ages))
    woman = bool(rng.uniform() < population.women)
    speed = _clip(
        population.mean_speed(age, woman) + population.speed_spread * float(rng.standard_normal()),
        population.speed_range,
    )
    delay = _clip(
        BASE_DELAY
        + DELAY_PER_YEAR * (age - DELAY_REFERENCE_AGE)
        + DELAY_SPREAD * float(rng.standard_normal()),
        DELAY_RANGE,
    )
    strength = (
        (1.0 - STRENGTH_LOSS_PER_YEAR * (age - REFERENCE_AGE))
        * (WOMEN_STRENGTH if woman else 1.0)
        * math.exp(STRENGTH_SPREAD * float(rng.standard_normal()))
    )
    push_max = _clip(REFERENCE_PUSH * strength, PUSH_RANGE)
    amplitude = float(rng.uniform(*GAIT_AMPLITUDE_RANGE))
    sway = float(rng.uniform(*GAIT_SWAY_RANGE))
    k3 = math.exp(float(rng.uniform(math.log(K3_RANGE[0]), math.log(K3_RANGE[1]))))
    resistance = float(rng.uniform(0.0, 1.0))
    lean_share = float(rng.uniform(*population.lean_share))
    person = dataclasses.replace(
        params,
        gains=dataclasses.replace(params.gains, v_d=speed, k3=k3, k4=K4_PER_K3 * k3),
        push_max=push_max,
        pull_max=PULL_SHARE * push_max,
        lean_force=0.5 * lean_share * BODY_MASS * GRAVITY,
        perception=dataclasses.replace(PERCEPTION, delay=delay),
        gait=GaitParams(amplitude=amplitude, sway=sway, step_frequency=step_frequency(speed)),
        resistance=resistance,
        population="none",
    )
    return SampledPerson(population.name, age, woman, person)
