"""The controller interface: what a brake guidance sees each tick and what it returns.

A controller is made once per run by a *factory*, ``factory(context) -> controller``, from a
:class:`ControllerContext` (the path, the walker's parameters, the brake model, the control
period, the encoder speed resolution, a seeded random generator and the controller's own
parameters). Each tick it receives an :class:`Observation` of what the walker itself knows
(localisation and estimates, never the plant's truth unless the run's estimator is ``oracle``)
and returns the two brake levels in [0, 1]: a ``(level_left, level_right)`` tuple or a
:class:`BrakeAction` (with a holding-brake flag and per-tick diagnostics). ``reset()`` is
optional. The on-board safety monitor stays between every controller and the brakes.

A controller class may also offer the vectorised form, a classmethod
``step_batch(controllers, obs: BatchObservation) -> BatchAction`` (:class:`BatchController`):
one call for many walkers' controllers of that class, each field of the observation and of the
action an (N,) array. The batched engine (``friwalk_mj.batch``) calls it for all the walkers
whose controllers have it, when they are at least the class's ``batch_from`` (the fewest
walkers for which the class measured its vectorised form faster than their scalar steps inside
the engine; default 1; None: at no size, because the engine's per-walker conversions alone cost
more than the scalar step, and the form serves callers that hold arrays already); fewer run
their scalar steps, with the same results; every
other controller runs its scalar ``step`` per walker. The
vectorised form must give, walker by walker, what ``step`` gives (tested for each built-in to
1e-9), update each controller's state as ``step`` would, and leave every state as it was when
it raises (the engine then runs the walkers' ``step`` one by one to find whose it was).

Built-in controllers: ``paper`` (``controllers.guidance.PaperController``), ``bangbang``
(``controllers.bangbang.BangBangController``) and ``none`` (:class:`Released`).
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple, Protocol

import numpy as np

from friwalk_mj.controllers.brakes import BrakeModel
from friwalk_mj.controllers.path import Path
from friwalk_mj.controllers.walker import WalkerParams

__all__ = [
    "BatchAction",
    "BatchController",
    "BatchObservation",
    "BrakeAction",
    "Controller",
    "ControllerContext",
    "ControllerError",
    "ControllerFactory",
    "Observation",
    "Released",
    "as_action",
    "batch_from",
    "batch_step",
]


class Observation(NamedTuple):
    """What the walker knows at one control tick (estimates, not the plant's truth).

    t [s]; x, y [m], theta [rad]: the localisation the monitor accepted (or dead reckoning);
    wheel_speed_left/right [rad/s] and tau_h_left/right [N m]: the estimator's wheel speeds and
    human wheel torques; v [m/s], omega [rad/s]: the body velocities of those wheel speeds;
    s [m], l [m], theta_tilde [rad]: the Frenet errors of the pose against the closest path
    point (l > 0 left of the path), curvature [1/m]: the path's curvature there;
    path_length [m]: the path's length (s runs from 0 to it);
    tau_g_left/right [N m]: the wheel torques of gravity on a slope, as the estimator sees them
    (zero for an estimator that assumes a level floor): the thrust the brakes work against is
    tau_h + tau_g; slip: the estimator finds the wheels slipping on the floor (a brake then
    skids the wheel instead of steering the walker).
    """

    t: float
    x: float
    y: float
    theta: float
    wheel_speed_left: float
    wheel_speed_right: float
    tau_h_left: float
    tau_h_right: float
    v: float
    omega: float
    s: float
    l: float
    theta_tilde: float
    curvature: float
    path_length: float
    tau_g_left: float = 0.0
    tau_g_right: float = 0.0
    slip: bool = False


class BrakeAction(NamedTuple):
    """A controller's command: levels in [0, 1], the holding brake, and diagnostics to record."""

    level_left: float
    level_right: float
    hold: bool = False
    diagnostics: Mapping[str, float] | None = None


@dataclass(frozen=True)
class ControllerContext:
    """What a controller's factory receives, once per run.

    Attributes:
        name: the controller's name as the scenario gives it (``paper``, ``pkg.mod:make``...).
        path: the path to follow.
        walker: the nominal walker's parameters (what the walker's computer knows).
        brake: the brake model (what a level means).
        dt: control period [s].
        speed_resolution: one encoder count per control period [rad/s]: below it a wheel
            counts as at rest.
        rng: a random generator derived from the scenario's seed, the controller's own.
        params: the controller's parameters: the scenario's ``guidance`` for ``paper``, its
            ``bangbang`` for ``bangbang``, its ``controller_params`` mapping for a user's own.
    """

    name: str
    path: Path
    walker: WalkerParams
    brake: BrakeModel
    dt: float
    speed_resolution: float
    rng: np.random.Generator
    params: Any


class Controller(Protocol):
    """A brake guidance: ``step`` once per control tick (``reset`` is optional)."""

    def step(self, obs: Observation) -> BrakeAction | tuple[float, float]: ...


ControllerFactory = Callable[[ControllerContext], Controller]


class BatchObservation(NamedTuple):
    """The :class:`Observation` fields of N walkers at one tick, each an (N,) array (float64;
    ``slip`` bool), walker k's in element k."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    wheel_speed_left: np.ndarray
    wheel_speed_right: np.ndarray
    tau_h_left: np.ndarray
    tau_h_right: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    s: np.ndarray
    l: np.ndarray
    theta_tilde: np.ndarray
    curvature: np.ndarray
    path_length: np.ndarray
    tau_g_left: np.ndarray
    tau_g_right: np.ndarray
    slip: np.ndarray

    @classmethod
    def stack(cls, observations: Sequence[Observation]) -> BatchObservation:
        """The observations of N walkers as columns (values copied exactly)."""
        columns = np.array(observations, dtype=float).T.reshape(len(Observation._fields), -1)
        return cls._make([*columns[:-1], columns[-1] != 0.0])


class BatchAction(NamedTuple):
    """N walkers' commands: levels [0, 1], holding brakes (bool) and the diagnostics, each an
    (N,) array."""

    level_left: np.ndarray
    level_right: np.ndarray
    hold: np.ndarray
    diagnostics: Mapping[str, np.ndarray]

    def actions(self) -> list[BrakeAction]:
        """Walker by walker, the :class:`BrakeAction` the scalar ``step`` returns (diagnostics
        None when there are none)."""
        names = tuple(self.diagnostics)
        levels = zip(
            self.level_left.tolist(), self.level_right.tolist(), self.hold.tolist(), strict=True
        )
        if not names:
            return [BrakeAction(left, right, bool(hold)) for left, right, hold in levels]
        rows = zip(*(self.diagnostics[k].tolist() for k in names), strict=True)
        return [
            BrakeAction(left, right, bool(hold), dict(zip(names, row, strict=True)))
            for (left, right, hold), row in zip(levels, rows, strict=True)
        ]


class BatchController(Protocol):
    """A controller class with the vectorised form of ``step`` (module docstring); it may
    also set ``batch_from``, the fewest walkers worth one ``step_batch`` call in the engine
    (default 1; None: none)."""

    @classmethod
    def step_batch(
        cls, controllers: Sequence[BatchController], obs: BatchObservation
    ) -> BatchAction: ...


def batch_step(obj: object, method: str = "step_batch") -> Callable[..., Any] | None:
    """The vectorised form ``method`` of the object's class (a controller's, an estimator's, a
    person's ``step_batch``, the sensors' ``read_batch``), or None: scalar only, or this object
    not (its ``batchable`` False: a person whose perception errors or gait the vectorised form
    does not compute)."""
    step = getattr(type(obj), method, None)
    return step if callable(step) and getattr(obj, "batchable", True) else None


def batch_from(controller: object) -> int | None:
    """The fewest walkers for which the engine calls the class's ``step_batch`` (module
    docstring): its ``batch_from``, default 1, None for never.

    Raises:
        ControllerError: ``batch_from`` is not None or a whole number >= 1.
    """
    value = getattr(type(controller), "batch_from", 1)
    if value is None:
        return None
    try:
        count = None if isinstance(value, bool) else operator.index(value)
    except TypeError:
        count = None
    if count is None or count < 1:
        raise ControllerError(
            f"{type(controller).__name__}.batch_from must be None or an integer >= 1, got {value!r}"
        )
    return count


class ControllerError(RuntimeError):
    """A controller returned something that is not a brake command, or raised."""


def as_action(name: str, obs: Observation, out: object) -> BrakeAction:
    """The controller ``name``'s output at ``obs`` as a checked :class:`BrakeAction`, its
    diagnostics too (each a number with a text name), every tick.

    Raises:
        ControllerError: naming the controller and the tick, for anything but two levels in
            [0, 1] (NaN is not), or diagnostics that are not numbers.
    """
    if type(out) is BrakeAction:
        action = out
    elif isinstance(out, tuple | list) and len(out) == 2:
        action = BrakeAction(out[0], out[1])
    elif isinstance(out, np.ndarray) and out.shape == (2,):  # a policy's action, say
        left, right = out.tolist()
        action = BrakeAction(left, right)
    else:
        raise ControllerError(
            f"controller {name!r} at t = {obs.t:.2f} s returned {out!r}; return "
            "(level_left, level_right), an array of the two, or a BrakeAction"
        )
    try:  # plain comparisons (NaN fails them, text raises): the per-tick hot path
        valid = 0.0 <= action.level_left <= 1.0 and 0.0 <= action.level_right <= 1.0
    except TypeError:
        valid = False
    if not valid:
        raise ControllerError(
            f"controller {name!r} at t = {obs.t:.2f} s returned levels "
            f"({action.level_left!r}, {action.level_right!r}); levels lie in [0, 1]"
        )
    if action.diagnostics:
        for key, value in action.diagnostics.items():
            if (
                not isinstance(key, str)
                or isinstance(value, bool)
                or not isinstance(value, int | float)
            ):
                raise ControllerError(
                    f"controller {name!r} at t = {obs.t:.2f} s: diagnostic {key!r} = {value!r} "
                    "is not a number"
                )
    return action


class Released:
    """The controller ``none``: both brakes released, always (the unguided baseline)."""

    batch_from: ClassVar[int | None] = None
    """Never in the engine: its scalar step costs 1-2 us per walker-tick there, its vectorised
    form with the engine's conversions 4 us at 32 and 128 walkers (``bench_batch``'s clock on
    ``_decide``)."""

    def __init__(self, context: ControllerContext) -> None:
        self.context = context

    def step(self, obs: Observation) -> BrakeAction:
        return RELEASED

    @classmethod
    def step_batch(cls, controllers: Sequence[Released], obs: BatchObservation) -> BatchAction:
        zeros = np.zeros(len(controllers))
        return BatchAction(zeros, zeros.copy(), np.zeros(len(controllers), dtype=bool), {})


RELEASED = BrakeAction(0.0, 0.0)
