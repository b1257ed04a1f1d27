"""The vectorised safety monitor (``monitor_step_batch``) equals ``monitor_step`` walker by walker
and tick by tick to the bit: next states and health, over random thresholds, walkers, periods
and brakes (with and without lag), on evidence that trips every check: encoder dropouts and
bursts against the gyro, missing and non-finite poses, localisation jumps beyond the gates,
dead reckoning long enough to be a fault, stuck and unresponsive brakes through the whole
brake-fault response, push spikes, NaN and infinite wheel speeds and gyro readings, a biased
gyro's start-up calibration (rests of every length, ended by the wheels, by the gyro leaving
its band, by a missing reading or gyro; walkers that start moving); walkers leave and rejoin
the group from tick to tick."""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
import pytest

from friwalk_mj.controllers.brakes import BrakeModel, FrictionBrake, ViscousBrake
from friwalk_mj.controllers.monitor import (
    MonitorInputs,
    MonitorParams,
    MonitorSetup,
    MonitorState,
    initial_monitor_state,
    monitor_step,
    monitor_step_batch,
)
from friwalk_mj.controllers.walker import WalkerParams
from friwalk_mj.model import walker_params

WALKERS = [
    walker_params(),
    WalkerParams(r=0.125, d=0.55, b_w=0.05, b_max=0.3, m_body=12.0, J_body=1.3, J_w=0.004),
]


def _key(value: Any) -> Any:
    """A value with its floats as their bits (so -0.0, NaN and the last bit count)."""
    if isinstance(value, float):
        return ("f", struct.pack("<d", value))
    if isinstance(value, tuple):
        return (type(value).__name__, tuple(_key(v) for v in value))
    return (type(value).__name__, value)


def _setup(rng: np.random.Generator) -> MonitorSetup:
    params = MonitorParams(
        consistency_threshold=float(rng.uniform(0.05, 0.3)),
        consistency_ticks=int(rng.integers(1, 8)),
        pose_gate_xy=float(rng.uniform(0.01, 0.1)),
        pose_gate_theta=float(rng.uniform(0.01, 0.1)),
        max_dead_reckoning=float(rng.uniform(0.05, 0.5)),
        brake_mismatch=float(rng.uniform(0.02, 0.2)),
        push_spike_torque=float(rng.uniform(0.5, 5.0)),
        recovery_time=float(rng.uniform(0.02, 0.3)),
        release_rate=float(rng.uniform(0.5, 5.0)),
        brake_retest_interval=float(rng.uniform(0.02, 0.3)),
        rest_wheel_speed=float(rng.uniform(0.02, 0.1)),
        gyro_rest_band=float(rng.uniform(0.01, 0.04)),
    )
    walker = WALKERS[int(rng.integers(2))]
    tau = float(rng.choice([0.0, 0.03]))
    brake: BrakeModel = (
        ViscousBrake(b_max=walker.b_max, time_constant=tau)
        if rng.uniform() < 0.5
        else FrictionBrake(torque_max=float(rng.uniform(0.5, 2.0)), time_constant=tau)
    )
    return MonitorSetup(params, walker, float(rng.choice([0.01, 0.02])), brake)


