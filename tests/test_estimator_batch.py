"""The vectorised coupled estimator (``CoupledEstimator.step_batch``) equals its scalar
``step`` walker by walker and tick by tick to the bit: every estimate, innovation and state,
over randomised walkers, periods, sensor figures, brake kinds (one the vectorised forms do not
know included), brake levels, holds, and encoder readings that start at different ticks."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import pytest

from friwalk_mj.controllers.brakes import BrakeModel, FrictionBrake, ViscousBrake
from friwalk_mj.controllers.estimation import EstimatorInput, EstimatorParams
from friwalk_mj.controllers.estimation.coupled import CoupledEstimator
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.controllers.walker import WalkerParams


class _Doubled(ViscousBrake):
    """A brake the vectorised forms do not know: its torque is twice a viscous brake's."""

    def torque(self, level: float, wheel_speed: float, speed_resolution: float) -> float:
        return 2.0 * super().torque(level, wheel_speed, speed_resolution)


def _bits(values: Any) -> list[bytes]:
    return [struct.pack("<d", float(v)) for v in values]


def _estimator(rng: np.random.Generator, k: int) -> CoupledEstimator:
    walker = WalkerParams(
        r=float(rng.uniform(0.08, 0.15)),
        d=float(rng.uniform(0.4, 0.7)),
        b_w=float(rng.uniform(0.02, 0.3)),
        b_max=float(rng.uniform(0.05, 1.0)),
        m_body=float(rng.uniform(5.0, 20.0)),
        J_body=float(rng.uniform(0.5, 2.0)),
        J_w=float(rng.uniform(0.001, 0.01)),
        a=float(rng.uniform(-0.05, 0.3)),
    )
    brake: BrakeModel = [
        ViscousBrake(b_max=walker.b_max),
        FrictionBrake(torque_max=float(rng.uniform(0.3, 3.0))),
        _Doubled(b_max=walker.b_max),
    ][k % 3]
    params = EstimatorParams(
        encoder_resolution=float(np.radians(rng.choice([0.01, 0.1, 0.5]))),
        torque_std=float(rng.uniform(0.05, 1.0)),
    )
    return CoupledEstimator(walker, float(rng.choice([0.01, 0.02, 0.005])), params, brake)


def _input(rng: np.random.Generator, tick: int, k: int) -> EstimatorInput:
    speed = 30.0 * np.sin(0.01 * tick + k)
    return EstimatorInput(
        round(float(speed) * tick) + int(rng.integers(-3, 4)),
        round(1.1 * float(speed) * tick) + int(rng.integers(-3, 4)),
        float(rng.choice([0.0, 1.0, rng.uniform()])),
        float(rng.choice([0.0, 1.0, rng.uniform()])),
        bool(rng.random() < 0.05),
    )


def test_the_vectorised_coupled_estimator_equals_its_scalar_steps_to_the_bit() -> None:
    rng = np.random.default_rng(7)
    n, ticks = 24, 200
    seeds = [int(s) for s in rng.integers(0, 2**31, n)]
    scalar = [_estimator(np.random.default_rng(s), k) for k, s in enumerate(seeds)]
    vector = [_estimator(np.random.default_rng(s), k) for k, s in enumerate(seeds)]
    starts = rng.integers(0, 20, n)  # each walker's first reading at its own tick
    for tick in range(ticks):
        inputs = [(k, _input(rng, tick, k)) for k in range(n) if tick >= starts[k]]
        want = [scalar[k].step(inp) for k, inp in inputs]
        got = CoupledEstimator.step_batch([vector[k] for k, _ in inputs], [i for _, i in inputs])
        for (k, _), w, g in zip(inputs, want, got, strict=True):
            assert _bits(w) == _bits(g), (tick, k, w, g)
            assert _bits(scalar[k]._x) == _bits(vector[k]._x), (tick, k)
            assert scalar[k].innovation == vector[k].innovation, (tick, k)
            assert scalar[k]._origin == vector[k]._origin


def test_a_bad_level_fails_the_vectorised_step_before_any_state_changes() -> None:
    """A walker on the holding brake, one moving and one with a NaN level: nothing is written
    (no origin taken, no state moved), fresh estimators and stepped ones alike."""
    rng = np.random.default_rng(8)
    hold, good = EstimatorInput(10, 12, 1.0, 1.0, hold=True), EstimatorInput(10, 12, 0.2, 0.3)
    bad = EstimatorInput(20, 22, 0.2, float("nan"))
    fresh = [_estimator(rng, k) for k in range(3)]
    stepped = [_estimator(rng, k) for k in range(3)]
    CoupledEstimator.step_batch(stepped, [good] * 3)
    CoupledEstimator.step_batch(stepped, [EstimatorInput(40, 45, 0.1, 0.1)] * 3)
    for estimators in (fresh, stepped):
        before = [(list(e._x), e.innovation, e._origin) for e in estimators]
        with pytest.raises(InvalidParameter, match="brake levels must lie in"):
            CoupledEstimator.step_batch(estimators, [hold, good, bad])
        assert [(list(e._x), e.innovation, e._origin) for e in estimators] == before


def test_a_brake_that_raises_fails_the_vectorised_step_before_any_state_changes() -> None:
    """A brake model whose torque raises (a user's, say): the moving walkers' arithmetic fails
    before anything is written, the held walker's step included."""

    class Broken(ViscousBrake):
        def torque(self, level: float, wheel_speed: float, speed_resolution: float) -> float:
            raise RuntimeError("brake model broken")

    rng = np.random.default_rng(9)
    estimators = [_estimator(rng, 0), _estimator(rng, 1)]
    walker = estimators[1].walker
    estimators[1] = CoupledEstimator(walker, 0.01, EstimatorParams(), Broken(b_max=walker.b_max))
    before = [(list(e._x), e.innovation, e._origin) for e in estimators]
    with pytest.raises(RuntimeError, match="brake model broken"):
        CoupledEstimator.step_batch(
            estimators, [EstimatorInput(5, 6, 1.0, 1.0, hold=True), EstimatorInput(5, 6, 0.2, 0.2)]
        )
    assert [(list(e._x), e.innovation, e._origin) for e in estimators] == before
