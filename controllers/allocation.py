"""Optimal Control by Brakes (OCB), best effort and ROCB in closed form (docs/method.md, section 5).

Notation: wheel speeds ``w`` = dα/dt [rad/s], positive rolling forward; brake torques ``tau``
[N m]. The guidance needs a brake torque difference

    tau_r - tau_l = diff                                                        (eq. 12)

with each brake torque dissipative: between 0 and -sgn(w) times what the brake can deliver
(eq. 11). That is a box per wheel, B = [lo, hi] with lo <= 0 <= hi. OCB minimises
|tau_l| + |tau_r| (eq. 10) over the boxes and that line. With tau_r = tau_l + diff, tau_l ranges
over

    I = B_l ∩ (B_r - diff),

and the cost |tau_l| + |tau_l + diff| is minimal, equal to |diff|, on
[min(0, -diff), max(0, -diff)]. Let q1 be the point of I nearest 0 (least left brake) and q2 the
point of I nearest -diff (least right brake); the solution is tau_l* = gamma q1 + (1 - gamma) q2,
gamma in [0, 1]. For wheel speeds of the same sign q1 = q2 (unique optimum); for mixed signs every
point of I is optimal and gamma picks one (gamma = 1: least left brake, the paper's choice).

Feasible set (eqs. 15-16): N = [lo_r - hi_l, hi_r - lo_l]. Outside N the best effort answer
(eqs. 17-18, read as minimising |tau_r - tau_l - diff| over the boxes) is the closed form applied
to diff clamped to N: the single box vertex attaining the nearest end of N.

Which box a brake gives a wheel is the brake model's business (``controllers.brakes``); this
module only solves the allocation. The functions take and return plain floats (the per-tick hot
path); :func:`allocate_boxes_batch` is :func:`allocate_boxes` for N walkers' (N,) arrays, the
same comparisons and operations in the same order, so equal to it element by element to the bit
(a numpy form of the scalar one would cost a scalar tick microseconds per operation).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from friwalk_mj.controllers.validation import InvalidParameter, positive

__all__ = [
    "BrakeTorques",
    "allocate_boxes",
    "allocate_boxes_batch",
    "capacity_box",
    "capacity_boxes_batch",
    "feasible_range",
    "rocb_factor",
    "rocb_factor_batch",
    "solve_box",
    "solve_ocb",
    "viscous_boxes_batch",
]


class BrakeTorques(NamedTuple):
    """Brake torques of the two rear wheels [N m].

    Attributes:
        tau_left: left brake torque tau_l^b [N m].
        tau_right: right brake torque tau_r^b [N m].
        feasible: True when the requested difference lay in N and is tracked exactly; False when
            the best effort (nearest end of N) was returned instead.
    """

    tau_left: float
    tau_right: float
    feasible: bool


def allocate_boxes(
    l_lo: float, l_hi: float, r_lo: float, r_hi: float, diff: float, gamma: float
) -> BrakeTorques:
    """The closed form over boxes [l_lo, l_hi] and [r_lo, r_hi] without validation.

    For callers that build valid boxes themselves (lo <= 0 <= hi, finite, gamma in [0, 1]):
    the per-tick hot path. :func:`solve_box` is the validated form.
    """
    n_lo = r_lo - l_hi
    n_hi = r_hi - l_lo
    # At or beyond an end of N, I is the single vertex attaining that end: return it exactly
    # rather than through I, whose ends rounding can cross by an ulp there.
    if diff >= n_hi:
        return BrakeTorques(l_lo, r_hi, diff == n_hi)
    if diff <= n_lo:
        return BrakeTorques(l_hi, r_lo, diff == n_lo)
    if diff != diff:
        # NaN request: releasing both brakes is always in the box and never steers.
        return BrakeTorques(0.0, 0.0, False)
    u = diff

    i_lo = r_lo - u
    if i_lo < l_lo:
        i_lo = l_lo
    i_hi = r_hi - u
    if i_hi > l_hi:
        i_hi = l_hi

    if i_lo > 0.0:
        q1 = i_lo
    elif i_hi < 0.0:
        q1 = i_hi
    else:
        q1 = 0.0
    if gamma == 1.0:
        tau_l = q1
    else:
        t = -u
        if t < i_lo:
            q2 = i_lo
        elif t > i_hi:
            q2 = i_hi
        else:
            q2 = t
        tau_l = gamma * q1 + (1.0 - gamma) * q2

    # Rounding can still make I empty by an ulp next to an end of N; the clips keep the box exact.
    if tau_l < l_lo:
        tau_l = l_lo
    elif tau_l > l_hi:
        tau_l = l_hi
    tau_r = tau_l + u
    if tau_r < r_lo:
        tau_r = r_lo
    elif tau_r > r_hi:
        tau_r = r_hi
    return BrakeTorques(tau_l, tau_r, True)


def allocate_boxes_batch(
    l_lo: np.ndarray,
    l_hi: np.ndarray,
    r_lo: np.ndarray,
    r_hi: np.ndarray,
    diff: np.ndarray,
    gamma: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`allocate_boxes` element by element on (N,) arrays: (tau_left, tau_right, feasible).

    Every branch of the scalar form is evaluated and the one it takes is selected with the same
    comparison, so each element equals the scalar result to the bit (signed zeros included).
    """
    n_lo = r_lo - l_hi
    n_hi = r_hi - l_lo
    upper = diff >= n_hi
    lower = ~upper & (diff <= n_lo)
    nan = diff != diff
    u = diff
    i_lo = r_lo - u
    i_lo = np.where(i_lo < l_lo, l_lo, i_lo)
    i_hi = r_hi - u
    i_hi = np.where(i_hi > l_hi, l_hi, i_hi)
    q1 = np.where(i_lo > 0.0, i_lo, np.where(i_hi < 0.0, i_hi, 0.0))
    least_left = gamma == 1.0
    if least_left.all():  # the paper's gamma: q2 is not needed
        tau_l = q1
    else:
        t = -u
        q2 = np.where(t < i_lo, i_lo, np.where(t > i_hi, i_hi, t))
        tau_l = np.where(least_left, q1, gamma * q1 + (1.0 - gamma) * q2)
    tau_l = np.where(tau_l < l_lo, l_lo, np.where(tau_l > l_hi, l_hi, tau_l))
    tau_r = tau_l + u
    tau_r = np.where(tau_r < r_lo, r_lo, np.where(tau_r > r_hi, r_hi, tau_r))
    tau_l = np.where(upper, l_lo, np.where(lower, l_hi, np.where(nan, 0.0, tau_l)))
    tau_r = np.where(upper, r_hi, np.where(lower, r_lo, np.where(nan, 0.0, tau_r)))
    feasible = np.where(upper, diff == n_hi, np.where(lower, diff == n_lo, ~nan))
    return tau_l, tau_r, feasible


