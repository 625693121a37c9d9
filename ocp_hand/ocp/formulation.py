"""The trajectory optimisation of one finger, declared once.

Unknowns ``z``: for every knot (key frame) ``k`` and free joint ``j`` the value, rate and
acceleration of the joint's quintic spline (:mod:`ocp_hand.ocp.spline`), knot-major:
``z[k * B + 3 j + d]`` with ``B = 3 * n_free`` and ``d`` = 0 (q), 1 (v), 2 (a). Time is in
units of :data:`~ocp_hand.ocp.spline.TIME_SCALE_S` inside.

Objective, one constant quadratic form ``1/2 z'Hz + g'z + c``: the weighted sum of the
terms of :mod:`ocp_hand.ocp.objective`, by default::

    w_jerk  * sum_j integral (d^3 q_j / dt^3)^2 dt           (exact: Gauss-Legendre)
  + w_reg   * sum_j integral (q_j - q_ref_j)^2 dt            (q_ref: the PCHIP of the key frames)
  + w_angles * sum_k |q(t_k) - q_glove_k|^2                  (mode "both" only)

Constraints, every one a row at one time except the fingertip:

* fingertip equality ``tip(q(t_k)) = target_k`` at the key frames (modes ``tip`` and
  ``both``): the only nonlinear rows, evaluated with the one FK expression
  (:meth:`ocp_hand.model.Finger.tip_expression`: the planar closed form or the 3D chain)
  through a CasADi Function, in 2 or 3 coordinates;
* pinned key frames (degenerate, or every key frame in mode ``joint``): ``q(t_k) = q_glove``;
* DIP = k PIP and fixed joints by elimination (they are not unknowns);
* joint bounds ``lo <= q_j(t) <= hi`` everywhere on the spline, and optional rate and
  acceleration bounds: as rows at the points where a segment's extreme would violate
  them (see :meth:`FingerFormulation.violations`), added until none is violated.

Both solvers (:mod:`ocp_hand.ocp.fast`, :mod:`ocp_hand.ocp.ipopt`) solve this one
formulation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from itertools import combinations
from math import comb
from typing import Any

import casadi as ca
import numpy as np

from ..kinematics import Chain, chain_arrays
from ..model import Finger, tip_expression_of
from ..options import OcpOptions
from . import spline
from .conditioning import FingerKeys
from .objective import Weights, active_terms, linear_term, objective_shape
from .tolerances import (
    HELD_TOL,
    ON_BOUND_RAD,
    ROOT_IMAG_TOL,
    ROOT_POLISH,
    SAMPLES_PER_SEGMENT,
    TOUCH_MERGE,
    TOUCH_NEWTON,
    TOUCH_REACH,
    TOUCH_TAU_TOL,
    VIOLATION_SCREEN,
)

T = spline.TIME_SCALE_S
SIGN_ROW = 10
"""Row orders from this up are sign rows on a knot's rate or acceleration (see
:meth:`FingerFormulation.point_rows`)."""
EXTRA_ROW = 100
"""The order column of a nonlinear inequality row linearised at an iterate (an object row,
:mod:`~ocp_hand.ocp.objects`; its ``key[:, 4]`` is its number there): no bound row."""


def inside_segment(order: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Which bound rows, by their order column and place ``tau`` in their segment, are
    points inside a segment (not at a knot, not sign rows)."""
    return (order < SIGN_ROW) & (tau > 0.0) & (tau < 1.0)


@dataclass(frozen=True)
class Rows:
    """Linear rows ``coef . z[idx] (<=|=) rhs``, each touching at most one segment.

    Attributes
    ----------
    idx : ndarray of int, shape (m, 6)
        Unknowns of each row (padded with repeats of the first and zero coefficients).
    coef : ndarray, shape (m, 6)
    rhs : ndarray, shape (m,)
    stage : ndarray of int, shape (m,)
        The last knot the row touches (where the banded solver places its multiplier).
    key : ndarray of int, shape (m, 5)
        For inequality rows: (segment, joint, order, side, 0); -1 for equality rows.
    tau : ndarray, shape (m,)
        For inequality rows, where in the segment the row sits.
    """

    idx: np.ndarray
    coef: np.ndarray
    rhs: np.ndarray
    stage: np.ndarray
    key: np.ndarray
    tau: np.ndarray

    @staticmethod
    def empty() -> Rows:
        return Rows(
            np.zeros((0, 6), dtype=int),
            np.zeros((0, 6)),
            np.zeros(0),
            np.zeros(0, dtype=int),
            np.zeros((0, 5), dtype=int),
            np.zeros(0),
        )

    def __len__(self) -> int:
        return int(self.rhs.size)

    def concat(self, other: Rows) -> Rows:
        a, b = self, other
        if a.idx.shape[1] != b.idx.shape[1]:  # rows of several segments' joints are wider
            width = max(a.idx.shape[1], b.idx.shape[1])
            a, b = a.widened(width), b.widened(width)
        return Rows(
            np.vstack([a.idx, b.idx]),
            np.vstack([a.coef, b.coef]),
            np.concatenate([a.rhs, b.rhs]),
            np.concatenate([a.stage, b.stage]),
            np.vstack([a.key, b.key]),
            np.concatenate([a.tau, b.tau]),
        )

    def widened(self, width: int) -> Rows:
        """The rows with ``width`` entries each (padded with repeats of the first unknown
        and zero coefficients)."""
        extra = width - self.idx.shape[1]
        if extra <= 0:
            return self
        first = self.idx[:, :1] if self.idx.shape[1] else np.zeros((len(self), 1), dtype=int)
        return Rows(
            np.hstack([self.idx, np.repeat(first, extra, axis=1)]),
            np.hstack([self.coef, np.zeros((len(self), extra))]),
            self.rhs,
            self.stage,
            self.key,
            self.tau,
        )

    def take(self, sel: np.ndarray) -> Rows:
        return Rows(
            self.idx[sel],
            self.coef[sel],
            self.rhs[sel],
            self.stage[sel],
            self.key[sel],
            self.tau[sel],
        )

    def apply(self, z: np.ndarray) -> np.ndarray:
        """``coef . z[idx]`` for every row."""
        return np.einsum("mi,mi->m", self.coef, z[self.idx])

    def inside_segments(self) -> np.ndarray:
        """Which rows are bound points inside a segment (not at a knot, not sign rows)."""
        return inside_segment(self.key[:, 2], self.tau)


