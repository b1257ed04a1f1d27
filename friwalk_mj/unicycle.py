"""The ideal unicycle plant: the paper's model (spec 2.1, eqs. 1, 2, 8, 9) with wheel-spin inertia.

State (x, y, theta, v, omega) plus the two wheel angles. No slip, so the wheel speeds follow
from (v, omega). Wheel torques tau_(.) = tau^h_(.) + tau^b_(.) - b_w alpha'_(.) with the viscous
brake tau^b = -level b_max alpha' and the exact planar equations for a centre of mass a distance
``a`` ahead of the axle mid-point (spec 2.1; the paper's a = 0 drops the extra terms):

    m v' = (tau_r + tau_l)/r + m_body a omega^2,
    J omega' = (tau_r - tau_l) d/(2r) - m_body a v omega,

with m = m_body + 2 J_w/r^2 and J = J_body + J_w d^2/(2 r^2) from ``WalkerParams``. The front
casters' spin and swivel inertia are neglected. Integration: classical RK4 at ``physics_step``,
inputs held over each call of ``advance``.

Holding brake: the static branch of eq. 9 with c^b = 1 (tau^b = -tau^h) is an ideal lock. When
``hold`` is set the wheels are locked at once (v = omega = 0; the kinetic energy at that instant
is lost), and the reported brake torque is the one that cancels the push.
"""

from __future__ import annotations

import math

from controllers.walker import WalkerParams, handle_forces_to_wheel_torques, wheel_speeds
from friwalk_mj.plant import BrakeCommand, GroundTruth, HandleForces, Pose


class UnicyclePlant:
    """The paper's walker model as a ``Plant``."""

    def __init__(self, params: WalkerParams, physics_step: float = 0.002) -> None:
        if not (math.isfinite(physics_step) and physics_step > 0.0):
            raise ValueError(f"physics_step must be finite and > 0, got {physics_step!r}")
        self._params = params
        self._h = physics_step
        self.reset(Pose(0.0, 0.0, 0.0))

    @property
    def params(self) -> WalkerParams:
        return self._params

    @property
    def physics_step(self) -> float:
        return self._h

    def reset(self, pose: Pose) -> None:
        self._t = 0.0
        self._state = [pose.x, pose.y, pose.theta, 0.0, 0.0, 0.0, 0.0]
        self._brakes = BrakeCommand()
        self._forces = HandleForces()
        self._tau_h = (0.0, 0.0)

    def set_brakes(self, command: BrakeCommand) -> None:
        self._brakes = command

    def apply_handle_forces(self, forces: HandleForces) -> None:
        self._forces = forces
        self._tau_h = handle_forces_to_wheel_torques(forces.left, forces.right, self._params)

    def _derivative(self, s: list[float]) -> list[float]:
        p = self._params
        _, _, theta, v, omega, _, _ = s
        w_l, w_r = wheel_speeds(v, omega, p.r, p.d)
        b_l = p.b_w + self._brakes.level_left * p.b_max
        b_r = p.b_w + self._brakes.level_right * p.b_max
        tau_l = self._tau_h[0] - b_l * w_l
        tau_r = self._tau_h[1] - b_r * w_r
        v_dot = ((tau_r + tau_l) / p.r + p.m_body * p.a * omega * omega) / p.m
        omega_dot = ((tau_r - tau_l) * p.d / (2.0 * p.r) - p.m_body * p.a * v * omega) / p.J
        return [v * math.cos(theta), v * math.sin(theta), omega, v_dot, omega_dot, w_l, w_r]

    def advance(self, n_steps: int) -> None:
        h = self._h
        s = self._state
        if self._brakes.hold:
            s[3] = s[4] = 0.0
            self._state = s
            self._t += n_steps * h
            return
        for _ in range(n_steps):
            k1 = self._derivative(s)
            k2 = self._derivative([a + 0.5 * h * b for a, b in zip(s, k1, strict=True)])
            k3 = self._derivative([a + 0.5 * h * b for a, b in zip(s, k2, strict=True)])
            k4 = self._derivative([a + h * b for a, b in zip(s, k3, strict=True)])
            s = [
                a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4, strict=True)
            ]
        if not all(math.isfinite(value) for value in s):
            raise FloatingPointError(
                f"unicycle state became non-finite at t = {self._t:.3f} s: {s}"
            )
        self._state = s
        self._t += n_steps * h

    def truth(self) -> GroundTruth:
        p = self._params
        x, y, theta, v, omega, a_l, a_r = self._state
        w_l, w_r = wheel_speeds(v, omega, p.r, p.d)
        if self._brakes.hold:
            tau_b_l, tau_b_r = -self._tau_h[0], -self._tau_h[1]
        else:
            tau_b_l = -self._brakes.level_left * p.b_max * w_l
            tau_b_r = -self._brakes.level_right * p.b_max * w_r
        return GroundTruth(
            t=self._t,
            pose=Pose(x, y, math.atan2(math.sin(theta), math.cos(theta))),
            v=v,
            omega=omega,
            wheel_angle_left=a_l,
            wheel_angle_right=a_r,
            wheel_speed_left=w_l,
            wheel_speed_right=w_r,
            tau_h_left=self._tau_h[0],
            tau_h_right=self._tau_h[1],
            tau_b_left=tau_b_l,
            tau_b_right=tau_b_r,
        )
