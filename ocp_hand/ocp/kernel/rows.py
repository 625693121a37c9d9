"""The kernel's table of constraint rows: each row's unknowns and coefficients (a point of
a spline at a segment's place, a pinned value, a fingertip row), filled and grown in place;
the rows' products with the unknowns and with ``H^-1``'s columns for the multiplier view
(:func:`value_columns`); and the compiled sampler of a solution's angles
(:func:`sample_degrees`)."""

from __future__ import annotations

import numpy as np

from ..formulation import SIGN_ROW
from ..spline import TIME_SCALE_S
from ._jit import _jit, _jit_inline
from .linalg import _band_solve

# status codes of solve_finger
CONVERGED = 0


MAX_ITER = 1


SINGULAR = 2


NO_SETTLE = 3


NOT_FINITE = 4


BOUNDS_LEFT = 5


# columns of the int row table: 6 unknowns, then segment, joint, order, side (-1 for equalities),
# then NX, the row's unknowns beyond the first six, and those (from XI; an object row's, on
# every joint of its segment); of the float table: 6 coefficients, then the right-hand side,
# tau, and BANNED, then the coefficients of the unknowns beyond six (from XF)
SEG, JOINT, ORDER, SIDE, NX, XI = 6, 7, 8, 9, 10, 11


RHS, TAU, BANNED, XF = 6, 7, 8, 9


# the order column of the object rows (their joint column: the row's number) and of the contact
# knots' rate inequalities (:mod:`~.grasp`); their side column says whether the row's column
# H^-1 a_r is made (1) or is made only when the QP takes the row (0)
OBJECT_ROW, RATE_ROW = 200, 201


@_jit
def _grow(ri: np.ndarray, rf: np.ndarray, need: int) -> tuple[np.ndarray, np.ndarray]:
    """Row tables with room for ``need`` rows (doubled when full)."""
    if need <= ri.shape[0]:
        return ri, rf
    cap = max(need, 2 * ri.shape[0])
    ri2 = np.zeros((cap, ri.shape[1]), dtype=np.int64)
    rf2 = np.zeros((cap, rf.shape[1]))
    ri2[: ri.shape[0]] = ri
    rf2[: rf.shape[0]] = rf
    return ri2, rf2


@_jit_inline
def _basis_row(tau: float, h: float, order: int, unit: np.ndarray, out: np.ndarray) -> None:
    """``out[0:6]``: weights of (q0, v0, a0, q1, v1, a1) in the ``order``-th derivative
    (segment time) at ``tau`` on a segment of length ``h`` (as :func:`spline.rows`)."""
    for i in range(6):
        out[i] = 0.0
    power = 1.0  # tau ** (p - order), by products (no pow a term)
    for p in range(order, 6):
        f = 1.0
        for k in range(p - order + 1, p + 1):
            f *= k
        tp = f * power
        power *= tau
        for i in range(6):
            out[i] += unit[i, p] * tp
    scale = h**order
    out[0] /= scale
    out[1] *= h / scale
    out[2] *= h * h / scale
    out[3] /= scale
    out[4] *= h / scale
    out[5] *= h * h / scale


@_jit
def spline_pose(
    z: np.ndarray,
    ts: np.ndarray,
    h: np.ndarray,
    t_s: float,
    free: np.ndarray,
    fixed_q: np.ndarray,
    couple: float,
    pip: int,
    dip: int,
    unit: np.ndarray,
    row: np.ndarray,
    q: np.ndarray,
) -> int:
    """``q`` (n_joints,): every joint's angle [rad] at time ``t_s`` [s] of the splines
    ``z`` on knots ``ts`` (scaled time, segment lengths ``h``), held at the ends outside
    them, the fixed joints and the coupling ``dip = couple * pip`` (NaN: none) filled in;
    ``row`` (6,): the value's weights of the segment's unknowns there (q0, v0, a0, q1, v1,
    a1 of each joint). Returns the segment."""
    K = ts.size
    nj = free.size
    B = 3 * nj
    x = min(max(t_s / TIME_SCALE_S, ts[0]), ts[K - 1])
    s = 0  # the last knot at or before x, the last segment at most (no call: see _basis_row)
    while s < K - 2 and ts[s + 1] <= x:
        s += 1
    _basis_row((x - ts[s]) / h[s], h[s], 0, unit, row)
    for c in range(fixed_q.size):
        q[c] = fixed_q[c]
    for j in range(nj):
        a = s * B + 3 * j
        b = a + B
        v = 0.0
        for d in range(3):
            v += row[d] * z[a + d] + row[3 + d] * z[b + d]
        q[free[j]] = v
    if couple == couple:
        q[dip] = couple * q[pip]
    return int(s)


