"""A bang-bang hybrid brake guidance (docs/method.md, section 12): one rear wheel fully braked
or none, decided by a small automaton on the pose alone.

After the hybrid path following of Andreetto, Divan, Fontanelli and Palopoli (IROS 2016 and the
later journal version): one wheel braked at a time turns the walker on a fixed radius, an
automaton decides when. It needs no estimate of the person's push, only the localisation: that
is its appeal. Two independent hysteresis bands keep it from chattering, one on the lateral
distance (which phase) and one on the heading error (which brake), and a brake state lasts at
least ``dwell_time``.

Phases, on the Frenet errors (l, θ̃) of the pose against the closest path point:

- ``approach`` (entered when |l| > ``approach_distance``, left when |l| < ``follow_distance``):
  steer towards the path at a fixed angle, the desired heading offset δ = −sgn(l) ψ_a;
- ``follow``: a proportional approach angle, δ = −ψ_f clip(l / d_f, −1, 1), zero on the path.

The heading error e = wrap(θ̃ − δ) decides the brake: e > e_on (heading too far left) brakes the
right wheel, e < −e_on the left one; a braked wheel is released when the error is back within
e_off. At rest (|v| below ``min_speed``) nothing is braked: a walker at rest cannot be steered.

Default thresholds, from the walker rather than from the scenarios:

- with one wheel at full brake the walker turns at about 0.4 rad/s at 0.6 m/s (measured on the
  MuJoCo walker with the paper's viscous brake: a radius of about 1.5 m), so a 45° approach
  (ψ_a = π/4) takes about 2 s to set up and 1.5 (1 − cos 45°) = 0.44 m of lateral travel to
  take out again: the approach phase ends at d_f = 0.25 m, the follow phase starts braking back
  before the path is crossed, and a walker is in the approach phase only beyond
  ``approach_distance`` = 0.5 m, half the 1 m of the paper's tunnel (V <= T_d = 0.5 at θ̃ = 0);
- e_on = 0.15 rad is well above the heading noise of a localisation fix (a few 0.01 rad) and
  e_off = 0.03 rad keeps a braked wheel on until the turn is nearly done;
- ``dwell_time`` = 0.3 s: at 0.4 rad/s a brake state turns the walker by at least 0.12 rad, about
  one hysteresis band, and pulses closer than a quarter of a second are one sensation to the
  hands (the metrics' intervention gap): the person feels episodes, not a buzz.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from friwalk_mj.controllers.angles import wrap_angle, wrap_angles_exact
from friwalk_mj.controllers.interface import (
    BatchAction,
    BatchObservation,
    BrakeAction,
    ControllerContext,
    Observation,
)
from friwalk_mj.controllers.validation import InvalidParameter, each, positive, within

FOLLOW, APPROACH = 0, 1
NONE, LEFT, RIGHT = 0, -1, 1


# Ranges of BangBangParams: distances within a corridor's or a room's size, angles within a
# quarter or a half turn, a dwell of at most a minute, a speed threshold below a brisk walk.
_LIMITS = {
    "approach_distance": (0.0, 10.0, "m"),
    "follow_distance": (0.0, 10.0, "m"),
    "approach_angle": (0.0, math.pi / 2, "rad"),
    "follow_angle": (0.0, math.pi / 2, "rad"),
    "heading_on": (0.0, math.pi, "rad"),
    "heading_off": (0.0, math.pi, "rad"),
    "dwell_time": (0.0, 60.0, "s"),
    "brake_level": (0.0, 1.0, ""),
    "min_speed": (0.0, 3.0, "m/s"),
}


@dataclass(frozen=True)
class BangBangParams:
    """Thresholds of the bang-bang automaton (module docstring).

    Attributes:
        approach_distance: |l| beyond which the approach phase starts [m].
        follow_distance: |l| below which the follow phase starts again, and the scale of its
            proportional approach angle [m].
        approach_angle: heading offset towards the path in the approach phase [rad].
        follow_angle: largest heading offset towards the path in the follow phase [rad].
        heading_on: heading error beyond which a wheel is braked [rad].
        heading_off: heading error within which the braked wheel is released [rad].
        dwell_time: shortest time between two changes of the brakes [s].
        brake_level: the level of the braked wheel, in (0, 1] (1: fully braked).
        min_speed: below this forward speed nothing is braked [m/s].
    """

    approach_distance: float = 0.5
    follow_distance: float = 0.25
    approach_angle: float = math.pi / 4
    follow_angle: float = 0.3
    heading_on: float = 0.15
    heading_off: float = 0.03
    dwell_time: float = 0.3
    brake_level: float = 1.0
    min_speed: float = 0.05

    def __post_init__(self) -> None:
        each(
            "bangbang",
            positive,
            self,
            "approach_distance",
            "follow_distance",
            "heading_on",
            "dwell_time",
            "min_speed",
        )
        within("bangbang", self, _LIMITS)
        if not self.follow_distance < self.approach_distance:
            raise InvalidParameter(
                "bangbang.follow_distance must be below bangbang.approach_distance (the "
                f"hysteresis band), got {self.follow_distance!r} >= {self.approach_distance!r}"
            )
        if not self.heading_off < self.heading_on:
            raise InvalidParameter(
                "bangbang.heading_off must be below bangbang.heading_on (the hysteresis band), "
                f"got {self.heading_off!r} >= {self.heading_on!r}"
            )
        if not self.brake_level > 0.0:
            raise InvalidParameter(f"bangbang.brake_level must be > 0, got {self.brake_level!r}")


class BangBangController:
    """The bang-bang hybrid guidance (``bangbang``); ``context.params`` is its
    :class:`BangBangParams`. Diagnostics: ``phase`` (0 follow, 1 approach), ``brake`` (-1 left,
    0 none, 1 right), ``heading_error`` e [rad] and ``switches`` (brake changes so far)."""

    batch_from: ClassVar[int | None] = None
    """Never in the engine: inside the batched loop its scalar steps cost 2.2-2.9 us per
    walker-tick, its vectorised form 17, 7.7 and 5.9 us at 8, 32 and 128 walkers (the engine's
    per-walker conversions alone exceed the scalar step). The form serves callers that hold
    arrays already."""

    def __init__(self, context: ControllerContext) -> None:
        if not isinstance(context.params, BangBangParams):
            raise InvalidParameter(
                f"the bangbang controller needs BangBangParams, got {type(context.params).__name__}"
            )
        self.params = context.params
        p = self.params
        # The thresholds in the order step_batch takes them (params are frozen).
        self._thresholds = (
            p.approach_distance, p.follow_distance, p.approach_angle, p.follow_angle,
            p.heading_on, p.heading_off, p.dwell_time, p.brake_level, p.min_speed,
        )  # fmt: skip
        self.reset()

    def reset(self) -> None:
        self.phase = FOLLOW
        self.brake = NONE
        self.last_switch = -math.inf
        self.switches = 0

    def _desired_offset(self, l: float) -> float:
        p = self.params
        if self.phase == APPROACH:
            return -math.copysign(p.approach_angle, l)
        return -p.follow_angle * min(max(l / p.follow_distance, -1.0), 1.0)

    def step(self, obs: Observation) -> BrakeAction:
        p = self.params
        l = obs.l
        if self.phase == FOLLOW and abs(l) > p.approach_distance:
            self.phase = APPROACH
        elif self.phase == APPROACH and abs(l) < p.follow_distance:
            self.phase = FOLLOW
        error = wrap_angle(obs.theta_tilde - self._desired_offset(l))
        wanted = self.brake
        if obs.v < p.min_speed:
            wanted = NONE
        elif self.brake == NONE:
            if error > p.heading_on:
                wanted = RIGHT
            elif error < -p.heading_on:
                wanted = LEFT
        elif self.brake == RIGHT and error < p.heading_off:
            wanted = NONE
        elif self.brake == LEFT and error > -p.heading_off:
            wanted = NONE
        if wanted != self.brake and (
            obs.t - self.last_switch >= p.dwell_time - 1e-9 or obs.v < p.min_speed
        ):
            self.brake, self.last_switch = wanted, obs.t
            self.switches += 1
        level = p.brake_level
        return BrakeAction(
            level if self.brake == LEFT else 0.0,
            level if self.brake == RIGHT else 0.0,
            False,
            {
                "phase": float(self.phase),
                "brake": float(self.brake),
                "heading_error": error,
                "switches": float(self.switches),
            },
        )

    @classmethod
    def step_batch(
        cls, controllers: Sequence[BangBangController], obs: BatchObservation
    ) -> BatchAction:
        """:meth:`step` for N controllers at once (``controllers.interface.BatchController``):
        the same automaton on (N,) arrays, each walker with its own thresholds; the heading
        error is wrapped as :func:`wrap_angle` wraps a float (``wrap_angles_exact``), and the
        controllers' states are written back only once all of it is computed."""
        (approach, follow, approach_angle, follow_angle, on, off, dwell, level, min_speed) = (
            np.array([c._thresholds for c in controllers]).T
        )
        state = np.array([(c.phase, c.brake, c.last_switch, c.switches) for c in controllers])
        phase, brake = state[:, 0].astype(np.int64), state[:, 1].astype(np.int64)
        last_switch, switches = state[:, 2], state[:, 3].astype(np.int64)
        l, distance = obs.l, np.abs(obs.l)
        phase = np.where(
            (phase == FOLLOW) & (distance > approach),
            APPROACH,
            np.where((phase == APPROACH) & (distance < follow), FOLLOW, phase),
        )
        offset = np.where(
            phase == APPROACH,
            -np.copysign(approach_angle, l),
            -follow_angle * np.clip(l / follow, -1.0, 1.0),
        )
        error = wrap_angles_exact(obs.theta_tilde - offset)
        slow = obs.v < min_speed
        wanted = np.where(
            brake == NONE,
            np.where(error > on, RIGHT, np.where(error < -on, LEFT, NONE)),
            np.where(
                ((brake == RIGHT) & (error < off)) | ((brake == LEFT) & (error > -off)),
                NONE,
                brake,
            ),
        )
        wanted = np.where(slow, NONE, wanted)
        switch = (wanted != brake) & ((obs.t - last_switch >= dwell - 1e-9) | slow)
        brake = np.where(switch, wanted, brake)
        last_switch = np.where(switch, obs.t, last_switch)
        switches = switches + switch
        for c, p, b, s, n in zip(
            controllers,
            phase.tolist(),
            brake.tolist(),
            last_switch.tolist(),
            switches.tolist(),
            strict=True,
        ):
            c.phase, c.brake, c.last_switch, c.switches = p, b, s, n
        zero = np.zeros(len(controllers))
        return BatchAction(
            np.where(brake == LEFT, level, zero),
            np.where(brake == RIGHT, level, zero),
            np.zeros(len(controllers), dtype=bool),
            {
                "phase": phase.astype(float),
                "brake": brake.astype(float),
                "heading_error": error,
                "switches": switches.astype(float),
            },
        )
