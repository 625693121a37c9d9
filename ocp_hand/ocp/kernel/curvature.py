"""Low-rank curvature added to the QP's banded Hessian, by the Woodbury identity.

The QP works on the columns ``H^-1 a_r`` of its rows and on the unconstrained minimum
``zu = -H^-1 g``; with ``H`` banded (its Cholesky factor ``lb``) each column is one banded
solve. A term ``V' V`` added to the Hessian (``V`` of ``m`` rows, ``m`` small) leaves the
banded factor as it is: ``(H + V'V)^-1 = H^-1 - W' M^-1 W`` with ``W = V H^-1`` (row by
row) and ``M = I + V W'``, so a column of the curved QP is the banded one less ``m``
products. The object rows that track their touches (:mod:`~.grasp`) give such terms: a
row held where a bone's distance is least in time, with multiplier ``lam``, adds
``lam d_zt d_zt' / d_tt`` (the second-order change of the least distance as the touch
moves with the splines).
"""

from __future__ import annotations

from math import sqrt
from typing import NamedTuple

import numpy as np

from ._jit import _jit, _jit_inline
from .linalg import _band_solve, _chol_solve


class Curvature(NamedTuple):
    """The rank-``m`` term ``V' V`` and its Woodbury factors."""

    v: np.ndarray
    """``V`` (rows 0 .. m), shape (cap, n)."""
    w: np.ndarray
    """``W = V H^-1`` row by row, shape (cap, n)."""
    lm: np.ndarray
    """Lower Cholesky factor of ``M = I + V W'``, shape (cap, cap)."""
    tmp: np.ndarray
    """Scratch, shape (2, cap)."""
    span: np.ndarray
    """Each row's first nonzero entry and one past its last, shape (cap, 2): a tracked
    row's term lies on its segments' unknowns only."""
    m: int
    """The term's rank (0: no curvature)."""


@_jit
def no_curvature(n: int) -> Curvature:
    """The QP's Hessian as it is (rank 0) for ``n`` unknowns."""
    return Curvature(
        np.zeros((1, n)),
        np.zeros((1, n)),
        np.zeros((1, 1)),
        np.zeros((2, 1)),
        np.zeros((1, 2), dtype=np.int64),
        0,
    )


@_jit
def woodbury(v: np.ndarray, m: int, lb: np.ndarray) -> Curvature:
    """The factors of ``H + V'V`` for ``V = v[:m]`` (``H = L L'`` banded, ``lb``)."""
    cap, n = v.shape
    w = np.zeros((cap, n))
    lm = np.zeros((cap, cap))
    span = np.zeros((cap, 2), dtype=np.int64)
    for k in range(m):
        lo, hi = n, 0
        for u in range(n):
            if v[k, u] != 0.0:
                lo = min(lo, u)
                hi = u + 1
        span[k, 0], span[k, 1] = min(lo, hi), hi
        w[k] = v[k]
        _band_solve(lb, w[k], span[k, 0])
    for i in range(m):
        for j in range(i + 1):
            s = 1.0 if i == j else 0.0
            for u in range(span[i, 0], span[i, 1]):
                s += v[i, u] * w[j, u]
            for k in range(j):
                s -= lm[i, k] * lm[j, k]
            if i == j:
                lm[i, i] = sqrt(s)
            else:
                lm[i, j] = s / lm[j, j]
    return Curvature(v, w, lm, np.zeros((2, max(cap, 1))), span, m)


@_jit_inline
def _products(v: np.ndarray, span: np.ndarray, m: int, col: np.ndarray, y: np.ndarray) -> None:
    """``y = V col`` (each of the ``m`` rows of ``V`` over its span). Takes the arrays, not
    the named tuple: an inlined function counts a reference for each array of a named tuple
    passed to it, and this one runs once a column."""
    for k in range(m):
        s = 0.0
        for u in range(span[k, 0], span[k, 1]):
            s += v[k, u] * col[u]
        y[k] = s


@_jit
def curve_columns(cols: np.ndarray, lo: int, hi: int, c: Curvature) -> None:
    """``cols[r] = H^-1 a_r`` made ``(H + V'V)^-1 a_r`` for rows ``lo`` .. ``hi - 1``."""
    if c.m == 0:
        return
    y, x = c.tmp[0], c.tmp[1]
    v, w, span, lm, m = c.v, c.w, c.span, c.lm, c.m
    n = cols.shape[1]
    for r in range(lo, hi):
        col = cols[r]
        _products(v, span, m, col, y)
        _chol_solve(lm, m, y, x)
        for k in range(m):
            xk = x[k]
            for u in range(n):
                col[u] -= xk * w[k, u]


@_jit
def uncurve_columns(cols: np.ndarray, lo: int, hi: int, c: Curvature) -> None:
    """The inverse of :func:`curve_columns`: ``(H + V'V)^-1 a_r`` made ``H^-1 a_r``
    (``H^-1 (H + V'V) x = x + W' V x``)."""
    if c.m == 0:
        return
    n = cols.shape[1]
    y = c.tmp[0]
    v, w, span, m = c.v, c.w, c.span, c.m
    for r in range(lo, hi):
        col = cols[r]
        _products(v, span, m, col, y)
        for k in range(m):
            yk = y[k]
            for u in range(n):
                col[u] += yk * w[k, u]


@_jit
def curved_minimum(zu: np.ndarray, z: np.ndarray, c: Curvature, out: np.ndarray) -> None:
    """``out``: the unconstrained minimum of the objective with the term
    ``(z' - z)' V'V (z' - z) / 2`` added (centred on the iterate ``z``), from the
    objective's own ``zu = -H^-1 g``: ``(H + V'V)^-1 (H zu + V'V z)``."""
    out[:] = zu
    n = z.size
    for k in range(c.m):
        s = 0.0
        for u in range(c.span[k, 0], c.span[k, 1]):
            s += c.v[k, u] * z[u]
        for u in range(n):
            out[u] += s * c.w[k, u]
    col = out.reshape((1, n))
    curve_columns(col, 0, 1, c)


__all__ = [
    "Curvature",
    "curve_columns",
    "curved_minimum",
    "no_curvature",
    "uncurve_columns",
    "woodbury",
]
