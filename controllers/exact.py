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

__all__ = ["cos", "cube", "elementwise", "sin", "tanh"]


def elementwise(fn: Callable[[float], float], x: np.ndarray) -> np.ndarray:
    """``fn`` (a scalar function of a float) of each element of ``x``, a float array."""
    return np.fromiter(map(fn, x.ravel().tolist()), dtype=float, count=x.size).reshape(x.shape)


def sin(x: np.ndarray) -> np.ndarray:
    """``math.sin`` of each element."""
    return elementwise(math.sin, x)


def cos(x: np.ndarray) -> np.ndarray:
    """``math.cos`` of each element."""
    return elementwise(math.cos, x)


def tanh(x: np.ndarray) -> np.ndarray:
    """``math.tanh`` of each element."""
    return elementwise(math.tanh, x)


def _cube(e: float) -> float:
    return e**3


def cube(x: np.ndarray) -> np.ndarray:
    """Python's ``e**3`` (libm's ``pow``) of each element; numpy's ``x**3`` multiplies."""
    return elementwise(_cube, x)
