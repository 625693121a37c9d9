"""The fast solver's inner loop, compiled: SQP over a dual active set, in the space of
the active rows' multipliers, and the per-solve preparation before it.

The same algorithm as :mod:`ocp_hand.ocp.fast` (Gauss-Newton SQP with the objective's
constant Hessian; every QP by a dual active-set method (Goldfarb and Idnani 1983) over
a growing set of bound points, found by searching each segment's extremes), written
as loops over plain arrays so that numba compiles it (called through
:mod:`ocp_hand.ocp.compiled`). The difference is the linear algebra: the Hessian ``H`` is
positive definite in mode ``both`` (the angle target) and constant for a key-frame shape.

* **Multiplier view** (up to :data:`MAX_KNOTS` key frames): each QP works with the active
  rows' Gram matrix ``M = A H^-1 A'``; every row touches at most six unknowns, so an entry
  costs six products given ``H^-1 a_r`` (banded solves with the Cholesky factor of ``H``,
  which the solver object keeps per shape). A joining row is appended to the factor of
  ``M``, a leaving one removed by Givens rotations. The cost grows with the cube of the
  rows (the fingertip rows of every key frame among them).
* **Stagewise view** (longer clips): the equality rows (fingertips linearised, pinned
  knots) are eliminated knot by knot (an orthonormal basis of the directions each
  knot's rows leave free), the reduced Hessian is block tridiagonal and factored block
  by block, and only bound rows enter the multiplier space; cost linear in the clip.

Unlike the numpy path, every QP searches the splines for bound points (the search costs
microseconds here, and it saves SQP iterations), and with ``exact_touches`` the rows move
onto their touches between the SQP's QPs (:func:`settle_rows`), not inside each QP's
exchange: each move then costs one SQP iteration, and the moves ride along with the
iterations the fingertip rows need anyway.

:func:`solve_glove` does a whole solve in one call: the conditioning of glove angles, the
objective's linear term, the warm start, the SQP and the objective at its answer. The
numpy code each part mirrors stays the reference, and the tests hold each to it.

Everything here runs uncompiled as well (the tests compare the two). It is one module on
purpose: numba's disk cache follows each file's own time stamp, so a compiled caller in
another file would go on calling an older compile of what it calls here.
"""

from __future__ import annotations

from collections.abc import Callable
from math import comb, cos, inf, isfinite, sin, sqrt
from typing import Any, TypeVar, cast

import numba
import numpy as np

from ..timegrid import TIME_TOL_S
from .formulation import SIGN_ROW
from .spline import TIME_SCALE_S

# the numpy path's tolerances and the formulation's constants, the same here (numba reads
# them when it compiles)
from .tolerances import (
    EXTREME_HALVINGS,
    EXTREME_NEWTON,
    EXTREME_NUDGES,
    EXTREME_STEP_TOL,
    FLAT_GATE,
    FLAT_STEP_TOL,
    FLAT_STEPS,
    HELD_TOL,
    MAX_EXCHANGES,
    MAX_MOVES,
    MULTIPLIER_TOL,
    ON_BOUND_RAD,
    SAMPLES_PER_SEGMENT,
    STALL_AFTER,
    STALL_RATIO,
    STEP_TOL,
    TIP_TOL_MM,
    TOUCH_MERGE,
    TOUCH_NEWTON,
    TOUCH_REACH,
    TOUCH_TAU_TOL,
    VIOLATION_ADD,
    VIOLATION_SCREEN,
    VIOLATION_TOL,
)

F = TypeVar("F", bound=Callable[..., Any])


def _jit(fn: F) -> F:
    """Compiled by numba (cached on disk), releasing the interpreter lock while it runs;
    ``fn.py_func`` is the plain Python (the tests run both)."""
    return cast(F, numba.njit(cache=True, nogil=True)(fn))


MAX_KNOTS = 32
"""Largest number of key frames a finger may have for the multiplier view (every row in
the dense Gram matrix, cubic in the clip); longer clips take the stagewise view (the
equality rows eliminated knot by knot, linear in the clip). Measured here, four fingers of
a CyberGlove clip: 30 key frames 0.46 ms against 0.50 ms stagewise, 40 key frames 0.82 ms
against 0.57 ms, 150 key frames 30 ms against 4.5 ms."""


# status codes of solve_finger
CONVERGED = 0
MAX_ITER = 1
SINGULAR = 2
NO_SETTLE = 3
NOT_FINITE = 4
BOUNDS_LEFT = 5

# columns of the int row table: 6 unknowns, then segment, joint, order, side (-1 for equalities);
# of the float table: 6 coefficients, then the right-hand side, tau, and BANNED
SEG, JOINT, ORDER, SIDE = 6, 7, 8, 9
RHS, TAU, BANNED = 6, 7, 8


@_jit
def _grow(ri: np.ndarray, rf: np.ndarray, need: int) -> tuple[np.ndarray, np.ndarray]:
    """Row tables with room for ``need`` rows (doubled when full)."""
    if need <= ri.shape[0]:
        return ri, rf
    cap = max(need, 2 * ri.shape[0])
    ri2 = np.zeros((cap, 10), dtype=np.int64)
    rf2 = np.zeros((cap, 9))
    ri2[: ri.shape[0]] = ri
    rf2[: rf.shape[0]] = rf
    return ri2, rf2


@_jit
def _basis_row(tau: float, h: float, order: int, unit: np.ndarray, out: np.ndarray) -> None:
    """``out[0:6]``: weights of (q0, v0, a0, q1, v1, a1) in the ``order``-th derivative
    (segment time) at ``tau`` on a segment of length ``h`` (as :func:`spline.rows`)."""
    for i in range(6):
        out[i] = 0.0
    for p in range(order, 6):
        f = 1.0
        for k in range(p - order + 1, p + 1):
            f *= k
        tp = f * tau ** (p - order)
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
def touch_peaks(
    z: np.ndarray,
    ts: np.ndarray,
    h: np.ndarray,
    nj: int,
    seg0: np.ndarray,
    joint: np.ndarray,
    order: np.ndarray,
    side: np.ndarray,
    tau0: np.ndarray,
    unit: np.ndarray,
    newton: int,
    tol: float,
    reach: float,
) -> tuple[np.ndarray, np.ndarray]:
    """As :meth:`ocp_hand.ocp.formulation.FingerFormulation.touch_peaks`: from each bound
    row's place, Newton's method on the derivative of the whole spline (at most ``newton``
    steps, a row's own steps below ``tol`` segment time ending them); the peaks (scaled
    time) and whether each is a maximum of ``side * q^(order)`` within ``reach``."""
    n = seg0.size
    K = ts.size
    B = 3 * nj
    u = np.empty(n)
    ok = np.ones(n, dtype=np.bool_)
    r1 = np.empty(6)
    r2 = np.empty(6)
    for i in range(n):
        u0 = ts[seg0[i]] + tau0[i] * h[seg0[i]]
        ui = u0
        for _ in range(newton):
            seg = 0
            while seg < K - 2 and ts[seg + 1] <= ui:  # the segment holding ui
                seg += 1
            tau = (ui - ts[seg]) / h[seg]
            _basis_row(tau, h[seg], order[i] + 1, unit, r1)
            _basis_row(tau, h[seg], order[i] + 2, unit, r2)
            a = seg * B + 3 * joint[i]
            p1 = 0.0
            p2 = 0.0
            for d in range(3):
                p1 += r1[d] * z[a + d] + r1[3 + d] * z[a + B + d]
                p2 += r2[d] * z[a + d] + r2[3 + d] * z[a + B + d]
            if not side[i] * p2 < 0.0:
                ok[i] = False
                break
            step = p1 / p2
            ui = min(max(ui - step, ts[0]), ts[K - 1])
            if abs(step / h[seg]) <= tol:
                break
        if abs(ui - u0) > reach * h[seg0[i]]:
            ok[i] = False
        u[i] = ui
    return u, ok


