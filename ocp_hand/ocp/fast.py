"""The structure-exploiting solver: Gauss-Newton SQP, banded KKT systems, a working set.

Each SQP iteration linearises the fingertip equalities at the current point and
solves the quadratic program ``min 1/2 z'Hz + g'z`` subject to the linearised
fingertip rows, the pinned key frames and the bound rows of the working set. The
Hessian is the objective's own, constant (Gauss-Newton: the fingertip rows'
curvature is left out), so a fixed point of the iteration is a KKT point of the
nonlinear problem.

Every row touches one segment, and ``H`` couples a knot only with its neighbours, so
ordered knot by knot, with each row's multiplier placed after the last knot it
touches, the KKT matrix is banded: its bandwidth is set by one knot's unknowns and
rows, not by the clip's length, and one solve costs time linear in the number of key
frames (LAPACK ``gbsv`` through :func:`scipy.linalg.solve_banded`).

Bounds hold everywhere on the spline by an exchange over points: each QP is solved by a
dual active-set method (Goldfarb-Idnani) over a growing set of candidate rows; when no
candidate is violated, every segment is searched for its worst point for every joint,
derivative and side (:meth:`~ocp_hand.ocp.formulation.FingerFormulation.violations`),
and the violated ones become candidates. A pinned knot on a bound gets a sign row on
its rate instead of points ever closer to it. The working set carries over to the next
SQP iteration and, warm, to the next solve.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.linalg import LinAlgError

from . import banded
from .formulation import EXTRA_ROW, SIGN_ROW, FingerFormulation, Rows
from .objective import angle_weight
from .tolerances import (
    CLUSTER_TAU,
    FLAT_GATE,
    FLAT_STEP_TOL,
    FLAT_STEPS,
    MAX_EXCHANGES,
    MAX_MOVES,
    MULTIPLIER_TOL,
    PING_PONG_SWAPS,
    SEARCH_STEP,
    STEP_TOL,
    TIP_TOL_MM,
    VIOLATION_ADD,
    VIOLATION_TOL,
)

MAX_ITER_MESSAGE = "stopped at the cap of {max_iter} SQP iterations"
BOUNDS_LEFT_MESSAGE = "bounds violated by {viol:.3g} rad at the end"
"""How a solve that ran out of iterations, or ended with a bound violated, says so (the
numpy path and the compiled kernel alike)."""


@dataclass
class FastStats:
    """What one fast solve did."""

    sqp_iterations: int = 0
    qp_solves: int = 0
    working_rows: int = 0
    converged: bool = False
    message: str = ""
    tip_error_mm: float = float("nan")
    violation_rad: float = float("nan")
    wall_s: float = 0.0
    touches_settled: bool = True
    cycles_broken: int = 0
    """Times an extra row entered a working set it had entered before (the set then solved
    with it as equalities, or the row left out of that QP: :func:`solve_qp`)."""


class KKT:
    """The banded KKT matrix ``[H A'; A 0]`` of the rows ``A``, factored once.

    Unknowns are ordered knot by knot, each row's multiplier after the last knot it
    touches; the bandwidth is found from the entries. LAPACK's banded LU (``dgbtrf``,
    :mod:`~ocp_hand.ocp.banded`);
    every solve takes one step of iterative refinement, so rows hold to round-off.
    """

    def __init__(
        self,
        form: FingerFormulation,
        rows: Rows,
        extra: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ):
        n, m, B = form.n, len(rows), form.B
        self.n, self.m = n, m
        order_key = np.concatenate([(np.arange(n) // B) * 2, rows.stage * 2 + 1])
        perm = np.argsort(order_key, kind="stable")
        self.pos = np.empty_like(perm)
        self.pos[perm] = np.arange(n + m)
        mask = rows.coef != 0.0
        r_i = np.broadcast_to((n + np.arange(m))[:, None], rows.idx.shape)[mask]
        r_j = rows.idx[mask]
        r_v = rows.coef[mask]
        er, ec, ev = extra if extra is not None else (np.zeros(0, int),) * 2 + (np.zeros(0),)
        ii = np.concatenate([form.H_rows, er, r_i, r_j])
        jj = np.concatenate([form.H_cols, ec, r_j, r_i])
        self.vv = np.concatenate([form.H_vals, ev, r_v, r_v])
        self.pi, self.pj = self.pos[ii], self.pos[jj]
        d = self.pi - self.pj
        self.kl = int(max(d.max(initial=0), 0))
        self.ku = int(max((-d).max(initial=0), 0))
        self.N = n + m
        rows_ab = 2 * self.kl + self.ku + 1
        flat = (self.kl + self.ku + self.pi - self.pj) * self.N + self.pj
        ab = np.bincount(flat, weights=self.vv, minlength=rows_ab * self.N).reshape(rows_ab, self.N)
        self.lu, self.piv, info = banded.dgbtrf(ab, self.kl, self.ku)
        if info != 0:
            raise LinAlgError("singular KKT matrix (dependent rows)")

    def solve(self, top: np.ndarray, bottom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(z, lam)`` with ``H z + A' lam = top``, ``A z = bottom``."""
        rhs = np.empty(self.N)
        rhs[self.pos[: self.n]] = top
        rhs[self.pos[self.n :]] = bottom
        x = banded.dgbtrs(self.lu, self.kl, self.ku, rhs, self.piv)
        resid = rhs - np.bincount(self.pi, weights=self.vv * x[self.pj], minlength=self.N)
        dx = banded.dgbtrs(self.lu, self.kl, self.ku, resid, self.piv)
        x = x + dx
        if not np.all(np.isfinite(x)):
            raise LinAlgError("the KKT solution is not finite")
        return x[self.pos[: self.n]], x[self.pos[self.n :]]


