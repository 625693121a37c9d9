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
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.linalg import LinAlgError

from . import spline
from .fast import KKT
from .formulation import FingerFormulation, Rows
from .objective import angle_weight
from .tolerances import (
    MULTIPLIER_TOL,
    SETTLE_HALVINGS,
    SETTLE_MAX_DROPS,
    SETTLE_NEWTON_STEPS,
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

    held, free_sign = _one_row_an_unknown(working.take(~inner))  # rows at knots stay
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
        u_new, ok = peak(z_new, s, joint, order, side, tau)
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
            keep_held = np.arange(len(held)) != worst_held
            held, free_sign = held.take(keep_held), free_sign[keep_held]
        else:
            stay = np.arange(u.size) != worst_touch
            joint, order, side, u, mu = joint[stay], order[stay], side[stay], u[stay], mu[stay]
            if not u.size:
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
    return Settled(z, out, steps, value)


def _one_row_an_unknown(rows: Rows) -> tuple[Rows, np.ndarray]:
    """``rows`` (at knots) with the repeats of a row on one unknown left out, and which of
    those kept have a multiplier of either sign: a knot's rate held from both segments
    that meet there, ``v <= 0`` at one's end and ``-v <= 0`` at the other's start, is the
    equality ``v = 0`` (two rows of it would make the KKT matrix singular)."""
    nonzero = rows.coef != 0.0
    single = nonzero.sum(axis=1) == 1
    col = np.argmax(nonzero, axis=1)
    var = rows.idx[np.arange(len(rows)), col]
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
