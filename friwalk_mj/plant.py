"""The plant interface shared by the ideal unicycle and the MuJoCo walker.

A plant holds its inputs (brake command, handle forces) until they are changed and advances
the physics a whole number of physics steps at a time. The closed loop (``friwalk_mj.loop``)
only talks to this interface, so every scenario runs unchanged on either plant. Both plants
realise the same brake model (``controllers.brakes``), including its actuator lag
(:class:`BrakeLag`), and raise :class:`PhysicsError` when the simulation breaks down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

from friwalk_mj.controllers.brakes import BrakeModel
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.controllers.walker import WalkerParams


class PhysicsError(RuntimeError):
    """The simulation broke down: a MuJoCo warning, a non-finite state, or a tipped walker."""


class Pose(NamedTuple):
    """Planar pose of the rear-axle mid-point: x, y [m], theta = yaw from world x [rad]."""

    x: float
    y: float
    theta: float


@dataclass(frozen=True)
class BrakeCommand:
    """What the brake electronics receive for one control period.

    Attributes:
        level_left, level_right: normalised brake levels in [0, 1]. For the viscous brake
            (the paper's eq. 9) level = b^b / b_max, so the torque is -level * b_max * wheel speed.
        hold: engage the holding brake on both wheels (the stop-and-release policy).
    """

    level_left: float = 0.0
    level_right: float = 0.0
    hold: bool = False

    def __post_init__(self) -> None:
        for name in ("level_left", "level_right"):
            value = getattr(self, name)
            if not (0.0 <= value <= 1.0):  # also rejects NaN
                raise InvalidParameter(f"BrakeCommand.{name} must lie in [0, 1], got {value!r}")


class HandleForces(NamedTuple):
    """The person's forces on the walker at the left and right handle sites.

    Each is (F_x, F_y) [N] in the walker's body frame (x forward, y left). ``down`` is the
    vertical load the person puts on each handle by leaning on it [N, >= 0]: it does no work in
    the planar motion (no wheel torque, docs/method.md 2.3) but loads the rear wheels, which is what keeps
    them from slipping and the walker from pitching under a strong horizontal push. The ideal
    plant, which has no pitch or contact, ignores it.
    """

    left: tuple[float, float] = (0.0, 0.0)
    right: tuple[float, float] = (0.0, 0.0)
    down: float = 0.0


class GroundTruth(NamedTuple):
    """What the simulator knows and a real walker would not (apart from what sensors measure).

    Attributes:
        t: simulated time [s].
        pose: pose of the rear-axle mid-point.
        v: forward speed of the axle mid-point in the body frame [m/s].
        omega: yaw rate [rad/s].
        wheel_angle_left, wheel_angle_right: rear wheel angles [rad].
        wheel_speed_left, wheel_speed_right: rear wheel speeds [rad/s].
        tau_h_left, tau_h_right: human torques on the wheels from the handle forces (docs/method.md, 2.3) [N m].
        tau_b_left, tau_b_right: brake torques actually applied [N m].
        brake_level_left, brake_level_right: the levels the brakes have reached, after the
            actuator lag, at the end of the last physics step (what the brake drivers report).
        lateral_slip: sideways speed of the axle mid-point in the body frame [m/s]
            (zero by construction in the ideal plant).
        slip_left, slip_right: speed of each rear wheel's contact point over the floor, the
            wheel's material point under its hub [m/s] (tangential; zero for a wheel that
            rolls without slipping, so always zero in the ideal plant).
        caster_swivel_left, caster_swivel_right: each front caster's swivel angle about its
            vertical axis, 0 with the wheel trailing straight behind, > 0 turned left [rad]
            (always zero in the ideal plant, which has no casters).
        rear_load_left, rear_load_right: the floor's normal force on each rear wheel [N] (0
            while the wheel is off the floor; NaN in the ideal plant, which has no contacts).
    """

    t: float
    pose: Pose
    v: float
    omega: float
    wheel_angle_left: float
    wheel_angle_right: float
    wheel_speed_left: float
    wheel_speed_right: float
    tau_h_left: float
    tau_h_right: float
    tau_b_left: float
    tau_b_right: float
    brake_level_left: float = 0.0
    brake_level_right: float = 0.0
    lateral_slip: float = 0.0
    slip_left: float = 0.0
    slip_right: float = 0.0
    caster_swivel_left: float = 0.0
    caster_swivel_right: float = 0.0
    rear_load_left: float = math.nan
    rear_load_right: float = math.nan


@runtime_checkable
class Plant(Protocol):
    """A walker that can be braked and pushed. Implemented by ``UnicyclePlant`` and ``MujocoPlant``."""

    @property
    def params(self) -> WalkerParams:
        """The walker's physical parameters (r, d, b_w, b_max, inertias)."""
        ...

    @property
    def physics_step(self) -> float:
        """Integration step [s]; the control period must be a whole multiple of it."""
        ...

    @property
    def brake(self) -> BrakeModel:
        """The brake model (what ``BrakeCommand.level`` means)."""
        ...

    def reset(self, pose: Pose) -> None:
        """Place the walker at rest at ``pose``, time 0, inputs zero."""
        ...

    def set_brakes(self, command: BrakeCommand) -> None:
        """Hold this brake command until the next call."""
        ...

    def apply_handle_forces(self, forces: HandleForces) -> None:
        """Hold these handle forces until the next call."""
        ...

    def advance(self, n_steps: int) -> None:
        """Integrate ``n_steps`` physics steps with the held inputs.

        Raises:
            PhysicsError: the simulation broke down (naming the simulated time and why).
        """
        ...

    def truth(self) -> GroundTruth:
        """The current state, copied (safe to store)."""
        ...


