"""The kernel's searches of the splines: each segment's worst point for every joint,
derivative order and side of its bounds (a Bernstein hull test, then the quintic's extremes:
:func:`_violations`, the new bound points :func:`_new_points`), and the bound rows moved
onto the touches they converge on (:func:`touch_peaks`, :func:`settle_rows`; the
``exact_touches`` option)."""

from __future__ import annotations

from math import comb, inf

import numpy as np

from ..formulation import SIGN_ROW
from ..tolerances import (
    EXTREME_HALVINGS,
    EXTREME_NEWTON,
    EXTREME_NUDGES,
    EXTREME_STEP_TOL,
    SAMPLES_PER_SEGMENT,
    TOUCH_MERGE,
    TOUCH_NEWTON,
    TOUCH_REACH,
    TOUCH_TAU_TOL,
    VIOLATION_SCREEN,
)
from ._jit import _jit
from .rows import JOINT, ORDER, SEG, SIDE, TAU, _basis_row, _grow, _set_point_row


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
    tol: float,
    z: np.ndarray,
    ri: np.ndarray,
    rf: np.ndarray,
    n_rows: int,
    first_bound: int,
    K: int,
    nj: int,
    h: np.ndarray,
    pinned: np.ndarray,
    held: np.ndarray,
    lim: np.ndarray,
    orders: np.ndarray,
    unit: np.ndarray,
    bern: np.ndarray,
    vbuf: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Bound rows appended after row ``n_rows`` at ``z``: sign rows for held knot values
    (``held`` (K, nj): pinned, or held by the fingertip, :meth:`FingerFormulation.
    held_values`) on a value bound that the spline leaves outward, else the worst point of
    every (segment, joint, order, side) violated by more than ``tol`` (as
    :meth:`FingerFormulation.new_points`). Returns the tables and the new row count."""
    B = 3 * nj
    n_new = n_rows
    for side in (1, -1):
        for k in range(K):
            for j in range(nj):
                if not held[k, j]:
                    continue
                limit = lim[0, 1, j] if side > 0 else lim[0, 0, j]
                if abs(z[k * B + 3 * j] - limit) > 1e-12:
                    continue
                v = z[k * B + 3 * j + 1]
                for which in range(2):
                    seg = k if which == 0 else k - 1
                    tau = 0.0 if which == 0 else 1.0
                    sgn = side if which == 0 else -side
                    if seg < 0 or seg >= K - 1 or not sgn * v > tol:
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
        if not vbuf[i, 5] > tol:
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
