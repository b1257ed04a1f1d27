"""The ideal unicycle plant: the paper's model (eqs. 1, 2, 8, 9) with wheel-spin inertia.

State (x, y, theta, alpha_l, alpha_r, alpha_l', alpha_r'). No slip, so (v, omega) follow from the
wheel speeds: v = r (alpha_r' + alpha_l')/2, omega = r (alpha_r' - alpha_l')/d. The dynamics are
the wheel-coordinate form (docs/method.md, 2.2) with the centre of mass a distance ``a`` ahead of the axle
mid-point (the exact planar equations of docs/method.md, 2.1, premultiplied by the transposed wheel Jacobian;
the paper's a = 0 drops the extra terms):

    M q'' = P + tau^b,   P = tau^h - b_w q' + c + Q_g,
    c = m_body a omega r [omega/2 + v/d, omega/2 - v/d]^T,

with M = ``WalkerParams.wheel_mass_matrix`` (it contains m = m_body + 2 J_w/r^2 and
J = J_body + J_w d^2/(2 r^2)). Q_g is the slope (``WalkerSpec.slope``): the force
F = m_body g sin(slope) along world +x on the centre of mass, in the body frame
(F_x, F_y) = F (cos theta, -sin theta) at (a, 0), i.e. by virtual power
Q_g = [F_x r/2 - F_y a r/d, F_x r/2 + F_y a r/d] (its yaw moment about the axle is a F_y). A
payload (``WalkerSpec.payload_*``) is added to ``params`` by
:func:`friwalk_mj.walker_spec.with_payload` (point mass; the same as MuJoCo compiles). The front
casters' spin and swivel inertia are neglected. Integration: classical RK4 at ``physics_step``
(the MJCF's timestep, the same as MuJoCo's), inputs held over each physics step.

Each brake model kind has its law here (:data:`LAWS`, keyed by the model's type), applied at the
level of :class:`~friwalk_mj.plant.BrakeLag` (the command itself without a lag):

Viscous brake (:class:`ViscousLaw`, the paper's eq. 9): tau^b = -level b_max q'. Its holding
brake (``hold``) is the static branch with c^b = 1 as an ideal lock: the wheels are locked at once (q' = 0; the kinetic
energy at that instant is lost) and the reported brake torque is the one that cancels P.

Friction brake (:class:`FrictionLaw`), capacity C = level torque_max (level 1 on both when
``hold``), with stiction done as a per-wheel stick/slip mode, fixed over each RK4 step:

- a slipping wheel (q'_i != 0) gets tau^b_i = -C_i sgn(q'_i);
- a stuck wheel (q'_i = 0 exactly) has q''_i = 0, and its brake supplies whatever that takes:
  both stuck, tau^b = -P; left stuck, right free, M_12 q''_r = P_l + tau^b_l and
  M_22 q''_r = P_r + tau^b_r, so tau^b_l = M_12 q''_r - P_l (mirror for the right). With one wheel
  stuck the walker pivots about it: v = omega d/2 (right free), and c loads only the stuck wheel
  (c_l = m_body a r omega^2, c_r = 0);
- the mode of the wheels at rest is the unique solution of the Coulomb problem: the accelerations
  minimise (1/2) q''^T M q'' - F^T q'' + sum_(i at rest) C_i |q''_i| (F = P plus the slipping
  wheels' torques), a strictly convex problem since M is positive definite. Its optimality
  conditions are "stuck with |tau^b_i| <= C_i" or "starting with q''_i of the sign assumed and
  tau^b_i = -C_i sgn(q''_i)"; the plant enumerates the at most 9 combinations and takes the
  consistent one (stuck preferred on a tie within 1e-12 relative);
- re-stick: when a slipping wheel's speed changes sign within a step, the step is cut at the
  crossing (linear interpolation of the speed over the step), that wheel's speed is set to exactly
  0 and the mode is re-solved for the rest of the step.

So a wheel held within its capacity has speed exactly 0 and a constant brake torque from tick to
tick (no chattering), and a slipping wheel's brake torque is exactly the capacity.
``GroundTruth.tau_b`` reports the torque of the current mode.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import NamedTuple

from friwalk_mj.controllers.angles import wrap_angle
from friwalk_mj.controllers.brakes import BrakeModel, FrictionBrake, ViscousBrake
from friwalk_mj.controllers.validation import InvalidParameter, positive
from friwalk_mj.controllers.walker import (
    WalkerParams,
    centre_of_mass_torques,
    handle_forces_to_wheel_torques,
)
from friwalk_mj.plant import (
    BrakeCommand,
    BrakeDriver,
    GroundTruth,
    HandleForces,
    PhysicsError,
    Pose,
)
from friwalk_mj.walker_spec import GRAVITY, WalkerSpec, with_payload

# Relative tolerance of "within capacity" for a stuck wheel (round-off of the 2x2 solve).
_STICK_RTOL = 1e-12
# Most stick events handled within one physics step (two wheels, each may stick once).
_MAX_EVENTS = 4

# A mode: for each wheel, None = stuck, else the slip direction +1.0 / -1.0.
_Mode = tuple[float | None, float | None]
# Wheel accelerations (q''_l, q''_r) [rad/s^2] at (theta, q'_l, q'_r).
_Accelerations = Callable[[float, float, float], tuple[float, float]]


class UnicycleState(NamedTuple):
    """x, y [m], theta [rad] (unwrapped), wheel angles [rad] and speeds [rad/s]."""

    x: float
    y: float
    theta: float
    angle_left: float
    angle_right: float
    speed_left: float
    speed_right: float


class UnicyclePlant:
    """The paper's walker model as a ``Plant``."""

    def __init__(
        self,
        params: WalkerParams,
        physics_step: float,
        brake: BrakeModel | None = None,
        walker: WalkerSpec | None = None,
    ) -> None:
        """The ideal walker.

        Args:
            params: the plain walker (e.g. ``walker_params(WalkerSpec())``), without the payload:
                the walker spec's payload is added here (``params`` then reports it).
            physics_step: RK4 step [s]: the MJCF's timestep (``friwalk_mj.model.physics_step``).
            brake: brake model; None = viscous with ``params.b_max``. A viscous model's b_max
                replaces ``params.b_max``.
            walker: payload and slope (floor friction does not enter: no slip here).

        Raises:
            InvalidParameter: a bad physics step, or a brake model kind without a law here.
        """
        positive("unicycle", "physics_step", physics_step)
        self._walker = walker if walker is not None else WalkerSpec()
        params = with_payload(params, self._walker)
        if brake is None:
            brake = ViscousBrake(b_max=params.b_max)
        elif isinstance(brake, ViscousBrake) and brake.b_max != params.b_max:
            params = dataclasses.replace(params, b_max=brake.b_max)
        try:
            law = LAWS[type(brake)]
        except KeyError:
            raise InvalidParameter(
                f"no unicycle law for brake model {type(brake).__name__}"
            ) from None
        self._brake = brake
        self._params = params
        self._h = physics_step
        m = params.wheel_mass_matrix
        self.m11, self.m12, self.m22 = float(m[0, 0]), float(m[0, 1]), float(m[1, 1])
        det = self.m11 * self.m22 - self.m12 * self.m12
        self.i11, self.i12, self.i22 = self.m22 / det, -self.m12 / det, self.m11 / det
        self._slope_force = params.m_body * GRAVITY * math.sin(self._walker.slope)
        self._law: ViscousLaw | FrictionLaw = law(brake, self)  # type: ignore[arg-type]
        self._driver = BrakeDriver(self._law, brake.time_constant, physics_step)
        self.reset(Pose(0.0, 0.0, 0.0))

    @property
    def params(self) -> WalkerParams:
        """The walker as simulated (payload included, the viscous brake's b_max)."""
        return self._params

    @property
    def brake(self) -> BrakeModel:
        """The brake model (what ``BrakeCommand.level`` means)."""
        return self._brake

    @property
    def walker(self) -> WalkerSpec:
        """The walker simulated."""
        return self._walker

    @property
    def physics_step(self) -> float:
        return self._h

    @property
    def state(self) -> UnicycleState:
        """The current state."""
        return self._state

    def reset(self, pose: Pose) -> None:
        self._t = 0.0
        self._state = UnicycleState(pose.x, pose.y, pose.theta, 0.0, 0.0, 0.0, 0.0)
        self._driver.reset()
        self.set_brakes(BrakeCommand())
        self._forces = HandleForces()
        self._tau_h = (0.0, 0.0)

    def set_brakes(self, command: BrakeCommand) -> None:
        self._driver.command(command)

    def apply_handle_forces(self, forces: HandleForces) -> None:
        self._forces = forces
        self._tau_h = handle_forces_to_wheel_torques(forces.left, forces.right, self._params)

    # ------------------------------------------------------------------------- dynamics

    def push(self, theta: float, w_l: float, w_r: float) -> tuple[float, float]:
        """P = tau^h - b_w q' + c + Q_g, the generalised wheel torques other than the brakes."""
        p = self._params
        r, d = p.r, p.d
        v = r * (w_r + w_l) / 2.0
        omega = r * (w_r - w_l) / d
        k = p.m_body * p.a * omega * r
        p_l = self._tau_h[0] - p.b_w * w_l + k * (omega / 2.0 + v / d)
        p_r = self._tau_h[1] - p.b_w * w_r + k * (omega / 2.0 - v / d)
        if self._slope_force != 0.0:
            f_x = self._slope_force * math.cos(theta)
            f_y = -self._slope_force * math.sin(theta)
            g_l, g_r = centre_of_mass_torques(f_x, f_y, p.a, r, d)
            p_l += g_l
            p_r += g_r
        return p_l, p_r

    def rk4(self, s: UnicycleState, h: float, accelerations: _Accelerations) -> UnicycleState:
        """One classical RK4 step of length h [s] with the wheel ``accelerations``.

        The derivative depends on (theta, q'_l, q'_r) only; each stage is written out (the
        hot path), with the same arithmetic as the textbook form.
        """
        p = self._params
        r, d = p.r, p.d
        x, y, th1, al, ar, wl1, wr1 = s
        half = 0.5 * h

        al1, ar1 = accelerations(th1, wl1, wr1)
        v1, om1 = r * (wr1 + wl1) / 2.0, r * (wr1 - wl1) / d
        th2, wl2, wr2 = th1 + half * om1, wl1 + half * al1, wr1 + half * ar1
        al2, ar2 = accelerations(th2, wl2, wr2)
        v2, om2 = r * (wr2 + wl2) / 2.0, r * (wr2 - wl2) / d
        th3, wl3, wr3 = th1 + half * om2, wl1 + half * al2, wr1 + half * ar2
        al3, ar3 = accelerations(th3, wl3, wr3)
        v3, om3 = r * (wr3 + wl3) / 2.0, r * (wr3 - wl3) / d
        th4, wl4, wr4 = th1 + h * om3, wl1 + h * al3, wr1 + h * ar3
        al4, ar4 = accelerations(th4, wl4, wr4)
        v4, om4 = r * (wr4 + wl4) / 2.0, r * (wr4 - wl4) / d

        w = h / 6.0
        cos, sin = math.cos, math.sin
        return UnicycleState(
            x + w * (v1 * cos(th1) + 2.0 * (v2 * cos(th2)) + 2.0 * (v3 * cos(th3)) + v4 * cos(th4)),
            y + w * (v1 * sin(th1) + 2.0 * (v2 * sin(th2)) + 2.0 * (v3 * sin(th3)) + v4 * sin(th4)),
            th1 + w * (om1 + 2.0 * om2 + 2.0 * om3 + om4),
            al + w * (wl1 + 2.0 * wl2 + 2.0 * wl3 + wl4),
            ar + w * (wr1 + 2.0 * wr2 + 2.0 * wr3 + wr4),
            wl1 + w * (al1 + 2.0 * al2 + 2.0 * al3 + al4),
            wr1 + w * (ar1 + 2.0 * ar2 + 2.0 * ar3 + ar4),
        )

    def advance(self, n_steps: int) -> None:
        h = self._h
        s = self._state
        law, driver = self._law, self._driver
        for _ in range(n_steps):
            if not driver.instant:
                driver.step()
            s = law.step(s, h)
        if not all(math.isfinite(value) for value in s):
            raise PhysicsError(f"unicycle state became non-finite at t = {self._t:.3f} s: {s}")
        self._state = s
        self._t += n_steps * h

    def truth(self) -> GroundTruth:
        p = self._params
        s = self._state
        w_l, w_r = s.speed_left, s.speed_right
        tau_b_l, tau_b_r = self._law.torques(s)
        levels = self._driver.levels
        return GroundTruth(
            t=self._t,
            pose=Pose(s.x, s.y, wrap_angle(s.theta)),
            v=p.r * (w_r + w_l) / 2.0,
            omega=p.r * (w_r - w_l) / p.d,
            wheel_angle_left=s.angle_left,
            wheel_angle_right=s.angle_right,
            wheel_speed_left=w_l,
            wheel_speed_right=w_r,
            tau_h_left=self._tau_h[0],
            tau_h_right=self._tau_h[1],
            tau_b_left=tau_b_l + 0.0,
            tau_b_right=tau_b_r + 0.0,
            brake_level_left=levels[0],
            brake_level_right=levels[1],
        )


