"""Brake models: what one rear-wheel brake can do, one type per kind (docs/method.md, section 6).

A brake model tells the guidance and the estimators everything they need about the brake:

- ``capacity(w)``: the largest torque it delivers against a wheel turning at w [N m];
- ``acting_speeds(...)``: the wheel speeds at which it acts (a friction brake at rest acts against
  the push, in the direction the wheel is about to turn);
- ``allocate(...)``: the OCB allocation over its boxes (``controllers.allocation``);
- ``levels(...)``: the command levels in [0, 1] that deliver given torques (the inversion);
- ``torque(level, w)``: the torque it exerts at a level, the estimators' known input;
- ``full_torques(...)``: its torques at full level (the holding stop);
- ``time_constant``: the actuator lag, a first-order response of the applied level to the
  commanded one (0: instantaneous, the paper's brake).

``acting_speeds_batch``, ``allocate_batch``, ``levels_batch`` and ``torque_batch`` are the
first three and ``torque`` for N walkers' brakes of one class on (N,) arrays (the vectorised
paper controller's and coupled estimator's): brake by brake by default, and for the two kinds
here the same operations on arrays, equal to the scalar forms element by element to the bit
(tests/test_vectorised_forms.py); :func:`by_kind` runs brakes of mixed classes. A class's own vectorised forms serve
only that class (:func:`batch_kind`): a subclass that changes a scalar method gets the
brake-by-brake ones unless it defines its own.

The plants realise each kind in their own terms (``friwalk_mj.unicycle``,
``friwalk_mj.mujoco_plant``), each keyed by the model's type. Adding a kind is one class here
(registered in :data:`BRAKE_KINDS` by its ``kind``), one per plant, and a test.

Two kinds:

- :class:`ViscousBrake`, the paper's controllable damper (eq. 9): tau = -b w with
  b = level b_max in [0, b_max]; capacity b_max |w|, fading as the walker slows and zero at rest.
- :class:`FrictionBrake`, an electromagnetic (dry-friction) brake: a torque of up to
  level torque_max opposing the motion at any speed, and at rest a holding torque of up to that
  capacity in either direction.

A held wheel does not turn and the torque it takes is set by the push, not by the brake
command, so a brake at rest cannot steer; the allocation treats speeds below the encoder
resolution as rest.
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from friwalk_mj.controllers.allocation import (
    BrakeTorques,
    allocate_boxes,
    allocate_boxes_batch,
    capacity_box,
    capacity_boxes_batch,
    solve_ocb,
    viscous_boxes_batch,
)
from friwalk_mj.controllers.validation import (
    InvalidParameter,
    in_range,
    one_of,
    positive,
)

__all__ = [
    "BRAKE_KINDS",
    "BrakeModel",
    "BrakeSpec",
    "FrictionBrake",
    "ViscousBrake",
    "batch_kind",
]

# A first-order brake slower than this is not a brake a guidance can steer with [s].
MAX_TIME_CONSTANT = 1.0
# A wheel brake of more than this cannot act: a 0.1 m wheel under a walker and its leaning user
# (1000 N, a generous bound) skids at mu N r = 100 N m on the grippiest floor (mu 1) [N m].
MAX_BRAKE_TORQUE = 100.0


class BrakeModel(ABC):
    """What one rear-wheel brake can do (both wheels have the same brake)."""

    kind: ClassVar[str]
    time_constant: float

    @abstractmethod
    def capacity(self, wheel_speed: float) -> float:
        """Largest brake torque magnitude at this wheel speed [N m] (0 for a non-finite speed)."""

    def acting_speeds(
        self,
        wheel_speed_left: float,
        wheel_speed_right: float,
        tau_h_left: float,
        tau_h_right: float,
        speed_resolution: float,
    ) -> tuple[float, float]:
        """The wheel speeds [rad/s] at which the brake acts this tick (default: as measured)."""
        return wheel_speed_left, wheel_speed_right

    @abstractmethod
    def allocate(
        self,
        wheel_speed_left: float,
        wheel_speed_right: float,
        torque_difference: float,
        gamma: float,
        speed_resolution: float,
    ) -> BrakeTorques:
        """OCB with best effort: least total torque that tracks tau_r - tau_l = difference."""

    @abstractmethod
    def levels(
        self,
        tau_left: float,
        tau_right: float,
        wheel_speed_left: float,
        wheel_speed_right: float,
        speed_resolution: float,
    ) -> tuple[float, float]:
        """Command levels in [0, 1] that deliver the brake torques; always finite."""

    @abstractmethod
    def torque(self, level: float, wheel_speed: float, speed_resolution: float) -> float:
        """The torque [N m] the brake at ``level`` exerts on a wheel turning at ``wheel_speed``."""

    @abstractmethod
    def full_torques(
        self, wheel_speed_left: float, wheel_speed_right: float
    ) -> tuple[float, float]:
        """The torques [N m] of both brakes at level 1 (the holding stop)."""

    def _check_time_constant(self) -> None:
        in_range("brake", "time_constant", self.time_constant, 0.0, MAX_TIME_CONSTANT, "s")

    @classmethod
    def acting_speeds_batch(
        cls,
        brakes: Sequence[BrakeModel],
        wheel_speed_left: np.ndarray,
        wheel_speed_right: np.ndarray,
        tau_h_left: np.ndarray,
        tau_h_right: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`acting_speeds` of N brakes of this class on (N,) arrays (default: one by one)."""
        rows = _brake_by_brake(
            brakes,
            "acting_speeds",
            wheel_speed_left,
            wheel_speed_right,
            tau_h_left,
            tau_h_right,
            speed_resolution,
        )
        return _columns(rows, 2)  # type: ignore[return-value]

    @classmethod
    def allocate_batch(
        cls,
        brakes: Sequence[BrakeModel],
        wheel_speed_left: np.ndarray,
        wheel_speed_right: np.ndarray,
        torque_difference: np.ndarray,
        gamma: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`allocate` of N brakes of this class on (N,) arrays: (tau_left, tau_right,
        feasible) (default: one by one)."""
        rows = _brake_by_brake(
            brakes,
            "allocate",
            wheel_speed_left,
            wheel_speed_right,
            torque_difference,
            gamma,
            speed_resolution,
        )
        tau_l, tau_r, feasible = _columns(rows, 3)
        return tau_l, tau_r, feasible != 0.0

    @classmethod
    def levels_batch(
        cls,
        brakes: Sequence[BrakeModel],
        tau_left: np.ndarray,
        tau_right: np.ndarray,
        wheel_speed_left: np.ndarray,
        wheel_speed_right: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`levels` of N brakes of this class on (N,) arrays (default: one by one)."""
        rows = _brake_by_brake(
            brakes,
            "levels",
            tau_left,
            tau_right,
            wheel_speed_left,
            wheel_speed_right,
            speed_resolution,
        )
        return _columns(rows, 2)  # type: ignore[return-value]

    @classmethod
    def torque_batch(
        cls,
        brakes: Sequence[BrakeModel],
        level: np.ndarray,
        wheel_speed: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> np.ndarray:
        """:meth:`torque` of N brakes of this class on (N,) arrays (default: one by one)."""
        rows = zip(
            brakes, level.tolist(), wheel_speed.tolist(), speed_resolution.tolist(), strict=True
        )
        return np.array([b.torque(lv, w, res) for b, lv, w, res in rows], dtype=float)


BATCH_FORMS = ("acting_speeds_batch", "allocate_batch", "levels_batch", "torque_batch")
"""The vectorised forms a brake class defines beside its scalar methods."""


def batch_kind(brake: BrakeModel) -> type[BrakeModel]:
    """The class whose ``*_batch`` forms compute for ``brake``: its own class if that defines
    them itself (all of :data:`BATCH_FORMS`), else :class:`BrakeModel` (brake by brake through the scalar
    methods, which a subclass may have changed)."""
    return _batch_kind(type(brake))


@functools.cache
def _batch_kind(kind: type[BrakeModel]) -> type[BrakeModel]:
    # Once per class: the vectorised forms call this for every brake of every call.
    return kind if all(name in vars(kind) for name in BATCH_FORMS) else BrakeModel


def by_kind(
    brakes: Sequence[BrakeModel],
    compute: Callable[..., tuple[np.ndarray, ...]],
    *columns: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """``compute(kind, brakes, *columns)`` for N brakes of any classes mixed: each batch kind
    (:func:`batch_kind`) on its own brakes and its elements of the (N,) ``columns``, the
    outputs ((N,) arrays) put back in the brakes' order."""
    kinds = [batch_kind(brake) for brake in brakes]
    if all(kind is kinds[0] for kind in kinds):
        return compute(kinds[0], brakes, *columns)
    groups: dict[type[BrakeModel], list[int]] = {}
    for j, kind in enumerate(kinds):
        groups.setdefault(kind, []).append(j)
    computed = []
    for kind, members in groups.items():
        g = np.array(members)
        parts = compute(kind, [brakes[j] for j in members], *(column[g] for column in columns))
        computed.append((g, parts))
    out = [
        np.empty(len(brakes), dtype=np.result_type(*(parts[k] for _, parts in computed)))
        for k in range(len(computed[0][1]))
    ]
    for g, parts in computed:
        for whole, part in zip(out, parts, strict=True):
            whole[g] = part
    return tuple(out)


def torques_batch(
    brakes: Sequence[BrakeModel],
    level: np.ndarray,
    wheel_speed: np.ndarray,
    speed_resolution: np.ndarray,
) -> np.ndarray:
    """Each brake's :meth:`BrakeModel.torque` on its elements of the (N,) arrays, brakes of
    any classes mixed (:func:`by_kind`)."""

    def torques(kind: type[BrakeModel], group: Sequence[BrakeModel], *args: np.ndarray) -> Any:
        return (kind.torque_batch(group, *args),)

    return by_kind(brakes, torques, level, wheel_speed, speed_resolution)[0]


def _brake_by_brake(
    brakes: Sequence[BrakeModel], method: str, *columns: np.ndarray
) -> list[tuple[float, ...]]:
    """Each brake's scalar ``method`` on its elements of the (N,) ``columns``."""
    rows = zip(brakes, *(column.tolist() for column in columns), strict=True)
    return [getattr(b, method)(*args) for b, *args in rows]


def _field(brakes: Sequence[BrakeModel], name: str) -> np.ndarray:
    """The parameter ``name`` of N brakes of one class as an (N,) float array."""
    return np.array([getattr(b, name) for b in brakes], dtype=float)


def _columns(rows: Sequence[Sequence[float]], width: int) -> tuple[np.ndarray, ...]:
    """The columns of N rows of ``width`` numbers as (N,) float arrays."""
    return tuple(np.array(rows, dtype=float).reshape(len(rows), width).T.copy())


def _check_resolutions(speed_resolution: np.ndarray) -> None:
    """:func:`_check_resolution` for N walkers."""
    bad = ~((speed_resolution >= 0.0) & (speed_resolution < math.inf))
    if bad.any():
        _check_resolution(float(speed_resolution[bad][0]))


def _check_gammas(gamma: np.ndarray) -> None:
    bad = ~((gamma >= 0.0) & (gamma <= 1.0))
    if bad.any():
        raise InvalidParameter(f"gamma must be in [0, 1], got {float(gamma[bad][0])!r}")


@dataclass(frozen=True)
class ViscousBrake(BrakeModel):
    """The paper's controllable damper (eq. 9): tau = -level b_max w.

    Attributes:
        b_max: largest viscous coefficient [N m s/rad] (read from the MJCF damper's kv).
        time_constant: first-order lag of the applied level behind the command [s].
    """

    kind: ClassVar[str] = "viscous"
    b_max: float = 0.1
    time_constant: float = 0.0

    def __post_init__(self) -> None:
        positive("brake", "b_max", self.b_max)
        self._check_time_constant()

    def capacity(self, wheel_speed: float) -> float:
        """b_max |w| (0 at rest, and 0 for a non-finite speed or product)."""
        c = self.b_max * abs(wheel_speed)
        if c - c != 0.0:
            return 0.0
        return c

    def allocate(
        self,
        wheel_speed_left: float,
        wheel_speed_right: float,
        torque_difference: float,
        gamma: float,
        speed_resolution: float,
    ) -> BrakeTorques:
        """:func:`~friwalk_mj.controllers.allocation.solve_ocb`: the box b_max |w| shrinks to
        nothing near rest by itself, so no speed is zeroed here (the inversion releases there)."""
        return solve_ocb(wheel_speed_left, wheel_speed_right, torque_difference, self.b_max, gamma)

    def levels(
        self,
        tau_left: float,
        tau_right: float,
        wheel_speed_left: float,
        wheel_speed_right: float,
        speed_resolution: float,
    ) -> tuple[float, float]:
        """level = b / b_max with b = -tau / w clipped into [0, b_max] (eq. 9 inverted).

        Near-zero rule: where |w| < speed_resolution (or w == 0) the level is 0 (released).
        There the viscous box has collapsed, so any torque OCB asked for is at most
        b_max * speed_resolution in size (about 2e-3 N m for the paper's encoders): releasing
        gives up only that, whereas the ratio of two noise-sized numbers would jump between 0
        and 1 from tick to tick and the sign of w is not even known. Holding a wheel at rest is
        the holding brake's job, not this map's. Non-finite torques or speeds also give 0, and a
        torque of the non-dissipative sign gives 0 by the clip.
        """
        _check_resolution(speed_resolution)
        b_max = self.b_max
        b_l = _coefficient(tau_left, wheel_speed_left, b_max, speed_resolution)
        b_r = _coefficient(tau_right, wheel_speed_right, b_max, speed_resolution)
        return min(1.0, b_l / b_max), min(1.0, b_r / b_max)

    def torque(self, level: float, wheel_speed: float, speed_resolution: float) -> float:
        """-level b_max w."""
        return -level * self.b_max * wheel_speed

    def full_torques(
        self, wheel_speed_left: float, wheel_speed_right: float
    ) -> tuple[float, float]:
        """-b_max w on each wheel."""
        return -self.b_max * wheel_speed_left, -self.b_max * wheel_speed_right

    @classmethod
    def acting_speeds_batch(
        cls,
        brakes: Sequence[BrakeModel],
        wheel_speed_left: np.ndarray,
        wheel_speed_right: np.ndarray,
        tau_h_left: np.ndarray,
        tau_h_right: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """As measured."""
        return wheel_speed_left, wheel_speed_right

    @classmethod
    def allocate_batch(
        cls,
        brakes: Sequence[BrakeModel],
        wheel_speed_left: np.ndarray,
        wheel_speed_right: np.ndarray,
        torque_difference: np.ndarray,
        gamma: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`allocate` (:func:`solve_ocb`) for N brakes."""
        b_max = _field(brakes, "b_max")
        _check_gammas(gamma)
        l_lo, l_hi = viscous_boxes_batch(b_max, wheel_speed_left)
        r_lo, r_hi = viscous_boxes_batch(b_max, wheel_speed_right)
        return allocate_boxes_batch(l_lo, l_hi, r_lo, r_hi, torque_difference, gamma)

    @classmethod
    def levels_batch(
        cls,
        brakes: Sequence[BrakeModel],
        tau_left: np.ndarray,
        tau_right: np.ndarray,
        wheel_speed_left: np.ndarray,
        wheel_speed_right: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`levels` for N brakes."""
        _check_resolutions(speed_resolution)
        b_max = _field(brakes, "b_max")
        b_l = _coefficients(tau_left, wheel_speed_left, b_max, speed_resolution)
        b_r = _coefficients(tau_right, wheel_speed_right, b_max, speed_resolution)
        level_l, level_r = b_l / b_max, b_r / b_max
        return np.where(level_l < 1.0, level_l, 1.0), np.where(level_r < 1.0, level_r, 1.0)

    @classmethod
    def torque_batch(
        cls,
        brakes: Sequence[BrakeModel],
        level: np.ndarray,
        wheel_speed: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> np.ndarray:
        """:meth:`torque` for N brakes."""
        return -level * _field(brakes, "b_max") * wheel_speed

    @classmethod
    def from_spec(cls, spec: BrakeSpec, b_max: float) -> ViscousBrake:
        """The scenario's viscous brake on a walker whose damper gain is ``b_max``."""
        return cls(b_max=b_max, time_constant=spec.time_constant)


def _check_resolution(speed_resolution: float) -> None:
    """A plain comparison, not the validation helper: this is the per-tick hot path."""
    if not 0.0 <= speed_resolution < math.inf:
        raise InvalidParameter(
            f"speed_resolution must be finite and >= 0, got {speed_resolution!r}"
        )


def _coefficient(tau: float, wheel_speed: float, b_max: float, speed_resolution: float) -> float:
    """b = -tau / w clipped into [0, b_max], 0 below the speed resolution or for non-finite input."""
    if not (math.isfinite(tau) and math.isfinite(wheel_speed)):
        return 0.0
    speed = abs(wheel_speed)
    if speed < speed_resolution or speed == 0.0:
        return 0.0
    b = -tau / wheel_speed
    # "not b > 0" also maps -0.0 to +0.0; a ratio overflowing to inf clips to b_max below.
    if not b > 0.0:
        return 0.0
    if b > b_max:
        return b_max
    return b


def _coefficients(
    tau: np.ndarray, wheel_speed: np.ndarray, b_max: np.ndarray, speed_resolution: np.ndarray
) -> np.ndarray:
    """:func:`_coefficient` for N wheels."""
    speed = np.abs(wheel_speed)
    released = (
        ~(np.isfinite(tau) & np.isfinite(wheel_speed)) | (speed < speed_resolution) | (speed == 0.0)
    )
    with np.errstate(all="ignore"):
        b = -tau / wheel_speed
    b = np.where(b > 0.0, np.where(b > b_max, b_max, b), 0.0)
    return np.where(released, 0.0, b)


@dataclass(frozen=True)
class FrictionBrake(BrakeModel):
    """A dry-friction (electromagnetic) brake: up to level torque_max against the motion.

    Attributes:
        torque_max: capacity of one brake at level 1 [N m]. The default 1 N m holds a 10 N
            forward push per handle (r = 0.1 m) and stays below the ~1.2 N m per wheel at which
            a held walker slides on a floor of friction 1 (models/README.md, operating limits).
        time_constant: first-order lag of the applied level behind the command [s];
            electromagnetic brakes respond in tens of milliseconds.
    """

    kind: ClassVar[str] = "friction"
    torque_max: float = 1.0
    time_constant: float = 0.0

    def __post_init__(self) -> None:
        positive("brake", "torque_max", self.torque_max)
        self._check_time_constant()

    def capacity(self, wheel_speed: float) -> float:
        """torque_max at any speed, also at rest (where it is the largest holding torque)."""
        return self.torque_max

    def acting_speeds(
        self,
        wheel_speed_left: float,
        wheel_speed_right: float,
        tau_h_left: float,
        tau_h_right: float,
        speed_resolution: float,
    ) -> tuple[float, float]:
        """At rest (|w| < resolution) a friction brake can hold the wheel against the push: it
        acts as if the wheel turned at the resolution in the push's direction."""
        return (
            _about_to_turn(wheel_speed_left, tau_h_left, speed_resolution),
            _about_to_turn(wheel_speed_right, tau_h_right, speed_resolution),
        )

    def allocate(
        self,
        wheel_speed_left: float,
        wheel_speed_right: float,
        torque_difference: float,
        gamma: float,
        speed_resolution: float,
    ) -> BrakeTorques:
        """OCB over the boxes between 0 and -sgn(w) torque_max; speeds with
        |w| < speed_resolution count as rest (box {0}): the box does not shrink with speed, so
        without a resolution an encoder's noise sign would pick the brake's full authority."""
        _check_resolution(speed_resolution)
        if not 0.0 <= gamma <= 1.0:
            raise InvalidParameter(f"gamma must be in [0, 1], got {gamma!r}")
        w_l = 0.0 if abs(wheel_speed_left) < speed_resolution else wheel_speed_left
        w_r = 0.0 if abs(wheel_speed_right) < speed_resolution else wheel_speed_right
        l_lo, l_hi = capacity_box(w_l, self.torque_max)
        r_lo, r_hi = capacity_box(w_r, self.torque_max)
        return allocate_boxes(l_lo, l_hi, r_lo, r_hi, torque_difference, gamma)

    def levels(
        self,
        tau_left: float,
        tau_right: float,
        wheel_speed_left: float,
        wheel_speed_right: float,
        speed_resolution: float,
    ) -> tuple[float, float]:
        """level = |tau| / torque_max, clipped to [0, 1].

        It is 0 for a torque of the accelerating sign on a wheel whose speed is resolved
        (|w| >= speed_resolution and tau w > 0: a brake cannot push), while on a wheel at rest
        (below the resolution) |tau| / torque_max is the holding capacity asked for. Non-finite
        torques or speeds give 0 (released).
        """
        _check_resolution(speed_resolution)
        t_max = self.torque_max
        return (
            _friction_level(tau_left, wheel_speed_left, t_max, speed_resolution),
            _friction_level(tau_right, wheel_speed_right, t_max, speed_resolution),
        )

    def torque(self, level: float, wheel_speed: float, speed_resolution: float) -> float:
        """-level torque_max sgn(w), the sign ramped linearly over |w| < speed_resolution.

        At rest the friction torque is whatever holds the wheel, which a model of the brake
        alone cannot know; the ramp gives the estimators a continuous, bounded guess through
        zero speed.
        """
        if speed_resolution > 0.0:
            sign = min(max(wheel_speed / speed_resolution, -1.0), 1.0)
        else:
            sign = 0.0 if wheel_speed == 0.0 else math.copysign(1.0, wheel_speed)
        return -level * self.torque_max * sign

    def full_torques(
        self, wheel_speed_left: float, wheel_speed_right: float
    ) -> tuple[float, float]:
        """-torque_max sgn(w) on each wheel."""
        t = self.torque_max
        return -math.copysign(t, wheel_speed_left), -math.copysign(t, wheel_speed_right)

    @classmethod
    def acting_speeds_batch(
        cls,
        brakes: Sequence[BrakeModel],
        wheel_speed_left: np.ndarray,
        wheel_speed_right: np.ndarray,
        tau_h_left: np.ndarray,
        tau_h_right: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`acting_speeds` for N brakes."""
        return (
            _about_to_turn_batch(wheel_speed_left, tau_h_left, speed_resolution),
            _about_to_turn_batch(wheel_speed_right, tau_h_right, speed_resolution),
        )

    @classmethod
    def allocate_batch(
        cls,
        brakes: Sequence[BrakeModel],
        wheel_speed_left: np.ndarray,
        wheel_speed_right: np.ndarray,
        torque_difference: np.ndarray,
        gamma: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`allocate` for N brakes."""
        _check_resolutions(speed_resolution)
        _check_gammas(gamma)
        t_max = _field(brakes, "torque_max")
        w_l = np.where(np.abs(wheel_speed_left) < speed_resolution, 0.0, wheel_speed_left)
        w_r = np.where(np.abs(wheel_speed_right) < speed_resolution, 0.0, wheel_speed_right)
        l_lo, l_hi = capacity_boxes_batch(w_l, t_max)
        r_lo, r_hi = capacity_boxes_batch(w_r, t_max)
        return allocate_boxes_batch(l_lo, l_hi, r_lo, r_hi, torque_difference, gamma)

    @classmethod
    def levels_batch(
        cls,
        brakes: Sequence[BrakeModel],
        tau_left: np.ndarray,
        tau_right: np.ndarray,
        wheel_speed_left: np.ndarray,
        wheel_speed_right: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`levels` for N brakes."""
        _check_resolutions(speed_resolution)
        t_max = _field(brakes, "torque_max")
        return (
            _friction_levels(tau_left, wheel_speed_left, t_max, speed_resolution),
            _friction_levels(tau_right, wheel_speed_right, t_max, speed_resolution),
        )

    @classmethod
    def torque_batch(
        cls,
        brakes: Sequence[BrakeModel],
        level: np.ndarray,
        wheel_speed: np.ndarray,
        speed_resolution: np.ndarray,
    ) -> np.ndarray:
        """:meth:`torque` for N brakes."""
        with np.errstate(all="ignore"):
            ramp = wheel_speed / speed_resolution
        ramp = np.where(ramp > 1.0, 1.0, np.where(ramp < -1.0, -1.0, ramp))
        step = np.where(wheel_speed == 0.0, 0.0, np.copysign(1.0, wheel_speed))
        sign = np.where(speed_resolution > 0.0, ramp, step)
        return -level * _field(brakes, "torque_max") * sign

    @classmethod
    def from_spec(cls, spec: BrakeSpec, b_max: float) -> FrictionBrake:
        """The scenario's friction brake (its capacity is the scenario's, not the MJCF's)."""
        return cls(torque_max=spec.torque_max, time_constant=spec.time_constant)


def _about_to_turn(wheel_speed: float, push: float, resolution: float) -> float:
    """The wheel speed, or at rest (|w| < resolution) the push's direction at the resolution."""
    if abs(wheel_speed) >= resolution or push == 0.0 or not math.isfinite(push):
        return wheel_speed
    return math.copysign(resolution, push)


def _about_to_turn_batch(
    wheel_speed: np.ndarray, push: np.ndarray, resolution: np.ndarray
) -> np.ndarray:
    """:func:`_about_to_turn` for N wheels."""
    keep = (np.abs(wheel_speed) >= resolution) | (push == 0.0) | ~np.isfinite(push)
    return np.where(keep, wheel_speed, np.copysign(resolution, push))


def _friction_level(
    tau: float, wheel_speed: float, torque_max: float, speed_resolution: float
) -> float:
    if not (math.isfinite(tau) and math.isfinite(wheel_speed)):
        return 0.0
    if abs(wheel_speed) >= speed_resolution and tau * wheel_speed > 0.0:
        return 0.0
    level = abs(tau) / torque_max
    if not level > 0.0:
        return 0.0
    if level > 1.0:
        return 1.0
    return level


def _friction_levels(
    tau: np.ndarray, wheel_speed: np.ndarray, torque_max: np.ndarray, speed_resolution: np.ndarray
) -> np.ndarray:
    """:func:`_friction_level` for N wheels."""
    with np.errstate(all="ignore"):
        pushing = (np.abs(wheel_speed) >= speed_resolution) & (tau * wheel_speed > 0.0)
        level = np.abs(tau) / torque_max
    released = ~(np.isfinite(tau) & np.isfinite(wheel_speed)) | pushing | ~(level > 0.0)
    return np.where(released, 0.0, np.where(level > 1.0, 1.0, level))


BRAKE_KINDS: dict[str, type[ViscousBrake] | type[FrictionBrake]] = {
    ViscousBrake.kind: ViscousBrake,
    FrictionBrake.kind: FrictionBrake,
}
"""Brake models by ``kind`` (the scenario's ``brake.kind``)."""


@dataclass(frozen=True)
class BrakeSpec:
    """The brake of a scenario (``--set brake.kind=friction``).

    Attributes:
        kind: ``viscous`` (the paper's, b_max from the walker's
            MJCF) or ``friction`` (an electromagnetic brake of ``torque_max``).
        torque_max: friction brake capacity per wheel [N m].
        time_constant: actuator lag of either kind [s] (0: the paper's instantaneous brake).
    """

    kind: str = "viscous"
    torque_max: float = 1.0
    time_constant: float = 0.0

    def __post_init__(self) -> None:
        one_of("brake", "kind", self.kind, BRAKE_KINDS)
        in_range("brake", "torque_max", self.torque_max, 0.0, MAX_BRAKE_TORQUE, "N m")
        # Every kind validates its own parameters; the fields of the kinds not chosen must be
        # valid too, so that switching kind with --set never meets a bad value left behind.
        for kind in BRAKE_KINDS.values():
            kind.from_spec(self, 1.0)

    def model(self, b_max: float) -> BrakeModel:
        """The brake model on a walker whose viscous damper gain is ``b_max`` [N m s/rad]."""
        return BRAKE_KINDS[self.kind].from_spec(self, b_max)