def solve_qp(
    form: FingerFormulation,
    eq: Rows,
    warm: Rows,
    stats: FastStats,
    search: bool = True,
    curvature: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    z_now: np.ndarray | None = None,
    exact: bool = False,
    extra: Rows | None = None,
) -> tuple[np.ndarray, Rows, np.ndarray]:
    """``min 1/2 z'Hz + g'z`` s.t. the equality rows ``eq`` and the bounds everywhere.

    A dual active-set method (Goldfarb and Idnani 1983) over a growing set of candidate
    points: from the equality-constrained minimum (with the warm working set, its
    negative multipliers dropped first), the most violated candidate enters, by full
    or partial steps that keep the multipliers of the inequality rows >= 0; when no
    candidate is violated, the splines are searched for new points. Each step is one
    banded KKT solve. With ``search=False`` only the given candidates are used (the
    early, inexact QPs of the SQP, whose active set is still moving).

    ``curvature`` (Hessian entries ``P``, with the point ``z_now``) adds the fingertip
    rows' curvature: the QP's objective is then ``f(z) + 1/2 (z - z_now)' P (z - z_now)``.

    ``extra`` are further inequality rows, candidates from the start but not in the warm
    working set (the object rows, :mod:`~ocp_hand.ocp.objects`). Where one enters a
    working set it has entered before (the dual steps cycling between nearly parallel
    rows), the set with it is solved as equalities and taken where every multiplier is
    >= 0, else the row is left out of this QP (counted in ``stats.cycles_broken``).

    With ``exact`` (the ``exact_touches`` option), once no point is violated the active
    bound rows inside segments are moved onto their splines' extremes
    (:meth:`~ocp_hand.ocp.formulation.FingerFormulation.settled_rows`) and the QP goes
    on from them as its working set, until they stay (at most :data:`MAX_MOVES` moves;
    then the last solution before a move).

    Returns
    -------
    z : ndarray
        The solution.
    active : Rows
        The bound rows active at it (the next warm working set).
    lam_eq : ndarray
        The multipliers of the equality rows.
    """
    ne = len(eq)
    g = form.g
    if curvature is not None and curvature[2].size and z_now is not None:
        pz = np.bincount(curvature[0], weights=curvature[2] * z_now[curvature[1]], minlength=form.n)
        g = form.g - pz
    cand = warm if extra is None or not len(extra) else warm.concat(extra)
    active = np.arange(len(warm))

    def factor(act: np.ndarray) -> KKT:
        stats.qp_solves += 1
        return KKT(form, eq.concat(cand.take(act)), curvature)

    def start(active: np.ndarray) -> tuple[KKT, np.ndarray, np.ndarray, np.ndarray]:
        # a dual-feasible start: the set as equalities, negative multipliers dropped (and
        # the warm set forgotten if its rows are dependent)
        nonlocal cand
        while True:
            try:
                kkt = factor(active)
            except LinAlgError:
                if active.size == 0:
                    raise
                cand, active = Rows.empty(), np.zeros(0, dtype=int)
                continue
            z, lam = kkt.solve(-g, np.concatenate([eq.rhs, cand.rhs[active]]))
            mu = lam[ne:]
            if mu.size == 0 or mu.min() >= -MULTIPLIER_TOL:
                return kkt, z, lam, active
            active = np.delete(active, int(np.argmin(mu)))

    kkt, z, lam, active = start(active)
    lam_e, mu = lam[:ne], np.maximum(lam[ne:], 0.0)
    budget = MAX_EXCHANGES + 10 * (form.K - 1) * form.nj * len(form.orders)
    history: dict[tuple[int, ...], tuple[float, float]] = {}
    seen: set[tuple[int, ...]] = set()
    moves = 0
    last_ok: tuple[np.ndarray, Rows, np.ndarray] | None = None
    floor, before_last, last, swaps = VIOLATION_ADD, None, None, 0
    for _ in range(budget):
        slack = cand.apply(z) - cand.rhs if len(cand) else np.zeros(0)
        slack[active] = -np.inf
        p = int(np.argmax(slack)) if slack.size else -1
        viol = float(slack[p]) if slack.size else -np.inf
        if viol > floor:
            # two rows swapping in and out, each pushing the other out at round-off: the
            # QP is at its floor, and from then on adds only rows violated beyond what an
            # answer may keep (VIOLATION_TOL; tolerances.PING_PONG_SWAPS)
            row = (*cand.key[p].tolist(), float(cand.tau[p]))
            swaps = swaps + 1 if (row == before_last and row != last) else 0
            before_last, last = last, row
            if swaps >= PING_PONG_SWAPS and viol <= VIOLATION_TOL:
                floor = VIOLATION_TOL
        if viol <= floor:
            new = form.new_points(z, cand, floor) if search else Rows.empty()
            if len(new) == 0:
                if not (search and exact) or moves >= MAX_MOVES:
                    stats.touches_settled = not (search and exact)  # moves ran out
                    return z, cand.take(active), lam_e
                last_ok = (z, cand.take(active), lam_e)
                settled = form.settled_rows(z, last_ok[1], history)
                if settled is None:
                    stats.touches_settled = True
                    return last_ok
                moves += 1
                others = np.ones(len(cand), dtype=bool)
                others[active] = False
                cand = cand.take(others)
                seen.clear()
                active = len(cand) + np.arange(len(settled))
                cand = cand.concat(settled)
                kkt, z, lam, active = start(active)
                lam_e, mu = lam[:ne], np.maximum(lam[ne:], 0.0)
                continue
            cand = cand.concat(new)
            continue
        bound_row = cand.key[p, 2] < SIGN_ROW and 0.0 < cand.tau[p] < 1.0
        state = (p, *sorted(active.tolist())) if cand.key[p, 2] >= EXTRA_ROW or bound_row else ()
        if state and state in seen and bound_row:
            # a bound row entering the same working set again: rows of a cluster on one
            # touch, 1e-5 of a segment apart, pushing each other out at round-off. The
            # cluster becomes one row at the spline's peak next to it
            seen.clear()
            stats.cycles_broken += 1
            merged = _cluster_merged(form, z, cand, active, p)
            if merged is None:
                cand, active = _without(cand, active, p)
            else:
                cand, active = merged
                kkt, z, lam, active = start(active)
                lam_e, mu = lam[:ne], np.maximum(lam[ne:], 0.0)
            continue
        if state and state in seen:
            # an extra row entering the same working set again: the dual steps between
            # nearly parallel rows (an object's rows microseconds apart on a touch) cycle
            # on round-off. The set with it as equalities, where that is the optimum
            # (every multiplier >= 0); else it is left out of this QP
            seen.clear()
            stats.cycles_broken += 1
            both = np.append(active, p)
            try:
                kkt_b = factor(both)
                z_b, lam_b = kkt_b.solve(-g, np.concatenate([eq.rhs, cand.rhs[both]]))
                ok_b = lam_b[ne:].min() >= -MULTIPLIER_TOL
            except LinAlgError:
                ok_b = False
            if ok_b:
                kkt, z, active = kkt_b, z_b, both
                lam_e, mu = lam_b[:ne], lam_b[ne:]
            else:
                cand, active = _without(cand, active, p)
            continue
        if state:
            seen.add(state)
        n_p = np.zeros(form.n)
        np.add.at(n_p, cand.idx[p], cand.coef[p])
        mu_p = 0.0
        while True:  # steps until p is active (full) or a blocking row leaves (partial)
            dz, dlam = kkt.solve(-n_p, np.zeros(ne + active.size))
            dmu = dlam[ne:]
            drop = dmu < -1e-300
            t1 = float(np.min(mu[drop] / -dmu[drop])) if drop.any() else np.inf
            rate = -float(n_p @ dz)
            t2 = viol / rate if rate > 1e-14 * max(1.0, float(n_p @ n_p)) else np.inf
            if not np.isfinite(min(t1, t2)):
                if exact and mu_p == 0.0:  # p, next to a moved row, adds nothing: dropped
                    cand, active = _without(cand, active, p)
                    seen.clear()
                    break
                raise LinAlgError("the bounds cannot all be met (infeasible QP)")
            t = min(t1, t2)
            z = z + t * dz
            lam_e = lam_e + t * dlam[:ne]
            mu = mu + t * dmu
            mu_p += t
            viol -= t * rate
            if t2 <= t1:
                active = np.append(active, p)
                mu = np.append(mu, mu_p)
                kkt = factor(active)
                break
            k = int(np.argmin(np.where(drop, mu / np.where(drop, -dmu, 1.0), np.inf)))
            active = np.delete(active, k)
            mu = np.delete(mu, k)
            kkt = factor(active)
        # re-solve for round-off: the active rows hold exactly
        z, lam = kkt.solve(-g, np.concatenate([eq.rhs, cand.rhs[active]]))
        lam_e, mu = lam[:ne], lam[ne:]
        stats.working_rows = max(stats.working_rows, active.size)
    if last_ok is not None:  # the rows moved onto the touches did not settle: as before
        stats.touches_settled = False
        return last_ok
    raise LinAlgError(f"working set did not settle in {budget} exchanges")