@lru_cache(maxsize=64)
def _tip_functions(
    geometry: Chain | tuple[float, ...],
    fixed_q: tuple[float, ...],
    free: tuple[int, ...],
    couple: tuple[float, int, int] | None,
    n_keys: int,
    basis: tuple[float, ...] | None = None,
) -> ca.Function:
    """``tipjac(Q, L) -> (tips (D, K), jac (D n_free, K), hess (n_free^2, K))``: fingertips,
    their Jacobians and the Hessians of ``L . tip`` from the free joints ``Q`` (n_free, K),
    for a finger's ``geometry`` (its 3D chain, or the planar finger's link lengths);
    ``couple`` is (k, pip, dip): dip = k pip; ``basis`` the (2, 3) plane, row-major, of a 3D
    finger in a plane (:attr:`~ocp_hand.model.Finger.tip_basis`)."""
    x = ca.SX.sym("x", len(free))
    q: list[Any] = [ca.SX(v) for v in fixed_q]
    for j, i in enumerate(free):
        q[i] = x[j]
    if couple is not None:
        k, pip, dip = couple
        q[dip] = k * q[pip]
    tip = tip_expression_of(geometry, ca.vertcat(*q))
    if basis is not None:
        tip = ca.mtimes(ca.DM(np.reshape(basis, (2, 3))), tip)
    dim = int(tip.shape[0])
    jac = ca.jacobian(tip, x)
    lam = ca.SX.sym("lam", dim)
    hess = ca.hessian(ca.dot(lam, tip), x)[0]
    f = ca.Function(
        "tipjac", [x, lam], [tip, ca.reshape(jac, dim * len(free), 1), ca.reshape(hess, -1, 1)]
    )
    return f.map(n_keys)


def knot_spacing(time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, bytes]:
    """Knot times and segment lengths in scaled time, and the key of what a key-frame
    shape builds: the lengths rounded to 1e-12 (1e-13 s), so that key frames every 80 ms
    give one shape wherever a window starts, as bytes (which keep their hash)."""
    ts = time_s / T
    h = ts[1:] - ts[:-1]
    return ts, h, np.round(h, 12).tobytes()


@dataclass(frozen=True)
class LinearTerm:
    """The objective's part that depends on the glove's angles: the reference's slopes at
    the knots (K, n_free) (scaled time), the linear term ``g`` (n,) and the constant ``c``."""

    slopes: np.ndarray
    g: np.ndarray
    c: float


def pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """PCHIP slopes at the knots (Fritsch and Carlson; scipy's ``PchipInterpolator``,
    end conditions included), for ``y`` of shape (K, m).

    Inside, the weighted harmonic mean of the neighbouring secants where they have the
    same sign (zero elsewhere), written ``(w1 + w2) m0 m1 / (w1 m1 + w2 m0)`` so that no
    division by a zero secant happens; at the ends scipy's three-point formula, limited.
    """
    h = np.diff(x)[:, None]
    m = np.diff(y, axis=0) / h
    if y.shape[0] == 2:
        return np.vstack([m, m])
    m0, m1 = m[:-1], m[1:]
    w1 = 2 * h[1:] + h[:-1]
    w2 = h[1:] + 2 * h[:-1]
    same = m0 * m1 > 0
    d = np.empty_like(y)
    d[1:-1] = np.where(same, (w1 + w2) * m0 * m1 / np.where(same, w1 * m1 + w2 * m0, 1.0), 0.0)
    # both ends at once: (first, last) secant, the next one in, and their intervals
    h0, h1 = h[[0, -1]], h[[1, -2]]
    s0, s1 = m[[0, -1]], m[[1, -2]]
    e = ((2 * h0 + h1) * s0 - h0 * s1) / (h0 + h1)
    e = np.where(np.sign(e) != np.sign(s0), 0.0, e)
    e = np.where((np.sign(s0) != np.sign(s1)) & (np.abs(e) > 3 * np.abs(s0)), 3 * s0, e)
    d[0], d[-1] = e[0], e[1]
    return d


def kernel_chain_arrays(finger: Finger) -> tuple[np.ndarray, ...]:
    """The finger's kinematics as the compiled kernel takes it (the fields ``pair`` to
    ``basis`` of :class:`~ocp_hand.ocp.kernel.args.FingerArgs`): the (pip, dip) indices,
    then the chain's joint axes, signs, offsets [mm], base (rotation rows, then position
    [mm]), fingertip offset [mm] and the equality's coordinates; empty chain arrays for the
    planar finger (its closed form)."""
    pair = np.asarray(finger.pip_dip or (2, 3), dtype=np.int64)
    ch = finger.chain
    if ch is None:
        return (
            pair,
            np.zeros(0, dtype=np.int64),
            np.zeros(0),
            np.zeros((0, 3)),
            np.zeros((4, 3)),
            np.zeros(3),
            np.eye(2, 3),
        )
    basis = finger.tip_basis
    axes, signs, offsets, base, tip_offset, _ = chain_arrays(ch)
    return (
        pair,
        axes,
        signs,
        offsets,
        base,
        tip_offset,
        np.eye(3) if basis is None else np.ascontiguousarray(basis, dtype=float),
    )


