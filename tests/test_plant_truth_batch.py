"""The vectorised truth of MuJoCo walkers (``MujocoPlant.truth_batch``) equals each plant's own
``truth()`` to the bit, from the plants' states as a batch holds them: walkers that differ in
floor, slope, brake gain and lag, turning and slipping under uneven pushes and brakes, headings
all round the circle. Plants that read constraint forces (the friction brake, held locks) and
plants of different layouts are refused."""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
import pytest

from friwalk_mj.controllers.brakes import FrictionBrake, ViscousBrake
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.mujoco_plant import MujocoPlant
from friwalk_mj.plant import BrakeCommand, GroundTruth, HandleForces, Pose
from friwalk_mj.walker_spec import WalkerSpec


def _key(truth: GroundTruth) -> list[Any]:
    flat = [*truth[:1], *truth.pose, *truth[2:]]
    return [struct.pack("<d", float(v)) for v in flat]


def _arrays(plants: list[MujocoPlant]) -> tuple[np.ndarray, ...]:
    return tuple(
        np.array([np.array(getattr(p.data, name), dtype=float) for p in plants])
        for name in ("time", "qpos", "qvel", "sensordata", "ctrl")
    )


def _plants(rng: np.random.Generator) -> list[MujocoPlant]:
    plants = []
    for k in range(6):
        walker = WalkerSpec(
            floor_friction=float(rng.choice([1.0, 0.4])), slope=float(rng.uniform(-0.05, 0.05))
        )
        brake = ViscousBrake(
            b_max=float(rng.uniform(0.05, 0.3)), time_constant=float(rng.choice([0.0, 0.03]))
        )
        plant = MujocoPlant(brake=brake, walker=walker)
        plant.reset(Pose(float(rng.normal()), float(rng.normal()), -math.pi + k * 1.2))
        plants.append(plant)
    return plants


def test_truth_batch_equals_truth_to_the_bit() -> None:
    rng = np.random.default_rng(4)
    plants = _plants(rng)
    for tick in range(60):
        truths = MujocoPlant.truth_batch(plants, *_arrays(plants))
        for plant, truth in zip(plants, truths, strict=True):
            assert _key(truth) == _key(plant.truth()), tick
        for plant in plants:
            push = float(rng.uniform(0.0, 40.0))
            plant.apply_handle_forces(
                HandleForces(left=(push, float(rng.normal(0.0, 5.0))), right=(push * 0.3, 0.0))
            )
            plant.set_brakes(BrakeCommand(float(rng.uniform()), float(rng.uniform() ** 3)))
            plant.advance(5)
    moving = MujocoPlant.truth_batch(plants, *_arrays(plants))
    assert all(abs(t.v) > 0.05 for t in moving)  # the walkers were pushed about
    assert any(abs(t.slip_left) > 1e-4 for t in moving)


def test_plants_that_read_constraints_or_differ_in_layout_are_refused() -> None:
    friction = MujocoPlant(brake=FrictionBrake())
    plain = MujocoPlant()
    assert friction.truth_layout is None and plain.truth_layout is not None
    with pytest.raises(InvalidParameter, match="truth_layout"):
        MujocoPlant.truth_batch([plain, friction], *_arrays([plain, friction]))
    held = MujocoPlant()
    held.set_brakes(BrakeCommand(1.0, 1.0, hold=True))
    assert held.reads_constraints and held.truth_layout is None

    class Other(MujocoPlant):  # a walker model whose truth is read at other addresses
        @property
        def truth_layout(self) -> tuple[object, ...] | None:
            return ("elsewhere",)

    other = Other()
    with pytest.raises(InvalidParameter, match="2 layouts"):
        MujocoPlant.truth_batch([plain, other], *_arrays([plain, other]))