def _cluster_merged(
    form: FingerFormulation, z: np.ndarray, cand: Rows, active: np.ndarray, p: int
) -> tuple[Rows, np.ndarray] | None:
    """The candidates with bound row ``p``'s cluster (the rows of its segment, joint, order
    and side within :data:`~ocp_hand.ocp.tolerances.CLUSTER_TAU` of it, segment time)
    replaced by one active row at the peak of its spline next to ``p`` at ``z``, and the
    active rows' new indices; None when no peak lies within reach."""
    key = cand.key[p]
    seg, joint, order, side = (key[c : c + 1] for c in range(4))
    u, ok = form.touch_peaks(z, seg, joint, order, side, cand.tau[p : p + 1])
    if not ok[0]:
        return None
    s = np.clip(np.searchsorted(form.ts, u, side="right") - 1, 0, form.K - 2)
    row = form.point_rows(s, joint, order, side, (u - form.ts[s]) / form.h[s])
    same = np.all(cand.key[:, :4] == key[:4], axis=1) & (
        np.abs(cand.tau - cand.tau[p]) <= CLUSTER_TAU
    )
    keep = ~same
    index = np.cumsum(keep) - 1
    kept = cand.take(keep)
    return kept.concat(row), np.append(index[active[keep[active]]], len(kept))


