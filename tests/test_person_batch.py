"""The vectorised person (``Person.step_batch``) equals its scalar ``step`` person by person
and tick by tick to the bit for the people it computes (cooperative and uncooperative, seeing
the truth, without gait or fatigue): the handle forces and the target point after every tick,
with random gains, disturbances, resistance and bounds that bite, on paths no scenario has, on
walkers of different sizes, exactly on their paths and off them. Every other person (perception
errors, gait, fatigue, populations, the other kinds, a subclass) is refused."""

from __future__ import annotations

import dataclasses
import math
import struct
from typing import Any

import numpy as np
import pytest

from friwalk_mj.controllers.following import FollowingGains
from friwalk_mj.controllers.path import Path
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.model import walker_params
from friwalk_mj.people import PersonParams
from friwalk_mj.people.fatigue import FatigueParams
from friwalk_mj.people.gait import GaitParams
from friwalk_mj.people.perception import PerceptionParams
from friwalk_mj.people.person import VECTOR_KINDS, Person
from friwalk_mj.plant import GroundTruth, Pose
from friwalk_mj.walker_spec import WalkerSpec

DT = 0.01
PATHS = [
    Path.from_waypoints([(0.0, 0.0), (6.0, 0.0)], 0.5),
    Path.from_pieces((1.0, -2.0), 0.3, [(4.0, 0.8)]),
    Path.from_waypoints([(0.0, 0.0), (2.0, 1.5), (4.0, -1.0), (3.0, -4.0)], 0.4),
]
KINDS = ["cooperative", "uncooperative", "steady", "drifting", "corner_cutting", "stop_and_go"]


def _bits(values: Any) -> list[bytes]:
    return [struct.pack("<d", float(v)) for v in values]


def _params(rng: np.random.Generator, k: int) -> PersonParams:
    gains = FollowingGains(
        **{f"k{i}": float(rng.uniform(0.2, 6.0)) for i in range(1, 9)},
        k_delta=float(rng.uniform(3 * math.pi / 8, math.pi)),
        v_d=float(rng.uniform(0.0, 1.2)),
    )
    params = PersonParams(
        kind=KINDS[k % len(KINDS)],  # type: ignore[arg-type]
        gains=gains,
        disturbance_amplitude=float(rng.choice([0.0, 0.1, rng.uniform(0.0, 0.5)])),
        disturbance_frequency=float(rng.uniform(0.1, 2.0)),
        push_amplitude=float(rng.uniform(0.05, 2.0)),
        push_frequency=float(rng.uniform(0.05, 1.0)),
        divergence_angle=float(rng.uniform(0.1, 1.5)),
        push_max=float(rng.choice([40.0, 3.0])),  # 3 N: the bounds bite
        pull_max=float(rng.choice([20.0, 2.0])),
        lean_force=float(rng.uniform(0.0, 100.0)),
        resistance=float(rng.choice([0.0, 1.0, rng.uniform()])),
    )
    extra = k // len(KINDS) % 8  # some of each kind with what step_batch hands to step
    if extra == 1:
        params = dataclasses.replace(params, perception=PerceptionParams(delay=0.2))
    elif extra == 2:
        params = dataclasses.replace(params, gait=GaitParams(amplitude=0.3))
    elif extra == 3:
        params = dataclasses.replace(params, fatigue=FatigueParams(rate=0.01))
    elif extra == 4 and params.kind in ("cooperative", "uncooperative"):
        params = dataclasses.replace(params, population="older-adults")
    return params