class ViscousLaw:
    """The paper's viscous brake on the ideal walker, with its ideal holding lock."""

    def __init__(self, brake: ViscousBrake, plant: UnicyclePlant) -> None:
        self._plant = plant
        self._b_max = plant.params.b_max
        self._visc = (0.0, 0.0)
        self._held = False

    def targets(self, command: BrakeCommand) -> tuple[float, float]:
        return command.level_left, command.level_right

    def hold(self, engage: bool) -> None:
        self._held = engage

    def apply(self, levels: tuple[float, float]) -> None:
        self._visc = (levels[0] * self._b_max, levels[1] * self._b_max)

    def _accelerations(self, theta: float, w_l: float, w_r: float) -> tuple[float, float]:
        plant = self._plant
        p_l, p_r = plant.push(theta, w_l, w_r)
        f_l, f_r = p_l - self._visc[0] * w_l, p_r - self._visc[1] * w_r
        return plant.i11 * f_l + plant.i12 * f_r, plant.i12 * f_l + plant.i22 * f_r

    def step(self, s: UnicycleState, h: float) -> UnicycleState:
        if self._held:  # locked at once: the kinetic energy at that instant is lost
            return s._replace(speed_left=0.0, speed_right=0.0)
        return self._plant.rk4(s, h, self._accelerations)

    def torques(self, s: UnicycleState) -> tuple[float, float]:
        """-level b_max q', or while locked the torques that cancel P [N m]."""
        if self._held:
            p_l, p_r = self._plant.push(s.theta, 0.0, 0.0)
            return -p_l, -p_r
        return -self._visc[0] * s.speed_left, -self._visc[1] * s.speed_right


