"""The kernel's linear algebra: banded products and solves with the Hessian's Cholesky
factor (LAPACK's lower band storage), and the dense Cholesky factor of the active rows'
Gram matrix, solved with and updated as rows leave it."""

from __future__ import annotations

from math import sqrt

import numpy as np

from ._jit import _jit


@_jit
def _band_quadratic(lb: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """``d' H d = |L' d|^2`` for ``d = x - y``, with ``H = L L'`` banded (``lb``, LAPACK's
    lower band storage)."""
    bw = lb.shape[0] - 1
    n = x.size
    quad = 0.0
    for j in range(n):
        acc = 0.0
        for i in range(j, min(n, j + bw + 1)):
            acc += lb[i - j, j] * (x[i] - y[i])
        quad += acc * acc
    return quad


@_jit
def _band_solve(lb: np.ndarray, x: np.ndarray, first: int) -> None:
    """``x = H^-1 x`` in place with ``H = L L'`` banded (``lb``, LAPACK's lower band
    storage: ``lb[i - j, j] = L[i, j]``); ``x`` is zero before index ``first``."""
    bw = lb.shape[0] - 1
    n = x.size
    for i in range(first, n):
        acc = x[i]
        for j in range(max(first, i - bw), i):
            acc -= lb[i - j, j] * x[j]
        x[i] = acc / lb[0, i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, min(n, i + bw + 1)):
            acc -= lb[k - i, i] * x[k]
        x[i] = acc / lb[0, i]


@_jit
def _delete(L: np.ndarray, na: int, pos: int) -> None:
    """The Cholesky factor ``L`` of ``M`` (``na`` rows) made that of ``M`` without row and
    column ``pos``, in place (rows ``0 .. na - 2``): the rows below ``pos`` move up, and
    Givens rotations of neighbouring columns make the factor lower triangular again.
    ``O(na^2)`` instead of a new factorisation; the pivots only grow (a row fewer)."""
    for i in range(pos, na - 1):
        for k in range(i + 2):
            L[i, k] = L[i + 1, k]
    for j in range(pos, na - 1):
        x, y = L[j, j], L[j, j + 1]
        r = sqrt(x * x + y * y)
        c, s = x / r, y / r
        for i in range(j, na - 1):
            a, b = L[i, j], L[i, j + 1]
            L[i, j] = c * a + s * b
            L[i, j + 1] = c * b - s * a
        L[j, j + 1] = 0.0
    for i in range(na - 1):
        L[i, na - 1] = 0.0


@_jit
def _chol_solve(L: np.ndarray, na: int, y: np.ndarray, out: np.ndarray) -> None:
    """``out = M^-1 y`` with ``M = L L'``."""
    for i in range(na):
        s = y[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(na - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, na):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@_jit
def sym_extremes(G: np.ndarray, D: int) -> tuple[float, float]:
    """The smallest and largest eigenvalues of the symmetric ``G[:D, :D]`` (D <= 3; ``G``
    is overwritten) by cyclic Jacobi rotations (Golub and Van Loan 2013, section 8.5):
    each rotation zeroes one off-diagonal entry, the sweeps converge quadratically, and
    the eigenvalues come out to a few units in the last place of the largest, as LAPACK's
    ``dsyevd`` gives them (tested against ``numpy.linalg.eigvalsh``), with no LAPACK call
    and nothing allocated."""
    for _ in range(16):
        off = 0.0
        scale = 0.0
        for p in range(D):
            scale += G[p, p] * G[p, p]
            for q in range(p + 1, D):
                off += G[p, q] * G[p, q]
        if not off > 1e-36 * scale:  # the rest moves the eigenvalues by < 1e-36 relative
            break
        for p in range(D):
            for q in range(p + 1, D):
                apq = G[p, q]
                if apq == 0.0:
                    continue
                theta = (G[q, q] - G[p, p]) / (2.0 * apq)
                if abs(theta) > 1e150:
                    t = 0.5 / theta
                else:
                    t = 1.0 / (abs(theta) + sqrt(theta * theta + 1.0))
                    if theta < 0.0:
                        t = -t
                c = 1.0 / sqrt(t * t + 1.0)
                s = t * c
                G[p, p] -= t * apq
                G[q, q] += t * apq
                G[p, q] = 0.0
                G[q, p] = 0.0
                for r in range(D):
                    if r != p and r != q:
                        grp, grq = G[r, p], G[r, q]
                        G[r, p] = c * grp - s * grq
                        G[p, r] = G[r, p]
                        G[r, q] = s * grp + c * grq
                        G[q, r] = G[r, q]
    lo, hi = G[0, 0], G[0, 0]
    for p in range(1, D):
        lo = min(lo, G[p, p])
        hi = max(hi, G[p, p])
    return lo, hi
