"""The people who push the walker (docs/method.md, section 9): one module per concept.

- ``params``: :class:`PersonParams`, the kinds (:data:`PERSON_KINDS`) and the populations' names;
- ``person``: :class:`Person`, one tick of the person's push, and :func:`sample_person`;
- ``perception``: reaction delay and misjudgement of the walker's pose;
- ``gait``: the push's oscillation with the steps; ``resistance``: yielding or resisting the
  brakes; ``fatigue``: the force limits' decay;
- ``episodes``: attention lapses and rests at random times; ``corners``: pure-pursuit steering;
- ``population``: populations of walker users and the draw of a person from a seed;
- ``own``: a person of your own (``person.kind = "path/to/file.py:factory"``), and the
  interface every person has (:class:`PersonModel`).
"""

from friwalk_mj.people.own import PersonContext, PersonModel
from friwalk_mj.people.params import PERSON_KINDS, POPULATION_NAMES, PersonKind, PersonParams
from friwalk_mj.people.person import Person, sample_person
from friwalk_mj.people.population import POPULATIONS, SampledPerson
from friwalk_mj.plant import GroundTruth, HandleForces

__all__ = [
    "PERSON_KINDS",
    "POPULATIONS",
    "POPULATION_NAMES",
    "GroundTruth",
    "HandleForces",
    "Person",
    "PersonContext",
    "PersonKind",
    "PersonModel",
    "PersonParams",
    "SampledPerson",
    "sample_person",
]