@_jit
def sample_degrees(
    z: np.ndarray,
    ts: np.ndarray,
    h: np.ndarray,
    t_s: np.ndarray,
    free: np.ndarray,
    fixed_q: np.ndarray,
    couple: float,
    lower: np.ndarray,
    upper: np.ndarray,
    roundoff: float,
    unit: np.ndarray,
    out: np.ndarray,
    pip: int = 2,
    dip: int = 3,
) -> None:
    """``out[i]``: every joint's angle [deg] (the planar finger's cmc, mcp, pip, dip) at time
    ``t_s[i]`` [s] of the splines ``z`` on knots ``ts`` (scaled time, segment lengths
    ``h``), held at the ends outside them, fixed joints and the coupling ``dip = couple *
    pip`` (NaN: none; ``pip``, ``dip`` the joints' indices) filled in, and values past a
    bound by at most ``roundoff`` [rad] put on it (as
    :meth:`~ocp_hand.ocp.solution.FingerSolution.q_rad`)."""
    nq = fixed_q.size
    row = np.zeros(6)
    q = np.zeros(nq)
    for i in range(t_s.size):
        spline_pose(z, ts, h, t_s[i], free, fixed_q, couple, pip, dip, unit, row, q)
        for c in range(nq):
            v = q[c]
            if lower[c] - roundoff <= v <= upper[c] + roundoff:
                v = min(max(v, lower[c]), upper[c])
            out[i, c] = v * (180.0 / np.pi)


@_jit
def _set_point_row(
    ri: np.ndarray,
    rf: np.ndarray,
    r: int,
    seg: int,
    joint: int,
    order: int,
    side: int,
    tau: float,
    B: int,
    h: np.ndarray,
    lim: np.ndarray,
    unit: np.ndarray,
) -> None:
    """Row ``r``: ``side * q_joint^(order)(tau) <= side * limit`` on segment ``seg``; orders
    from :data:`SIGN_ROW` up are sign rows ``side * q^(order - SIGN_ROW) <= 0``."""
    for d in range(3):
        ri[r, d] = seg * B + 3 * joint + d
        ri[r, 3 + d] = (seg + 1) * B + 3 * joint + d
    ri[r, SEG] = seg
    ri[r, JOINT] = joint
    ri[r, ORDER] = order
    ri[r, SIDE] = side
    ri[r, NX] = 0
    _basis_row(tau, h[seg], order % SIGN_ROW, unit, rf[r, :6])
    for i in range(6):
        rf[r, i] *= side
    if order < SIGN_ROW:
        rf[r, RHS] = lim[order, 1, joint] if side > 0 else -lim[order, 0, joint]
    else:
        rf[r, RHS] = 0.0
    rf[r, TAU] = tau


@_jit
def _set_linear_row(
    ri: np.ndarray, rf: np.ndarray, m: int, idx: np.ndarray, cf: np.ndarray
) -> None:
    """Table row ``m``: ``cf[:6] . z[idx] <= cf[6]`` (or ``=``)."""
    for a in range(6):
        ri[m, a] = idx[a]
        rf[m, a] = cf[a]
    ri[m, NX] = 0
    rf[m, RHS] = cf[6]


