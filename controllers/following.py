"""Dynamic path-following law (paper eq. 7, after Soetanto, Lapierre and Pascoal, CDC 2003).

docs/method.md, section 4. The law computes the wheel-torque inputs a fully actuated walker would need,
u_f = tau_r + tau_l and u_n = tau_r - tau_l, to converge to the path, plus the Lyapunov function

    V_d = 1/2 (k6 (p^2 + l^2) + k1 (theta~ - delta)^2 + k7 (omega - omega_d)^2 + k8 (v - v_d)^2).

The brake guidance tracks only u_n; a cooperative person pushes with the same law and other gains.

Decisions where the method is open (docs/method.md, section 4; tested in
``tests/test_following.py``):
- s' is not clipped: the Lyapunov proof holds everywhere, and the virtual target follows a walker
  that backs up. The initial s is chosen by the caller (the scenarios use where a walk from the
  start pose begins, ``Path.project_start``).
- theta~ - delta is not wrapped: theta~ is wrapped into (-pi, pi] and |delta| < k_delta <= pi, so
  the difference stays in (-2 pi, 2 pi) and the law is smooth except where theta~ itself wraps
  (walker pointing exactly backwards along the path).
- omega_d' is differentiated analytically (the chain below) with the v' the caller supplies and a v''
  the caller may supply (default 0). Curvature is piecewise constant, so c' = 0 inside pieces and
  the impulse at joints is dropped.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import astuple, dataclass
from typing import Any, NamedTuple

import numpy as np

from friwalk_mj.controllers import exact
from friwalk_mj.controllers.path import Path, frenet_batch
from friwalk_mj.controllers.validation import InvalidParameter, in_range, number, positive
from friwalk_mj.controllers.walker import WalkerParams

# Fast walking is about 2 m/s; a desired speed beyond this is not a person with a rollator.
MAX_WALKING_SPEED = 3.0
# A convergence rate of 1000 /s is settled within one 10 ms tick; beyond is not a gain but a typo.
MAX_GAIN = 1000.0


@dataclass(frozen=True)
class FollowingGains:
    """Gains of eq. 7; all k_i > 0.

    Attributes:
        k1: weight of the heading error (theta~ - delta)^2 in V_d [1/rad^2, relative].
        k2: virtual-target gain, s' = v cos(theta~) + k2 p [1/s].
        k3: heading convergence rate [1/s].
        k4: yaw-rate convergence rate [1/s].
        k5: speed convergence rate [1/s].
        k6: weight of the position error in V_d [1/m^2, relative to k1].
        k7: weight of the yaw-rate error in V_d [s^2, relative to k1].
        k8: weight of the speed error in V_d [s^2/m^2].
        k_delta: largest approach angle, in [3 pi/8, pi] [rad].
        v_d: desired forward speed [m/s].
    """

    k1: float = 1.0
    k2: float = 1.0
    k3: float = 1.5
    k4: float = 4.0
    k5: float = 1.0
    k6: float = 1.0
    k7: float = 1.0
    k8: float = 1.0
    k_delta: float = math.pi / 2
    v_d: float = 0.6

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "k3", "k4", "k5", "k6", "k7", "k8"):
            if positive("gains", name, getattr(self, name)) > MAX_GAIN:
                raise InvalidParameter(
                    f"gains.{name} must lie in (0, {MAX_GAIN:g}], got {getattr(self, name)!r}"
                )
        if not (
            3 * math.pi / 8 - 1e-12 <= number("gains", "k_delta", self.k_delta) <= math.pi + 1e-12
        ):
            raise InvalidParameter(
                f"k_delta must lie in [3 pi/8, pi] = [1.178, 3.142], got {self.k_delta!r}"
            )
        in_range("gains", "v_d", self.v_d, 0.0, MAX_WALKING_SPEED, "m/s (a walking speed)")

    def as_tuple(self) -> tuple[float, ...]:
        """(k1, ..., k8, k_delta, v_d): the order of :func:`follow_batch`'s gain rows."""
        return astuple(self)


class FollowingInputs(NamedTuple):
    """Measured walker state for one evaluation of the law.

    x, y [m] and theta [rad]: pose of the rear-axle mid-point; v [m/s], omega [rad/s]: body
    velocities; v_dot [m/s^2]: forward acceleration, smoothed (None: the walker follows the law's
    own u_f, v' = a_f u_f, as under full actuation); v_ddot [m/s^3]: usually 0.
    """

    x: float
    y: float
    theta: float
    v: float
    omega: float
    v_dot: float | None = None
    v_ddot: float = 0.0