@_jit
def settle_rows(
    z: np.ndarray,
    ts: np.ndarray,
    h: np.ndarray,
    nj: int,
    w_int: np.ndarray,
    w_f: np.ndarray,
    hist_i: np.ndarray,
    hist_f: np.ndarray,
    n_hist: int,
    unit: np.ndarray,
) -> tuple[bool, np.ndarray, np.ndarray, int, float]:
    """As :meth:`ocp_hand.ocp.formulation.FingerFormulation.settled_rows`, on the kernel's
    row tables: the working rows ``w_int`` / ``w_f`` with each point inside a segment moved
    onto its spline's extreme next to it (by the secant through its last two places where
    ``hist_i`` / ``hist_f`` hold them: (joint, order, side, peak code) and (place, peak),
    ``n_hist`` of them, updated here), rows that land together merged.

    Returns
    -------
    moved : bool
        Whether any row moved (else the rows are returned as they were).
    rows_int, rows_tau : ndarray
        The rows' (segment, joint, order, side) and places, as a warm working set.
    n_hist : int
        Entries of the history now.
    largest : float
        The largest move (segment time).
    """
    n = w_int.shape[0]
    K = ts.size
    rows_int = np.empty((n, 4), dtype=np.int64)
    rows_tau = np.empty(n)
    for r in range(n):
        for c in range(4):
            rows_int[r, c] = w_int[r, SEG + c]
        rows_tau[r] = w_f[r, TAU]
    inner = np.empty(n, dtype=np.int64)
    m = 0
    for r in range(n):
        if rows_int[r, 2] < SIGN_ROW and 0.0 < rows_tau[r] < 1.0:
            inner[m] = r
            m += 1
    if m == 0:
        return False, rows_int, rows_tau, n_hist, 0.0
    inner = inner[:m]
    seg0 = rows_int[inner, 0].copy()
    joint = rows_int[inner, 1].copy()
    order = rows_int[inner, 2].copy()
    side = rows_int[inner, 3].copy()
    tau0 = rows_tau[inner].copy()
    u, ok = touch_peaks(
        z,
        ts,
        h,
        nj,
        seg0,
        joint,
        order,
        side,
        tau0,
        unit,
        TOUCH_NEWTON,
        1e-3 * TOUCH_TAU_TOL,
        TOUCH_REACH,
    )
    changed = np.zeros(n, dtype=np.bool_)
    any_move = False
    largest = 0.0
    for i in range(m):
        if not ok[i]:
            continue
        u0 = ts[seg0[i]] + tau0[i] * h[seg0[i]]
        out = u[i]
        code = np.int64(np.rint(u[i] * 1e4))
        found = -1
        for e in range(n_hist):
            if (
                hist_i[e, 0] == joint[i]
                and hist_i[e, 1] == order[i]
                and hist_i[e, 2] == side[i]
                and hist_i[e, 3] == code
            ):
                found = e
                break
        if found >= 0 and abs(u0 - hist_f[found, 0]) > 1e-15:
            slope = (u[i] - hist_f[found, 1]) / (u0 - hist_f[found, 0])
            if slope < 0.9 or slope > 1.1:  # the fixed point of a linear map
                out = min(max(u0 + (u[i] - u0) / (1.0 - slope), ts[0]), ts[K - 1])
        e = found
        if e < 0 and n_hist < hist_i.shape[0]:
            e = n_hist
            n_hist += 1
            hist_i[e, 0] = joint[i]
            hist_i[e, 1] = order[i]
            hist_i[e, 2] = side[i]
            hist_i[e, 3] = code
        if e >= 0:
            hist_f[e, 0] = u0
            hist_f[e, 1] = u[i]
        if abs(out - u0) > TOUCH_TAU_TOL * h[seg0[i]]:
            largest = max(largest, abs(out - u0) / h[seg0[i]])
            r = inner[i]
            seg = 0
            while seg < K - 2 and ts[seg + 1] <= out:
                seg += 1
            rows_int[r, 0] = seg
            rows_tau[r] = min(max((out - ts[seg]) / h[seg], 0.0), 1.0)
            changed[r] = True
            any_move = True
    if not any_move:  # nothing was written to the rows
        return False, rows_int, rows_tau, n_hist, 0.0
    for r in range(n):  # a segment's end as the next one's start
        if rows_tau[r] >= 1.0 and rows_int[r, 0] < K - 2 and rows_int[r, 2] < SIGN_ROW:
            rows_int[r, 0] += 1
            rows_tau[r] = 0.0
            changed[r] = True
    # rows that land on one another: the first kept
    keep = np.ones(n, dtype=np.bool_)
    for b in range(n):
        if rows_int[b, 2] >= SIGN_ROW:
            continue
        for a in range(n):
            if a == b or not keep[a]:
                continue
            if rows_int[a, 1] != rows_int[b, 1] or rows_int[a, 2] != rows_int[b, 2]:
                continue
            if rows_int[a, 3] != rows_int[b, 3]:
                continue
            d = (rows_int[b, 0] + rows_tau[b]) - (rows_int[a, 0] + rows_tau[a])
            if abs(d) < TOUCH_MERGE and (d > 0.0 or (d == 0.0 and a < b)):
                keep[b] = False
                break
    out_int = np.empty((n, 4), dtype=np.int64)
    out_tau = np.empty(n)
    c = 0
    for pass_changed in (False, True):  # the rows that stay, then the moved ones
        for r in range(n):
            if keep[r] and changed[r] == pass_changed:
                out_int[c] = rows_int[r]
                out_tau[c] = rows_tau[r]
                c += 1
    return True, out_int[:c].copy(), out_tau[:c].copy(), n_hist, largest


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
) -> None:
    """``out[i]``: the joint angles (cmc, mcp, pip, dip) [deg] at time ``t_s[i]`` [s] of the
    splines ``z`` on knots ``ts`` (scaled time, segment lengths ``h``), held at the ends
    outside them, fixed joints and the coupling ``dip = couple * pip`` (NaN: none) filled
    in, and values past a bound by at most ``roundoff`` [rad] put on it (as
    :meth:`~ocp_hand.ocp.solution.FingerSolution.q_rad`)."""
    K = ts.size
    nj = free.size
    B = 3 * nj
    row = np.zeros(6)
    q = np.zeros(4)
    for i in range(t_s.size):
        x = min(max(t_s[i] / TIME_SCALE_S, ts[0]), ts[K - 1])
        s = min(max(np.searchsorted(ts, x, side="right") - 1, 0), K - 2)
        _basis_row((x - ts[s]) / h[s], h[s], 0, unit, row)
        for c in range(4):
            q[c] = fixed_q[c]
        for j in range(nj):
            a = s * B + 3 * j
            b = a + B
            v = 0.0
            for d in range(3):
                v += row[d] * z[a + d] + row[3 + d] * z[b + d]
            q[free[j]] = v
        if couple == couple:
            q[3] = couple * q[2]
        for c in range(4):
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
    _basis_row(tau, h[seg], order % SIGN_ROW, unit, rf[r, :6])
    for i in range(6):
        rf[r, i] *= side
    if order < SIGN_ROW:
        rf[r, RHS] = lim[order, 1, joint] if side > 0 else -lim[order, 0, joint]
    else:
        rf[r, RHS] = 0.0
    rf[r, TAU] = tau


@_jit
def _row_dot(ri: np.ndarray, rf: np.ndarray, r: int, z: np.ndarray) -> float:
    acc = 0.0
    for a in range(6):
        acc += rf[r, a] * z[ri[r, a]]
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