def _truth(rng: np.random.Generator, path: Path, tick: int) -> GroundTruth:
    s = min(0.6 * tick * DT, path.length)
    x, y = path.point(s)
    h = path.heading(s)
    off = float(rng.choice([rng.normal(0.0, 0.05), rng.normal(0.0, 2.0), 0.0, -0.0]))
    if off == 0.0:  # exactly on the path (on the straight one, l = +-0 at any target)
        return GroundTruth(tick * DT, Pose(x, y, h), 0.6, 0.0, 0.0, 0.0, 6.0, 6.0, 0.0, 0.0,
                           -0.1, -0.1)  # fmt: skip
    w = rng.normal(6.0, 2.0, 2)
    return GroundTruth(
        t=tick * DT,
        pose=Pose(x - off * math.sin(h), y + off * math.cos(h), h + float(rng.normal(0.0, 0.5))),
        v=float(rng.normal(0.6, 0.3)),
        omega=float(rng.normal(0.0, 0.5)),
        wheel_angle_left=0.0,
        wheel_angle_right=0.0,
        wheel_speed_left=float(w[0]),
        wheel_speed_right=float(w[1]),
        tau_h_left=0.0,
        tau_h_right=0.0,
        tau_b_left=float(rng.normal(-0.3, 0.3)),
        tau_b_right=float(rng.normal(-0.3, 0.3)),
    )


def test_the_vectorised_person_equals_its_scalar_steps_to_the_bit() -> None:
    rng = np.random.default_rng(21)
    n, ticks = 96, 120
    base = walker_params()
    walkers = [
        base,
        walker_params(WalkerSpec(payload_mass=8.0, payload_x=0.1)),
        dataclasses.replace(base, r=0.075, d=0.62, handle_y=0.21, b_w=0.0),
        dataclasses.replace(base, r=0.125, d=0.44, handle_y=-0.3, b_w=0.3),
    ]
    made = []
    for k in range(n):
        params, seed = _params(rng, k), int(rng.integers(2**31))
        path, walker = PATHS[k % len(PATHS)], walkers[k // 2 % len(walkers)]
        slope = (0.0, 0.05, -0.1, -0.0)[k % 4]  # flat, downhill, uphill (on +x)
        made.append([Person(params, path, walker, DT, np.random.default_rng(seed), 0.0, slope)
                     for _ in range(2)])  # fmt: skip
    batchable = [k for k in range(n) if made[k][1].batchable]
    scalar, vector = [made[k][0] for k in batchable], [made[k][1] for k in batchable]
    assert len(vector) >= 15
    assert {p.params.kind for p in vector} == VECTOR_KINDS
    for tick in range(ticks):
        truths = [_truth(rng, PATHS[k % len(PATHS)], tick) for k in batchable]
        want = [p.step(t) for p, t in zip(scalar, truths, strict=True)]
        got = Person.step_batch(vector, truths)
        for k in range(len(vector)):
            w, g = want[k], got[k]
            assert _bits([*w.left, *w.right, w.down]) == _bits([*g.left, *g.right, g.down]), (
                tick, k, scalar[k].params.kind, w, g,
            )  # fmt: skip
            assert _bits([scalar[k]._s]) == _bits([vector[k]._s]), (tick, k)


def test_only_the_people_it_computes_on_arrays_go_to_the_vectorised_step() -> None:
    """A person with a reaction delay, a gait, fatigue, or of another kind is not batchable
    (the engine steps it by itself); handed to step_batch anyway, nothing moves."""
    walker = walker_params()
    plain = PersonParams()
    others = [
        dataclasses.replace(plain, perception=PerceptionParams(delay=0.2)),
        dataclasses.replace(plain, gait=GaitParams(amplitude=0.3)),
        dataclasses.replace(plain, fatigue=FatigueParams(rate=0.01)),
        dataclasses.replace(plain, kind="drifting"),
        dataclasses.replace(plain, kind="steady"),
    ]

    class Stronger(Person):  # its own push: the array form does not know it
        def step(self, truth: GroundTruth) -> Any:
            return super().step(truth)

    assert not Stronger(plain, PATHS[0], walker, DT, np.random.default_rng(0), 0.0).batchable
    assert Person(plain, PATHS[0], walker, DT, np.random.default_rng(0), 0.0).batchable
    for params in others:
        person = Person(params, PATHS[0], walker, DT, np.random.default_rng(0), 0.0)
        assert not person.batchable
        good = Person(plain, PATHS[0], walker, DT, np.random.default_rng(0), 0.0)
        truth = _truth(np.random.default_rng(1), PATHS[0], 10)
        with pytest.raises(InvalidParameter, match="is stepped by step, not step_batch"):
            Person.step_batch([good, person], [truth, truth])
        assert good._s == 0.0
