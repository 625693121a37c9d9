"""One QP of the SQP, by the dual active-set method (Goldfarb and Idnani 1983) over a
growing set of bound points: start dual feasible, add the most violated candidate row
(dropping blocking rows on the way), and when every candidate holds, search the splines
for new bound points (:func:`~.search._new_points`) until none is found."""

from __future__ import annotations

from math import inf, sqrt
from typing import NamedTuple

import numpy as np

from ..tolerances import MAX_EXCHANGES, PING_PONG_SWAPS, VIOLATION_ADD, VIOLATION_TOL
from ._jit import _jit
from .args import BoundArgs, SplineTables
from .curvature import Curvature, curve_columns
from .dual import _dual_start, _multipliers
from .linalg import _chol_solve, _delete
from .rows import (
    BANNED,
    CONVERGED,
    NO_SETTLE,
    OBJECT_ROW,
    ORDER,
    RHS,
    SIDE,
    XI,
    _fill_columns,
    _gram,
    _gram_wide,
    _row_dot,
    _row_dot_wide,
)
from .search import _new_points
from .stagewise import StageWork, _stage_columns


class QpWork(NamedTuple):
    """The dual active set's work space (grown with the candidate rows)."""

    act: np.ndarray
    """The active rows (indices into the row table), equalities first."""
    L: np.ndarray
    """Lower Cholesky factor of the active rows' Gram matrix ``A H^-1 A'``."""
    lam: np.ndarray
    """The active rows' multipliers."""
    work: np.ndarray
    """Scratch (one entry an active row)."""
    work2: np.ndarray
    """Scratch (one entry an active row)."""


@_jit
def _qp_work(size: int) -> QpWork:
    """Empty work space for ``size`` active rows."""
    return QpWork(
        np.zeros(size, dtype=np.int64),
        np.zeros((size, size)),
        np.zeros(size),
        np.zeros(size),
        np.zeros(size),
    )


@_jit
def _grown(w: QpWork, na: int, n_rows: int) -> QpWork:
    """``w``, or a larger copy of its ``na`` active rows when ``n_rows`` candidates no
    longer fit."""
    if n_rows + 8 <= w.act.size:
        return w
    bigger = _qp_work(2 * n_rows + 8)
    bigger.act[:na] = w.act[:na]
    bigger.L[:na, :na] = w.L[:na, :na]
    bigger.lam[:na] = w.lam[:na]
    return bigger


@_jit
def _most_violated(
    ri: np.ndarray,
    rf: np.ndarray,
    ne: int,
    n_rows: int,
    act: np.ndarray,
    na: int,
    z: np.ndarray,
    floor: float,
) -> tuple[int, float]:
    """The most violated candidate row (table rows ``ne`` .. ``n_rows``) that is neither
    active nor banned, and its violation; (-1, floor) when none is violated by more than
    ``floor`` (:data:`~ocp_hand.ocp.tolerances.VIOLATION_ADD`, or the QP's round-off floor:
    :func:`solve_qp`)."""
    p, viol = -1, floor
    wide = ri.shape[1] > XI
    for r in range(ne, n_rows):
        if rf[r, BANNED] != 0.0:
            continue
        if wide:
            s = _row_dot_wide(ri, rf, r, z) - rf[r, RHS]
        else:
            s = _row_dot(ri, rf, r, z) - rf[r, RHS]
        if s > viol:
            inactive = True
            for i in range(ne, na):
                if act[i] == r:
                    inactive = False
                    break
            if inactive:
                p, viol = r, s
    return p, viol


@_jit
def _add_row(
    p: int,
    viol: float,
    w: QpWork,
    na: int,
    ne: int,
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    info_int: np.ndarray,
) -> tuple[int, bool]:
    """Row ``p`` (violated by ``viol``) made active: steps along the dual direction until
    ``p`` holds (it joins the factor) or an active inequality's multiplier reaches zero
    (that row leaves, and the step goes on). Returns the active count and whether ``p``
    depends on the active rows to working precision (then nothing joined)."""
    act, L, lam, work, work2 = w.act, w.L, w.lam, w.work, w.work2
    mu_p = 0.0
    wide = ri.shape[1] > XI
    while True:
        for i in range(na):
            if wide:
                work[i] = _gram_wide(ri, rf, act[i], p, cols)
            else:
                work[i] = _gram(ri, rf, act[i], p, cols)
        _chol_solve(L, na, work, work2)  # M^-1 v; the dual direction is -work2
        gpp = _gram_wide(ri, rf, p, p, cols) if wide else _gram(ri, rf, p, p, cols)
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
            return na, True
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
                return na, True
            L[na, na] = sqrt(d)
            act[na] = p
            lam[na] = mu_p
            info_int[2] += 1
            return na + 1, False
        _delete(L, na, blocking)
        for i in range(blocking, na - 1):
            act[i] = act[i + 1]
            lam[i] = lam[i + 1]
        na -= 1
        info_int[2] += 1