@dataclass(frozen=True)
class FingerStatic:
    """What a finger and the options fix for every solve: the free joints, their bounds
    (value, rate, acceleration, in scaled units), the fixed joints' angles, the links."""

    couple: float | None
    free: tuple[int, ...]
    lo: np.ndarray
    hi: np.ndarray
    fixed_q: np.ndarray
    orders: list[int]
    limit_table: np.ndarray  # (3, 2, nj): (lower, upper) of value, rate, acceleration
    orders_mask: np.ndarray  # (3,) which derivatives are bounded
    free_index: np.ndarray  # the free joints as an int64 array
    lengths: np.ndarray  # link lengths [mm]
    terms: Weights  # the objective's active terms and their weights
    pair: tuple[int, int] | None = None  # (pip, dip) indices of the coupled pair
    chain: tuple[np.ndarray, ...] = ()  # the kernel's chain arrays (kernel_chain_arrays)

    def kernel_fields(self) -> tuple[Any, ...]:
        """The finger's kinematics as the compiled kernel takes it: the fields of
        :class:`~ocp_hand.ocp.kernel.args.FingerArgs`, in order."""
        couple = np.nan if self.couple is None else float(self.couple)
        return (self.lengths, self.fixed_q, self.free_index, couple, *self.chain)

    @staticmethod
    def of(finger: Finger, options: OcpOptions) -> FingerStatic:
        """The static part of ``finger``'s problem under ``options``."""
        couple = finger.coupling(options.couple_dip_pip)
        free = finger.free_joints(couple)
        lo, hi = finger.free_bounds_rad(couple)
        lo_all, hi_all = finger.lower_rad, finger.upper_rad
        nj = len(free)

        def symmetric(limit_deg: float | None, order: int) -> tuple[np.ndarray, np.ndarray]:
            if limit_deg is None:
                return np.full(nj, -np.inf), np.full(nj, np.inf)
            v = np.radians(limit_deg) * T**order  # in scaled time
            return np.full(nj, -v), np.full(nj, v)

        orders = (
            [0]
            + [1] * (options.max_velocity_deg_s is not None)
            + [2] * (options.max_acceleration_deg_s2 is not None)
        )
        limits = [
            (lo, hi),
            symmetric(options.max_velocity_deg_s, 1),
            symmetric(options.max_acceleration_deg_s2, 2),
        ]
        return FingerStatic(
            couple,
            free,
            lo,
            hi,
            np.where(hi_all > lo_all, 0.0, lo_all),
            orders,
            np.array(limits),
            np.array([m in orders for m in range(3)]),
            np.asarray(free, dtype=np.int64),
            np.asarray(finger.lengths_mm, dtype=float),
            active_terms(options),
            finger.pip_dip if couple is not None else None,
            kernel_chain_arrays(finger),
        )