class FollowingOutput(NamedTuple):
    """Law outputs and diagnostics.

    u_n, u_f [N m]: desired torque difference and sum (eq. 5); p, l [m], theta_tilde [rad]: Frenet
    errors at the virtual target; delta [rad]: approach angle; omega_d [rad/s], omega_d_dot
    [rad/s^2]; s_dot [m/s]: virtual-target speed; V_d: Lyapunov function (eq. 6).
    """

    u_n: float
    u_f: float
    p: float
    l: float
    theta_tilde: float
    delta: float
    omega_d: float
    omega_d_dot: float
    s_dot: float
    V_d: float


def _sinc(x: float) -> float:
    """Unnormalised sinc, sin(x)/x, with its series near 0."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return math.sin(x) / x


def _sinc_prime(x: float) -> float:
    """d/dx sinc(x) = (x cos x - sin x)/x^2, with its series near 0."""
    if abs(x) < 1e-3:
        return -x / 3.0 + x**3 / 30.0
    return (x * math.cos(x) - math.sin(x)) / (x * x)


class _Functions(NamedTuple):
    """The functions the law's chain calls: of floats (:func:`follow`) or, element by element
    to the same bits, of arrays (:func:`follow_batch`)."""

    cos: Callable[[Any], Any]
    sin: Callable[[Any], Any]
    tanh: Callable[[Any], Any]
    sinc: Callable[[Any], Any]
    sinc_prime: Callable[[Any], Any]


def _law(
    fn: _Functions,
    p: Any, l: Any, th: Any, c: Any,
    v: Any, omega: Any, v_dot: Any, v_ddot: Any,
    k1: Any, k2: Any, k3: Any, k4: Any, k5: Any, k6: Any, k7: Any, k8: Any,
    k_delta: Any, v_d: Any, u_f: Any, a_n: Any,
) -> tuple[Any, ...]:  # fmt: skip
    """The chain of eq. 7 (:func:`follow`'s docstring) from the Frenet errors p, l, th and the
    curvature c, on floats or on (N,) arrays alike (one implementation, the same operations in
    the same order): (u_n, delta, omega_d, omega_d_dot, s_dot, V_d)."""
    cos_th, sin_th = fn.cos(th), fn.sin(th)
    s_dot = v * cos_th + k2 * p
    p_dot = -s_dot * (1.0 - c * l) + v * cos_th
    l_dot = -c * s_dot * p + v * sin_th
    th_dot = omega - c * s_dot

    xv = l * v
    xv_dot = l_dot * v + l * v_dot
    tanh_x = fn.tanh(xv)
    sech2 = 1.0 - tanh_x * tanh_x
    delta = -k_delta * tanh_x
    delta_dot = -k_delta * sech2 * xv_dot

    err = th - delta
    half_sum, half_diff = 0.5 * (th + delta), 0.5 * err
    sinc_h = fn.sinc(half_diff)
    cos_h = fn.cos(half_sum)
    S = cos_h * sinc_h
    S_dot = -fn.sin(half_sum) * 0.5 * (th_dot + delta_dot) * sinc_h + cos_h * fn.sinc_prime(
        half_diff
    ) * 0.5 * (th_dot - delta_dot)

    k61 = k6 / k1
    omega_d = c * s_dot + delta_dot - k61 * xv * S - k3 * err

    s_ddot = v_dot * cos_th - v * sin_th * th_dot + k2 * p_dot
    l_ddot = -c * s_ddot * p - c * s_dot * p_dot + v_dot * sin_th + v * cos_th * th_dot
    xv_ddot = l_ddot * v + 2.0 * l_dot * v_dot + l * v_ddot
    delta_ddot = -k_delta * sech2 * (xv_ddot - 2.0 * tanh_x * xv_dot * xv_dot)
    omega_d_dot = (
        c * s_ddot + delta_ddot - k61 * (xv_dot * S + xv * S_dot) - k3 * (th_dot - delta_dot)
    )

    u_n = (omega_d_dot - (k1 / k7) * err - k4 * (omega - omega_d)) / a_n
    V_d = 0.5 * (
        k6 * (p * p + l * l)
        + k1 * err * err
        + k7 * (omega - omega_d) * (omega - omega_d)
        + k8 * (v - v_d) * (v - v_d)
    )
    return u_n, delta, omega_d, omega_d_dot, s_dot, V_d


def follow(
    path: Path,
    s: float,
    inputs: FollowingInputs,
    gains: FollowingGains,
    walker: WalkerParams,
) -> FollowingOutput:
    """Evaluate eq. 7 at virtual target ``s`` [m]. Advance s by ``s_dot * dt`` outside.

    Chain (docs/method.md, section 4), with c' = 0 inside a piece and x = l v:
        s'  = v cos th + k2 p,   p' = -s'(1 - c l) + v cos th,   l' = -c s' p + v sin th,
        th' = omega - c s',   delta = -k_delta tanh(x),   delta' = -k_delta (1 - T^2) x',
        S   = cos((th + delta)/2) sinc((th - delta)/2),
        omega_d = c s' + delta' - (k6/k1) x S - k3 (th - delta),
        u_f = (v_d' - k5 (v - v_d)) / a_f   (v_d constant),
        u_n = (omega_d' - (k1/k7)(th - delta) - k4 (omega - omega_d)) / a_n.
    """
    g = gains
    x_pos, y_pos, theta, v, omega, v_dot, v_ddot = inputs
    p, l, th = path.frenet(x_pos, y_pos, theta, s)
    c = path.curvature(s)

    u_f = -g.k5 * (v - g.v_d) / walker.a_f
    if v_dot is None:
        v_dot = walker.a_f * u_f
    u_n, delta, omega_d, omega_d_dot, s_dot, V_d = _law(
        _SCALAR, p, l, th, c, v, omega, v_dot, v_ddot,
        g.k1, g.k2, g.k3, g.k4, g.k5, g.k6, g.k7, g.k8, g.k_delta, g.v_d, u_f, walker.a_n,
    )  # fmt: skip
    return FollowingOutput(u_n, u_f, p, l, th, delta, omega_d, omega_d_dot, s_dot, V_d)


class FollowingOutputs(NamedTuple):
    """:class:`FollowingOutput` of N walkers, each field an (N,) array."""

    u_n: np.ndarray
    u_f: np.ndarray
    p: np.ndarray
    l: np.ndarray
    theta_tilde: np.ndarray
    delta: np.ndarray
    omega_d: np.ndarray
    omega_d_dot: np.ndarray
    s_dot: np.ndarray
    V_d: np.ndarray


def follow_batch(
    paths: Sequence[Path],
    s: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    v: np.ndarray,
    omega: np.ndarray,
    v_dot: np.ndarray,
    gains: np.ndarray,
    a_f: np.ndarray,
    a_n: np.ndarray,
) -> FollowingOutputs:
    """:func:`follow` for N walkers (given v', v'' = 0), each argument an (N,) array but
    ``paths`` (one per walker) and ``gains`` (10, N), the rows in
    :meth:`FollowingGains.as_tuple`'s order.

    Equal to :func:`follow` walker by walker to the bit: the Frenet errors and the curvature are
    :func:`~friwalk_mj.controllers.path.frenet_batch`'s, the chain is :func:`follow`'s own
    (``_law``) on arrays, with the transcendental functions math's element by element
    (:mod:`~friwalk_mj.controllers.exact`).
    """
    k1, k2, k3, k4, k5, k6, k7, k8, k_delta, v_d = gains
    p, l, th, c = frenet_batch(paths, x, y, theta, s)
    with np.errstate(all="ignore"):
        u_f = -k5 * (v - v_d) / a_f
        u_n, delta, omega_d, omega_d_dot, s_dot, V_d = _law(
            _ARRAYS, p, l, th, c, v, omega, v_dot, 0.0,
            k1, k2, k3, k4, k5, k6, k7, k8, k_delta, v_d, u_f, a_n,
        )  # fmt: skip
    return FollowingOutputs(u_n, u_f, p, l, th, delta, omega_d, omega_d_dot, s_dot, V_d)


def _sinc_batch(x: np.ndarray) -> np.ndarray:
    """:func:`_sinc` for N arguments."""
    return np.where(np.abs(x) < 1e-4, 1.0 - x * x / 6.0, exact.sin(x) / x)


def _sinc_prime_batch(x: np.ndarray) -> np.ndarray:
    """:func:`_sinc_prime` for N arguments (the cube is Python's, where numpy's differs)."""
    small = np.abs(x) < 1e-3
    out = (x * exact.cos(x) - exact.sin(x)) / (x * x)
    if small.any():
        xs = x[small]
        out[small] = -xs / 3.0 + exact.cube(xs) / 30.0
    return out


_SCALAR = _Functions(math.cos, math.sin, math.tanh, _sinc, _sinc_prime)
_ARRAYS = _Functions(exact.cos, exact.sin, exact.tanh, _sinc_batch, _sinc_prime_batch)
