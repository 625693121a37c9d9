"""The SQP on one finger: Gauss-Newton steps with the objective's constant Hessian, the
fingertip rows linearised at each iterate, one QP a step (:func:`~.qp.solve_qp`), the
active bound rows kept as the next step's working set and, with ``exact_touches``, moved
onto their touches between the steps."""

from __future__ import annotations

from math import inf, isfinite, sqrt
from typing import NamedTuple

import numpy as np

from ..tolerances import (
    FLAT_GATE,
    FLAT_STEP_TOL,
    FLAT_STEPS,
    MAX_MOVES,
    STALL_AFTER,
    STALL_RATIO,
    STEP_TOL,
    TIP_TOL_MM,
    VIOLATION_TOL,
)
from ._jit import _jit
from .args import BoundArgs, FingerArgs, KeyRows, SplineTables
from .curvature import no_curvature
from .kinematics import _tip, tip_work
from .linalg import _band_quadratic, _band_solve
from .qp import solve_qp
from .rows import (
    BOUNDS_LEFT,
    CONVERGED,
    MAX_ITER,
    NOT_FINITE,
    RHS,
    SEG,
    SINGULAR,
    XF,
    XI,
    _fill_columns,
    _fill_value_columns,
    _set_linear_row,
    _set_point_row,
)
from .search import _violations, settle_rows
from .stagewise import stage_equalities, stage_work


