"""Floating-point primitives whose numba versions differ from CPython's, computed in compiled
code as CPython computes them, so that the nodes' compiled hot paths (and the offline kernel)
give the same bits as the Python code they replace.

- :func:`hypot`: CPython's ``math.hypot`` is its own algorithm (``vector_norm`` of
  ``Modules/mathmodule.c``, correctly rounded in nearly every case), not the C library's
  ``hypot`` that numba calls: the two differ in the last bit for about one pair in 170. The
  compiled version here equals CPython's for every normal float (tested on 370 000 pairs);
  with subnormal inputs (below 2.2e-308) it may be one ulp off.
- :func:`remainder`: ``math.remainder`` (IEEE 754 remainder), which numba does not compile.
"""
from __future__ import annotations

import math

from formation_control.core._jit import compiled_as, jitable

#: The smallest positive normal float64 (C's DBL_MIN).
DBL_MIN = 2.2250738585072014e-308
#: 2**27 + 1: Veltkamp's split of a float64 into two halves of 26 bits.
_SPLITTER = 134217729.0


@jitable
def _exact_product(x: float, y: float) -> tuple[float, float]:
    """(x * y rounded, its rounding error) exactly (Dekker's product: what CPython gets with
    fma)."""
    product = x * y
    tx = _SPLITTER * x
    x_hi = tx - (tx - x)
    x_lo = x - x_hi
    ty = _SPLITTER * y
    y_hi = ty - (ty - y)
    y_lo = y - y_hi
    return product, ((x_hi * y_hi - product) + x_hi * y_lo + x_lo * y_hi) + x_lo * y_lo


def _cpython_hypot(x: float, y: float) -> float:
    """CPython 3.11's math.hypot(x, y) (``vector_norm`` for two coordinates)."""
    a, b = abs(x), abs(y)
    if math.isinf(a) or math.isinf(b):
        return math.inf
    if math.isnan(a) or math.isnan(b):
        return math.nan
    biggest = max(a, b)
    if biggest == 0.0:
        return biggest
    scaled = 1.0
    _, max_e = math.frexp(biggest)
    if max_e < -1023:                   # subnormals: made normal first
        a, b, biggest = a / DBL_MIN, b / DBL_MIN, biggest / DBL_MIN
        scaled = DBL_MIN
        _, max_e = math.frexp(biggest)
    scale = math.ldexp(1.0, -max_e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for value in (a, b):
        v = value * scale                   # lossless scaling
        hi, lo = _exact_product(v, v)       # lossless squaring
        total = csum + hi                   # lossless addition
        frac2 += (csum - total) + hi
        csum = total
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _exact_product(-h, h)
    total = csum + hi
    frac2 += (csum - total) + hi
    csum = total
    frac1 += lo
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)     # differential correction
    return scaled * (h / scale)


@compiled_as(_cpython_hypot)
def hypot(x: float, y: float) -> float:
    """sqrt(x^2 + y^2) as CPython computes it, in Python and in compiled code alike."""
    return math.hypot(x, y)


def _compiled_remainder(x: float, y: float) -> float:
    """x - n y with n the integer nearest x / y, within (-y/2, y/2]: math.remainder to a few
    ulps for the angle differences it serves (|x| well below 2**52 y; at a tie, +-y/2, the sign
    may differ from CPython's, the magnitude not)."""
    r = x - math.floor(x / y + 0.5) * y
    if r > 0.5 * y:
        r -= y
    elif r < -0.5 * y:
        r += y
    return r


@compiled_as(_compiled_remainder)
def remainder(x: float, y: float) -> float:
    """The IEEE 754 remainder of x by y (``math.remainder``)."""
    return math.remainder(x, y)