def viscous_boxes_batch(
    b_max: np.ndarray, wheel_speed: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The boxes of :func:`solve_ocb` for N wheels, (lo, hi) arrays, equal to its to the bit."""
    t = -b_max * wheel_speed
    t = np.where(t - t != 0.0, 0.0, t)
    return np.where(t < 0.0, t, 0.0), np.where(t > 0.0, t, 0.0)


def capacity_boxes_batch(
    wheel_speed: np.ndarray, capacity: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`capacity_box` for N wheels, (lo, hi) arrays, equal to its to the bit."""
    finite = wheel_speed - wheel_speed == 0.0
    return (
        np.where((wheel_speed > 0.0) & finite, -capacity, 0.0),
        np.where((wheel_speed < 0.0) & finite, capacity, 0.0),
    )


def _check_gamma(gamma: float) -> None:
    if not 0.0 <= gamma <= 1.0:
        raise InvalidParameter(f"gamma must be in [0, 1], got {gamma!r}")


def solve_box(
    box_left: tuple[float, float],
    box_right: tuple[float, float],
    torque_difference: float,
    gamma: float = 1.0,
) -> BrakeTorques:
    """OCB over per-wheel torque boxes given directly.

    Minimises |tau_l| + |tau_r| subject to tau_l in box_left, tau_r in box_right and
    tau_r - tau_l = torque_difference, by the clip form of the module docstring. If
    torque_difference lies outside N = [lo_r - hi_l, hi_r - lo_l] it is clamped to N first (best
    effort, ``feasible=False``). At or beyond the upper end of N the answer is exactly the vertex
    (lo_l, hi_r), at or beyond the lower end exactly (hi_l, lo_r). A NaN torque_difference gives
    (0, 0, False).

    Args:
        box_left: (lo, hi) of the left brake torque, lo <= 0 <= hi, finite [N m].
        box_right: (lo, hi) of the right brake torque, lo <= 0 <= hi, finite [N m].
        torque_difference: required tau_r - tau_l [N m].
        gamma: weight in [0, 1] between least left brake (1) and least right brake (0); matters
            only when several points are optimal.

    Raises:
        InvalidParameter: if a box is not finite with lo <= 0 <= hi, or gamma is outside [0, 1].
    """
    l_lo, l_hi = box_left
    r_lo, r_hi = box_right
    if not -math.inf < l_lo <= 0.0 <= l_hi < math.inf:
        raise InvalidParameter(f"box_left must be finite with lo <= 0 <= hi, got {box_left!r}")
    if not -math.inf < r_lo <= 0.0 <= r_hi < math.inf:
        raise InvalidParameter(f"box_right must be finite with lo <= 0 <= hi, got {box_right!r}")
    _check_gamma(gamma)
    return allocate_boxes(l_lo, l_hi, r_lo, r_hi, torque_difference, gamma)


def _viscous_box(b_max: float, wheel_speed: float) -> tuple[float, float]:
    """[min(0, -b_max w), max(0, -b_max w)]; {0} for a non-finite speed or product."""
    t = -b_max * wheel_speed
    # NaN/inf speed (sensor fault) or overflow: no trustworthy authority, so release that brake.
    if t - t != 0.0 or t == 0.0:
        return 0.0, 0.0
    if t < 0.0:
        return t, 0.0
    return 0.0, t


def solve_ocb(
    wheel_speed_left: float,
    wheel_speed_right: float,
    torque_difference: float,
    b_max: float,
    gamma: float = 1.0,
) -> BrakeTorques:
    """OCB for the paper's viscous brakes (eqs. 10-12), with best effort outside N (eqs. 17-18).

    Each box is B = [min(0, -b_max w), max(0, -b_max w)] [N m]; see :func:`solve_box`. A
    non-finite wheel speed (or a product b_max * w that overflows) collapses that wheel's box to
    {0}: without a trustworthy speed the brake is released. For the ROCB pass
    ``f * torque_difference`` (scale, then this function clamps).

    Args:
        wheel_speed_left: left wheel speed dα_l/dt [rad/s].
        wheel_speed_right: right wheel speed dα_r/dt [rad/s].
        torque_difference: required tau_r^b - tau_l^b [N m].
        b_max: largest viscous brake coefficient, finite and > 0 [N m s/rad].
        gamma: as in :func:`solve_box`.

    Raises:
        InvalidParameter: if b_max is not finite and > 0, or gamma is outside [0, 1].
    """
    # Checks and _viscous_box inlined: this is the per-tick hot path.
    if not 0.0 < b_max < math.inf:
        raise InvalidParameter(f"b_max must be finite and > 0, got {b_max!r}")
    if not 0.0 <= gamma <= 1.0:
        raise InvalidParameter(f"gamma must be in [0, 1], got {gamma!r}")
    tl = -b_max * wheel_speed_left
    if tl - tl != 0.0:
        tl = 0.0
    tr = -b_max * wheel_speed_right
    if tr - tr != 0.0:
        tr = 0.0
    if tl < 0.0:
        l_lo, l_hi = tl, 0.0
    elif tl > 0.0:
        l_lo, l_hi = 0.0, tl
    else:
        l_lo = l_hi = 0.0
    if tr < 0.0:
        r_lo, r_hi = tr, 0.0
    elif tr > 0.0:
        r_lo, r_hi = 0.0, tr
    else:
        r_lo = r_hi = 0.0
    return allocate_boxes(l_lo, l_hi, r_lo, r_hi, torque_difference, gamma)


def feasible_range(
    wheel_speed_left: float, wheel_speed_right: float, b_max: float
) -> tuple[float, float]:
    """Feasible set N of torque differences tau_r^b - tau_l^b for viscous brakes (eqs. 15-16) [N m].

    N = [min B_r - max B_l, max B_r - min B_l] with the boxes of :func:`solve_ocb` (same rule
    for non-finite speeds). Forward same-sign speeds give [-b_max w_r, b_max w_l]; mixed signs
    give the interval between 0 and b_max (w_l - w_r).

    Raises:
        InvalidParameter: if b_max is not finite and > 0.
    """
    positive("", "b_max", b_max)
    l_lo, l_hi = _viscous_box(b_max, wheel_speed_left)
    r_lo, r_hi = _viscous_box(b_max, wheel_speed_right)
    return r_lo - l_hi, r_hi - l_lo


def capacity_box(wheel_speed: float, capacity: float) -> tuple[float, float]:
    """The box of a brake that delivers up to ``capacity`` [N m] against a wheel at ``wheel_speed``.

    Between 0 and -sgn(w) capacity: [-capacity, 0] rolling forward, [0, capacity] rolling
    backward, and {0} at rest (w == 0) or for a non-finite speed (no trustworthy sign).
    """
    # "w - w == 0" is False for NaN and +-inf.
    if wheel_speed > 0.0 and wheel_speed - wheel_speed == 0.0:
        return -capacity, 0.0
    if wheel_speed < 0.0 and wheel_speed - wheel_speed == 0.0:
        return 0.0, capacity
    return 0.0, 0.0


def rocb_factor(l: float, theta_tilde: float, T_d: float) -> float:
    """Relaxation factor of ROCB, f = min(1, V / T_d) with V = (l^2 + theta_tilde^2) / 2 (eq. 19).

    The ROCB request is f * torque_difference, clamped to N afterwards (scale, then clamp).
    A NaN error gives f = 1 (an unknown error is treated as a large one, as an infinite one is).

    Args:
        l: lateral error [m].
        theta_tilde: heading error [rad].
        T_d: comfort threshold, finite and > 0 [same units as V].

    Raises:
        InvalidParameter: if T_d is not finite and > 0.
    """
    if not 0.0 < T_d < math.inf:
        raise InvalidParameter(f"T_d must be finite and > 0, got {T_d!r}")
    v = 0.5 * (l * l + theta_tilde * theta_tilde)
    if v < T_d:
        return v / T_d
    return 1.0


def rocb_factor_batch(l: np.ndarray, theta_tilde: np.ndarray, T_d: np.ndarray) -> np.ndarray:
    """:func:`rocb_factor` for N walkers' (N,) arrays, equal to it to the bit.

    Raises:
        InvalidParameter: if any T_d is not finite and > 0.
    """
    bad = ~((T_d > 0.0) & (T_d < math.inf))
    if bad.any():
        raise InvalidParameter(f"T_d must be finite and > 0, got {float(T_d[bad][0])!r}")
    v = 0.5 * (l * l + theta_tilde * theta_tilde)
    with np.errstate(all="ignore"):
        return np.where(v < T_d, v / T_d, 1.0)