class FrictionLaw:
    """The friction brake on the ideal walker: per-wheel stick/slip (module docstring)."""

    def __init__(self, brake: FrictionBrake, plant: UnicyclePlant) -> None:
        self._plant = plant
        self._torque_max = brake.torque_max
        self._cap = (0.0, 0.0)

    def targets(self, command: BrakeCommand) -> tuple[float, float]:
        """``hold`` is level 1 on both wheels: the friction brake holds by itself."""
        if command.hold:
            return 1.0, 1.0
        return command.level_left, command.level_right

    def hold(self, engage: bool) -> None:
        """Nothing to engage: holding is the full level (:meth:`targets`)."""

    def apply(self, levels: tuple[float, float]) -> None:
        self._cap = (levels[0] * self._torque_max, levels[1] * self._torque_max)

    def _solve(
        self, mode: _Mode, theta: float, w_l: float, w_r: float
    ) -> tuple[float, float, float, float]:
        """(q''_l, q''_r, tau^b_l, tau^b_r) in a stick/slip mode."""
        plant = self._plant
        p_l, p_r = plant.push(theta, w_l, w_r)
        s_l, s_r = mode
        c_l, c_r = self._cap
        if s_l is None and s_r is None:
            return 0.0, 0.0, -p_l, -p_r
        if s_l is None:
            assert s_r is not None
            t_r = -c_r * s_r
            a_r = (p_r + t_r) / plant.m22
            return 0.0, a_r, plant.m12 * a_r - p_l, t_r
        if s_r is None:
            t_l = -c_l * s_l
            a_l = (p_l + t_l) / plant.m11
            return a_l, 0.0, t_l, plant.m12 * a_l - p_r
        t_l, t_r = -c_l * s_l, -c_r * s_r
        f_l, f_r = p_l + t_l, p_r + t_r
        return plant.i11 * f_l + plant.i12 * f_r, plant.i12 * f_l + plant.i22 * f_r, t_l, t_r

    def _mode(self, theta: float, w_l: float, w_r: float) -> _Mode:
        """The stick/slip mode at this state (module docstring): the consistent combination."""
        moving_l = None if w_l == 0.0 else (1.0 if w_l > 0.0 else -1.0)
        moving_r = None if w_r == 0.0 else (1.0 if w_r > 0.0 else -1.0)
        options_l = (moving_l,) if moving_l is not None else (None, 1.0, -1.0)
        options_r = (moving_r,) if moving_r is not None else (None, 1.0, -1.0)
        best: _Mode = (options_l[0], options_r[0])
        best_violation = math.inf
        for s_l in options_l:
            for s_r in options_r:
                mode = (s_l, s_r)
                a_l, a_r, t_l, t_r = self._solve(mode, theta, w_l, w_r)
                violation = 0.0
                for s, w, a, t, c in (
                    (s_l, w_l, a_l, t_l, self._cap[0]),
                    (s_r, w_r, a_r, t_r, self._cap[1]),
                ):
                    if s is None:
                        excess = abs(t) - c * (1.0 + _STICK_RTOL)
                        if excess > 0.0:
                            violation += excess
                    elif w == 0.0 and not s * a > 0.0:
                        # Starting to slip: the acceleration must have the assumed sign.
                        violation += abs(a) * self._plant.m11 + 1e-300
                if violation == 0.0:
                    return mode
                if violation < best_violation:
                    best, best_violation = mode, violation
        # Only reachable by round-off at a stick/slip boundary: the least inconsistent mode.
        return best

    def _rk4(self, s: UnicycleState, h: float, mode: _Mode) -> UnicycleState:
        def accelerations(theta: float, w_l: float, w_r: float) -> tuple[float, float]:
            a_l, a_r, _, _ = self._solve(mode, theta, w_l, w_r)
            return a_l, a_r

        out = self._plant.rk4(s, h, accelerations)
        # Stuck wheels stay exactly at rest (their accelerations are exactly 0 anyway).
        if mode[0] is None:
            out = out._replace(speed_left=0.0)
        if mode[1] is None:
            out = out._replace(speed_right=0.0)
        return out

    def step(self, s: UnicycleState, h: float) -> UnicycleState:
        """One physics step, cut at stick events with the mode re-solved after each."""
        remaining = h
        for _ in range(_MAX_EVENTS):
            mode = self._mode(s.theta, s.speed_left, s.speed_right)
            new = self._rk4(s, remaining, mode)
            fraction = 1.0
            sticking = ""
            for side, direction in (("speed_left", mode[0]), ("speed_right", mode[1])):
                w1 = getattr(new, side)
                if direction is None or direction * w1 > 0.0:
                    continue
                w0 = getattr(s, side)
                f = w0 / (w0 - w1) if w0 != 0.0 else 1.0
                if f < fraction or not sticking:
                    fraction, sticking = min(f, 1.0), side
            if not sticking:
                return new
            if fraction < 1.0:
                new = self._rk4(s, fraction * remaining, mode)
            s = new._replace(**{sticking: 0.0})
            remaining -= fraction * remaining
            if remaining <= 0.0:
                return s
        return self._rk4(s, remaining, self._mode(s.theta, s.speed_left, s.speed_right))

    def torques(self, s: UnicycleState) -> tuple[float, float]:
        """The brake torques of the current mode [N m]."""
        w_l, w_r = s.speed_left, s.speed_right
        _, _, t_l, t_r = self._solve(self._mode(s.theta, w_l, w_r), s.theta, w_l, w_r)
        return t_l, t_r


LAWS: dict[type[BrakeModel], type[ViscousLaw] | type[FrictionLaw]] = {
    ViscousBrake: ViscousLaw,
    FrictionBrake: FrictionLaw,
}
"""How each brake model kind acts on the ideal walker, by the model's type."""