@_jit
def _factor(
    act: np.ndarray, na: int, ri: np.ndarray, rf: np.ndarray, cols: np.ndarray, L: np.ndarray
) -> bool:
    """Cholesky factor ``L`` (lower, in place) of the Gram matrix of the active rows;
    False when a row is dependent on the ones before it to working precision (its pivot
    below 1e-12 of its own diagonal: within about 1e-6 rad of their span)."""
    for i in range(na):
        for j in range(i + 1):
            L[i, j] = _gram(ri, rf, act[i], act[j], cols)
    for j in range(na):
        own = L[j, j]
        d = own
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 1e-12 * own:
            return False
        d = sqrt(d)
        L[j, j] = d
        for i in range(j + 1, na):
            s = L[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    return True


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
def _primal(
    act: np.ndarray,
    na: int,
    lam: np.ndarray,
    cols: np.ndarray,
    zu: np.ndarray,
    z: np.ndarray,
) -> None:
    """``z = zu - H^-1 A' lam`` over the active rows."""
    z[:] = zu
    for i in range(na):
        c = lam[i]
        if c != 0.0:
            row = act[i]
            for q in range(z.size):
                z[q] -= c * cols[row, q]


@_jit
def _multipliers(
    act: np.ndarray,
    na: int,
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    zu: np.ndarray,
    L: np.ndarray,
    lam: np.ndarray,
    z: np.ndarray,
    work: np.ndarray,
    work2: np.ndarray,
    passes: int = 2,
    fresh: bool = True,
) -> None:
    """The multipliers of the active rows as equalities, and ``z``: from ``lam = 0``
    (``fresh``) or the current ``lam``, ``passes`` times the residual of the active rows at
    ``z``, ``lam += M^-1`` residual, ``z = zu - H^-1 A' lam``. Two passes (one step of
    iterative refinement) make the rows hold to round-off."""
    if fresh:
        for i in range(na):
            lam[i] = 0.0
        z[:] = zu
    for _ in range(passes):
        for i in range(na):
            work[i] = _row_dot(ri, rf, act[i], z) - rf[act[i], RHS]
        _chol_solve(L, na, work, work2)
        for i in range(na):
            lam[i] += work2[i]
        _primal(act, na, lam, cols, zu, z)


@_jit
def _dual_start(
    act: np.ndarray,
    na: int,
    ne: int,
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    zu: np.ndarray,
    L: np.ndarray,
    lam: np.ndarray,
    z: np.ndarray,
    work: np.ndarray,
    work2: np.ndarray,
    info_int: np.ndarray,
) -> tuple[int, int]:
    """A dual-feasible start: the active rows as equalities, the most negative inequality
    multiplier dropped until none is (all inequality rows dropped if they are dependent).
    Returns the active count and CONVERGED or SINGULAR."""
    info_int[2] += 1
    if not _factor(act, na, ri, rf, cols, L):
        if na == ne:
            return na, SINGULAR
        na = ne
        info_int[2] += 1
        if not _factor(act, na, ri, rf, cols, L):
            return na, SINGULAR
    while True:
        _multipliers(act, na, ri, rf, cols, zu, L, lam, z, work, work2)
        worst, where = -MULTIPLIER_TOL, -1
        for i in range(ne, na):
            if lam[i] < worst:
                worst, where = lam[i], i
        if where < 0:
            break
        info_int[2] += 1
        _delete(L, na, where)
        for i in range(where, na - 1):
            act[i] = act[i + 1]
        na -= 1
    for i in range(ne, na):
        lam[i] = max(lam[i], 0.0)
    return na, CONVERGED


@_jit
def _poly(c: np.ndarray, deg: int, t: float) -> float:
    out = c[deg]
    for i in range(deg - 1, -1, -1):
        out = out * t + c[i]
    return out


_BINOMIAL = np.array([[comb(i, j) for j in range(6)] for i in range(6)], dtype=np.float64)


@_jit
def _worst_point(
    c: np.ndarray, deg: int, side: int, floor: float, bern: np.ndarray
) -> tuple[float, float]:
    """Where ``side * p(tau)`` is largest on [0, 1] and ``p`` there (as
    :func:`formulation._extremes`: a grid, from every grid point an ascent of ``side * p``,
    Newton where it is concave, else uphill, steps capped at the spacing and the cap halved
    when a step turns back, until it converges; the best of all).

    Only from grid points next to a cell whose Bernstein hull of ``side * p`` passes
    ``floor`` (the bound, in the polynomial's units; ``-inf``: every cell): where the hull
    stays below, no point breaks the bound, and the grid's best is answer enough. Measured
    on the sliding window: the ascent from every grid point cost 10 % more kernel time than
    five Newton steps from each, the cells' hulls took that back."""
    dc = np.zeros(6)
    ddc = np.zeros(6)
    for i in range(1, deg + 1):
        dc[i - 1] = i * c[i]
    for i in range(1, deg):
        ddc[i - 1] = i * dc[i]
    n = SAMPLES_PER_SEGMENT
    cap = 1.0 / n
    live = np.zeros(n, dtype=np.bool_)
    shifted = np.zeros(6)
    for k in range(n):
        a = k * cap
        wj = 1.0
        for j in range(deg + 1):  # p(a + cap s) in s
            acc = 0.0
            ai = 1.0
            for i in range(j, deg + 1):
                acc += _BINOMIAL[i, j] * c[i] * ai
                ai *= a
            shifted[j] = acc * wj
            wj *= cap
        top = -inf
        for q in range(deg + 1):
            acc = 0.0
            for i in range(q + 1):
                acc += bern[deg, q, i] * shifted[i]
            top = max(top, side * acc)
        live[k] = top > floor
    best_t, best_v = 0.0, c[0]
    best_s = side * best_v
    for g in range(n + 1):
        t0 = g / n
        v0 = _poly(c, deg, t0)
        if side * v0 > best_s:
            best_s, best_t, best_v = side * v0, t0, v0
        if not ((g > 0 and live[g - 1]) or (g < n and live[g])):
            continue
        if deg >= 2:
            t = t0
            cap_g = cap
            last = 0.0
            for _ in range(EXTREME_NEWTON):
                gr = side * _poly(dc, deg - 1, t)
                cu = side * _poly(ddc, deg - 2, t)
                if cu < 0.0:
                    step = -gr / cu
                elif gr > 0.0:
                    step = cap_g
                elif gr < 0.0:
                    step = -cap_g
                else:
                    step = 0.0
                if step * last < 0.0:  # turned back: a bracket
                    cap_g *= 0.5
                step = min(max(step, -cap_g), cap_g)
                # halved until it lands higher (uphill, still facing uphill)
                here = side * _poly(c, deg, t)
                for _ in range(EXTREME_HALVINGS):
                    if abs(step) <= EXTREME_STEP_TOL:
                        break
                    land = min(max(t + step, 0.0), 1.0)
                    there = side * _poly(c, deg, land)
                    if there > here and (cu < 0.0 or side * _poly(dc, deg - 1, land) * gr > 0.0):
                        break
                    step *= 0.5
                t_new = min(max(t + step, 0.0), 1.0)
                if not cu < 0.0 and abs(t_new - t) <= EXTREME_STEP_TOL:
                    # stuck where side * p is not concave: 1/2, 1/4, ... of the cap each way
                    best_look = here
                    d = cap_g
                    for _ in range(EXTREME_NUDGES):
                        d *= 0.5
                        for at in (min(t + d, 1.0), max(t - d, 0.0)):
                            f_at = side * _poly(c, deg, at)
                            if f_at > best_look:
                                best_look, t_new = f_at, at
                moved = abs(t_new - t)
                last = step
                t = t_new
                if moved <= EXTREME_STEP_TOL:
                    break
            v = _poly(c, deg, t)
            if side * v > best_s:
                best_s, best_t, best_v = side * v, t, v
    return best_t, best_v


@_jit
def _violations(
    z: np.ndarray,
    K: int,
    nj: int,
    h: np.ndarray,
    pinned: np.ndarray,
    lim: np.ndarray,
    orders: np.ndarray,
    unit: np.ndarray,
    bern: np.ndarray,
    out: np.ndarray,
    only_values: bool,
) -> int:
    """The worst point of every (segment, joint, order, side) whose Bernstein hull passes
    its bound: rows ``(seg, joint, order, side, tau, violation)`` in ``out``; their count.
    As :meth:`FingerFormulation.violations`."""
    B = 3 * nj
    n_out = 0
    c = np.zeros(6)
    cm = np.zeros(6)
    zs = np.zeros(6)
    for s in range(K - 1):
        hs = h[s]
        sc = (1.0, hs, hs * hs, 1.0, hs, hs * hs)
        for j in range(nj):
            for d in range(3):
                zs[d] = z[s * B + 3 * j + d] * sc[d]
                zs[3 + d] = z[(s + 1) * B + 3 * j + d] * sc[3 + d]
            for p in range(6):
                acc = 0.0
                for i in range(6):
                    acc += zs[i] * unit[i, p]
                c[p] = acc
            for m in range(3):
                if not orders[m] or (only_values and m > 0):
                    continue
                deg = 5 - m
                for p in range(deg + 1):
                    f = 1.0
                    for k in range(p + 1, p + m + 1):
                        f *= k
                    cm[p] = c[p + m] * f
                scale = hs ** (-m)
                lo_b, hi_b = inf, -inf
                for k in range(deg + 1):
                    acc = 0.0
                    for i in range(k + 1):
                        acc += bern[deg, k, i] * cm[i]
                    acc *= scale
                    lo_b = min(lo_b, acc)
                    hi_b = max(hi_b, acc)
                for side in (1, -1):
                    limit = lim[m, 1, j] if side > 0 else lim[m, 0, j]
                    reach = hi_b if side > 0 else lo_b
                    if not side * (reach - limit) > VIOLATION_SCREEN:
                        continue
                    tau, val = _worst_point(cm, deg, side, side * limit / scale, bern)
                    viol = side * (val * scale - limit)
                    if m == 0 and ((tau <= 0.0 and pinned[s]) or (tau >= 1.0 and pinned[s + 1])):
                        viol = -inf
                    out[n_out, 0] = s
                    out[n_out, 1] = j
                    out[n_out, 2] = m
                    out[n_out, 3] = side
                    out[n_out, 4] = tau
                    out[n_out, 5] = viol
                    n_out += 1
    return n_out


violations = _violations
"""The violation search by itself (what :func:`~ocp_hand.ocp.compiled.violations` calls)."""


@_jit
def _new_points(
    z: np.ndarray,
    ri: np.ndarray,
    rf: np.ndarray,
    n_rows: int,
    first_bound: int,
    K: int,
    nj: int,
    h: np.ndarray,
    pinned: np.ndarray,
    lim: np.ndarray,
    orders: np.ndarray,
    unit: np.ndarray,
    bern: np.ndarray,
    vbuf: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Bound rows appended after row ``n_rows`` at ``z``: sign rows for pinned knots on a
    value bound that the spline leaves outward, else the worst violated point of every
    (segment, joint, order, side) (as :meth:`FingerFormulation.new_points`). Returns the
    tables and the new row count."""
    B = 3 * nj
    n_new = n_rows
    for side in (1, -1):
        for k in range(K):
            if not pinned[k]:
                continue
            for j in range(nj):
                limit = lim[0, 1, j] if side > 0 else lim[0, 0, j]
                if abs(z[k * B + 3 * j] - limit) > 1e-12:
                    continue
                v = z[k * B + 3 * j + 1]
                for which in range(2):
                    seg = k if which == 0 else k - 1
                    tau = 0.0 if which == 0 else 1.0
                    sgn = side if which == 0 else -side
                    if seg < 0 or seg >= K - 1 or not sgn * v > VIOLATION_ADD:
                        continue
                    have = False
                    for r in range(first_bound, n_new):
                        if (
                            ri[r, SEG] == seg
                            and ri[r, JOINT] == j
                            and ri[r, ORDER] == SIGN_ROW + 1
                            and ri[r, SIDE] == sgn
                        ):
                            have = True
                            break
                    if have:
                        continue
                    ri, rf = _grow(ri, rf, n_new + 1)
                    _set_point_row(ri, rf, n_new, seg, j, SIGN_ROW + 1, sgn, tau, B, h, lim, unit)
                    n_new += 1
    if n_new > n_rows:
        return ri, rf, n_new
    n_v = _violations(z, K, nj, h, pinned, lim, orders, unit, bern, vbuf, False)
    for i in range(n_v):
        if not vbuf[i, 5] > VIOLATION_ADD:
            continue
        seg = int(vbuf[i, 0])
        tau = vbuf[i, 4]
        if tau >= 1.0 and seg < K - 2:
            seg += 1
            tau = 0.0
        j, m, side = int(vbuf[i, 1]), int(vbuf[i, 2]), int(vbuf[i, 3])
        dup = False
        for r in range(n_rows, n_new):
            if (
                ri[r, SEG] == seg
                and ri[r, JOINT] == j
                and ri[r, ORDER] == m
                and ri[r, SIDE] == side
                and rf[r, TAU] == tau
            ):
                dup = True
                break
        if dup:
            continue
        ri, rf = _grow(ri, rf, n_new + 1)
        _set_point_row(ri, rf, n_new, seg, j, m, side, tau, B, h, lim, unit)
        n_new += 1
    return ri, rf, n_new


@_jit
def _fk(
    z: np.ndarray,
    k: int,
    B: int,
    nj: int,
    free: np.ndarray,
    fixed_q: np.ndarray,
    couple: float,
    lengths: np.ndarray,
    jac: np.ndarray,
) -> tuple[float, float]:
    """Fingertip (x, y) [mm] at knot ``k`` and its Jacobian ``jac`` (2, nj) in the free
    joints (as :func:`ocp_hand.model.fk_expression`: angles accumulate from cmc)."""
    q = fixed_q.copy()
    for j in range(nj):
        q[free[j]] = z[k * B + 3 * j]
    coupled = couple == couple  # not NaN
    if coupled:
        q[3] = couple * q[2]
    a = 0.0
    x = 0.0
    y = 0.0
    sx = np.zeros(4)
    sy = np.zeros(4)
    for i in range(4):
        a += q[i]
        sx[i] = lengths[i] * sin(a)
        sy[i] = lengths[i] * cos(a)
        x += sx[i]
        y += sy[i]
    dx = np.zeros(4)  # d tip / d q_i: the links from i outward turn
    dy = np.zeros(4)
    accx, accy = 0.0, 0.0
    for i in range(3, -1, -1):
        accx += sy[i]
        accy -= sx[i]
        dx[i] = accx
        dy[i] = accy
    for j in range(nj):
        i = free[j]
        jac[0, j] = dx[i]
        jac[1, j] = dy[i]
        if coupled and i == 2:
            jac[0, j] += couple * dx[3]
            jac[1, j] += couple * dy[3]
    return x, y


@_jit
def _stage_setup(
    z: np.ndarray,
    K: int,
    nj: int,
    pinned: np.ndarray,
    pin_val: np.ndarray,
    tip_of: np.ndarray,
    tip_target: np.ndarray,
    free: np.ndarray,
    fixed_q: np.ndarray,
    couple: float,
    lengths: np.ndarray,
    jac: np.ndarray,
    Nb: np.ndarray,
    dims: np.ndarray,
    xp: np.ndarray,
) -> None:
    """The stagewise view of a knot's equality rows (linearised at ``z``): an orthonormal
    basis ``Nb[k]`` (B, d_k) of the directions they leave free, ``dims[k] = d_k``, and a
    point ``xp`` on them (the fingertip rows' least-norm solution in the values, rates and
    accelerations zero; a pinned knot's values)."""
    B = 3 * nj
    xp[:] = 0.0
    Nb[:] = 0.0
    basis = np.zeros((nj, nj))
    for k in range(K):
        col = 0
        if pinned[k]:
            for j in range(nj):
                xp[k * B + 3 * j] = pin_val[k, j]
        else:
            t = tip_of[k]
            x, y = _fk(z, k, B, nj, free, fixed_q, couple, lengths, jac)
            b0 = tip_target[t, 0] - x
            b1 = tip_target[t, 1] - y
            for j in range(nj):
                b0 += jac[0, j] * z[k * B + 3 * j]
                b1 += jac[1, j] * z[k * B + 3 * j]
            # J' = [u1 u2] R (Gram-Schmidt), then the rest of an orthonormal basis
            r00 = 0.0
            for j in range(nj):
                r00 += jac[0, j] ** 2
            r00 = sqrt(r00)
            r01 = 0.0
            for j in range(nj):
                basis[0, j] = jac[0, j] / r00
                r01 += jac[1, j] * basis[0, j]
            r11 = 0.0
            for j in range(nj):
                basis[1, j] = jac[1, j] - r01 * basis[0, j]
                r11 += basis[1, j] ** 2
            r11 = sqrt(r11)
            for j in range(nj):
                basis[1, j] /= r11
            w0 = b0 / r00
            w1 = (b1 - r01 * w0) / r11
            for j in range(nj):
                xp[k * B + 3 * j] = w0 * basis[0, j] + w1 * basis[1, j]
            m = 2
            for e in range(nj):
                if m == nj:
                    break
                v = np.zeros(nj)
                v[e] = 1.0
                for _ in range(2):  # twice: orthogonal to round-off
                    for i in range(m):
                        d = 0.0
                        for j in range(nj):
                            d += basis[i, j] * v[j]
                        for j in range(nj):
                            v[j] -= d * basis[i, j]
                nv = 0.0
                for j in range(nj):
                    nv += v[j] ** 2
                if nv < 0.1:
                    continue
                nv = sqrt(nv)
                for j in range(nj):
                    basis[m, j] = v[j] / nv
                for j in range(nj):
                    Nb[k, 3 * j, col] = basis[m, j]
                col += 1
                m += 1
        for j in range(nj):
            Nb[k, 3 * j + 1, col] = 1.0
            Nb[k, 3 * j + 2, col + 1] = 1.0
            col += 2
        dims[k] = col


@_jit
def _block_times_basis(Hb: np.ndarray, Nk: np.ndarray, d: int, out: np.ndarray) -> None:
    """``out[:, :d] = Hb @ Nk[:, :d]``: a Hessian block times a knot's basis."""
    B = Hb.shape[0]
    for a in range(B):
        for c in range(d):
            acc = 0.0
            for b in range(B):
                acc += Hb[a, b] * Nk[b, c]
            out[a, c] = acc


@_jit
def _stage_factor(
    Hd: np.ndarray, Ho: np.ndarray, Nb: np.ndarray, dims: np.ndarray, Ld: np.ndarray, Lo: np.ndarray
) -> bool:
    """Block Cholesky factor of the reduced Hessian ``N'HN`` (block tridiagonal: ``H``
    couples a knot with its neighbours only): ``Ld[k]`` lower, ``Lo[k]`` the block of knot
    ``k + 1`` against knot ``k``. False when it is not positive definite."""
    K, B = Hd.shape[0], Hd.shape[1]
    T = np.zeros((B, Nb.shape[2]))
    for k in range(K):
        d = dims[k]
        _block_times_basis(Hd[k], Nb[k], d, T)
        for i in range(d):
            for c in range(i + 1):
                acc = 0.0
                for a in range(B):
                    acc += Nb[k, a, i] * T[a, c]
                if k > 0:
                    for q in range(dims[k - 1]):
                        acc -= Lo[k - 1, i, q] * Lo[k - 1, c, q]
                Ld[k, i, c] = acc
        for c in range(d):  # Cholesky of the block, in place
            v = Ld[k, c, c]
            for q in range(c):
                v -= Ld[k, c, q] ** 2
            if not v > 0.0:
                return False
            v = sqrt(v)
            Ld[k, c, c] = v
            for i in range(c + 1, d):
                acc = Ld[k, i, c]
                for q in range(c):
                    acc -= Ld[k, i, q] * Ld[k, c, q]
                Ld[k, i, c] = acc / v
        if k + 1 < K:
            d1 = dims[k + 1]
            _block_times_basis(Ho[k], Nb[k], d, T)
            for i in range(d1):
                for c in range(d):
                    acc = 0.0
                    for a in range(B):
                        acc += Nb[k + 1, a, i] * T[a, c]
                    Lo[k, i, c] = acc
                # Lo[k] = R_{k+1,k} Ld[k]^-T: forward substitution along the row
                for c in range(d):
                    acc = Lo[k, i, c]
                    for q in range(c):
                        acc -= Lo[k, i, q] * Ld[k, c, q]
                    Lo[k, i, c] = acc / Ld[k, c, c]
    return True


@_jit
def _stage_solve(
    Ld: np.ndarray,
    Lo: np.ndarray,
    Nb: np.ndarray,
    dims: np.ndarray,
    s: np.ndarray,
    out: np.ndarray,
    first: int,
    w: np.ndarray,
) -> None:
    """``out = N (N'HN)^-1 N' s`` (the step of the equality-constrained QP along ``s``);
    ``s`` is zero before knot ``first``. ``w`` (K, d) is work space."""
    K, B = Nb.shape[0], Nb.shape[1]
    for k in range(first):
        for c in range(dims[k]):
            w[k, c] = 0.0
    for k in range(first, K):
        d = dims[k]
        for c in range(d):
            acc = 0.0
            for a in range(B):
                acc += Nb[k, a, c] * s[k * B + a]
            if k > 0:
                for q in range(dims[k - 1]):
                    acc -= Lo[k - 1, c, q] * w[k - 1, q]
            for q in range(c):
                acc -= Ld[k, c, q] * w[k, q]
            w[k, c] = acc / Ld[k, c, c]
    for k in range(K - 1, -1, -1):
        d = dims[k]
        for c in range(d - 1, -1, -1):
            acc = w[k, c]
            if k + 1 < K:
                for q in range(dims[k + 1]):
                    acc -= Lo[k, q, c] * w[k + 1, q]
            for q in range(c + 1, d):
                acc -= Ld[k, q, c] * w[k, q]
            w[k, c] = acc / Ld[k, c, c]
        for a in range(B):
            acc = 0.0
            for c in range(d):
                acc += Nb[k, a, c] * w[k, c]
            out[k * B + a] = acc


@_jit
def _stage_hx(Hd: np.ndarray, Ho: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """``out = H x`` from the Hessian's blocks."""
    K, B = Hd.shape[0], Hd.shape[1]
    for k in range(K):
        for a in range(B):
            acc = 0.0
            for b in range(B):
                acc += Hd[k, a, b] * x[k * B + b]
            if k > 0:
                for b in range(B):
                    acc += Ho[k - 1, a, b] * x[(k - 1) * B + b]
            if k + 1 < K:
                for b in range(B):
                    acc += Ho[k, b, a] * x[(k + 1) * B + b]
            out[k * B + a] = acc


@_jit
def _stage_columns(
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    lo: int,
    hi: int,
    Ld: np.ndarray,
    Lo: np.ndarray,
    Nb: np.ndarray,
    dims: np.ndarray,
    w: np.ndarray,
    s: np.ndarray,
) -> None:
    """As :func:`_fill_columns` in the stagewise view: ``cols[r] = N (N'HN)^-1 N' a_r``."""
    B = Nb.shape[1]
    for r in range(lo, hi):
        first = _scatter_row(ri, rf, r, s)
        _stage_solve(Ld, Lo, Nb, dims, s, cols[r], first // B if first < s.size else 0, w)


@_jit
def _move_onto_touches(
    z_new: np.ndarray,
    ts_local: np.ndarray,
    h: np.ndarray,
    nj: int,
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    ne: int,
    n_rows: int,
    hist_i: np.ndarray,
    hist_f: np.ndarray,
    n_hist: int,
    unit: np.ndarray,
    lim: np.ndarray,
    lb: np.ndarray,
    stagewise: bool,
    info_int: np.ndarray,
    last_move: float,
) -> tuple[bool, int, int, float]:
    """``exact_touches``, one step of :func:`solve_finger`: the working rows (table rows
    ``ne`` .. ``n_rows``) moved onto their touches at ``z_new`` (:func:`settle_rows`), their
    columns made again (multiplier view), the moves counted in ``info_int[4]``; the rows
    said unsettled (``info_int[5] = 0``) when the moves run out or stop shrinking. Returns
    whether any row moved, the rows now, the history's entries and the largest move."""
    B = 3 * nj
    moved = False
    if info_int[4] >= MAX_MOVES:
        info_int[5] = 0
    else:
        moved, r_int, r_tau, n_hist, largest = settle_rows(
            z_new,
            ts_local,
            h,
            nj,
            ri[ne:n_rows],
            rf[ne:n_rows],
            hist_i,
            hist_f,
            n_hist,
            unit,
        )
        # moves that stopped shrinking will not settle (the settling ones
        # shrink tenfold and more a move once the secant has two places)
        if moved and info_int[4] >= STALL_AFTER and largest > STALL_RATIO * last_move:
            moved = False
            info_int[5] = 0
        if moved:
            for i in range(r_int.shape[0]):
                _set_point_row(
                    ri,
                    rf,
                    ne + i,
                    r_int[i, 0],
                    r_int[i, 1],
                    r_int[i, 2],
                    r_int[i, 3],
                    r_tau[i],
                    B,
                    h,
                    lim,
                    unit,
                )
            n_rows = ne + r_int.shape[0]
            if not stagewise:
                _fill_columns(ri, rf, cols, ne, n_rows, lb)
            info_int[4] += 1
            last_move = largest
    return moved, n_rows, n_hist, last_move


@_jit
def solve_finger(
    z0: np.ndarray,
    lb: np.ndarray,
    qcols: np.ndarray,
    g: np.ndarray,
    pin_keys: np.ndarray,
    pin_rhs: np.ndarray,
    tip_keys: np.ndarray,
    tip_target: np.ndarray,
    all_target: np.ndarray,
    lengths: np.ndarray,
    fixed_q: np.ndarray,
    free: np.ndarray,
    couple: float,
    h: np.ndarray,
    pinned: np.ndarray,
    lim: np.ndarray,
    orders: np.ndarray,
    unit: np.ndarray,
    bern: np.ndarray,
    warm_int: np.ndarray,
    warm_tau: np.ndarray,
    max_iter: int,
    Hd: np.ndarray,
    Ho: np.ndarray,
    exact: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-Newton SQP on one finger (see the module docstring).

    Parameters
    ----------
    z0 : ndarray, shape (n,)
        Start point.
    lb, g : ndarray
        The Cholesky factor of ``H`` in LAPACK's lower band storage (bw + 1, n), and the
        objective's linear term (n,).
    qcols : ndarray, shape (K nj, n)
        The value columns of ``H^-1`` (:func:`value_columns`).
    pin_keys, pin_rhs : ndarray
        Pinned rows: ``z[pin_keys[i]] = pin_rhs[i]`` (value unknowns).
    tip_keys, tip_target : ndarray
        Fingertip key frames (Kt,) and their targets (Kt, 2) [mm].
    all_target : ndarray, shape (K, 2)
        Every key frame's fingertip target [mm] (for the final error, pinned ones too).
    lengths, fixed_q, free, couple
        The finger: link lengths [mm], angles of fixed joints [rad], the free joints'
        indices into (cmc, mcp, pip, dip), dip = couple * pip (NaN: not coupled).
    h, pinned : ndarray
        Segment lengths (scaled time) and pinned knots.
    lim : ndarray, shape (3, 2, nj)
        Lower and upper bounds of value, rate and acceleration (scaled units; inf: none).
    orders : ndarray of bool, shape (3,)
        Which derivatives are bounded.
    unit, bern : ndarray
        The unit-segment basis coefficients and Bernstein conversion matrices.
    warm_int, warm_tau : ndarray
        Warm working set: (segment, joint, order, side) and tau of each row.
    Hd, Ho : ndarray
        For the stagewise view (long clips): the Hessian's diagonal blocks (K, B, B) and the
        blocks of each knot against the one before (K - 1, B, B); empty (0, B, B) for the
        multiplier view, which then takes ``qcols``.
    exact : bool
        The ``exact_touches`` option: after each QP the working rows inside segments are
        moved onto their touches (:func:`settle_rows`), and the SQP converges only on an
        iteration that moves none (at most :data:`~ocp_hand.ocp.tolerances.MAX_MOVES` moves;
        then the rows stay, and the answer says so).

    Returns
    -------
    z : ndarray
    working_int, working_float : ndarray
        The final working set: its rows of the int and float tables (unknowns, then
        segment, joint, order, side; coefficients, then right-hand side and tau).
    info_int : ndarray of int
        (status, SQP iterations, QP solves, largest working set, moves of the rows onto
        the touches, whether they settled: 1, or 0 when the moves ran out).
    info_f : ndarray
        (largest error at the fingertip key frames [mm], largest value-bound violation
        [rad], largest error at any key frame [mm]).
    """
    n = z0.size
    K = pinned.size
    nj = free.size
    B = 3 * nj
    # the stagewise view (Hd given): the equality rows (fingertips, pinned knots) are
    # eliminated knot by knot and only bound rows go to the multiplier space; else every
    # row does (the dense Gram matrix of the fingertip rows is then cubic in the clip)
    stagewise = Hd.shape[0] > 0
    n_pin = 0 if stagewise else pin_keys.size
    n_tip = 0 if stagewise else 2 * tip_keys.size
    ne = n_pin + n_tip
    # the stagewise view's work space (a knot's basis has at most B columns); empty in the
    # multiplier view
    Ks = K if stagewise else 0
    Nb = np.zeros((Ks, B, B))
    dims = np.zeros(Ks, dtype=np.int64)
    xp = np.zeros(n if stagewise else 0)
    Ld = np.zeros((Ks, B, B))
    Lo = np.zeros((max(Ks - 1, 0), B, B))
    wst = np.zeros((Ks, B))
    sbuf = np.zeros(n if stagewise else 0)
    pin_val = np.zeros((Ks, nj))
    tip_of = np.zeros(Ks, dtype=np.int64)
    if stagewise:
        for i in range(pin_keys.size):
            u = pin_keys[i]
            pin_val[u // B, (u % B) // 3] = pin_rhs[i]
        for t in range(tip_keys.size):
            tip_of[tip_keys[t]] = t
    cap = ne + warm_int.shape[0] + 16
    ri = np.zeros((cap, 10), dtype=np.int64)
    rf = np.zeros((cap, 9))
    for i in range(n_pin):
        for a in range(6):
            ri[i, a] = pin_keys[i]
        rf[i, 0] = 1.0
        rf[i, RHS] = pin_rhs[i]
        ri[i, SEG] = -1
    for i in range(n_tip):
        ri[n_pin + i, SEG] = -1
    n_rows = ne
    for w in range(warm_int.shape[0]):
        _set_point_row(
            ri,
            rf,
            n_rows,
            warm_int[w, 0],
            warm_int[w, 1],
            warm_int[w, 2],
            warm_int[w, 3],
            warm_tau[w],
            B,
            h,
            lim,
            unit,
        )
        n_rows += 1
    zu = -g  # the unconstrained minimum -H^-1 g
    cols = np.zeros((ri.shape[0], n))
    if not stagewise:
        _band_solve(lb, zu, 0)
        _fill_value_columns(ri, rf, cols, 0, n_pin, qcols, B)
        _fill_columns(ri, rf, cols, ne, n_rows, lb)
    z = z0.copy()
    z_new = np.zeros(n)
    jac = np.zeros((2, nj))
    info_int = np.zeros(6, dtype=np.int64)
    info_int[5] = 1
    info_f = np.zeros(3)
    # exact_touches: the knots' times (from 0), and each touch's last place and peak
    ts_local = np.zeros(K if exact else 0)
    for k in range(1, ts_local.size):
        ts_local[k] = ts_local[k - 1] + h[k - 1]
    hist_i = np.zeros((64 if exact else 0, 4), dtype=np.int64)
    hist_f = np.zeros((64 if exact else 0, 2))
    n_hist = 0
    last_move = inf
    vbuf = np.zeros((6 * K * nj + 6, 6))
    budget = MAX_EXCHANGES + 10 * (K - 1) * nj * (1 + int(orders[1]) + int(orders[2]))
    # the working set: rows ne .. ne + n_w - 1 of the table are its candidates
    status = MAX_ITER
    step = inf
    prev_step = inf
    flat = 0
    tip_err = 0.0
    for it in range(1, max_iter + 1):
        # linearise the fingertip rows at z
        for t in range(n_tip // 2):
            k = tip_keys[t]
            x, y = _fk(z, k, B, nj, free, fixed_q, couple, lengths, jac)
            for a in range(2):
                r = n_pin + 2 * t + a
                rhs = -(x - tip_target[t, 0]) if a == 0 else -(y - tip_target[t, 1])
                for j in range(6):
                    jj = j if j < nj else 0
                    ri[r, j] = k * B + 3 * jj
                    rf[r, j] = jac[a, j] if j < nj else 0.0
                    if j < nj:
                        rhs += jac[a, j] * z[k * B + 3 * j]
                rf[r, RHS] = rhs
        if stagewise:
            # the equality rows at z, eliminated: the QP's minimum on them (zu) and each
            # candidate row's step on them (its column)
            _stage_setup(
                z,
                K,
                nj,
                pinned,
                pin_val,
                tip_of,
                tip_target,
                free,
                fixed_q,
                couple,
                lengths,
                jac,
                Nb,
                dims,
                xp,
            )
            if not _stage_factor(Hd, Ho, Nb, dims, Ld, Lo):
                status = SINGULAR
                break
            _stage_hx(Hd, Ho, xp, sbuf)
            for i in range(n):
                sbuf[i] = -(sbuf[i] + g[i])
            _stage_solve(Ld, Lo, Nb, dims, sbuf, zu, 0, wst)
            for i in range(n):
                zu[i] += xp[i]
            _stage_columns(ri, rf, cols, 0, n_rows, Ld, Lo, Nb, dims, wst, sbuf)
        else:
            _fill_value_columns(ri, rf, cols, n_pin, ne, qcols, B)
        search = True  # a search costs microseconds here: every QP searches (fewer SQP steps)
        # ---- the QP, by the dual active-set method
        na_cap = n_rows + 8
        act = np.zeros(na_cap, dtype=np.int64)
        for i in range(ne):
            act[i] = i
        na = ne
        for r in range(ne, n_rows):  # the working set: the candidates after the equalities
            act[na] = r
            na += 1
        L = np.zeros((na_cap, na_cap))
        lam = np.zeros(na_cap)
        work = np.zeros(na_cap)
        work2 = np.zeros(na_cap)
        for r in range(ne, n_rows):
            rf[r, BANNED] = 0.0
        na, qp_status = _dual_start(
            act, na, ne, ri, rf, cols, zu, L, lam, z_new, work, work2, info_int
        )
        if qp_status == CONVERGED:
            qp_status = NO_SETTLE
            refined = True
            for _ in range(budget):
                # the most violated candidate that is not active
                p, viol = -1, VIOLATION_ADD
                for r in range(ne, n_rows):
                    if rf[r, BANNED] != 0.0:
                        continue
                    s = _row_dot(ri, rf, r, z_new) - rf[r, RHS]
                    if s > viol:
                        inact = True
                        for i in range(ne, na):
                            if act[i] == r:
                                inact = False
                                break
                        if inact:
                            p, viol = r, s
                if p < 0 and not refined:  # the rows hold to round-off, then search again
                    _multipliers(act, na, ri, rf, cols, zu, L, lam, z_new, work, work2, 1, False)
                    refined = True
                    continue
                if p < 0:
                    if not search:
                        qp_status = CONVERGED
                        break
                    before = n_rows
                    ri, rf, n_rows = _new_points(
                        z_new, ri, rf, n_rows, ne, K, nj, h, pinned, lim, orders, unit, bern, vbuf
                    )
                    if n_rows == before:
                        qp_status = CONVERGED
                        break
                    if cols.shape[0] < ri.shape[0]:
                        cols2 = np.zeros((ri.shape[0], n))
                        cols2[:before] = cols[:before]
                        cols = cols2
                    if stagewise:
                        _stage_columns(ri, rf, cols, before, n_rows, Ld, Lo, Nb, dims, wst, sbuf)
                    else:
                        _fill_columns(ri, rf, cols, before, n_rows, lb)
                    if n_rows + 8 > act.size:
                        act2 = np.zeros(2 * n_rows + 8, dtype=np.int64)
                        act2[:na] = act[:na]
                        act = act2
                        m2 = act.size
                        L2 = np.zeros((m2, m2))
                        L2[:na, :na] = L[:na, :na]
                        L = L2
                        lam2 = np.zeros(m2)
                        lam2[:na] = lam[:na]
                        lam = lam2
                        work = np.zeros(m2)
                        work2 = np.zeros(m2)
                    continue
                mu_p = 0.0
                dependent = False
                while True:  # steps until p is active (full) or a blocking row leaves
                    for i in range(na):
                        work[i] = _gram(ri, rf, act[i], p, cols)
                    _chol_solve(L, na, work, work2)  # M^-1 v; the dual direction is -work2
                    gpp = _gram(ri, rf, p, p, cols)
                    schur = gpp
                    for i in range(na):
                        schur -= work[i] * work2[i]
                    t1, blocking = inf, -1
                    for i in range(ne, na):
                        if work2[i] > 1e-300:
                            ratio = lam[i] / work2[i]
                            if ratio < t1:
                                t1, blocking = ratio, i
                    t2 = viol / schur if schur > 1e-12 * gpp else inf
                    if t1 == inf and t2 == inf:
                        dependent = True
                        break
                    step_t = min(t1, t2)
                    for i in range(na):
                        lam[i] -= step_t * work2[i]
                    mu_p += step_t
                    viol -= step_t * schur
                    if t2 <= t1:
                        # p joins the factor: its row is L^-1 v, its pivot the Schur complement
                        d = gpp
                        for i in range(na):
                            acc = work[i]
                            for k in range(i):
                                acc -= L[i, k] * L[na, k]
                            L[na, i] = acc / L[i, i]
                            d -= L[na, i] * L[na, i]
                        if not d > 1e-12 * gpp:
                            dependent = True
                            break
                        L[na, na] = sqrt(d)
                        act[na] = p
                        lam[na] = mu_p
                        na += 1
                        info_int[2] += 1
                        break
                    _delete(L, na, blocking)
                    for i in range(blocking, na - 1):
                        act[i] = act[i + 1]
                        lam[i] = lam[i + 1]
                    na -= 1
                    info_int[2] += 1
                if dependent:
                    # p depends on the active rows to working precision: it is left out of
                    # this QP (the final check of the bounds everywhere still judges the
                    # result) and the active set is made dual feasible again
                    rf[p, BANNED] = 1.0
                    na, qp_status = _dual_start(
                        act, na, ne, ri, rf, cols, zu, L, lam, z_new, work, work2, info_int
                    )
                    if qp_status != CONVERGED:
                        break
                    qp_status = NO_SETTLE
                    refined = True
                    continue
                # refined once the QP ends: the exchanges in between need no more
                _multipliers(act, na, ri, rf, cols, zu, L, lam, z_new, work, work2, 1)
                refined = False
                info_int[3] = max(info_int[3], na - ne)
        if qp_status != CONVERGED:
            status = qp_status
            break
        # the active bound rows become the working set: move them to the front
        n_keep = na - ne
        tmp_i = np.zeros((max(n_keep, 1), 10), dtype=np.int64)
        tmp_f = np.zeros((max(n_keep, 1), 9))
        tmp_c = np.zeros((max(n_keep, 1), n))
        for i in range(n_keep):
            tmp_i[i] = ri[act[ne + i]]
            tmp_f[i] = rf[act[ne + i]]
            tmp_c[i] = cols[act[ne + i]]
        for i in range(n_keep):
            ri[ne + i] = tmp_i[i]
            rf[ne + i] = tmp_f[i]
            cols[ne + i] = tmp_c[i]
        n_rows = ne + n_keep
        step = 0.0
        for i in range(n):
            step = max(step, abs(z_new[i] - z[i]))
        moved = False
        if exact and n_keep > 0 and info_int[5] == 1:
            moved, n_rows, n_hist, last_move = _move_onto_touches(
                z_new,
                ts_local,
                h,
                nj,
                ri,
                rf,
                cols,
                ne,
                n_rows,
                hist_i,
                hist_f,
                n_hist,
                unit,
                lim,
                lb,
                stagewise,
                info_int,
                last_move,
            )
        # the step's dz' H dz (see tolerances.FLAT_STEP_TOL), for small steps only
        quad = _band_quadratic(lb, z_new, z) if step < FLAT_GATE else inf
        flat = flat + 1 if 0.5 * quad <= FLAT_STEP_TOL else 0
        z[:] = z_new
        info_int[1] = it
        tip_err = 0.0
        for t in range(tip_keys.size):
            x, y = _fk(z, tip_keys[t], B, nj, free, fixed_q, couple, lengths, jac)
            tip_err = max(tip_err, sqrt((x - tip_target[t, 0]) ** 2 + (y - tip_target[t, 1]) ** 2))
        finite = True
        for i in range(n):
            if not isfinite(z[i]):
                finite = False
        if not finite:
            status = NOT_FINITE
            break
        # converged when the step is below STEP_TOL, or when the linear rate seen so far
        # says the steps still to come add up to less than it (the Gauss-Newton rate here
        # is about 1e-3 a step: this saves the last, confirming, iteration)
        rate = step / prev_step if 0.0 < prev_step < inf else 1.0
        to_come = step * rate / (1.0 - rate) if rate < 0.5 else inf
        prev_step = step
        settled = min(step, to_come) <= STEP_TOL or flat >= FLAT_STEPS
        if search and settled and tip_err <= TIP_TOL_MM and not moved:
            status = CONVERGED
            break
    info_f[0] = tip_err
    viol_max = 0.0
    n_v = _violations(z, K, nj, h, pinned, lim, orders, unit, bern, vbuf, True)
    for i in range(n_v):
        viol_max = max(viol_max, vbuf[i, 5])
    info_f[1] = viol_max
    worst_key = 0.0
    for k in range(K):
        x, y = _fk(z, k, B, nj, free, fixed_q, couple, lengths, jac)
        worst_key = max(worst_key, sqrt((x - all_target[k, 0]) ** 2 + (y - all_target[k, 1]) ** 2))
    info_f[2] = worst_key
    if status == CONVERGED and viol_max > VIOLATION_TOL:
        status = BOUNDS_LEFT
    info_int[0] = status
    n_w = n_rows - ne
    return z, ri[ne : ne + n_w].copy(), rf[ne : ne + n_w].copy(), info_int, info_f


def bernstein_tables() -> np.ndarray:
    """``bern[deg, k, i]``: Bernstein coefficient k on [0, 1] of a degree-``deg`` polynomial
    from its monomial coefficient i (degrees 0 to 5)."""
    out = np.zeros((6, 6, 6))
    for deg in range(6):
        for k in range(deg + 1):
            for i in range(k + 1):
                out[deg, k, i] = comb(k, i) / comb(deg, i)
    return out


# ---------------------------------------------------------------- per-solve preparation
# (in this module, so that numba's disk cache, which follows each file's own timestamp,
# never pairs this driver with an older compile of the SQP it calls)


@_jit
def condition_keys(
    q_key: np.ndarray,
    lengths: np.ndarray,
    free: np.ndarray,
    ratio: float,
    lo: np.ndarray,
    hi: np.ndarray,
    tips: np.ndarray,
    pinned: np.ndarray,
) -> None:
    """Fingertips ``tips`` (K, 2) [mm] of the key-frame angles ``q_key`` (K, 4) [rad], and
    ``pinned`` (K,): key frames whose fingertip Jacobian in the ``free`` joints has a
    singular-value ratio below ``ratio`` (as :func:`ocp_hand.ocp.conditioning._degenerate`),
    or whose angles the fingertip and the bounds ``lo``, ``hi`` (nj,) [rad] they sit on hold
    in place (as :func:`ocp_hand.ocp.conditioning.held_keyframes`, uncoupled)."""
    K = q_key.shape[0]
    nj = free.size
    sx = np.zeros(4)
    sy = np.zeros(4)
    jx = np.zeros(4)
    jy = np.zeros(4)
    nx = np.zeros(3)
    for k in range(K):
        a = 0.0
        for i in range(4):
            a += q_key[k, i]
            sx[i] = lengths[i] * np.sin(a)
            sy[i] = lengths[i] * np.cos(a)
        tips[k, 0] = sx[0] + sx[1] + sx[2] + sx[3]
        tips[k, 1] = sy[0] + sy[1] + sy[2] + sy[3]
        if nj < 2:
            pinned[k] = True
            continue
        accx, accy = 0.0, 0.0
        for i in range(3, -1, -1):  # joint i turns the links from i outward
            accx += sy[i]
            accy -= sx[i]
            jx[i] = accx
            jy[i] = accy
        aa, bb, cc = 0.0, 0.0, 0.0
        for j in range(nj):
            aa += jx[free[j]] * jx[free[j]]
            bb += jx[free[j]] * jy[free[j]]
            cc += jy[free[j]] * jy[free[j]]
        mid = 0.5 * (aa + cc)
        rad = sqrt(0.25 * (aa - cc) ** 2 + bb * bb)
        pinned[k] = sqrt(max(mid - rad, 0.0)) < ratio * sqrt(mid + rad)
        if pinned[k] or nj > 3:
            continue
        # held in place: two free joints, one on a bound; three, two on bounds that forbid
        # both ways along the direction nx the fingertip equality leaves
        if nj == 3:
            a0, a1, a2 = free[0], free[1], free[2]
            nx[0] = jx[a1] * jy[a2] - jx[a2] * jy[a1]
            nx[1] = jx[a2] * jy[a0] - jx[a0] * jy[a2]
            nx[2] = jx[a0] * jy[a1] - jx[a1] * jy[a0]
            norm = sqrt(nx[0] ** 2 + nx[1] ** 2 + nx[2] ** 2)
            if not norm > HELD_TOL * sqrt(aa * cc):  # |J0| |J1|: a singular Jacobian
                continue
            nx /= norm
        pos, neg = False, False
        for j in range(nj):
            q = q_key[k, free[j]]
            side = 1.0 if abs(q - hi[j]) <= ON_BOUND_RAD else 0.0
            if side == 0.0 and abs(q - lo[j]) <= ON_BOUND_RAD:
                side = -1.0
            if nj == 2:  # the fingertip equality alone holds the pose
                pos = pos or side != 0.0
                neg = pos
            else:
                pos = pos or side * nx[j] > HELD_TOL
                neg = neg or side * nx[j] < -HELD_TOL
        pinned[k] = pos and neg


@_jit
def _sign(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@_jit
def _end_slope(h0: float, h1: float, s0: float, s1: float) -> float:
    """scipy's three-point end slope of a PCHIP, limited (see :func:`pchip_slopes`)."""
    e = ((2.0 * h0 + h1) * s0 - h0 * s1) / (h0 + h1)
    if _sign(e) != _sign(s0):
        return 0.0
    if _sign(s0) != _sign(s1) and abs(e) > 3.0 * abs(s0):
        return 3.0 * s0
    return e


@_jit
def pchip_slopes(x: np.ndarray, y: np.ndarray, d: np.ndarray) -> None:
    """PCHIP slopes ``d`` (K, m) at the knots ``x`` of ``y`` (K, m): the loops of
    :func:`ocp_hand.ocp.formulation.pchip_slopes` (Fritsch and Carlson, scipy's ends)."""
    K, m = y.shape
    for c in range(m):
        if K == 2:
            s = (y[1, c] - y[0, c]) / (x[1] - x[0])
            d[0, c] = s
            d[1, c] = s
            continue
        for k in range(1, K - 1):
            h0, h1 = x[k] - x[k - 1], x[k + 1] - x[k]
            m0, m1 = (y[k, c] - y[k - 1, c]) / h0, (y[k + 1, c] - y[k, c]) / h1
            if m0 * m1 > 0.0:
                w1, w2 = 2.0 * h1 + h0, h1 + 2.0 * h0
                d[k, c] = (w1 + w2) * m0 * m1 / (w1 * m1 + w2 * m0)
            else:
                d[k, c] = 0.0
        h0, h1 = x[1] - x[0], x[2] - x[1]
        d[0, c] = _end_slope(h0, h1, (y[1, c] - y[0, c]) / h0, (y[2, c] - y[1, c]) / h1)
        h0, h1 = x[K - 1] - x[K - 2], x[K - 2] - x[K - 3]
        d[K - 1, c] = _end_slope(
            h0, h1, (y[K - 1, c] - y[K - 2, c]) / h0, (y[K - 2, c] - y[K - 3, c]) / h1
        )


@_jit
def linear_term(
    q_glove: np.ndarray,
    slopes: np.ndarray,
    cross_band: np.ndarray,
    gram_band: np.ndarray,
    w_reg: float,
    w_angles: float,
    g: np.ndarray,
) -> float:
    """The objective's linear term ``g`` (n,) and its constant (returned) for the glove's
    angles ``q_glove`` (K, nj) [rad] and the reference's slopes, from the shape's
    quadrature bands ``cross_band`` (K, 3, 3, 2) and ``gram_band`` (K, 2, 3, 2) (as
    :meth:`~ocp_hand.ocp.formulation.FingerFormulation._build_objective`; the bands are
    :class:`~ocp_hand.ocp.formulation._Shape`'s): linear in the clip."""
    K, nj = q_glove.shape
    B = 3 * nj
    g[:] = 0.0
    const = 0.0
    if w_reg > 0.0:
        quad = 0.0
        for k in range(K):
            for t in range(3):
                kk = k + t - 1
                if kk < 0 or kk >= K:
                    continue
                for j in range(nj):
                    v0, v1 = q_glove[kk, j], slopes[kk, j]
                    for d in range(3):
                        c0, c1 = cross_band[k, d, t, 0], cross_band[k, d, t, 1]
                        g[k * B + 3 * j + d] -= 2.0 * w_reg * (c0 * v0 + c1 * v1)
                    u0, u1 = q_glove[k, j], slopes[k, j]
                    quad += u0 * (gram_band[k, 0, t, 0] * v0 + gram_band[k, 0, t, 1] * v1)
                    quad += u1 * (gram_band[k, 1, t, 0] * v0 + gram_band[k, 1, t, 1] * v1)
        const += w_reg * quad
    if w_angles > 0.0:
        sq = 0.0
        for k in range(K):
            for j in range(nj):
                g[k * B + 3 * j] -= 2.0 * w_angles * q_glove[k, j]
                sq += q_glove[k, j] ** 2
        const += w_angles * sq
    return const


@_jit
def warm_start(
    z: np.ndarray,
    time_s: np.ndarray,
    q_clip: np.ndarray,
    pinned: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    prev_time_s: np.ndarray,
    prev_z: np.ndarray,
    prev_clip: np.ndarray,
    prev_int: np.ndarray,
    prev_tau: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The start ``z`` (the cold start on entry) moved onto the previous solution, and the
    previous working set carried over (as :func:`ocp_hand.ocp._start` and
    :func:`ocp_hand.ocp._carried_rows`).

    Knots whose time matches one of the previous solve's take its values, rates and
    accelerations, the values shifted by how much the glove's (clipped) angles moved
    (``q_clip``, ``prev_clip``: (K, nj) [rad]). Working rows shift with the knots; rows
    off the segments, and sign rows whose knot is no longer pinned on its bound, are left
    out. Returns the carried rows' (segment, joint, order, side) and tau.
    """
    K, nj = q_clip.shape
    B = 3 * nj
    Kp = prev_time_s.size
    shift = -1
    for k in range(K):
        j = np.searchsorted(prev_time_s, time_s[k])
        j = min(max(j, 0), Kp - 1)
        if abs(prev_time_s[j] - time_s[k]) > TIME_TOL_S:
            continue
        if shift < 0:
            shift = j - k
        for i in range(B):
            z[k * B + i] = prev_z[j * B + i]
        for c in range(nj):
            z[k * B + 3 * c] += q_clip[k, c] - prev_clip[j, c]
    m = prev_int.shape[0]
    keep = np.zeros(m, dtype=np.bool_)
    if shift < 0:
        return prev_int[:0].copy(), prev_tau[:0].copy()
    for r in range(m):
        seg = prev_int[r, 0] - shift
        if seg < 0 or seg >= K - 1:
            continue
        if prev_int[r, 2] >= SIGN_ROW:
            k = seg if prev_tau[r] <= 0.0 else seg + 1
            j = min(max(prev_int[r, 1], 0), nj - 1)
            side = prev_int[r, 3] if prev_tau[r] <= 0.0 else -prev_int[r, 3]
            lim = hi[j] if side > 0 else lo[j]
            if not (pinned[k] and abs(q_clip[k, j] - lim) <= 1e-12):
                continue
        keep[r] = True
    out_i = prev_int[keep].copy()
    out_i[:, 0] -= shift
    return out_i, prev_tau[keep].copy()


@_jit
def solve_glove(
    time_s: np.ndarray,
    q_key: np.ndarray,
    given: bool,
    tips: np.ndarray,
    pinned: np.ndarray,
    lengths: np.ndarray,
    fixed_q: np.ndarray,
    free: np.ndarray,
    couple: float,
    ratio: float,
    lim: np.ndarray,
    orders: np.ndarray,
    w_reg: float,
    w_angles: float,
    lb: np.ndarray,
    qcols: np.ndarray,
    cross_band: np.ndarray,
    gram_band: np.ndarray,
    prev_time_s: np.ndarray,
    prev_z: np.ndarray,
    prev_glove: np.ndarray,
    prev_int: np.ndarray,
    prev_tau: np.ndarray,
    unit: np.ndarray,
    bern: np.ndarray,
    max_iter: int,
    Hd: np.ndarray,
    Ho: np.ndarray,
    exact: bool,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float
]:
    """One finger from its key frames to its solution, warm from the previous one.

    Parameters
    ----------
    time_s, q_key : ndarray
        Key-frame times (K,) [s] and angles (K, 4) (cmc, mcp, pip, dip) [rad].
    given : bool
        Whether ``tips`` (K, 2) [mm] and ``pinned`` (K,) are given (conditioned in Python:
        coupled fingers, fingertip targets); else they are filled here.
    lengths, fixed_q, free, couple, lim, orders
        The finger and its bounds (see :func:`ocp_hand.ocp.kernel.solve_finger`); ``lim``
        also gives the value bounds the glove's angles are clipped to.
    ratio : float
        Singular-value ratio below which a key frame is degenerate (pinned).
    w_reg, w_angles : float
        Weights of the regulariser and the angle target.
    lb, qcols, cross_band, gram_band : ndarray
        What the key-frame shape fixes: the Hessian's banded Cholesky factor, its value
        columns, and the quadrature bands of the objective's linear term and constant.
    prev_time_s, prev_z, prev_glove, prev_int, prev_tau : ndarray
        The previous solution: key-frame times [s], unknowns, the free joints' glove angles
        (Kp, nj) [rad], its working set ((segment, joint, order, side), tau); empty times
        for a cold solve.
    unit, bern : ndarray
        The spline's unit-segment basis and the Bernstein tables.
    max_iter : int
        SQP iteration cap.
    Hd, Ho : ndarray
        The Hessian's blocks for the kernel's stagewise view (long clips), else empty.
    exact : bool
        The ``exact_touches`` option (see :func:`solve_finger`).

    Returns
    -------
    z, working_int, working_float, info_int, info_f
        As :func:`ocp_hand.ocp.kernel.solve_finger`.
    slopes : ndarray, shape (K, nj)
        The reference's slopes (scaled time).
    g : ndarray, shape (n,)
        The objective's linear term.
    const : float
        The objective's constant.
    objective : float
        The objective at ``z``.
    """
    K = time_s.size
    nj = free.size
    B = 3 * nj
    n = K * B
    if not given:
        condition_keys(q_key, lengths, free, ratio, lim[0, 0], lim[0, 1], tips, pinned)
    ts = time_s / TIME_SCALE_S
    h = ts[1:] - ts[:-1]
    q_glove = np.empty((K, nj))
    q_clip = np.empty((K, nj))
    for k in range(K):
        for j in range(nj):
            q_glove[k, j] = q_key[k, free[j]]
            q_clip[k, j] = min(max(q_glove[k, j], lim[0, 0, j]), lim[0, 1, j])
    slopes = np.empty((K, nj))
    pchip_slopes(ts, q_glove, slopes)
    g = np.empty(n)
    const = linear_term(q_glove, slopes, cross_band, gram_band, w_reg, w_angles, g)
    n_pin = 0
    for k in range(K):
        n_pin += pinned[k]
    pin_index = np.empty(n_pin * nj, dtype=np.int64)
    pin_value = np.empty(n_pin * nj)
    tip_keys = np.empty(K - n_pin, dtype=np.int64)
    p, t = 0, 0
    for k in range(K):
        if pinned[k]:
            for j in range(nj):
                pin_index[p] = k * B + 3 * j
                pin_value[p] = q_clip[k, j]
                p += 1
        else:
            tip_keys[t] = k
            t += 1
    tip_target = np.empty((tip_keys.size, 2))
    for i in range(tip_keys.size):
        tip_target[i] = tips[tip_keys[i]]
    z0 = np.zeros(n)  # the cold start: the clipped glove angles with the PCHIP's rates
    for k in range(K):
        for j in range(nj):
            z0[k * B + 3 * j] = q_clip[k, j]
            z0[k * B + 3 * j + 1] = slopes[k, j]
    warm_int = prev_int[:0].copy()
    warm_tau = prev_tau[:0].copy()
    if prev_time_s.size > 0 and prev_glove.shape[1] == nj:
        prev_clip = np.empty_like(prev_glove)
        for k in range(prev_glove.shape[0]):
            for j in range(nj):
                prev_clip[k, j] = min(max(prev_glove[k, j], lim[0, 0, j]), lim[0, 1, j])
        warm_int, warm_tau = warm_start(
            z0,
            time_s,
            q_clip,
            pinned,
            lim[0, 0],
            lim[0, 1],
            prev_time_s,
            prev_z,
            prev_clip,
            prev_int,
            prev_tau,
        )
    z, w_int, w_f, info_i, info_f = solve_finger(
        z0,
        lb,
        qcols,
        g,
        pin_index,
        pin_value,
        tip_keys,
        tip_target,
        tips,
        lengths,
        fixed_q,
        free,
        couple,
        h,
        pinned,
        lim,
        orders,
        unit,
        bern,
        warm_int,
        warm_tau,
        max_iter,
        Hd,
        Ho,
        exact,
    )
    quad = _band_quadratic(lb, z, np.zeros(n))  # z'Hz
    lin = 0.0
    for i in range(n):
        lin += g[i] * z[i]
    return z, w_int, w_f, info_i, info_f, slopes, g, const, 0.5 * quad + lin + const
