"""Touches of the bounds, settled by Newton's method on the local reduction.

A bound that holds everywhere on a spline, ``side * q^(m)(t) <= lim``, is met at its
touches: points inside a segment where ``side * q^(m)`` peaks at the limit. The exchange
(:mod:`~ocp_hand.ocp.fast`) holds each touch by a row at a point; with ``exact_touches``
the rows are moved onto the peaks and solved again until they stay. Those moves are a
fixed-point iteration: each holds the spline at the last peak and ignores that the peak
moves with the unknowns. Where two touches sit close together, or a touch lies on a flat
stretch, the map swings, and after :data:`~ocp_hand.ocp.tolerances.MAX_MOVES` moves the rows are
left near, not on, their touches (the answer "unsettled", 2e-6 deg off the optimum on
some of the tests' random grasps).

This module settles them by the local reduction of semi-infinite programming (Hettich
and Kortanek 1993): each active touch is the constraint ``c(z) = max_u side q^(m)(z, u)
<= lim``. By the envelope theorem its gradient is the point row at the peak ``u*``, and
its Hessian is ``r r' / |q^(m+2)(u*)|`` with ``r`` the row of ``q^(m+1)`` at ``u*`` (how
the peak moves with ``z``). An SQP step with the active set held, the touches' curvature
(times their multipliers) added to the objective's Hessian, and the rows then moved onto
the new peaks converges quadratically where the moves alone swing.

A knot whose value sits on a bound and cannot leave it (the fingertip rows of a key frame
fix that joint, or a combination of joints each on its bound; a pinned knot) is a touch
of its own: the bound holds on both sides of the knot only with the knot's rate 0. A touch
next to such a knot is no touch of the reduction: its row is the knot's value row to
within the touch's distance from the knot (2e-6 to 2e-5, scaled time, on the tests' random
3D grasps), nearly in the equalities' span, and its multiplier has no bound (1e6 to 1e9,
swinging in sign), so the steps wander and the answer, resting on rows up to 1e-12 rad
past the bound, lies up to 1.4e-6 (relative) below the bound's true optimum. Such touches
are taken onto their knots (:func:`_touches_at_held_knots`); the knots' value rows are
cut to ones independent of the equalities (:func:`_independent_values`, a cut one taking a
kept one's place where the kept one's multiplier turns negative) and their rate rows
held at 0 with a multiplier of either sign (:func:`_held_rates`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.linalg import LinAlgError

from . import spline
from .fast import KKT
from .formulation import SIGN_ROW, FingerFormulation, Rows
from .objective import angle_weight
from .tolerances import (
    MULTIPLIER_TOL,
    SETTLE_AT_KNOT,
    SETTLE_HALVINGS,
    SETTLE_HELD_SPAN,
    SETTLE_MAX_DROPS,
    SETTLE_NEWTON_STEPS,
    SETTLE_ON_BOUND,
    SETTLE_PEAK_TOL,
    SETTLE_SAME_TOUCH,
    SETTLE_STEP_TOL,
    TIP_TOL_MM,
    VIOLATION_ADD,
)


class Settled(NamedTuple):
    """The answer with its touches settled."""

    z: np.ndarray
    working: Rows
    steps: int
    """Newton steps taken."""
    violation_rad: float
    """The value bounds' largest violation anywhere on the splines [rad] (0: none); every
    bound, value, rate and acceleration, holds to 1e-12 (scaled units)."""
    held_knots: int = 0
    """Knots' rates held at 0 where their values are held on a bound (the module
    docstring)."""


Peaks = Callable[..., tuple[np.ndarray, np.ndarray]]
Violations = Callable[[FingerFormulation, np.ndarray], tuple[np.ndarray, np.ndarray]]


def settle(
    form: FingerFormulation,
    z: np.ndarray,
    working: Rows,
    peaks: Peaks | None = None,
    violations: Violations | None = None,
) -> Settled | None:
    """Newton's method on the locally reduced problem from a converged answer ``z`` and its
    active rows ``working``, holding that active set (see the module docstring).

    ``peaks`` (``form``, then the arguments of :meth:`~ocp_hand.ocp.formulation.
    FingerFormulation.touch_peaks`) and ``violations`` (``form``, ``z``: as
    :meth:`~ocp_hand.ocp.formulation.FingerFormulation.violations`) may be the compiled
    kernel's (:mod:`~ocp_hand.ocp.compiled`): the same answers, faster.

    Returns None when the active set does not hold (a multiplier turns negative, a bound
    is violated away from the rows, the Newton steps do not converge, a touch leaves its
    segment's reach): the caller keeps its answer.
    """
    inner = working.inside_segments()
    if not inner.any():
        return None

    def peak(zv: np.ndarray, *where: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return peaks(form, zv, *where) if peaks is not None else form.touch_peaks(zv, *where)

    rows = working.take(inner)
    seg, joint, order, side = (rows.key[:, c] for c in range(4))
    u, ok = peak(z, seg, joint, order, side, rows.tau)
    if not ok.all():
        return None
    # one row per touch: the clusters the exchange leaves become one
    code = (joint * 8 + order) * 2 + (side > 0)
    first = np.lexsort((u, code))
    keep = np.ones(u.size, dtype=bool)
    a, b = first[:-1], first[1:]
    keep[b[(code[a] == code[b]) & (np.abs(u[b] - u[a]) < SETTLE_SAME_TOUCH)]] = False
    joint, order, side, u = joint[keep], order[keep], side[keep], u[keep]
    ts, h, last = form.ts, form.h, form.K - 2
    n_fixed = len(form.eq_fixed)
    # rows at knots stay; touches next to a knot that the equalities hold go onto it
    spans = _KnotSpans(form, form.eq_fixed.concat(form.tip_rows(z)[0]))
    held, pair_free = _one_row_an_unknown(working.take(~inner))
    at_knot, knot_rows = _touches_at_held_knots(form, spans, held, joint, order, side, u)
    if at_knot.any():
        held, pair_free = _one_row_an_unknown(held.concat(knot_rows))
        joint, order, side, u = joint[~at_knot], order[~at_knot], side[~at_knot], u[~at_knot]
    held, pair_free, spares = _independent_values(form, spans, held, pair_free)
    free_sign = pair_free | _held_rates(form, z, spans, held)
    held_knots = int(free_sign.sum() - pair_free.sum())
    mu = np.zeros(u.size)
    lam_tip = np.zeros(0)
    steps = drops = 0
    for steps in range(1, SETTLE_NEWTON_STEPS + 1):  # noqa: B007 (the count is returned)
        s = np.clip(np.searchsorted(ts, u, side="right") - 1, 0, last)
        tau = (u - ts[s]) / h[s]
        if np.any((tau <= 0.0) | (tau >= 1.0)):
            return None  # a touch on a knot: the knot's own rows hold it
        touch = form.point_rows(s, joint, order, side, tau)
        tips, _ = form.tip_rows(z)
        eq = form.eq_fixed.concat(tips)
        extra = _curvature(form, z, lam_tip, s, joint, order, side, tau, mu)
        try:
            kkt = KKT(form, eq.concat(held).concat(touch), extra)
        except LinAlgError:
            return None
        pz = np.bincount(extra[0], weights=extra[2] * z[extra[1]], minlength=form.n)
        rhs = np.concatenate([eq.rhs, held.rhs, touch.rhs])
        try:
            z_new, lam = kkt.solve(-(form.g - pz), rhs)
        except LinAlgError:
            return None
        lam_tip = lam[n_fixed : len(eq)]
        mu_held, mu = lam[len(eq) : len(eq) + len(held)], lam[len(eq) + len(held) :]
        if u.size:
            u_new, ok = peak(z_new, s, joint, order, side, tau)
        else:  # every touch held at a knot
            u_new, ok = u, np.ones(0, dtype=bool)
        for _ in range(SETTLE_HALVINGS):  # a step that takes a touch's peak away: shorter
            if ok.all():
                break
            z_new = 0.5 * (z + z_new)
            u_new, ok = peak(z_new, s, joint, order, side, tau)
        if not ok.all():
            return None
        dz = float(np.abs(z_new - z).max(initial=0.0))
        z = z_new
        du = float(np.abs(u_new - u).max(initial=0.0))
        u = u_new
        if dz > SETTLE_STEP_TOL or du > SETTLE_PEAK_TOL:
            continue
        # converged on this active set: a row whose multiplier is negative leaves it (the
        # most negative), and the steps go on without it
        signed = np.where(free_sign, np.inf, mu_held)
        worst_held = int(np.argmin(signed)) if signed.size else -1
        worst_touch = int(np.argmin(mu)) if mu.size else -1
        low_held = signed[worst_held] if worst_held >= 0 else np.inf
        low_touch = mu[worst_touch] if worst_touch >= 0 else np.inf
        if min(low_held, low_touch) >= -MULTIPLIER_TOL:
            break
        if drops == SETTLE_MAX_DROPS:
            return None
        drops += 1
        if low_held < low_touch:
            knot = int(_single_vars(held)[1][worst_held]) // form.B
            keep_held = np.arange(len(held)) != worst_held
            held, pair_free = held.take(keep_held), pair_free[keep_held]
            if spares.get(knot):  # another value row holds that knot in its place
                held = held.concat(spares[knot].pop())
                pair_free = np.append(pair_free, False)
            free_sign = pair_free | _held_rates(form, z, spans, held)
            held_knots = int(free_sign.sum() - pair_free.sum())
        else:
            stay = np.arange(u.size) != worst_touch
            joint, order, side, u, mu = joint[stay], order[stay], side[stay], u[stay], mu[stay]
            if not u.size and not held_knots:
                return None  # no touch left to settle: the answer as it was
    else:
        return None
    s = np.clip(np.searchsorted(ts, u, side="right") - 1, 0, last)
    touch = form.point_rows(s, joint, order, side, np.clip((u - ts[s]) / h[s], 0.0, 1.0))
    out = held.concat(touch)
    if float(form.tip_rows(z)[1].max(initial=0.0)) > TIP_TOL_MM:
        return None
    if len(form.knot_sign_rows(z, out, VIOLATION_ADD)):
        return None  # a pinned knot on a bound that the spline leaves outward
    value, every = form.max_violations(z, violations)
    if every > VIOLATION_ADD:
        return None
    return Settled(z, out, steps, value, held_knots)


def _one_row_an_unknown(rows: Rows) -> tuple[Rows, np.ndarray]:
    """``rows`` (at knots) with the repeats of a row on one unknown left out, and which of
    those kept have a multiplier of either sign: a knot's rate held from both segments
    that meet there, ``v <= 0`` at one's end and ``-v <= 0`` at the other's start, is the
    equality ``v = 0`` (two rows of it would make the KKT matrix singular)."""
    single, var = _single_vars(rows)
    col = np.argmax(rows.coef != 0.0, axis=1)
    sign = np.sign(rows.coef[np.arange(len(rows)), col])
    keep = np.ones(len(rows), dtype=bool)
    free = np.zeros(len(rows), dtype=bool)
    first: dict[int, int] = {}
    for i in np.nonzero(single)[0]:
        j = first.setdefault(int(var[i]), int(i))
        if j != i:
            keep[i] = False
            free[j] |= sign[i] != sign[j]
    return rows.take(keep), free[keep]


def _single_vars(rows: Rows) -> tuple[np.ndarray, np.ndarray]:
    """Which of ``rows`` hold one unknown, and that unknown's index (of the first nonzero
    coefficient for the others)."""
    nonzero = rows.coef != 0.0
    col = np.argmax(nonzero, axis=1)
    return nonzero.sum(axis=1) == 1, rows.idx[np.arange(len(rows)), col]


class _KnotSpans:
    """The equalities at each knot, in that knot's value coordinates (one a joint): a key
    frame's fingertip rows and a pinned key frame's rows each hold the values of one knot,
    so whether a value is held comes down to a test in ``nj`` dimensions. Rows over more
    than one knot's values (none in this formulation) are left out, which can only find
    fewer values held."""

    def __init__(self, form: FingerFormulation, eq: Rows) -> None:
        self.form = form
        self._rows: dict[int, list[np.ndarray]] = {}
        nz = eq.coef != 0.0
        for r in range(len(eq)):
            var = eq.idx[r][nz[r]]
            k, local = np.divmod(var, form.B)
            if var.size == 0 or np.any(k != k[0]) or np.any(local % 3 != 0):
                continue
            row = np.zeros(form.nj)
            np.add.at(row, local // 3, eq.coef[r][nz[r]])
            self._rows.setdefault(int(k[0]), []).append(row)

    def outside(self, k: int, joint: int, also: list[int] | tuple[int, ...] = ()) -> float:
        """How far the unit row on knot ``k``'s value of ``joint`` lies outside the span of
        that knot's equalities and the unit rows on the values of the joints ``also``."""
        cols = list(self._rows.get(k, ()))
        for j in also:
            e = np.zeros(self.form.nj)
            e[j] = 1.0
            cols.append(e)
        e = np.zeros(self.form.nj)
        e[joint] = 1.0
        if not cols:
            return 1.0
        u, sv, _ = np.linalg.svd(np.column_stack(cols), full_matrices=False)
        basis = u[:, sv > sv[0] * 1e-12]
        return float(np.linalg.norm(e - basis @ (basis.T @ e)))