@_jit
def _row_table(
    keys: KeyRows,
    stagewise: bool,
    warm_int: np.ndarray,
    warm_tau: np.ndarray,
    nj: int,
    h: np.ndarray,
    lim: np.ndarray,
    unit: np.ndarray,
    extra: int,
    eq_i: np.ndarray,
    eq_f: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """The row tables: the equality rows first (pinned values, then two fingertip rows a
    key frame, filled at each iterate; none in the stagewise view, which eliminates
    them; then the linear equalities ``eq_i``, ``eq_f``: unknowns (m, 6), coefficients and
    right-hand side (m, 7)), then the warm working set's bound points; room for ``extra``
    unknowns a row beyond six (wide rows, :data:`~.rows.NX`). Returns the int and float
    tables, the equality rows' count and all rows' count."""
    B = 3 * nj
    n_pin = 0 if stagewise else keys.pin_index.size
    n_tip = 0 if stagewise else keys.tip_target.shape[1] * keys.tip_keys.size
    n_eq = eq_i.shape[0]
    ne = n_pin + n_tip + n_eq
    cap = ne + warm_int.shape[0] + 16
    ri = np.zeros((cap, XI + extra), dtype=np.int64)
    rf = np.zeros((cap, XF + extra))
    for i in range(n_pin):
        for a in range(6):
            ri[i, a] = keys.pin_index[i]
        rf[i, 0] = 1.0
        rf[i, RHS] = keys.pin_value[i]
        ri[i, SEG] = -1
    for i in range(n_tip):
        ri[n_pin + i, SEG] = -1
    for i in range(n_eq):
        _set_linear_row(ri, rf, n_pin + n_tip + i, eq_i[i], eq_f[i])
        ri[n_pin + n_tip + i, SEG] = -1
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
    return ri, rf, ne, n_rows


@_jit
def _linearise_tips(
    z: np.ndarray,
    ri: np.ndarray,
    rf: np.ndarray,
    n_pin: int,
    n_tips: int,
    keys: KeyRows,
    finger: FingerArgs,
    jac: np.ndarray,
) -> None:
    """The rows of the first ``n_tips`` fingertip key frames (D each, the equality's
    coordinates, after the ``n_pin`` pinned rows) linearised at ``z``: ``J dq = target -
    tip(z) + J q(z)`` on the knot's value unknowns."""
    nj = finger.free.size
    B = 3 * nj
    D = keys.tip_target.shape[1]
    tip = np.empty(D)
    work = tip_work(finger)
    for t in range(n_tips):
        k = keys.tip_keys[t]
        _tip(z, k, B, nj, finger, jac, tip, work)
        for a in range(D):
            r = n_pin + D * t + a
            rhs = -(tip[a] - keys.tip_target[t, a])
            for j in range(6):
                jj = j if j < nj else 0
                ri[r, j] = k * B + 3 * jj
                rf[r, j] = jac[a, j] if j < nj else 0.0
                if j < nj:
                    rhs += jac[a, j] * z[k * B + 3 * j]
            rf[r, RHS] = rhs


@_jit
def _tip_error(
    z: np.ndarray, knots: np.ndarray, targets: np.ndarray, finger: FingerArgs, jac: np.ndarray
) -> float:
    """Largest fingertip distance [mm] from ``targets`` (m, D) at the ``knots`` (m,)."""
    nj = finger.free.size
    B = 3 * nj
    D = targets.shape[1]
    tip = np.empty(D)
    work = tip_work(finger)
    worst = 0.0
    for t in range(knots.size):
        _tip(z, knots[t], B, nj, finger, jac, tip, work)
        d2 = 0.0
        for a in range(D):
            d2 += (tip[a] - targets[t, a]) ** 2
        worst = max(worst, sqrt(d2))
    return worst


@_jit
def _keep_active(
    ri: np.ndarray, rf: np.ndarray, cols: np.ndarray, act: np.ndarray, ne: int, na: int
) -> int:
    """The active bound rows moved to the front of the candidates (table rows from
    ``ne``): the next step's working set. Returns the rows now."""
    n_keep = na - ne
    n = cols.shape[1]
    tmp_i = np.zeros((max(n_keep, 1), ri.shape[1]), dtype=np.int64)
    tmp_f = np.zeros((max(n_keep, 1), rf.shape[1]))
    tmp_c = np.zeros((max(n_keep, 1), n))
    for i in range(n_keep):
        tmp_i[i] = ri[act[ne + i]]
        tmp_f[i] = rf[act[ne + i]]
        tmp_c[i] = cols[act[ne + i]]
    for i in range(n_keep):
        ri[ne + i] = tmp_i[i]
        rf[ne + i] = tmp_f[i]
        cols[ne + i] = tmp_c[i]
    return ne + n_keep


@_jit
def _all_finite(z: np.ndarray) -> bool:
    """Whether every entry of ``z`` is finite."""
    for i in range(z.size):
        if not isfinite(z[i]):
            return False
    return True


class TouchWork(NamedTuple):
    """What ``exact_touches`` keeps between the SQP's steps."""

    knot_times: np.ndarray
    """The knots' times from 0 (K,) (scaled time)."""
    hist_i: np.ndarray
    """Each touch's (segment, joint, order, side) (64, 4)."""
    hist_f: np.ndarray
    """Each touch's last place and peak (64, 2)."""


@_jit
def _touch_work(exact: bool, h: np.ndarray) -> TouchWork:
    """The ``exact_touches`` work space for knots ``h`` apart (empty when not
    ``exact``)."""
    K = h.size + 1
    knot_times = np.zeros(K if exact else 0)
    for k in range(1, knot_times.size):
        knot_times[k] = knot_times[k - 1] + h[k - 1]
    return TouchWork(
        knot_times,
        np.zeros((64 if exact else 0, 4), dtype=np.int64),
        np.zeros((64 if exact else 0, 2)),
    )


@_jit
def _move_onto_touches(
    z_new: np.ndarray,
    touches: TouchWork,
    n_hist: int,
    last_move: float,
    h: np.ndarray,
    ri: np.ndarray,
    rf: np.ndarray,
    ne: int,
    n_rows: int,
    bounds: BoundArgs,
    unit: np.ndarray,
    info_int: np.ndarray,
) -> tuple[bool, int, int, float]:
    """``exact_touches``, one step of :func:`solve_finger`: the working rows (table rows
    ``ne`` .. ``n_rows``) moved onto their touches at ``z_new`` (:func:`settle_rows`) (the
    caller makes their columns again), the moves counted in ``info_int[4]``; the rows
    said unsettled (``info_int[5] = 0``) when the moves run out or stop shrinking. Returns
    whether any row moved, the rows now, the history's entries and the largest move."""
    nj = bounds.table.shape[2]
    B = 3 * nj
    moved = False
    if info_int[4] >= MAX_MOVES:
        info_int[5] = 0
    else:
        moved, r_int, r_tau, n_hist, largest = settle_rows(
            z_new,
            touches.knot_times,
            h,
            nj,
            ri[ne:n_rows],
            rf[ne:n_rows],
            touches.hist_i,
            touches.hist_f,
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
                    bounds.table,
                    unit,
                )
            n_rows = ne + r_int.shape[0]
            info_int[4] += 1
            last_move = largest
    return moved, n_rows, n_hist, last_move


@_jit
def _converged(step: float, prev_step: float, flat: int) -> bool:
    """Whether the steps have settled: the step is below STEP_TOL, or the linear rate
    seen so far says the steps still to come add up to less than it (the Gauss-Newton
    rate here is about 1e-3 a step: this saves the last, confirming, iteration), or the
    objective has been flat for FLAT_STEPS steps."""
    rate = step / prev_step if 0.0 < prev_step < inf else 1.0
    to_come = step * rate / (1.0 - rate) if rate < 0.5 else inf
    return min(step, to_come) <= STEP_TOL or flat >= FLAT_STEPS


@_jit
def _take_step(
    z: np.ndarray,
    z_new: np.ndarray,
    lb: np.ndarray,
    keys: KeyRows,
    finger: FingerArgs,
    jac: np.ndarray,
    prev_step: float,
    flat: int,
) -> tuple[float, int, float, bool, bool]:
    """``z`` moved to the QP's answer ``z_new``: the step's size (its largest change), the
    count of flat steps (``dz' H dz``, :data:`~ocp_hand.ocp.tolerances.FLAT_STEP_TOL`, for
    small steps only), the largest fingertip error [mm] at the new ``z``, whether it is
    finite, and whether the steps have settled (:func:`_converged`)."""
    step = 0.0
    for i in range(z.size):
        step = max(step, abs(z_new[i] - z[i]))
    quad = _band_quadratic(lb, z_new, z) if step < FLAT_GATE else inf
    flat = flat + 1 if 0.5 * quad <= FLAT_STEP_TOL else 0
    z[:] = z_new
    tip_err = _tip_error(z, keys.tip_keys, keys.tip_target, finger, jac)
    return step, flat, tip_err, _all_finite(z), _converged(step, prev_step, flat)


@_jit
def solve_finger(
    z0: np.ndarray,
    g: np.ndarray,
    lb: np.ndarray,
    qcols: np.ndarray,
    Hd: np.ndarray,
    Ho: np.ndarray,
    keys: KeyRows,
    finger: FingerArgs,
    h: np.ndarray,
    pinned: np.ndarray,
    bounds: BoundArgs,
    tables: SplineTables,
    warm_int: np.ndarray,
    warm_tau: np.ndarray,
    max_iter: int,
    exact: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-Newton SQP on one finger (see the package docstring).

    Parameters
    ----------
    z0 : ndarray, shape (n,)
        Start point.
    g : ndarray, shape (n,)
        The objective's linear term.
    lb : ndarray
        The Cholesky factor of ``H`` in LAPACK's lower band storage (bw + 1, n).
    qcols : ndarray, shape (K nj, n)
        The value columns of ``H^-1`` (:func:`~.rows.value_columns`; multiplier view).
    Hd, Ho : ndarray
        For the stagewise view (long clips): the Hessian's diagonal blocks (K, B, B) and the
        blocks of each knot against the one before (K - 1, B, B); empty (0, B, B) for the
        multiplier view, which then takes ``qcols``.
    keys : KeyRows
        The pinned and fingertip rows of the key frames.
    finger : FingerArgs
        The finger's kinematics.
    h, pinned : ndarray
        Segment lengths (scaled time) and pinned knots.
    bounds : BoundArgs
        The joint bounds (scaled units) and which orders are bounded.
    tables : SplineTables
        The spline basis's constants.
    warm_int, warm_tau : ndarray
        Warm working set: (segment, joint, order, side) and tau of each row.
    max_iter : int
        SQP iteration cap.
    exact : bool
        The ``exact_touches`` option: after each QP the working rows inside segments are
        moved onto their touches (:func:`~.search.settle_rows`), and the SQP converges only
        on an iteration that moves none (at most :data:`~ocp_hand.ocp.tolerances.MAX_MOVES`
        moves; then the rows stay, and the answer says so).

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
    nj = finger.free.size
    lim, unit = bounds.table, tables.unit
    # the stagewise view (Hd given): the equality rows (fingertips, pinned knots) are
    # eliminated knot by knot and only bound rows go to the multiplier space; else every
    # row does (the dense Gram matrix of the fingertip rows is then cubic in the clip)
    stagewise = Hd.shape[0] > 0
    stage = stage_work(stagewise, K, nj, keys)
    no_rows = np.zeros((0, 6), dtype=np.int64)
    ri, rf, ne, n_rows = _row_table(
        keys, stagewise, warm_int, warm_tau, nj, h, lim, unit, 0, no_rows, np.zeros((0, 7))
    )
    n_pin = 0 if stagewise else keys.pin_index.size
    n_tips = 0 if stagewise else keys.tip_keys.size
    zu = -g  # the unconstrained minimum -H^-1 g
    cols = np.zeros((ri.shape[0], n))
    if not stagewise:
        _band_solve(lb, zu, 0)
        _fill_value_columns(ri, rf, cols, 0, n_pin, qcols, 3 * nj)
        _fill_columns(ri, rf, cols, ne, n_rows, lb)
    z = z0.copy()
    z_new = np.zeros(n)
    jac = np.zeros((keys.tip_target.shape[1], nj))
    info = np.zeros(6, dtype=np.int64)
    info[5] = 1
    touches = _touch_work(exact, h)
    held = np.empty((K, nj), dtype=np.bool_)  # the pinned knots' values
    for k in range(K):
        for j in range(nj):
            held[k, j] = pinned[k]
    vbuf = np.zeros((6 * K * nj + 6, 6))  # the bound search's points
    flat_hessian = no_curvature(n)
    n_hist = 0
    last_move = inf
    status = MAX_ITER
    prev_step = inf
    flat = 0
    tip_err = 0.0
    for it in range(1, max_iter + 1):
        _linearise_tips(z, ri, rf, n_pin, n_tips, keys, finger, jac)
        if stagewise:
            if not stage_equalities(
                z, g, Hd, Ho, pinned, keys, finger, jac, stage, zu, ri, rf, cols, n_rows
            ):
                status = SINGULAR
                break
        else:
            _fill_value_columns(ri, rf, cols, n_pin, ne, qcols, 3 * nj)
        ri, rf, cols, n_rows, act, _, na, qp_status = solve_qp(
            z_new,
            zu,
            ri,
            rf,
            cols,
            n_rows,
            n_rows,
            ne,
            h,
            pinned,
            held,
            bounds,
            tables,
            lb,
            stage,
            vbuf,
            info,
            flat_hessian,
        )
        if qp_status != CONVERGED:
            status = qp_status
            break
        n_rows = _keep_active(ri, rf, cols, act, ne, na)
        moved = False
        if exact and n_rows > ne and info[5] == 1:
            moved, n_rows, n_hist, last_move = _move_onto_touches(
                z_new, touches, n_hist, last_move, h, ri, rf, ne, n_rows, bounds, unit, info
            )
            if moved and not stagewise:
                _fill_columns(ri, rf, cols, ne, n_rows, lb)
        info[1] = it
        prev_step, flat, tip_err, finite, settled = _take_step(
            z, z_new, lb, keys, finger, jac, prev_step, flat
        )
        if not finite:
            status = NOT_FINITE
            break
        if settled and tip_err <= TIP_TOL_MM and not moved:
            status = CONVERGED
            break
    return _report(
        z, ri, rf, ne, n_rows, status, tip_err, keys, finger, h, pinned, bounds, tables, vbuf, info
    )


@_jit
def _report(
    z: np.ndarray,
    ri: np.ndarray,
    rf: np.ndarray,
    ne: int,
    n_rows: int,
    status: int,
    tip_err: float,
    keys: KeyRows,
    finger: FingerArgs,
    h: np.ndarray,
    pinned: np.ndarray,
    bounds: BoundArgs,
    tables: SplineTables,
    vbuf: np.ndarray,
    info_int: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The answer of :func:`solve_finger`: the largest bound violation anywhere on the
    splines (BOUNDS_LEFT when a converged run leaves one above VIOLATION_TOL) and the
    fingertip errors, beside ``z`` and the working set."""
    K = pinned.size
    nj = finger.free.size
    jac = np.zeros((keys.tip_target.shape[1], nj))
    info_f = np.zeros(3)
    info_f[0] = tip_err
    viol_max = 0.0
    n_v = _violations(
        z, K, nj, h, pinned, bounds.table, bounds.orders, tables.unit, tables.bern, vbuf, True
    )
    for i in range(n_v):
        viol_max = max(viol_max, vbuf[i, 5])
    info_f[1] = viol_max
    info_f[2] = _tip_error(z, np.arange(K), keys.all_target, finger, jac)
    if status == CONVERGED and viol_max > VIOLATION_TOL:
        status = BOUNDS_LEFT
    info_int[0] = status
    return z, ri[ne:n_rows].copy(), rf[ne:n_rows].copy(), info_int, info_f