@_jit
def _row_dot(ri: np.ndarray, rf: np.ndarray, r: int, z: np.ndarray) -> float:
    """``a_r . z`` for a row of six unknowns (a table without wide rows: its own function,
    as the loop over a wide row's other unknowns slows every narrow one by about a tenth,
    measured on the five fingers' warm solves)."""
    acc = 0.0
    for a in range(6):
        acc += rf[r, a] * z[ri[r, a]]
    return acc


@_jit
def _row_dot_wide(ri: np.ndarray, rf: np.ndarray, r: int, z: np.ndarray) -> float:
    """``a_r . z`` in a table with wide rows (:data:`NX`)."""
    acc = _row_dot(ri, rf, r, z)
    for a in range(ri[r, NX]):
        acc += rf[r, XF + a] * z[ri[r, XI + a]]
    return acc


@_jit
def _gram(ri: np.ndarray, rf: np.ndarray, r: int, s: int, cols: np.ndarray) -> float:
    """``a_s H^-1 a_r`` from row r's column ``H^-1 a_r`` (see :func:`_fill_columns`)."""
    acc = 0.0
    for b in range(6):
        cb = rf[s, b]
        if cb != 0.0:
            acc += cb * cols[r, ri[s, b]]
    return acc


@_jit
def _gram_wide(ri: np.ndarray, rf: np.ndarray, r: int, s: int, cols: np.ndarray) -> float:
    """:func:`_gram` in a table with wide rows (:data:`NX`)."""
    acc = _gram(ri, rf, r, s, cols)
    for b in range(ri[s, NX]):
        acc += rf[s, XF + b] * cols[r, ri[s, XI + b]]
    return acc


@_jit
def _fill_columns(
    ri: np.ndarray, rf: np.ndarray, cols: np.ndarray, lo: int, hi: int, lb: np.ndarray
) -> None:
    """``cols[r] = H^-1 a_r`` for rows ``lo`` to ``hi - 1`` (banded solves with the
    Cholesky factor ``lb``): with them an entry of the Gram matrix costs six products and
    the primal point one pass per active row."""
    for r in range(lo, hi):
        col = cols[r]
        first = _scatter_row(ri, rf, r, col)
        if first < col.size:
            _band_solve(lb, col, first)


@_jit
def _scatter_row(ri: np.ndarray, rf: np.ndarray, r: int, out: np.ndarray) -> int:
    """``out = a_r`` (zero but for row ``r``'s unknowns); returns its first unknown
    (``out.size`` for an empty row)."""
    out[:] = 0.0
    first = out.size
    for a in range(6):
        c = rf[r, a]
        if c != 0.0:
            out[ri[r, a]] += c
            first = min(first, ri[r, a])
    if ri.shape[1] > XI:
        for a in range(ri[r, NX]):
            u = ri[r, XI + a]
            out[u] += rf[r, XF + a]
            first = min(first, u)
    return first


@_jit
def _fill_value_columns(
    ri: np.ndarray, rf: np.ndarray, cols: np.ndarray, lo: int, hi: int, qcols: np.ndarray, B: int
) -> None:
    """As :func:`_fill_columns` for rows on the knots' values only (fingertip and pinned
    rows), from the value columns of ``H^-1`` (:func:`value_columns`): no banded solves."""
    nj = B // 3
    for r in range(lo, hi):
        col = cols[r]
        col[:] = 0.0
        for a in range(6):
            c = rf[r, a]
            if c != 0.0:
                u = ri[r, a]
                src = qcols[(u // B) * nj + (u % B) // 3]
                for q in range(col.size):
                    col[q] += c * src[q]


@_jit
def value_columns(lb: np.ndarray, K: int, nj: int) -> np.ndarray:
    """``H^-1 e_u`` for every value unknown ``u`` (knot k, joint j), row ``k nj + j``."""
    B = 3 * nj
    n = K * B
    out = np.zeros((K * nj, n))
    for k in range(K):
        for j in range(nj):
            u = k * B + 3 * j
            col = out[k * nj + j]
            col[u] = 1.0
            _band_solve(lb, col, u)
    return out
