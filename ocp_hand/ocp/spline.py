"""The joint splines: quintic Hermite segments with knots at the key frames, C2 throughout.

Each free joint is a piecewise quintic; at every knot it has a value ``q``, a rate
``v`` and an acceleration ``a`` (time in units of :data:`TIME_SCALE_S`, so that all
are of order one), shared by the two segments that meet there, which makes the
spline C2. On a segment of length ``h`` with ``tau = s / h`` in [0, 1]::

    q(tau) = q0 H0 + h v0 H1 + h^2 a0 H2 + q1 H3 + h v1 H4 + h^2 a1 H5

with the quintic Hermite basis H0..H5. The basis is declared once here, as a
CasADi expression; everything numeric (evaluation rows, the exact integrals of
the objective, the polynomial coefficients used to find a segment's extremes) is
derived from it.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

TIME_SCALE_S = 0.1
"""Internal time unit [s]: rates and accelerations are per 0.1 s and per (0.1 s)^2."""

ORDERS = 4
"""Derivatives the rows cover: value, rate, acceleration, jerk (0..3)."""

GAUSS_POINTS = 6
"""Gauss-Legendre points per segment: exact for the degree-10 integrands of the objective."""


@lru_cache(maxsize=1)
def hermite_basis() -> ca.Function:
    """``basis(tau, h) -> (6, ORDERS)``: the six basis weights of the end values
    ``(q0, v0, a0, q1, v1, a1)`` and their derivatives in segment time, d^m/ds^m."""
    tau = ca.SX.sym("tau")
    h = ca.SX.sym("h")
    t2, t3, t4, t5 = tau**2, tau**3, tau**4, tau**5
    weights = ca.vertcat(
        1 - 10 * t3 + 15 * t4 - 6 * t5,
        h * (tau - 6 * t3 + 8 * t4 - 3 * t5),
        h**2 * (t2 - 3 * t3 + 3 * t4 - t5) / 2,
        10 * t3 - 15 * t4 + 6 * t5,
        h * (-4 * t3 + 7 * t4 - 3 * t5),
        h**2 * (t3 - 2 * t4 + t5) / 2,
    )
    cols = [weights]
    for _ in range(1, ORDERS):
        cols.append(ca.jacobian(cols[-1], tau) / h)
    return ca.Function("hermite_basis", [tau, h], [ca.horzcat(*cols)], ["tau", "h"], ["rows"])


@lru_cache(maxsize=1)
def _unit_coefficients() -> np.ndarray:
    """``C[i, p]``: coefficient of tau^p in basis weight i on a unit segment with h = 1.

    Taylor coefficients at tau = 0 of the CasADi basis (exact for polynomials).
    """
    tau = ca.SX.sym("tau")
    w = hermite_basis()(tau, 1.0)[:, 0]
    out = np.zeros((6, 6))
    d = w
    fact = 1.0
    for p in range(6):
        out[:, p] = np.asarray(ca.Function("d", [tau], [d])(0.0)).ravel() / fact
        d = ca.jacobian(d, tau)
        fact *= p + 1
    return out


def scale_vector(h: np.ndarray) -> np.ndarray:
    """``(n_seg, 6)``: how each end value enters a segment of length h: (1, h, h^2, 1, h, h^2)."""
    h = np.asarray(h, dtype=float)
    one = np.ones_like(h)
    return np.stack([one, h, h**2, one, h, h**2], axis=-1)


def rows(tau: np.ndarray, h: np.ndarray, order: int = 0) -> np.ndarray:
    """Evaluation rows on segments: ``(n, 6)`` weights of the end values for the
    ``order``-th derivative (segment time) at ``tau`` on segments of length ``h``."""
    tau = np.asarray(tau, dtype=float)
    h = np.asarray(h, dtype=float)
    ct, shift = _derivative_basis(order)  # (6 - order, 6), exponents 0 .. 5 - order
    weights = np.power.outer(tau, shift) @ ct  # (n, 6) in the unit-h parametrisation
    return weights * scale_vector(h) / h[..., None] ** order


@lru_cache(maxsize=ORDERS)
def _derivative_basis(order: int) -> tuple[np.ndarray, np.ndarray]:
    """``(C_m, p)``: the unit-segment basis of the ``order``-th derivative as
    ``tau^p @ C_m`` (``d^m/dtau^m tau^k = k! / (k - m)! tau^(k - m)``)."""
    c = _unit_coefficients()  # (6, 6) in tau^k for h = 1
    k = np.arange(order, 6)
    fall = np.array([np.prod(np.arange(j - order + 1, j + 1)) for j in k], dtype=float)
    return (c[:, order:] * fall).T.copy(), (k - order).astype(float)


def monomials(z_seg: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Polynomial coefficients in tau (low to high) of segments with end values ``z_seg``.

    Parameters
    ----------
    z_seg : ndarray, shape (..., 6)
        End values (q0, v0, a0, q1, v1, a1).
    h : ndarray, shape (...)
        Segment lengths.
    """
    return (np.asarray(z_seg) * scale_vector(h)) @ _unit_coefficients()


@lru_cache(maxsize=8)
def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``n``-point Gauss-Legendre rule on [-1, 1]: nodes (ascending) and weights, by
    Golub and Welsch (the eigenvalues of the Jacobi matrix of the Legendre recurrence, the
    weights from the first components of its eigenvectors): what
    ``numpy.polynomial.legendre.leggauss`` gives (tested equal), without importing
    ``numpy.polynomial`` (5 ms of every one-shot command's start-up)."""
    k = np.arange(1, n)
    off = k / np.sqrt(4.0 * k**2 - 1.0)
    nodes, vectors = np.linalg.eigh(np.diag(off, 1) + np.diag(off, -1))
    return nodes, 2.0 * vectors[0] ** 2


@lru_cache(maxsize=1)
def _gauss() -> tuple[np.ndarray, np.ndarray]:
    x, w = gauss_legendre(GAUSS_POINTS)
    return 0.5 * (x + 1.0), 0.5 * w


def gram(h: np.ndarray, order: int) -> np.ndarray:
    """``(n_seg, 6, 6)``: exact integral over each segment of ``r r^T`` for the rows ``r`` of
    the ``order``-th derivative, in segment time (``h`` times the unit-tau integral)."""
    x, w = _gauss()
    h = np.asarray(h, dtype=float)
    r = rows(np.tile(x, (h.size, 1)), np.repeat(h[:, None], x.size, axis=1), order)
    return np.einsum("sg,sgi,sgj->sij", w[None, :] * h[:, None], r, r)


__all__ = [
    "GAUSS_POINTS",
    "ORDERS",
    "TIME_SCALE_S",
    "gram",
    "hermite_basis",
    "monomials",
    "rows",
    "scale_vector",
]