class _Evidence:
    """One walker's evidence tick by tick: a walker that stands for a while (none to 60 ticks)
    with a biased gyro, then moves on a curve, with faults coming and going (each draws from
    the test's generator)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.x = self.y = 0.0
        self.theta = float(rng.uniform(-math.pi, math.pi))
        self.stuck: float | None = None
        self.commanded = (0.0, 0.0)
        self.bias = float(rng.uniform(-0.3, 0.3))
        self.rest = int(rng.integers(0, 60))

    def _resting(self) -> MonitorInputs:
        """A tick at rest: wheel speeds and gyro noise about the calibration's bounds, now and
        then a turn the encoders miss, a missing reading or gyro."""
        rng = self.rng
        self.rest -= 1
        draw = rng.uniform()
        gyro = self.bias + float(rng.normal(0.0, 0.01))
        if draw < 0.02:
            gyro = math.nan
        elif draw < 0.05:
            gyro += float(rng.choice([0.05, -0.3]))
        speeds = rng.normal(0.0, 0.03, 2).tolist()
        applied = self.commanded
        self.commanded = (0.0, 0.0)
        return MonitorInputs(
            encoder_valid=bool(rng.uniform() > 0.02),
            pose=(self.x, self.y, self.theta),
            gyro_z=gyro,
            wheel_speed_left=speeds[0],
            wheel_speed_right=speeds[1],
            tau_h_left=float(rng.normal(0.0, 0.5)),
            tau_h_right=float(rng.normal(0.0, 0.5)),
            commanded=(0.0, 0.0),
            applied=applied,
        )

    def next(self, dt: float) -> MonitorInputs:
        if self.rest > 0:
            return self._resting()
        rng = self.rng
        v, omega = 0.6, float(rng.normal(0.0, 0.3))
        self.x += v * math.cos(self.theta) * dt
        self.y += v * math.sin(self.theta) * dt
        self.theta = math.remainder(self.theta + omega * dt, 2 * math.pi)
        w = 0.6 / 0.1
        speeds = [w - omega * 2.5, w + omega * 2.5]
        draw = rng.uniform()
        if draw < 0.03:
            speeds[int(rng.integers(2))] = float(rng.choice([math.nan, math.inf, -math.inf]))
        elif draw < 0.1:  # a burst: the encoders disagree with the gyro
            speeds[0] += float(rng.normal(0.0, 5.0))
        pose: tuple[float, float, float] | None = (
            self.x + float(rng.normal(0.0, 0.002)),
            self.y,
            self.theta + float(rng.choice([0.0, 3.2, -3.2], p=[0.9, 0.05, 0.05])),
        )
        draw = rng.uniform()
        if draw < 0.12:
            pose = None
        elif draw < 0.16:
            pose = (self.x + float(rng.choice([0.5, -0.3])), self.y, self.theta)
        elif draw < 0.18:
            pose = (math.nan, self.y, self.theta)
        if rng.uniform() < 0.01:
            self.stuck = None if self.stuck is not None else float(rng.choice([0.0, 0.3, 0.9]))
        commanded = (float(rng.uniform()), float(rng.uniform()))
        applied = (
            self.commanded[0] if self.stuck is None else self.stuck,
            self.commanded[1],
        )
        self.commanded = commanded
        spike = float(rng.choice([0.0, 8.0, -9.0], p=[0.95, 0.03, 0.02]))
        return MonitorInputs(
            encoder_valid=bool(rng.uniform() > 0.05),
            pose=pose,
            gyro_z=float(
                rng.choice([self.bias + omega + rng.normal(0.0, 0.01), math.nan], p=[0.97, 0.03])
            ),
            wheel_speed_left=speeds[0],
            wheel_speed_right=speeds[1],
            tau_h_left=float(rng.normal(0.0, 0.5)) + spike,
            tau_h_right=float(rng.normal(0.0, 0.5)),
            commanded=commanded,
            applied=applied,
        )


@pytest.mark.parametrize("seed", range(3))
def test_monitor_step_batch_equals_monitor_step_to_the_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 24
    setups = [_setup(rng) for _ in range(n)]
    evidence = [_Evidence(np.random.default_rng([seed, k])) for k in range(n)]
    scalar: list[MonitorState] = [initial_monitor_state()] * n
    batched: list[MonitorState] = [initial_monitor_state()] * n
    seen: set[str] = set()
    for tick in range(600):
        group = [k for k in range(n) if rng.uniform() < 0.85]
        inputs = [evidence[k].next(setups[k].dt) for k in group]
        want = []
        for k, inp in zip(group, inputs, strict=True):
            s = setups[k]
            scalar[k], health = monitor_step(s.params, s.walker, s.dt, scalar[k], inp, s.brake)
            want.append(health)
        states, got = monitor_step_batch(
            [setups[k] for k in group], [batched[k] for k in group], inputs
        )
        for k, state, health, expected in zip(group, states, got, want, strict=True):
            batched[k] = state
            assert _key(health) == _key(expected), (tick, k, expected, health)
            assert _key(state) == _key(scalar[k]), (tick, k, scalar[k], state)
            seen |= {name for name in health._fields[1:8] if getattr(health, name)}
            seen.add(health.brake_mode)
            gyro = state.gyro
            seen.add(
                "calibrating" if gyro.calibrating
                else f"calibrated on {min(gyro.readings, 2)}" if gyro.readings
                else "uncalibrated"
            )  # fmt: skip
    # The evidence reached every check and every brake-fault mode.
    assert seen >= {
        "encoder_fault", "localisation_fault", "brake_fault", "push_spike", "pose_rejected",
        "released", "degraded", "guided", "matched", "probing", "confirming",
        "calibrating", "calibrated on 1", "calibrated on 2", "uncalibrated",
    }  # fmt: skip


def test_the_arguments_must_pair_up() -> None:
    setup = MonitorSetup(MonitorParams(), WALKERS[0], 0.01, ViscousBrake())
    with pytest.raises(ValueError, match="2 setups, 1 states"):
        monitor_step_batch([setup, setup], [initial_monitor_state()], [])
    assert monitor_step_batch([], [], []) == ([], [])
