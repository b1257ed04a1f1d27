"""The vectorised paper controller (``PaperController.step_batch``) equals its scalar ``step``
walker by walker and tick by tick to the bit: levels, hold, every diagnostic and the state after
every tick, over randomised parameters, paths, walkers, brake kinds and observations (implausible
ones, slip, poses far off the path, requests beyond the brakes so best effort and the
stop-and-release holds happen)."""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
import pytest

from friwalk_mj import scenarios
from friwalk_mj.controllers.brakes import BrakeModel, FrictionBrake, ViscousBrake
from friwalk_mj.controllers.following import FollowingGains
from friwalk_mj.controllers.guidance import GuidanceParams, PaperController
from friwalk_mj.controllers.interface import BatchObservation, ControllerContext, Observation
from friwalk_mj.controllers.path import Path
from friwalk_mj.controllers.walker import WalkerParams


class _HalfFriction(FrictionBrake):
    """A brake kind the vectorised forms do not know (its levels are half a friction brake's):
    the controller must run its scalar methods brake by brake."""

    def levels(self, *args: float) -> tuple[float, float]:
        left, right = super().levels(*args)  # type: ignore[arg-type]
        return 0.5 * left, 0.5 * right


class _Failing(ViscousBrake):
    def allocate(self, *args: Any) -> Any:
        raise RuntimeError("brake broken")


def _paths() -> list[Path]:
    registered = {
        repr(s.path): s.path.build() for s in (scenarios.get(n) for n in scenarios.names())
    }
    return [
        Path.from_waypoints([(0.0, 0.0), (6.0, 0.0)], 0.5),
        Path.from_pieces((1.0, -2.0), 0.3, [(4.0, 0.8)]),
        Path.from_waypoints([(0.0, 0.0), (2.0, 1.5), (4.0, -1.0), (3.0, -4.0)], 0.4),
        *registered.values(),
    ]


def _params(rng: np.random.Generator, gamma: float | None = None) -> GuidanceParams:
    gains = FollowingGains(
        **{f"k{i}": float(rng.uniform(0.2, 6.0)) for i in range(1, 9)},
        k_delta=float(rng.uniform(3 * math.pi / 8, math.pi)),
        v_d=float(rng.uniform(0.0, 1.2)),
    )
    return GuidanceParams(
        T_d=float(rng.choice([0.02, 0.5, rng.uniform(0.05, 3.0)])),
        gamma=float(rng.choice([1.0, 0.0, rng.uniform(0.0, 1.0)])) if gamma is None else gamma,
        gains=gains,
        policy=str(rng.choice(["best_effort", "stop_and_release"])),  # type: ignore[arg-type]
        hold_time=float(rng.choice([0.0, 0.05, rng.uniform(0.0, 0.5)])),
        release_time=float(rng.choice([0.0, 0.03, rng.uniform(0.0, 0.5)])),
        v_dot_time_constant=float(rng.choice([0.0, 0.3, rng.uniform(0.0, 1.0)])),
        thrust_time_constant=float(rng.choice([0.0, 0.05, rng.uniform(0.0, 0.5)])),
    )


def _brake(rng: np.random.Generator, k: int) -> BrakeModel:
    kind = k % 3
    if kind == 0:
        return ViscousBrake(b_max=float(rng.uniform(0.02, 0.5)))
    if kind == 1:
        return FrictionBrake(torque_max=float(rng.uniform(0.2, 2.0)))
    return _HalfFriction(torque_max=float(rng.uniform(0.2, 2.0)))


def _contexts(
    rng: np.random.Generator,
    n: int,
    brake: type[BrakeModel] | None = None,
    gamma: float | None = None,
) -> list:
    paths = _paths()
    out = []
    for k in range(n):
        walker = WalkerParams(
            r=float(rng.uniform(0.08, 0.15)), d=float(rng.uniform(0.4, 0.7)),
            b_w=float(rng.uniform(0.0, 0.3)), b_max=0.1, m_body=float(rng.uniform(5.0, 15.0)),
            J_body=float(rng.uniform(0.5, 2.0)), J_w=float(rng.uniform(0.001, 0.01)),
        )  # fmt: skip
        out.append(
            ControllerContext(
                "paper",
                paths[k % len(paths)],
                walker,
                _brake(rng, k) if brake is None else brake(),
                float(rng.choice([0.01, 0.02, 0.005])),
                float(rng.choice([0.0, 0.05, rng.uniform(0.01, 0.2)])),
                np.random.default_rng(k),
                _params(rng, gamma),
            )
        )
    return out