@dataclass
class FingerFormulation:
    """One finger's problem: the quadratic objective, the rows, the fingertip function.

    Parameters
    ----------
    finger : Finger
        Lengths, bounds, fixed joints.
    keys : FingerKeys
        Conditioned key frames (angles, targets, pinning).
    options : OcpOptions
        Weights, mode, coupling, rate bounds, interpolation of the reference.
    static : FingerStatic, optional
        The finger's static part under ``options`` (made here when not given; a solver
        object makes it once).
    linear : LinearTerm, optional
        The objective's data-dependent part, when already computed (by the compiled
        kernel, :func:`ocp_hand.ocp.kernel.solve_glove`); else computed here.
    spacing : tuple, optional
        :func:`knot_spacing` of the key frames' times, when already computed.
    """

    finger: Finger
    keys: FingerKeys
    options: OcpOptions
    static: FingerStatic | None = None
    linear: LinearTerm | None = None
    spacing: tuple[np.ndarray, np.ndarray, bytes] | None = None
    couple: float | None = field(init=False)
    free: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        if self.static is None:
            self.static = FingerStatic.of(self.finger, self.options)
        st = self.static
        self.couple = st.couple
        self.free = st.free
        self.free_index = st.free_index
        self.nj = len(self.free)
        self.B = 3 * self.nj
        t = self.keys.time_s
        self.K = t.size
        self.n = self.K * self.B
        self.ts, self.h, self.shape_key = self.spacing or knot_spacing(t)
        self.lo, self.hi = st.lo, st.hi
        self.fixed_q = st.fixed_q
        self.terms = st.terms
        self.q_glove = self.keys.q_rad[:, st.free_index]  # (K, nj)
        self.pinned = (
            np.ones(self.K, bool)
            if self.options.keyframe_mode == "joint"
            else self.keys.pinned.copy()
        )
        self.tip_keys = np.flatnonzero(~self.pinned)
        self.dim = self.finger.task_dim
        self.pair = st.pair
        self.tip_targets = self.finger.task_targets(self.keys.tip_mm)
        self._build_objective()
        self.orders = st.orders
        self.limit_table = st.limit_table
        self.orders_mask = st.orders_mask

    @cached_property
    def _pins(self) -> tuple[np.ndarray, np.ndarray]:
        ks = np.flatnonzero(self.pinned)
        k, j = np.repeat(ks, self.nj), np.tile(np.arange(self.nj), ks.size)
        return k * self.B + 3 * j, np.clip(self.q_glove[k, j], self.lo[j], self.hi[j])

    @property
    def pin_index(self) -> np.ndarray:
        """The value unknowns that pinned key frames fix."""
        return self._pins[0]

    @property
    def pin_value(self) -> np.ndarray:
        """The values pinned key frames fix them to [rad] (the glove's, clipped)."""
        return self._pins[1]

    @cached_property
    def eq_fixed(self) -> Rows:
        """The pinned key frames' rows."""
        return self._pinned_rows()

    @cached_property
    def _tipjac(self) -> ca.Function | None:
        if not self.tip_keys.size:
            return None
        fg = self.finger
        couple = None
        if self.couple is not None and self.pair is not None:
            couple = (float(self.couple), *self.pair)
        basis = fg.tip_basis
        return _tip_functions(
            fg.geometry,
            tuple(self.fixed_q),
            self.free,
            couple,
            int(self.tip_keys.size),
            None if basis is None else tuple(basis.ravel().tolist()),
        )

    # ------------------------------------------------------------------ indexing
    def var(self, k: np.ndarray | int, j: np.ndarray | int, d: int) -> np.ndarray:
        """Index of unknown (knot k, joint j, derivative d)."""
        return np.asarray(k) * self.B + 3 * np.asarray(j) + d

    def segment_vars(self, s: np.ndarray, j: np.ndarray) -> np.ndarray:
        """``(m, 6)``: the unknowns (q0, v0, a0, q1, v1, a1) of joint j on segment s."""
        s = np.asarray(s)[:, None]
        j = np.asarray(j)[:, None]
        d = np.array([0, 1, 2, 0, 1, 2])[None, :]
        k = s + np.array([0, 0, 0, 1, 1, 1])[None, :]
        return k * self.B + 3 * j + d

    # ------------------------------------------------------------------ objective
    def _build_objective(self) -> None:
        shape = objective_shape(self.shape_key, self.nj, self.terms)
        self.H_rows, self.H_cols, self.H_vals = shape.rows, shape.cols, shape.vals
        if self.linear is not None:  # computed by the compiled kernel
            self.slopes, self.g, self.c = self.linear.slopes, self.linear.g, self.linear.c
            return
        self.slopes = pchip_slopes(self.ts, self.q_glove)
        self.g, self.c = linear_term(shape, self.q_glove, self.slopes)

    def H_times(self, z: np.ndarray) -> np.ndarray:
        """``H @ z`` from the sparse entries."""
        return np.bincount(self.H_rows, weights=self.H_vals * z[self.H_cols], minlength=self.n)

    def quadratic(self, dz: np.ndarray) -> float:
        """``dz' H dz``, the objective's curvature along a step ``dz``."""
        return float(dz @ self.H_times(dz))

    def objective(self, z: np.ndarray) -> float:
        """``1/2 z'Hz + g'z + c``: the weighted jerk, regulariser and angle target."""
        return float(0.5 * z @ self.H_times(z) + self.g @ z + self.c)

    # ------------------------------------------------------------------ rows
    def _pinned_rows(self) -> Rows:
        m = self.pin_index.size
        if m == 0:
            return Rows.empty()
        idx = np.repeat(self.pin_index[:, None], 6, axis=1)
        coef = np.zeros((m, 6))
        coef[:, 0] = 1.0
        stage = self.pin_index // self.B
        return Rows(idx, coef, self.pin_value, stage, np.full((m, 5), -1), np.zeros(m))

    def tips_and_jacobians(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fingertips (K_tip, D) [mm] and their Jacobians (K_tip, D, n_free) at the
        fingertip key frames, in the equality's coordinates (D = 2 planar or a 3D finger in
        a plane, 3 in 3D: :meth:`~ocp_hand.model.Finger.task_tips_and_jacobians`)."""
        qk = z.reshape(self.K, self.nj, 3)[self.tip_keys, :, 0]  # (Kt, nj)
        # the numeric path of the FK expression (the tests hold it to CasADi's), in every
        # joint, then the chain rule onto the free ones (dip = k pip: pip's column gains
        # k times dip's)
        tips, jac = self.finger.task_tips_and_jacobians(self.full_angles(qk))
        if self.couple is not None and self.pair is not None:
            jac[:, :, self.pair[0]] += self.couple * jac[:, :, self.pair[1]]
        return tips, jac[:, :, self.free_index]

    def curvature(
        self, z: np.ndarray, lam: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fingertip rows' curvature for the SQP: ``sum_a lam_ka d2 tip_a / dq2`` at each
        fingertip key frame, made positive semidefinite (negative eigenvalues dropped), as
        Hessian entries (rows, cols, values) on the knots' q unknowns.

        Parameters
        ----------
        lam : ndarray, shape (D K_tip,)
            Multipliers of the fingertip rows from the last QP.
        """
        if self._tipjac is None or lam.size == 0:
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
        qk = z.reshape(self.K, self.nj, 3)[self.tip_keys, :, 0]
        _, _, hess = self._tipjac(qk.T, lam.reshape(-1, self.dim).T)
        h = np.asarray(hess).T.reshape(-1, self.nj, self.nj)
        h = 0.5 * (h + h.transpose(0, 2, 1))
        w, v = np.linalg.eigh(h)
        h = np.einsum("kij,kj,klj->kil", v, np.maximum(w, 0.0), v)
        idx = self.var(self.tip_keys[:, None], np.arange(self.nj)[None, :], 0)  # (Kt, nj)
        rows = np.repeat(idx[:, :, None], self.nj, axis=2).ravel()
        cols = np.repeat(idx[:, None, :], self.nj, axis=1).ravel()
        return rows, cols, h.ravel()

    def tip_rows(self, z: np.ndarray) -> tuple[Rows, np.ndarray]:
        """The fingertip equalities linearised at ``z``, and the current tip errors [mm]."""
        if not self.tip_keys.size:
            return Rows.empty(), np.zeros(0)
        tips, jac = self.tips_and_jacobians(z)
        err = tips - self.tip_targets[self.tip_keys]
        k = np.repeat(self.tip_keys, self.dim)
        qk = z.reshape(self.K, self.nj, 3)[self.tip_keys, :, 0]
        coef = jac.reshape(-1, self.nj)  # (D Kt, nj)
        rhs = np.einsum("mj,mj->m", coef, np.repeat(qk, self.dim, axis=0)) - err.ravel()
        idx = self.var(k[:, None], np.arange(self.nj)[None, :], 0)
        pad = np.zeros((k.size, 6))
        pad[:, : self.nj] = coef
        full_idx = np.repeat(idx[:, :1], 6, axis=1)
        full_idx[:, : self.nj] = idx
        return Rows(full_idx, pad, rhs, k, np.full((k.size, 5), -1), np.zeros(k.size)), (
            np.linalg.norm(err, axis=1)
        )

    def point_rows(
        self,
        seg: np.ndarray,
        joint: np.ndarray,
        order: np.ndarray,
        side: np.ndarray,
        tau: np.ndarray,
    ) -> Rows:
        """Bound rows ``side * q_j^(order)(t) <= side * limit`` at points on segments.

        Orders ``SIGN_ROW + d`` are sign rows ``side * q_j^(d)(t) <= 0`` at a knot
        (tau 0 or 1): where a knot sits on a bound, the spline must leave it inward.
        """
        seg = np.asarray(seg, dtype=int)
        joint = np.asarray(joint, dtype=int)
        order = np.asarray(order, dtype=int)
        side = np.asarray(side, dtype=int)
        tau = np.asarray(tau, dtype=float)
        idx = self.segment_vars(seg, joint)
        coef = np.zeros((seg.size, 6))
        rhs = np.zeros(seg.size)
        for m in set(order.tolist()):
            sel = order == m
            coef[sel] = spline.rows(tau[sel], self.h[seg[sel]], m % SIGN_ROW)
            if m < SIGN_ROW:
                lo, hi = self.limit_table[m]
                rhs[sel] = np.where(side[sel] > 0, hi[joint[sel]], -lo[joint[sel]])
        coef *= side[:, None]
        key = np.column_stack([seg, joint, order, side, np.zeros_like(seg)])
        return Rows(idx, coef, rhs, seg + 1, key, tau)

    # ------------------------------------------------------------------ bounds everywhere
    def violations(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The worst point of every (segment, joint, order, side) that may violate its bound,
        and by how much (scaled units; <= 0 where it does not).

        A segment is screened by the Bernstein coefficients of its polynomial (their
        range contains the polynomial's on the segment); only a segment whose hull
        reaches past a bound is searched: sampled on :data:`SAMPLES_PER_SEGMENT` points,
        each refined by Newton's method on the derivative, the best kept. That finds
        a quintic's extremes to round-off.

        Returns
        -------
        keys : ndarray of int, shape (m, 4)
            (segment, joint, order, side), side +1 for the upper bound.
        worst : ndarray, shape (m, 2)
            (tau, violation) of the worst point of each.
        """
        nj = self.nj
        zz = z.reshape(self.K, nj, 3)
        zseg = np.concatenate([zz[:-1], zz[1:]], axis=2)  # (S, nj, 6)
        coef = spline.monomials(zseg, self.h[:, None])  # (S, nj, 6) in tau
        keys, worst = [], []
        for m in self.orders:
            c = coef
            for _ in range(m):
                c = c[..., 1:] * np.arange(1, c.shape[-1])
            scale = self.h[:, None] ** (-m)
            bern = (c @ _bernstein(c.shape[-1] - 1).T) * scale[..., None]
            lo, hi = self.limit_table[m]
            for side, lim in ((1, hi), (-1, lo)):
                reach = bern.max(axis=-1) if side > 0 else bern.min(axis=-1)
                flag = side * (reach - lim[None, :]) > VIOLATION_SCREEN
                if not flag.any():
                    continue
                s_i, j_i = np.nonzero(flag)
                floor = side * lim[j_i] / scale[s_i, 0]
                tau, val = _extremes(c[s_i, j_i], side, _GRID, floor)
                viol = side * (val * scale[s_i, 0] - lim[j_i])
                if m == 0:
                    at_pin = ((tau <= 0.0) & self.pinned[s_i]) | (
                        (tau >= 1.0) & self.pinned[s_i + 1]
                    )
                    viol = np.where(at_pin, -np.inf, viol)
                keys.append(
                    np.column_stack([s_i, j_i, np.full(s_i.size, m), np.full(s_i.size, side)])
                )
                worst.append(np.column_stack([tau, viol]))
        if not keys:
            return np.zeros((0, 4), dtype=int), np.zeros((0, 2))
        return np.vstack(keys), np.vstack(worst)

    def held_values(self, z: np.ndarray, jacobians: np.ndarray | None = None) -> np.ndarray:
        """Which knots' values (K, nj) their key frames' equalities hold at ``z``
        (``jacobians``: the fingertip Jacobians there, (K_tip, D, nj) [mm/rad], where the
        caller has them, else :meth:`tips_and_jacobians`'s): every
        joint of a pinned key frame; at a fingertip key frame, each joint the fingertip
        Jacobian's null space leaves out (its part of that space's unit directions below
        :data:`~ocp_hand.ocp.tolerances.HELD_TOL`: a 3D finger's abduction, which alone
        moves the fingertip out of the finger's plane), and each joint on a bound that the
        fingertip moves only with another on its bound moving outward (the ring's and
        little's abduction and palm arch): no free direction ``d`` with ``s_i d_i >= 0``
        for the others on bounds (``s_i`` +1 on a lower bound, -1 on an upper) has
        ``s_j d_j > 0``."""
        held = np.repeat(self.pinned[:, None], self.nj, axis=1)
        if not self.tip_keys.size:
            return held
        q = z.reshape(self.K, self.nj, 3)[self.tip_keys, :, 0]
        inward = np.where(
            np.abs(q - self.lo) <= ON_BOUND_RAD,
            1.0,
            np.where(np.abs(q - self.hi) <= ON_BOUND_RAD, -1.0, 0.0),
        )  # (K_tip, nj): +1 on the lower bound, -1 on the upper, 0 inside
        jac = self.tips_and_jacobians(z)[1] if jacobians is None else jacobians
        _, sv, vt = np.linalg.svd(jac)  # vt: (K_tip, nj, nj)
        rank = (sv > sv[:, :1] * 1e-10).sum(axis=1)
        in_null = np.arange(self.nj)[None, :] >= rank[:, None]  # vt's rows: the free directions
        held_tip = np.sqrt(np.einsum("kr,krj->kj", in_null, vt * vt)) < HELD_TOL
        held[self.tip_keys] = held_tip
        for i in np.flatnonzero(((inward != 0.0) & ~held_tip).any(axis=1)):
            k = self.tip_keys[i]
            null = vt[i, rank[i] :].T  # (nj, r): the fingertip's free directions
            on = np.flatnonzero((inward[i] != 0.0) & ~held[k])
            for j in on:  # held by the others on their bounds (Farkas: see _in_cone)
                others = [inward[i, o] * null[o] for o in on if o != j]
                held[k, j] = _in_cone(-inward[i, j] * null[j], others)
        return held

    def knot_sign_rows(self, z: np.ndarray, have: Rows, tol: float) -> Rows:
        """Sign rows for knots on a value bound whose spline leaves it outward, where the
        key frame's equalities hold the value (:meth:`held_values`: pinned, or fixed by the
        fingertip).

        Such a knot at its lower bound needs a rate >= 0 to its right and <= 0 to its left;
        at the upper bound the opposite: the limit of ever closer points. Such a row holds
        as long as the knot is held there. Rows in ``have`` are not repeated.
        """
        zz = z.reshape(self.K, self.nj, 3)
        out = []
        keys = {tuple(k) for k in have.key[:, :4].tolist()} if len(have) else set()
        upper = np.abs(zz[:, :, 0] - self.hi[None, :]) <= ON_BOUND_RAD
        lower = np.abs(zz[:, :, 0] - self.lo[None, :]) <= ON_BOUND_RAD
        if not (upper | lower).any():
            return Rows.empty()
        held = self.held_values(z)
        for side, on in ((1, upper & held), (-1, lower & held)):
            for k, j in zip(*np.nonzero(on), strict=True):
                v = zz[k, j, 1]
                for seg, tau, sgn in ((k, 0.0, side), (k - 1, 1.0, -side)):
                    if not 0 <= seg < self.K - 1:
                        continue
                    vkey = (int(seg), int(j), SIGN_ROW + 1, int(sgn))
                    if sgn * v > tol and vkey not in keys:
                        out.append((seg, j, SIGN_ROW + 1, sgn, tau))
        if not out:
            return Rows.empty()
        arr = np.array(out, dtype=float)
        return self.point_rows(
            arr[:, 0].astype(int),
            arr[:, 1].astype(int),
            arr[:, 2].astype(int),
            arr[:, 3].astype(int),
            arr[:, 4],
        )

    def new_points(self, z: np.ndarray, have: Rows, tol: float) -> Rows:
        """Bound rows to add at ``z``: sign rows for held knots on a bound that the spline
        leaves outward (:meth:`knot_sign_rows`), else the worst point of every (segment,
        joint, order, side) violated by more than ``tol`` (a segment's end taken as the next
        one's start).

        Free knots get no sign rows: measured, they can hold a knot on its bound when the
        optimum leaves it (0.8 % worse objective on one of 200 random grasps); the points
        converge without them. A knot the fingertip holds gets them: otherwise the points
        next to it converge on it one more each round (measured with them left out: IPOPT
        fails on 6 of the tests' 200 random 3D grasps, its exchange out of rounds on 5, its
        restoration phase on 1)."""
        signs = self.knot_sign_rows(z, have, tol)
        if len(signs):
            return signs
        keys, worst = self.violations(z)
        viol = worst[:, 1] > tol
        if not viol.any():
            return Rows.empty()
        seg, tau = keys[viol, 0].copy(), worst[viol, 0].copy()
        end = (tau >= 1.0) & (seg < self.K - 2)
        seg[end] += 1
        tau[end] = 0.0
        pts = np.unique(
            np.column_stack([seg, keys[viol, 1], keys[viol, 2], keys[viol, 3], tau]), axis=0
        )
        return self.point_rows(
            pts[:, 0].astype(int),
            pts[:, 1].astype(int),
            pts[:, 2].astype(int),
            pts[:, 3].astype(int),
            pts[:, 4],
        )

    def touch_peaks(
        self,
        z: np.ndarray,
        seg0: np.ndarray,
        joint: np.ndarray,
        order: np.ndarray,
        side: np.ndarray,
        tau0: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Where each bound row's spline peaks next to it: Newton's method on the
        derivative of the whole spline from the row's place (so a peak next to a knot may
        lie in the neighbouring segment), at most :data:`TOUCH_NEWTON` steps.

        Returns
        -------
        u : ndarray
            The peaks (scaled time, global).
        ok : ndarray of bool
            Whether each is a maximum of ``side * q^(order)`` within :data:`TOUCH_REACH`
            (segment time) of the row.
        """
        ts, h, last_seg = self.ts, self.h, self.K - 2
        u0 = ts[seg0] + tau0 * h[seg0]
        u = u0.copy()
        ok = np.ones(u.size, dtype=bool)
        zz = z.reshape(self.K, self.nj, 3)
        for _ in range(TOUCH_NEWTON):
            seg = np.clip(np.searchsorted(ts, u, side="right") - 1, 0, last_seg)
            tau = (u - ts[seg]) / h[seg]
            zv = np.concatenate([zz[seg, joint], zz[seg + 1, joint]], axis=1)
            p1, p2 = np.empty(u.size), np.empty(u.size)
            for m in set(order.tolist()):
                sel = order == m
                hs = h[seg[sel]]
                p1[sel] = np.einsum("ij,ij->i", spline.rows(tau[sel], hs, m + 1), zv[sel])
                p2[sel] = np.einsum("ij,ij->i", spline.rows(tau[sel], hs, m + 2), zv[sel])
            ok &= side * p2 < 0.0  # a maximum of side * q^(m)
            step = np.where(ok, p1 / np.where(ok, p2, 1.0), 0.0)
            u = np.clip(u - step, ts[0], ts[-1])
            if np.abs(step / h[seg]).max() <= 1e-3 * TOUCH_TAU_TOL:
                break
        ok &= np.abs(u - u0) <= TOUCH_REACH * h[seg0]
        return u, ok

    def settled_rows(
        self,
        z: np.ndarray,
        rows: Rows,
        history: dict[tuple[int, ...], tuple[float, float]],
        peaks: Callable[..., tuple[np.ndarray, np.ndarray]] | None = None,
    ) -> Rows | None:
        """``rows`` with each interior point row moved onto the extreme of its spline next
        to it at ``z``, or None when none is farther from it than :data:`TOUCH_TAU_TOL`.

        The exchange over points leaves a touch of a bound as a cluster of rows near it,
        each violation under 1e-12 rad; but the answer depends to first order on where the
        rows hold the spline (by up to 1e-5 deg on random grasps). Moved onto the extreme
        (Newton's method on the derivative of the whole spline, so that a touch next to a
        knot may lie in the neighbouring segment; within :data:`TOUCH_REACH`) and re-solved
        until they stop moving, the rows hold each touch at the touch itself, the local
        reduction of the bound everywhere. A row's touch moves re-solve after re-solve by
        a fixed fraction of the row's last move, so a row seen in ``history`` (its last
        place and peak, kept by the caller) moves to the fixed point of the map row ->
        peak that a secant through the two estimates (also where the map's slope is
        below -1, a touch on a flat stretch, where plain moves would swing ever wider).
        Rows that land together (within :data:`TOUCH_MERGE`, a segment's end taken as the
        next one's start) become one.

        Parameters
        ----------
        z : ndarray
            The unknowns the splines are read from.
        rows : Rows
            Bound rows (the active ones); sign rows and rows at knots stay where they are.
        history : dict
            Kept by the caller between the calls of one settling: each touch's last row and
            peak (scaled time), by joint, order, side and peak to 1e-4 (scaled time).
        peaks : callable, optional
            :meth:`touch_peaks` or an equal one (the compiled kernel's, from its path).

        Returns
        -------
        Rows or None
            The rows, moved and merged; None when none moves.
        """
        key = rows.key
        inner = np.nonzero(rows.inside_segments())[0]
        if inner.size == 0:
            return None
        seg0, j, m, side = (key[inner, c] for c in range(4))
        ts, h, last_seg = self.ts, self.h, self.K - 2
        u0 = ts[seg0] + rows.tau[inner] * h[seg0]  # global (scaled) time: Newton may cross
        # a knot, where a touch next to it lies in the neighbouring segment
        u, ok = (peaks or self.touch_peaks)(z, seg0, j, m, side, rows.tau[inner])
        out = u.copy()
        for i in np.nonzero(ok)[0]:
            # a touch is known by where its peak is (to 1e-4), so that two touches of one
            # joint keep their own histories; one that moves farther starts afresh
            k = (int(j[i]), int(m[i]), int(side[i]), int(np.rint(u[i] * 1e4)))
            last = history.get(k)
            history[k] = (float(u0[i]), float(u[i]))
            if last is None or abs(u0[i] - last[0]) <= 1e-15:
                continue
            slope = (u[i] - last[1]) / (u0[i] - last[0])
            if slope < 0.9 or slope > 1.1:  # the fixed point of a linear map
                out[i] = min(max(u0[i] + (u[i] - u0[i]) / (1.0 - slope), ts[0]), ts[-1])
        move = ok & (np.abs(out - u0) > TOUCH_TAU_TOL * h[seg0])
        if not move.any():
            return None
        seg = np.clip(np.searchsorted(ts, out, side="right") - 1, 0, last_seg)
        new_seg, new_tau = key[:, 0].copy(), rows.tau.copy()
        new_seg[inner[move]] = seg[move]
        new_tau[inner[move]] = np.clip((out[move] - ts[seg[move]]) / h[seg[move]], 0.0, 1.0)
        end = (new_tau >= 1.0) & (new_seg < self.K - 2) & (key[:, 2] < SIGN_ROW)
        new_seg[end] += 1
        new_tau[end] = 0.0
        # rows that land on one another: the first kept
        keep = np.ones(len(rows), dtype=bool)
        pos = new_seg + new_tau
        code = (key[:, 1] * 4 * SIGN_ROW + key[:, 2]) * 2 + (key[:, 3] > 0)
        order_ = np.lexsort((pos, code))
        a, b = order_[:-1], order_[1:]
        dup = (code[a] == code[b]) & (np.abs(pos[b] - pos[a]) < TOUCH_MERGE)
        dup &= key[b, 2] < SIGN_ROW
        keep[b[dup]] = False
        changed = np.zeros(len(rows), dtype=bool)
        changed[inner[move]] = True
        changed |= end
        stay = keep & ~changed
        go = keep & changed
        moved = self.point_rows(new_seg[go], key[go, 1], key[go, 2], key[go, 3], new_tau[go])
        return rows.take(stay).concat(moved)

    def max_violation_rad(self, z: np.ndarray) -> float:
        """Largest bound violation anywhere on the splines (value bounds) [rad]."""
        return self.max_violations(z)[0]

    def max_violation_scaled(self, z: np.ndarray) -> float:
        """Largest violation of any bound anywhere on the splines, value, rate or
        acceleration, in the rows' units (rad, and rad per scaled time or its square)."""
        return self.max_violations(z)[1]

    def max_violations(
        self,
        z: np.ndarray,
        search: Callable[[FingerFormulation, np.ndarray], tuple[np.ndarray, np.ndarray]]
        | None = None,
    ) -> tuple[float, float]:
        """:meth:`max_violation_rad` and :meth:`max_violation_scaled`, by one search
        (:meth:`violations`, or ``search(self, z)``: the compiled kernel's, the same
        points)."""
        keys, worst = self.violations(z) if search is None else search(self, z)
        value = worst[keys[:, 2] == 0, 1]
        return (
            float(max(value.max(initial=0.0), 0.0)),
            float(max(worst[:, 1].max(initial=0.0), 0.0)),
        )

    # ------------------------------------------------------------------ start points
    def cold_start(self, rates: bool = True) -> np.ndarray:
        """Unknowns through the key-frame angles (clipped to the bounds) with the PCHIP's
        rates, or (``rates=False``) at rest at every knot: then every segment is a monotone
        smoothstep between its knots, inside the bounds: a feasible start (a new array)."""
        z = self._cold.copy()
        if not rates:
            z.reshape(self.K, self.nj, 3)[:, :, 1] = 0.0
        return z

    @cached_property
    def _cold(self) -> np.ndarray:
        z = np.zeros((self.K, self.nj, 3))
        z[:, :, 0] = np.clip(self.q_glove, self.lo, self.hi)
        z[:, :, 1] = self.slopes
        return z.ravel()

    def sample(self, z: np.ndarray, t_s: np.ndarray, order: int = 0) -> np.ndarray:
        """The free joints' splines (or a derivative, per scaled time) at times ``t_s`` [s],
        shape (len(t), n_free); held at the end values outside the key-frame span."""
        return self.sample_on(z, *self.sample_basis(t_s, order))

    def sample_basis(self, t_s: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Where times ``t_s`` [s] fall on the knots: their segments (n,) and the rows
        (n, 6) weighting the segments' end values (:meth:`sample_on`); the same for every
        formulation on these knots."""
        ts = np.clip(np.asarray(t_s, dtype=float) / T, self.ts[0], self.ts[-1])
        s = np.clip(np.searchsorted(self.ts, ts, side="right") - 1, 0, self.K - 2)
        tau = (ts - self.ts[s]) / self.h[s]
        return s, spline.rows(tau, self.h[s], order)

    def sample_on(self, z: np.ndarray, s: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The free joints' splines on segments ``s`` with rows ``r`` (:meth:`sample_basis`),
        shape (len(s), n_free)."""
        zz = z.reshape(self.K, self.nj, 3)
        ends = np.concatenate([zz[s], zz[s + 1]], axis=2)  # (n, nj, 6): (q0, v0, a0, q1, ...)
        return np.einsum("mi,mji->mj", r, ends)

    def sample_symbolic(self, x: Any, t_s: np.ndarray) -> list[Any]:
        """The free joints at times ``t_s`` [s] as CasADi expressions of the unknowns ``x``."""
        ts = np.clip(np.asarray(t_s, dtype=float) / T, self.ts[0], self.ts[-1])
        s = np.clip(np.searchsorted(self.ts, ts, side="right") - 1, 0, self.K - 2)
        tau = (ts - self.ts[s]) / self.h[s]
        r = spline.rows(tau, self.h[s], 0)
        out = []
        for i in range(ts.size):
            q = []
            for j in range(self.nj):
                idx = self.segment_vars(np.array([s[i]]), np.array([j]))[0]
                q.append(sum(float(r[i, c]) * x[int(idx[c])] for c in range(6)))
            out.append(ca.vertcat(*q))
        return out

    def keyframe_errors_mm(self, z: np.ndarray) -> np.ndarray:
        """Fingertip distance to each key-frame target at the knots of ``z`` [mm]."""
        q = self.full_angles(z.reshape(self.K, self.nj, 3)[:, :, 0])
        return np.linalg.norm(self.finger.tip(q) - self.keys.tip_mm, axis=1)

    def full_angles(self, q_free: np.ndarray) -> np.ndarray:
        """(n, n_joints) joint angles [rad] from the free joints (fixed joints and coupling
        filled)."""
        q = np.tile(self.fixed_q, (q_free.shape[0], 1))
        q[:, list(self.free)] = q_free
        if self.couple is not None and self.pair is not None:
            q[:, self.pair[1]] = self.couple * q[:, self.pair[0]]
        return q


_GRID = np.linspace(0.0, 1.0, SAMPLES_PER_SEGMENT + 1)


def _in_cone(target: np.ndarray, vectors: list[np.ndarray]) -> bool:
    """Whether ``target`` is a non-negative combination of ``vectors`` (to
    :data:`~ocp_hand.ocp.tolerances.HELD_TOL`): by Farkas' lemma, exactly when no direction
    ``c`` with ``v . c >= 0`` for every vector has ``target . c < 0``. Every subset is tried
    by least squares (a combination, if one exists, exists on linearly independent vectors:
    Caratheodory); a few vectors, so a few subsets."""
    if float(np.linalg.norm(target)) < HELD_TOL:
        return True
    for size in range(1, len(vectors) + 1):
        for pick in combinations(vectors, size):
            a = np.column_stack(pick)
            lam = np.linalg.lstsq(a, target, rcond=None)[0]
            if lam.min() >= -HELD_TOL and np.linalg.norm(a @ lam - target) < HELD_TOL:
                return True
    return False


@lru_cache(maxsize=8)
def _bernstein(degree: int) -> np.ndarray:
    """``M`` with ``b = M c``: Bernstein coefficients on [0, 1] from monomial coefficients."""
    out = np.zeros((degree + 1, degree + 1))
    for k in range(degree + 1):
        for i in range(k + 1):
            out[k, i] = comb(k, i) / comb(degree, i)
    return out


def _real_roots(dc: np.ndarray) -> np.ndarray:
    """Candidate real roots in [0, 1] of polynomials ``dc`` (n, d + 1), low to high: the
    eigenvalues of each one's companion matrix (one batched LAPACK call per degree; a
    leading coefficient below ``1e-14`` of the largest lowers the degree) whose imaginary
    part is within :data:`ROOT_IMAG_TOL`, clipped to [0, 1]; NaN where a row has fewer
    (shape (n, d))."""
    n, d1 = dc.shape
    d = d1 - 1
    out = np.full((n, max(d, 0)), np.nan)
    if d < 1 or n == 0:
        return out
    big = np.abs(dc).max(axis=1)
    significant = np.abs(dc) > 1e-14 * big[:, None]
    # the effective degree: the highest significant coefficient (0 where all are zero)
    eff = np.where(significant.any(axis=1), d - np.argmax(significant[:, ::-1], axis=1), 0)
    for e in range(1, d + 1):
        rows = np.flatnonzero(eff == e)
        if rows.size == 0:
            continue
        a = dc[rows, :e] / dc[rows, e : e + 1]  # monic, low to high
        if e == 1:
            roots = -a
        else:
            comp = np.zeros((rows.size, e, e))
            comp[:, np.arange(1, e), np.arange(e - 1)] = 1.0
            comp[:, :, -1] = -a
            lam = np.linalg.eigvals(comp)
            near = np.abs(lam.imag) <= ROOT_IMAG_TOL
            roots = np.where(near, lam.real, np.nan)
        inside = (roots >= -ROOT_IMAG_TOL) & (roots <= 1.0 + ROOT_IMAG_TOL)
        out[rows, :e] = np.where(inside, np.clip(roots, 0.0, 1.0), np.nan)
    return out


def _extremes(
    c: np.ndarray, side: int, grid: np.ndarray, floor: np.ndarray | float = -np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """Where ``side * p(tau)`` is largest on [0, 1], and ``p`` there, for polynomials ``c``
    (n, deg + 1), low to high.

    The candidates: the grid points (the ends among them) and the real roots of ``p'`` in
    [0, 1] (:func:`_real_roots`), each also after :data:`ROOT_POLISH` Newton steps on
    ``p'`` (kept only where they land on a smaller ``|p'|``); the best candidate wins, so the
    result is never worse than the grid and is the true extreme to round-off (every
    stationary point inside is a candidate). ``floor`` is accepted for the signature of the
    compiled twin (which searches only next to cells whose hull passes it) and not used:
    the roots cost less than the screening.
    """
    del floor
    c = np.asarray(c, dtype=float)
    lead = c.shape[:-1]
    c2 = c.reshape(-1, c.shape[-1])
    n, d1 = c2.shape
    deg = d1 - 1
    cand = np.broadcast_to(grid, (n, grid.size))
    if deg >= 2 and n:
        dc = c2[:, 1:] * np.arange(1, deg + 1)
        ddc = dc[:, 1:] * np.arange(1, deg)
        raw = _real_roots(dc)
        t = np.nan_to_num(raw, nan=0.0)
        g = _horner(dc, t)
        for _ in range(ROOT_POLISH):
            hh = _horner(ddc, t)
            step = np.divide(g, hh, out=np.zeros_like(g), where=hh != 0.0)
            t_new = np.clip(t - step, 0.0, 1.0)
            g_new = _horner(dc, t_new)
            better = np.abs(g_new) < np.abs(g)
            t, g = np.where(better, t_new, t), np.where(better, g_new, g)
        polished = np.where(np.isnan(raw), np.nan, t)
        cand = np.concatenate([cand, raw, polished], axis=1)
    vals = _horner(c2, np.nan_to_num(cand, nan=0.0))
    score = np.where(np.isnan(cand), -np.inf, side * vals)
    best = np.argmax(score, axis=1)[:, None]
    tau = np.take_along_axis(np.nan_to_num(cand, nan=0.0), best, 1)[:, 0]
    val = np.take_along_axis(vals, best, 1)[:, 0]
    return tau.reshape(lead), val.reshape(lead)


def _horner(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Polynomials ``c`` (n, d + 1), low to high, at points ``t`` (n, G)."""
    out = np.broadcast_to(c[:, -1:], t.shape).copy()
    for i in range(c.shape[1] - 2, -1, -1):
        out *= t
        out += c[:, i : i + 1]
    return out