@_jit
def _more_points(
    z: np.ndarray,
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    n_rows: int,
    ne: int,
    h: np.ndarray,
    pinned: np.ndarray,
    held: np.ndarray,
    bounds: BoundArgs,
    tables: SplineTables,
    vbuf: np.ndarray,
    lb: np.ndarray,
    stage: StageWork,
    floor: float,
    curv: Curvature,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """New bound points (violated by more than ``floor``) found on the splines at ``z``
    appended to the row table, with their columns (``H^-1 a_r``, or the stagewise view's);
    returns the tables and the rows now (unchanged when the search finds none)."""
    K = pinned.size
    nj = bounds.table.shape[2]
    n = z.size
    before = n_rows
    ri, rf, n_rows = _new_points(
        floor,
        z,
        ri,
        rf,
        n_rows,
        ne,
        K,
        nj,
        h,
        pinned,
        held,
        bounds.table,
        bounds.orders,
        tables.unit,
        tables.bern,
        vbuf,
    )
    if n_rows == before:
        return ri, rf, cols, n_rows
    if cols.shape[0] < ri.shape[0]:
        wider = np.zeros((ri.shape[0], n))
        wider[:before] = cols[:before]
        cols = wider
    if stage.Nb.shape[0] > 0:
        _stage_columns(
            ri,
            rf,
            cols,
            before,
            n_rows,
            stage.Ld,
            stage.Lo,
            stage.Nb,
            stage.dims,
            stage.wst,
            stage.sbuf,
        )
    else:
        _fill_columns(ri, rf, cols, before, n_rows, lb)
        curve_columns(cols, before, n_rows, curv)
    return ri, rf, cols, n_rows


@_jit
def solve_qp(
    z_new: np.ndarray,
    zu: np.ndarray,
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    n_rows: int,
    n_start: int,
    ne: int,
    h: np.ndarray,
    pinned: np.ndarray,
    held: np.ndarray,
    bounds: BoundArgs,
    tables: SplineTables,
    lb: np.ndarray,
    stage: StageWork,
    vbuf: np.ndarray,
    info_int: np.ndarray,
    curv: Curvature,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, np.ndarray, np.ndarray, int, int]:
    """The QP at the current linearisation: minimum ``z_new`` of the objective on the
    equality rows (table rows 0 .. ``ne``; ``zu`` its minimum on them alone) and the
    inequality rows (``ne`` .. ``n_rows``), the working set (rows ``ne`` .. ``n_start``) as
    the start and the rest candidates, new bound points searched for (into ``vbuf``) until
    every point of the splines holds; the knot values ``held`` (K, nj) get sign rows where
    they sit on a bound (:func:`~.search._new_points`); the Hessian with ``curv``'s term
    (``zu`` and the columns given with it, the new ones made so here).

    Returns the row tables and their columns (grown), the rows now, the active rows, their
    multipliers and their count, and the status (CONVERGED, SINGULAR, or NO_SETTLE when the exchange
    budget, :data:`~ocp_hand.ocp.tolerances.MAX_EXCHANGES` and ten a bounded spline
    segment, did not end it)."""
    K = pinned.size
    nj = bounds.table.shape[2]
    orders = bounds.orders
    budget = MAX_EXCHANGES + 10 * (K - 1) * nj * (1 + int(orders[1]) + int(orders[2]))
    w = _qp_work(n_rows + 8)
    for i in range(n_start):  # the equalities, then the working set
        w.act[i] = i
    na = n_start
    for r in range(ne, n_rows):
        rf[r, BANNED] = 0.0
    na, status = _dual_start(
        w.act, na, ne, ri, rf, cols, zu, w.L, w.lam, z_new, w.work, w.work2, info_int
    )
    if status != CONVERGED:
        return ri, rf, cols, n_rows, w.act, w.lam, na, status
    status = NO_SETTLE
    refined = True
    floor, before_last, last, swaps = VIOLATION_ADD, -1, -1, 0
    for _ in range(budget):
        p, viol = _most_violated(ri, rf, ne, n_rows, w.act, na, z_new, floor)
        if p >= 0:
            # two rows swapping in and out, each pushing the other out at round-off: the
            # QP is at its floor, and from then on adds only rows violated beyond what an
            # answer may keep (VIOLATION_TOL)
            swaps = swaps + 1 if (p == before_last and p != last) else 0
            before_last, last = last, p
            if swaps >= PING_PONG_SWAPS and viol <= VIOLATION_TOL:
                floor = VIOLATION_TOL
                continue
        if p < 0 and not refined:  # the rows hold to round-off, then search again
            _multipliers(w.act, na, ri, rf, cols, zu, w.L, w.lam, z_new, w.work, w.work2, 1, False)
            refined = True
            continue
        if p < 0:
            before = n_rows
            ri, rf, cols, n_rows = _more_points(
                z_new,
                ri,
                rf,
                cols,
                n_rows,
                ne,
                h,
                pinned,
                held,
                bounds,
                tables,
                vbuf,
                lb,
                stage,
                floor,
                curv,
            )
            if n_rows == before:
                status = CONVERGED
                break
            w = _grown(w, na, n_rows)
            continue
        if ri[p, ORDER] >= OBJECT_ROW and ri[p, SIDE] == 0:  # its column, as it is taken
            _fill_columns(ri, rf, cols, p, p + 1, lb)
            curve_columns(cols, p, p + 1, curv)
            ri[p, SIDE] = 1
        na, dependent = _add_row(p, viol, w, na, ne, ri, rf, cols, info_int)
        if dependent:
            # p depends on the active rows to working precision: it is left out of this
            # QP (the final check of the bounds everywhere still judges the result) and
            # the active set is made dual feasible again
            rf[p, BANNED] = 1.0
            na, status = _dual_start(
                w.act, na, ne, ri, rf, cols, zu, w.L, w.lam, z_new, w.work, w.work2, info_int
            )
            if status != CONVERGED:
                break
            status = NO_SETTLE
            refined = True
            continue
        # refined once the QP ends: the exchanges in between need no more
        _multipliers(w.act, na, ri, rf, cols, zu, w.L, w.lam, z_new, w.work, w.work2, 1)
        refined = False
        info_int[3] = max(info_int[3], na - ne)
    return ri, rf, cols, n_rows, w.act, w.lam, na, status


__all__ = ["QpWork", "solve_qp"]