def _value_rows(form: FingerFormulation, rows: Rows) -> dict[int, list[int]]:
    """The joints whose values at a knot ``rows`` hold by a row of their own, by knot."""
    single, var = _single_vars(rows)
    values = single & (rows.key[:, 2] == 0) & ~rows.inside_segments()
    out: dict[int, list[int]] = {}
    for v in var[values]:
        out.setdefault(int(v) // form.B, []).append(int(v) % form.B // 3)
    return out


def _touches_at_held_knots(
    form: FingerFormulation,
    spans: _KnotSpans,
    held: Rows,
    joint: np.ndarray,
    order: np.ndarray,
    side: np.ndarray,
    u: np.ndarray,
) -> tuple[np.ndarray, Rows]:
    """Which touches (``joint``, ``order``, ``side`` at peaks ``u``, scaled time) are touches
    of a value bound at a knot whose value is held, and their rows at the knots.

    A value touch within :data:`~ocp_hand.ocp.tolerances.SETTLE_AT_KNOT` (of a segment) of
    a knot is taken there when the knot's value is in the span of the equalities
    (``spans``), the ``held`` rows' values at that knot and the knot's other touching values
    (its part outside them below :data:`~ocp_hand.ocp.tolerances.SETTLE_HELD_SPAN`): that
    knot cannot leave its bound, and every touch next to it is taken there. Each becomes
    its value row and its rate row at the knot (:func:`_held_rates` holds the rate at 0).
    """
    ts, h, last = form.ts, form.h, form.K - 2
    knot = np.argmin(np.abs(u[:, None] - ts[None, :]), axis=1) if u.size else u.astype(int)
    near = (order == 0) & (np.abs(u - ts[knot]) <= SETTLE_AT_KNOT * h[np.minimum(knot, last)])
    at_knot = np.zeros(u.size, dtype=bool)
    if not near.any():
        return at_knot, Rows.empty()
    values = _value_rows(form, held)
    for k in np.unique(knot[near]):
        sel = np.nonzero(near & (knot == k))[0]
        also = list(values.get(int(k), ()))
        for i in sel:
            if spans.outside(int(k), int(joint[i]), also) < SETTLE_HELD_SPAN:
                at_knot[sel] = True
                break
            also.append(int(joint[i]))
    if not at_knot.any():
        return at_knot, Rows.empty()
    which = np.nonzero(at_knot)[0]
    knots = knot[which]
    seg, tau = np.minimum(knots, last), (knots > last).astype(float)  # the last: its end
    j, n = joint[which], which.size
    rates = form.point_rows(seg, j, np.full(n, SIGN_ROW + 1), np.ones(n, dtype=int), tau)
    return at_knot, rates.concat(form.point_rows(seg, j, order[which], side[which], tau))


def _independent_values(
    form: FingerFormulation, spans: _KnotSpans, held: Rows, pair_free: np.ndarray
) -> tuple[Rows, np.ndarray, dict[int, list[Rows]]]:
    """``held`` with its value rows at knots cut to ones independent of the equalities
    (``spans``) and of each other, ``pair_free`` cut alike, and the rows cut that may hold a
    knot in a kept one's place, by knot: a value row in the span of the equalities and the
    kept ones, but not of the equalities alone (two joints on their bounds whose
    combination the fingertip fixes), holds the knot as well as the kept one; which of them
    does depends on the multipliers' signs."""
    single, var = _single_vars(held)
    values = single & (held.key[:, 2] == 0) & ~held.inside_segments()
    keep = np.ones(len(held), dtype=bool)
    spares: dict[int, list[Rows]] = {}
    kept: dict[int, list[int]] = {}
    for i in np.nonzero(values)[0]:
        k, j = int(var[i]) // form.B, int(var[i]) % form.B // 3
        if spans.outside(k, j, kept.get(k, ())) >= SETTLE_HELD_SPAN:
            kept.setdefault(k, []).append(j)
            continue
        keep[i] = False
        if spans.outside(k, j) >= SETTLE_HELD_SPAN:
            spares.setdefault(k, []).append(held.take(np.array([i])))
    return held.take(keep), pair_free[keep], spares


def _held_rates(
    form: FingerFormulation, z: np.ndarray, spans: _KnotSpans, held: Rows
) -> np.ndarray:
    """Which of ``held`` are rate rows at knots whose values are held on a bound (by their
    own value rows, or by the equalities ``spans`` and the other held values): such a knot's
    rate is 0 (the bound holds on both sides of it), a row whose multiplier has either
    sign."""
    single, var = _single_vars(held)
    rate = single & (held.key[:, 2] == SIGN_ROW + 1) & (var % 3 == 1)
    out = np.zeros(len(held), dtype=bool)
    if not rate.any():
        return out
    values = _value_rows(form, held)
    for i in np.nonzero(rate)[0]:
        value = int(var[i]) - 1
        k, j = value // form.B, value % form.B // 3
        on = min(abs(z[value] - form.lo[j]), abs(z[value] - form.hi[j])) <= SETTLE_ON_BOUND
        out[i] = on and spans.outside(k, j, values.get(k, ())) < SETTLE_HELD_SPAN
    return out


def _curvature(
    form: FingerFormulation,
    z: np.ndarray,
    lam_tip: np.ndarray,
    seg: np.ndarray,
    joint: np.ndarray,
    order: np.ndarray,
    side: np.ndarray,
    tau: np.ndarray,
    mu: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hessian entries (rows, cols, values): the fingertip rows' curvature in mode ``tip``
    (:meth:`~ocp_hand.ocp.formulation.FingerFormulation.curvature`) and each touch's,
    ``mu r r' / |q^(m+2)|``."""
    # the fingertip rows' curvature where nothing else holds the knots (mode "tip", as the
    # fast solver's SQP): elsewhere the key frames' own rows hold them, and the steps
    # converge as fast without it
    if angle_weight(form.terms) == 0:
        tr, tc, tv = form.curvature(z, lam_tip)
    else:
        tr, tc, tv = np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    idx = form.segment_vars(seg, joint)  # (t, 6)
    r1 = np.zeros((seg.size, 6))
    p2 = np.zeros(seg.size)
    for m in set(order.tolist()):
        sel = order == m
        hs = form.h[seg[sel]]
        r1[sel] = spline.rows(tau[sel], hs, m + 1)
        p2[sel] = np.einsum("ij,ij->i", spline.rows(tau[sel], hs, m + 2), z[idx[sel]])
    weight = np.maximum(mu, 0.0) / np.maximum(np.abs(p2), 1e-300)
    vals = weight[:, None, None] * r1[:, :, None] * r1[:, None, :]
    rr = np.repeat(idx[:, :, None], 6, axis=2).ravel()
    cc = np.repeat(idx[:, None, :], 6, axis=1).ravel()
    return (
        np.concatenate([tr, rr]),
        np.concatenate([tc, cc]),
        np.concatenate([tv, vals.ravel()]),
    )


__all__ = ["Settled", "settle"]