def substeps(control_period: float, physics_step: float) -> int:
    """Physics steps per control period; InvalidParameter unless the ratio is a whole number."""
    ratio = control_period / physics_step
    n = round(ratio) if math.isfinite(ratio) else 0
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise InvalidParameter(
            f"control period {control_period} s is not a whole multiple of the physics step "
            f"{physics_step} s (ratio {ratio:.6g})"
        )
    return n


class BrakeLag:
    """The first-order response of the applied brake levels to the commanded ones.

    tau_b lambda' = lambda_c - lambda with the brake's ``time_constant`` tau_b, solved exactly
    over each physics step h of the commanded level held: lambda(t + h) = lambda_c +
    (lambda(t) - lambda_c) e^(-h / tau_b). A plant holds over each physics step the *mean* of
    lambda over that step, lambda_c + (lambda(t) - lambda_c) (tau_b / h) (1 - e^(-h / tau_b)), so
    the brake's impulse is exact whatever h. With tau_b = 0 the applied level is the command.
    Both plants use this one discretisation, so they realise the same brake.
    """

    def __init__(self, time_constant: float, physics_step: float) -> None:
        self.time_constant = time_constant
        self.instant = time_constant == 0.0
        if self.instant:
            self._decay = self._mean = 0.0
        else:
            x = physics_step / time_constant
            self._decay = math.exp(-x)
            self._mean = -math.expm1(-x) / x
        self.levels = (0.0, 0.0)

    def reset(self) -> None:
        """Both brakes released."""
        self.levels = (0.0, 0.0)

    def step(self, command: tuple[float, float]) -> tuple[float, float]:
        """Advance one physics step under ``command``; returns the levels to hold over it."""
        if self.instant:
            self.levels = command
            return command
        (c_l, c_r), (a_l, a_r) = command, self.levels
        self.levels = (c_l + (a_l - c_l) * self._decay, c_r + (a_r - c_r) * self._decay)
        return c_l + (a_l - c_l) * self._mean, c_r + (a_r - c_r) * self._mean


class BrakeActuator(Protocol):
    """How one brake kind acts on one plant (``MujocoPlant``'s actuations, ``UnicyclePlant``'s
    laws): the levels it chases under a command, its holding lock, and the levels to apply."""

    def targets(self, command: BrakeCommand) -> tuple[float, float]: ...

    def hold(self, engage: bool) -> None: ...

    def apply(self, levels: tuple[float, float]) -> None: ...


class BrakeDriver:
    """A plant's brake electronics: the command it holds, the lag, and the brake kind's actuator.

    Without a lag the command's levels are applied once, when it arrives; with one, the plant
    calls :meth:`step` before each physics step.
    """

    def __init__(self, actuator: BrakeActuator, time_constant: float, physics_step: float) -> None:
        self._actuator = actuator
        self._lag = BrakeLag(time_constant, physics_step)
        self.instant = self._lag.instant
        self._targets = (0.0, 0.0)

    @property
    def levels(self) -> tuple[float, float]:
        """The levels the brakes have reached (``BrakeLag.levels``)."""
        return self._lag.levels

    def reset(self) -> None:
        """Both brakes released, the command cleared."""
        self._lag.reset()
        self._targets = (0.0, 0.0)

    def command(self, command: BrakeCommand) -> None:
        """Hold ``command`` from now on (the lock engages or releases at once)."""
        self._targets = self._actuator.targets(command)
        self._actuator.hold(command.hold)
        if self.instant:
            self._actuator.apply(self._lag.step(self._targets))

    def step(self) -> None:
        """Advance the lag by one physics step and apply its level (lagged brakes only)."""
        self._actuator.apply(self._lag.step(self._targets))