def _without(cand: Rows, active: np.ndarray, p: int) -> tuple[Rows, np.ndarray]:
    """The candidates without row ``p`` (not active), and the active rows' new indices."""
    keep = np.ones(len(cand), dtype=bool)
    keep[p] = False
    return cand.take(keep), (np.cumsum(keep) - 1)[active]


ExtraRows = Callable[[np.ndarray, np.ndarray], tuple[Rows, Rows]]
"""``(z, active ids) -> (warm rows, candidate rows)``: nonlinear inequality rows linearised
at ``z`` (the object rows), split into those active at the last QP (``active ids``, their
``key[:, 4]``) and the others."""


def solve_finger(
    form: FingerFormulation,
    z0: np.ndarray,
    working: Rows | None = None,
    max_iter: int = 200,
    exact: bool | None = None,
    extra_rows: ExtraRows | None = None,
    extra_eq: Rows | None = None,
) -> tuple[np.ndarray, Rows, FastStats]:
    """Gauss-Newton SQP on one finger from ``z0`` (and a working set, when warm).

    ``exact`` (default: the ``exact_touches`` option) moves the bound rows onto the touches
    (:func:`solve_qp`); a solve that fails with it is made again without. ``extra_rows``
    adds nonlinear inequality rows, linearised at every iterate (the object rows; their
    ``key[:, 2]`` is :data:`~ocp_hand.ocp.formulation.EXTRA_ROW` or more); the working set
    returned holds the bound rows only. ``extra_eq`` are further linear equality rows (a contact's
    rate rows, :func:`~ocp_hand.ocp.objects.contact_rate_rows`).

    Returns
    -------
    z : ndarray
        The unknowns at the end.
    working : Rows
        The final working set (for the next, warm, solve).
    stats : FastStats
        Iterations, QP solves, convergence and why not.
    """
    t0 = time.perf_counter()
    if exact is None:
        exact = form.options.exact_touches
    stats = FastStats()
    w = working if working is not None else Rows.empty()
    w = _remake(form, w.take(w.key[:, 2] < EXTRA_ROW))
    z = np.asarray(z0, dtype=float).copy()
    extra_active = np.zeros(0, dtype=int)
    eq_fixed = form.eq_fixed if extra_eq is None else form.eq_fixed.concat(extra_eq)
    try:
        tip_rows, err = form.tip_rows(z)
        step = np.inf
        lam_tip = np.zeros(len(tip_rows))
        ne_fixed = len(eq_fixed)
        flat = 0
        for it in range(1, max_iter + 1):
            # the splines are searched for new bound points once the iterates settle (or
            # when the working set is empty); the QP of the last iteration always searches
            search = step <= SEARCH_STEP or len(w) == 0
            # the fingertip rows' curvature matters where nothing else holds the knots: in
            # mode "tip" (no angle target) the family of poses reaching a fingertip is curved
            curv = form.curvature(z, lam_tip) if angle_weight(form.terms) == 0 else None
            cand = None
            if extra_rows is not None:  # re-linearised here; the last QP's active ones warm
                warm_x, cand = extra_rows(z, extra_active)
                w = w.concat(warm_x)
            z_new, w, lam_eq = solve_qp(
                form, eq_fixed.concat(tip_rows), w, stats, search, curv, z, exact, cand
            )
            if extra_rows is not None:
                is_x = w.key[:, 2] >= EXTRA_ROW
                extra_active = w.key[is_x, 4]
                w = w.take(~is_x)
                w = Rows(w.idx[:, :6], w.coef[:, :6], w.rhs, w.stage, w.key, w.tau)
            lam_tip = lam_eq[ne_fixed:]
            dz = z_new - z
            step = float(np.max(np.abs(dz), initial=0.0))
            small = step < FLAT_GATE
            flat = flat + 1 if small and 0.5 * form.quadratic(dz) <= FLAT_STEP_TOL else 0
            z = z_new
            stats.sqp_iterations = it
            tip_rows, err = form.tip_rows(z)  # the next linearisation, and the error now
            stats.tip_error_mm = float(err.max(initial=0.0))
            settled = step <= STEP_TOL or flat >= FLAT_STEPS
            if search and settled and stats.tip_error_mm <= TIP_TOL_MM:
                stats.converged = True
                break
            if not np.all(np.isfinite(z)):
                raise LinAlgError("the iterate is not finite")
        else:
            stats.message = MAX_ITER_MESSAGE.format(max_iter=max_iter)
    except (LinAlgError, ValueError) as exc:
        stats.converged = False
        stats.message = f"fast solver failed: {exc}"
    stats.violation_rad = form.max_violation_rad(z) if np.all(np.isfinite(z)) else np.inf
    if stats.converged and stats.violation_rad > VIOLATION_TOL:
        stats.converged = False
        stats.message = BOUNDS_LEFT_MESSAGE.format(viol=stats.violation_rad)
    if stats.converged:
        stats.message = (
            f"converged in {stats.sqp_iterations} SQP iterations, {stats.qp_solves} QP solves"
        )
    stats.working_rows = len(w)
    stats.wall_s = time.perf_counter() - t0
    if exact and not stats.converged:  # the moved rows did not settle: solve as without
        z, w, plain = solve_finger(form, z0, working, max_iter, exact=False)
        plain.message += f" (the touches not settled: {stats.message})"
        plain.touches_settled = False
        plain.wall_s += stats.wall_s
        return z, w, plain
    return z, w, stats


def _remake(form: FingerFormulation, rows: Rows) -> Rows:
    """Rows of a (possibly older) working set rebuilt on this formulation's segments."""
    if len(rows) == 0:
        return rows
    ok = (rows.key[:, 0] >= 0) & (rows.key[:, 0] < form.K - 1) & (rows.key[:, 1] < form.nj)
    ok &= np.isin(rows.key[:, 2] % SIGN_ROW, form.orders) | (rows.key[:, 2] >= SIGN_ROW)
    r = rows.take(ok)
    return form.point_rows(r.key[:, 0], r.key[:, 1], r.key[:, 2], r.key[:, 3], r.tau)