def _observation(
    rng: np.random.Generator, context: ControllerContext, t: float, faults: float = 0.04
) -> Observation:
    path = context.path
    s = float(rng.uniform(-1.0, path.length + 1.0))
    x, y = path.point(s)
    off = float(rng.choice([0.05, 0.5, 3.0])) if rng.random() < 0.9 else 80.0
    x, y = x + off * float(rng.normal()), y + off * float(rng.normal())
    theta = path.heading(s) + float(rng.normal(0.0, 0.6 if rng.random() < 0.9 else 4.0))
    speed = float(rng.choice([0.0, 0.01, 1.0, 8.0])) * float(rng.normal(1.0, 0.5))
    w_l, w_r = speed + float(rng.normal(0.0, 1.0)), speed + float(rng.normal(0.0, 1.0))
    if rng.random() < 0.1:
        w_l = float(rng.normal(0.0, context.speed_resolution + 1e-3))
    push = float(rng.choice([0.5, 3.0, 20.0]))
    values = [x, y, theta, w_l, w_r, push * float(rng.normal()), push * float(rng.normal())]
    if rng.random() < faults:
        values[int(rng.integers(len(values)))] = float(
            rng.choice([math.nan, math.inf, -math.inf, 2e6, -3e5, 1e300])
        )
    return Observation(
        t, *values, 0.0, 0.0, s, 0.0, 0.0, 0.0, path.length,
        0.2 * float(rng.normal()), 0.2 * float(rng.normal()), bool(rng.random() < 0.05),
    )  # fmt: skip


def _bits(value: Any) -> Any:
    """A float as its 8 bytes (NaN, -0.0 and every last bit compared), other values as they are."""
    if isinstance(value, float):
        return struct.pack("<d", value)
    if isinstance(value, tuple):
        return tuple(_bits(v) for v in value)
    return value


@pytest.mark.parametrize(
    ("brake", "gamma", "faults"),
    [(None, None, 0.04), (ViscousBrake, 1.0, 0.0), (FrictionBrake, 1.0, 0.0)],
    ids=["mixed", "viscous", "friction"],
)
def test_paper_step_batch_equals_the_scalar_step_to_the_bit(
    brake: type[BrakeModel] | None, gamma: float | None, faults: float
) -> None:
    """Mixed: brake kinds (one unknown to the vectorised forms), gammas and implausible inputs
    in every tick; viscous and friction: one kind, gamma 1 and plausible inputs, the batch's
    shortcuts for the usual tick."""
    rng = np.random.default_rng(11)
    n = 45
    contexts = _contexts(rng, n, brake, gamma)
    scalar = [PaperController(c) for c in contexts]
    vector = [PaperController(c) for c in contexts]
    seen = {"hold": 0, "infeasible": 0, "released": 0, "slip": 0, "partial": 0, "filtered": 0}
    for tick in range(250):
        if tick == 120:
            for k in (3, 17, 30):  # a restart mid-run: the target is projected again
                scalar[k].reset()
                vector[k].reset()
        observations = [_observation(rng, c, 0.01 * tick, faults) for c in contexts]
        expected = [c.step(o) for c, o in zip(scalar, observations, strict=True)]
        got = PaperController.step_batch(vector, BatchObservation.stack(observations)).actions()
        for e, g, o in zip(expected, got, observations, strict=True):
            assert _bits((e.level_left, e.level_right, e.hold)) == _bits(
                (g.level_left, g.level_right, g.hold)
            )
            assert type(g.hold) is bool
            assert e.diagnostics is not None and g.diagnostics is not None
            assert list(e.diagnostics) == list(g.diagnostics)
            assert {k: _bits(v) for k, v in e.diagnostics.items()} == {
                k: _bits(v) for k, v in g.diagnostics.items()
            }
            assert all(type(v) is float for v in g.diagnostics.values())
            seen["hold"] += e.hold
            seen["infeasible"] += e.diagnostics["infeasible"] == 1.0
            seen["released"] += math.isnan(e.diagnostics["f"])
            seen["slip"] += o.slip
            seen["partial"] += 0.0 < e.level_left < 1.0 or 0.0 < e.level_right < 1.0
        for a, b in zip(scalar, vector, strict=True):
            assert _bits(tuple(a.state)) == _bits(tuple(b.state))  # type: ignore[arg-type]
            seen["filtered"] += a.state is not None and a.state.thrust_difference is not None
    # The ticks covered what the test is about (not a test that passes on released walkers).
    assert seen["hold"] > 100 and seen["infeasible"] > 1000 and seen["partial"] > 500
    assert seen["slip"] > 100 and seen["filtered"] > 5000
    assert seen["released"] > 100 if faults else seen["released"] == 0


def test_paper_step_batch_that_raises_leaves_every_state_as_it_was() -> None:
    rng = np.random.default_rng(5)
    good = [PaperController(c) for c in _contexts(rng, 4)]
    bad = [PaperController(c) for c in _contexts(rng, 2, _Failing)]
    controllers = [good[0], bad[0], *good[1:], bad[1]]
    observations = [_observation(rng, c.context, 0.0) for c in controllers]  # type: ignore[arg-type]
    PaperController.step_batch(good, BatchObservation.stack([observations[0], *observations[2:5]]))
    states = [c.state for c in controllers]
    with pytest.raises(RuntimeError, match="brake broken"):
        PaperController.step_batch(controllers, BatchObservation.stack(observations))
    assert [c.state for c in controllers] == states
