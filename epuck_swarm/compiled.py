"""Scalar math for compiled decisions, bit for bit equal to the Python the controllers run.

A swarm program's decision (``epuck_swarm.swarm``) must compute exactly what its per-robot
twin computes, because the continuous backend acts on every bit of a heading. numba's
``math.atan2``, ``cos``, ``sin`` and ``sqrt`` and its float ``%`` give CPython's results
(``tests/test_swarm_path.py`` checks them on random values); its ``math.hypot`` does not, so
:func:`hypot` is CPython's algorithm.
"""

from __future__ import annotations

import math

from numba import njit

_TAU = 2.0 * math.pi
_T27 = 134217729.0  # 2 ** 27 + 1, Veltkamp's splitting constant


@njit(cache=True, nogil=True)
def wrap(angle):  # pragma: no cover
    """``angles.wrap`` compiled: the same bits (Python's and numba's float ``%`` agree)."""
    return (angle + math.pi) % _TAU - math.pi


@njit(cache=True, nogil=True)
def hypot(a, b):  # pragma: no cover
    """CPython 3.11's ``math.hypot`` of two floats, bit for bit.

    numba's ``math.hypot`` calls the C library's, which differs from CPython's own
    (``vector_norm`` in Modules/mathmodule.c) in the last bit about once in 200 calls; a
    compiled decision must see the lengths its Python twin sees, so this is that algorithm.
    """
    x0 = abs(a)
    x1 = abs(b)
    if math.isinf(x0) or math.isinf(x1):
        return math.inf
    if math.isnan(x0) or math.isnan(x1):
        return math.nan
    mx = x0 if x0 >= x1 else x1
    if mx == 0.0:
        return mx
    _, max_e = math.frexp(mx)
    if max_e < -1023:
        csum = 1.0
        frac1 = 0.0
        for k in range(2):
            x = (x0 if k == 0 else x1) / mx
            x = x * x
            old = csum
            csum += x
            frac1 += (old - csum) + x
        return mx * math.sqrt(csum - 1.0 + frac1)
    scale = math.ldexp(1.0, -max_e)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    frac3 = 0.0
    for k in range(2):
        x = (x0 if k == 0 else x1) * scale
        t = x * _T27
        hi = t - (t - x)
        lo = x - hi
        x = hi * hi
        old = csum
        csum += x
        frac1 += (old - csum) + x
        x = 2.0 * hi * lo
        old = csum
        csum += x
        frac2 += (old - csum) + x
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    x = h
    t = x * _T27
    hi = t - (t - x)
    lo = x - hi
    x = -hi * hi
    old = csum
    csum += x
    frac1 += (old - csum) + x
    x = -2.0 * hi * lo
    old = csum
    csum += x
    frac2 += (old - csum) + x
    x = -lo * lo
    old = csum
    csum += x
    frac3 += (old - csum) + x
    x = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + x / (2.0 * h)) / scale
