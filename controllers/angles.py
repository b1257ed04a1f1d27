"""The one angle wrap of the project."""

from __future__ import annotations

import math
from typing import overload

import numpy as np

_TAU = 2.0 * math.pi


@overload
def wrap_angle(a: float) -> float: ...
@overload
def wrap_angle(a: np.ndarray) -> np.ndarray: ...
def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle [rad] into (-pi, pi].

    Scalars (Python or numpy floats) return a float, computed with the exact IEEE remainder;
    arrays return an array of the same shape. Non-finite input gives nan.
    """
    if isinstance(a, int | float):
        if not math.isfinite(a):
            return math.nan
        r = math.remainder(a, _TAU)
        # remainder() returns [-pi, pi]; -pi belongs to the other end of the interval.
        return math.pi if r == -math.pi else r
    arr = np.asarray(a, dtype=float)
    wrapped = arr - _TAU * np.round(arr / _TAU)
    wrapped = np.where(wrapped > math.pi, wrapped - _TAU, wrapped)
    return np.where(wrapped <= -math.pi, wrapped + _TAU, wrapped)


def wrap_angles_exact(a: np.ndarray) -> np.ndarray:
    """:func:`wrap_angle` of each element of a float array, to the bit of the scalar form (the
    array form of :func:`wrap_angle` rounds differently far from zero). Elements already in
    (-pi, pi] are returned as they are, which is what the exact remainder gives them; only the
    others (and NaN) go through the scalar wrap."""
    out = np.array(a, dtype=float)
    outside = np.flatnonzero(~((out > -math.pi) & (out <= math.pi)))
    for i in outside.tolist():
        out[i] = wrap_angle(float(out[i]))
    return out
