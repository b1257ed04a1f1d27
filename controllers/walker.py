"""Walker parameters, wheel kinematics and the handle-force map (docs/method.md, sections 1 and 2).

Conventions: body frame x forward, y left; reference point = mid-point of the rear axle;
wheel angles positive when the wheel rolls forward.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from friwalk_mj.controllers.validation import (
    InvalidParameter,
    each,
    finite,
    non_negative,
    positive,
)

GRAVITY = 9.81
"""Gravitational acceleration [m/s^2]: MuJoCo's default, which the MJCF keeps (checked by
tests/test_model.py); the ideal plant, the estimators and the people use the same number."""


@dataclass(frozen=True)
class WalkerParams:
    """Physical parameters the guidance and the ideal plant need.

    Attributes:
        r: rear wheel radius [m].
        d: rear track, distance between the rear wheels [m].
        b_w: viscous rolling resistance of each rear wheel [N m s/rad].
        b_max: largest viscous brake coefficient [N m s/rad].
        m_body: total mass, wheels included [kg].
        J_body: yaw inertia of all bodies about the axle mid-point, wheel spin excluded [kg m^2].
        J_w: spin inertia of one rear wheel about its axle [kg m^2].
        a: distance of the centre of mass ahead of the axle mid-point [m].
        handle_x: handle position along body x, relative to the axle mid-point [m].
        handle_y: lateral position of the left handle (the right one is at -handle_y) [m].
    """

    r: float
    d: float
    b_w: float
    b_max: float
    m_body: float
    J_body: float
    J_w: float
    a: float = 0.0
    handle_x: float = 0.0
    handle_y: float = 0.25

    def __post_init__(self) -> None:
        each("WalkerParams", positive, self, "r", "d", "b_max", "m_body", "J_body")
        each("WalkerParams", non_negative, self, "b_w", "J_w")
        each("WalkerParams", finite, self, "a", "handle_x", "handle_y")

    @property
    def m(self) -> float:
        """Effective translational inertia m = m_body + 2 J_w / r^2 [kg] (docs/method.md, 2.1)."""
        return self.m_body + 2.0 * self.J_w / self.r**2

    @property
    def J(self) -> float:
        """Effective yaw inertia J = J_body + J_w d^2 / (2 r^2) [kg m^2] (docs/method.md, 2.1)."""
        return self.J_body + self.J_w * self.d**2 / (2.0 * self.r**2)

    @property
    def a_f(self) -> float:
        """Forward input gain a_f = 1 / (r m) (eq. 4)."""
        return 1.0 / (self.r * self.m)

    @property
    def a_n(self) -> float:
        """Turning input gain a_n = d / (2 r J) (eq. 4)."""
        return self.d / (2.0 * self.r * self.J)

    @property
    def wheel_mass_matrix(self) -> np.ndarray:
        """M of the wheel-coordinate model M q'' = Q, q = (alpha_l, alpha_r) (docs/method.md, 2.2) [kg m^2]."""
        r, d = self.r, self.d
        ones = np.array([[1.0, 1.0], [1.0, 1.0]])
        diff = np.array([[1.0, -1.0], [-1.0, 1.0]])
        return (
            self.m_body * (r / 2) ** 2 * ones
            + self.J_body * (r / d) ** 2 * diff
            + self.J_w * np.eye(2)
        )

    @property
    def J_eq(self) -> float:
        """The paper's scalar 'half-car' wheel inertia M_11 [kg m^2] (docs/method.md, 2.2)."""
        return float(self.wheel_mass_matrix[0, 0])


def body_velocity(
    wheel_speed_left: float, wheel_speed_right: float, r: float, d: float
) -> tuple[float, float]:
    """(v, omega) from wheel speeds: v = r (a_r + a_l) / 2 [m/s], omega = r (a_r - a_l) / d [rad/s]."""
    return r * (wheel_speed_right + wheel_speed_left) / 2.0, r * (
        wheel_speed_right - wheel_speed_left
    ) / d


def wheel_speeds(v: float, omega: float, r: float, d: float) -> tuple[float, float]:
    """(alpha_l', alpha_r') [rad/s] from (v, omega): (v -+ omega d/2) / r (no slip)."""
    return (v - omega * d / 2.0) / r, (v + omega * d / 2.0) / r


def handle_forces_to_wheel_torques(
    force_left: tuple[float, float],
    force_right: tuple[float, float],
    params: WalkerParams,
) -> tuple[float, float]:
    """Generalised wheel torques (Q_l, Q_r) [N m] of the person's handle forces (docs/method.md, 2.3).

    Each force (F_x, F_y) [N] is in the body frame at its handle (handle_x, +-handle_y), by
    virtual power:  Q_l = F_x (r/2 + y_h r/d) - F_y x_h r/d,  Q_r = F_x (r/2 - y_h r/d) + F_y x_h r/d.
    This is the one definition of "human wheel torque" used by people, plants, estimators and metrics.
    """
    r, d, x_h = params.r, params.d, params.handle_x
    q_l = q_r = 0.0
    for (f_x, f_y), y_h in ((force_left, params.handle_y), (force_right, -params.handle_y)):
        q_l += f_x * (r / 2 + y_h * r / d) - f_y * x_h * r / d
        q_r += f_x * (r / 2 - y_h * r / d) + f_y * x_h * r / d
    return q_l, q_r


def wheel_torques_to_handle_forces(
    tau_left: float, tau_right: float, params: WalkerParams
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Forward-only handle forces that produce the wheel torques (tau_l, tau_r) [N m].

    Inverse of :func:`handle_forces_to_wheel_torques` for F_y = 0: with F_l, F_r the forward
    forces at y_h = +-h, Q_l = F_l (r/2 + h r/d) + F_r (r/2 - h r/d) and symmetrically for Q_r.
    The 2x2 system is singular only when h = 0 (one handle on the centre line).
    """
    a, b, det = handle_matrix(params.r, params.d, params.handle_y)
    if abs(det) < 1e-12:
        raise InvalidParameter("handle_y = 0: forward handle forces cannot steer the walker")
    f_l = (a * tau_left - b * tau_right) / det
    f_r = (a * tau_right - b * tau_left) / det
    return (f_l, 0.0), (f_r, 0.0)


def handle_matrix(r: Any, d: Any, h: Any) -> tuple[Any, Any, Any]:
    """(a, b, a^2 - b^2) of the forward handle forces' map onto the wheel torques,
    a = r/2 + h r/d and b = r/2 - h r/d (:func:`wheel_torques_to_handle_forces`), for floats or
    for (N,) arrays of walkers' r, d and handle_y [m]."""
    a, b = r / 2 + h * r / d, r / 2 - h * r / d
    return a, b, a * a - b * b


def centre_of_mass_torques(force_x: Any, force_y: Any, a: Any, r: Any, d: Any) -> tuple[Any, Any]:
    """The generalised wheel torques [N m] of a force (force_x, force_y) [N], in the body frame,
    applied at the centre of mass a [m] ahead of the axle mid-point: by virtual power
    [F_x r/2 - F_y a r/d, F_x r/2 + F_y a r/d] (the yaw moment about the axle is a F_y), for
    floats or for (N,) arrays of walkers. The slope's pull on the walker is such a force."""
    return force_x * r / 2.0 - force_y * a * r / d, force_x * r / 2.0 + force_y * a * r / d
