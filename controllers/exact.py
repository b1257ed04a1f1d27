"""Array forms of the ``math`` functions the scalar equations use, equal to ``math``'s to the bit.

A vectorised equation must give its scalar form's bits (docs/method.md, section 13): the series
pass through quantisers and thresholds, so a last-bit difference can become a different run.
numpy's arithmetic (``+ - * /``, ``sqrt``) is correctly rounded and gives the scalar bits in the
same order of operations, but its transcendental functions are SIMD kernels chosen at run time
for the CPU: on an AVX-512 machine ``numpy.exp``, ``numpy.arctan2`` and ``numpy.tanh`` differ
from ``math``'s in the last bit for 5-38 % of arguments, and which functions differ depends on
the CPU. These forms call ``math`` per element (about 0.1 us each), so that the agreement of the
vectorised and scalar paths does not depend on the machine.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["atan2", "cos", "cube", "elementwise", "hypot", "sin", "tanh"]


def elementwise(fn: Callable[[float], float], x: np.ndarray) -> np.ndarray:
    """``fn`` (a scalar function of a float) of each element of ``x``, a float array.

    Total, as numpy's forms are: where ``math`` raises, the element is NaN for a domain error
    (the sine of an infinity) and an infinity of the argument's sign for an overflow (the cube
    of 1e300). A vectorised form evaluates every branch on every element and selects
    afterwards, so it meets arguments its scalar form never computes with."""
    values = x.ravel().tolist()
    try:
        out = list(map(fn, values))
    except (ValueError, OverflowError):
        out = [_total(fn, e) for e in values]
    return np.array(out, dtype=float).reshape(x.shape)


def _total(fn: Callable[[float], float], e: float) -> float:
    try:
        return fn(e)
    except ValueError:
        return math.nan
    except OverflowError:
        return math.copysign(math.inf, e)


def sin(x: np.ndarray) -> np.ndarray:
    """``math.sin`` of each element."""
    return elementwise(math.sin, x)


def cos(x: np.ndarray) -> np.ndarray:
    """``math.cos`` of each element."""
    return elementwise(math.cos, x)


def tanh(x: np.ndarray) -> np.ndarray:
    """``math.tanh`` of each element."""
    return elementwise(math.tanh, x)


def atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``math.atan2`` of each pair of elements of two float arrays of one shape (total: it
    raises for no float)."""
    out = list(map(math.atan2, y.ravel().tolist(), x.ravel().tolist()))
    return np.array(out, dtype=float).reshape(y.shape)


def hypot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``math.hypot`` of each pair of elements of two float arrays of one shape (total: it
    raises for no float)."""
    out = list(map(math.hypot, x.ravel().tolist(), y.ravel().tolist()))
    return np.array(out, dtype=float).reshape(x.shape)


def _cube(e: float) -> float:
    return e**3


def cube(x: np.ndarray) -> np.ndarray:
    """Python's ``e**3`` (libm's ``pow``) of each element; numpy's ``x**3`` multiplies."""
    return elementwise(_cube, x)
