"""A key frame's pose moved out of the objects by the least change, in the compiled kernel
(:func:`move_pose`, what :func:`ocp_hand.objects.correct._correct_angles` asks from each
start): the nearest pose (sum of squared angle changes of the free joints) with every
bone out of every object to a clearance, each contact pad on its surface, within the
joint bounds.

SQP on the small problem (a few joints, a row per bone and object): each step's QP by the
kernel's dual active set (:mod:`~.dual`, :func:`~.qp._add_row`: the rows' columns
``B^-1 a_r`` by a dense Cholesky factor), ``B`` the Lagrangian's Hessian by damped BFGS
(Powell) from the objective's ``2 I``, the step cut back on the L1 merit function until it
decreases (Armijo), the distances and their derivatives analytic
(:func:`~.grasp.pose_distances`). It stops when a step is below ``step_tol`` at a feasible
pose (every bone out to :data:`~ocp_hand.objects.correct.CLEAR_TOL_MM`, every pad on the
surface to :data:`~ocp_hand.objects.correct.CONTACT_TOL_MM`, as the caller checks), or
when the step the line search takes is, there: at the answer the QP's step can stay a
little above ``step_tol`` (its rounding) with no cut of it lowering the merit."""

from __future__ import annotations

from math import inf, sqrt
from typing import Any

import numpy as np

from ..tolerances import VIOLATION_ADD
from ._jit import _jit, _jit_inline
from .args import FingerArgs, ObjectArgs
from .dual import _dual_start, _multipliers
from .grasp import finger_of, path_depths, placed_scene, pose_distances, scene_of
from .linalg import _chol_solve
from .qp import _add_row, _most_violated, _qp_work
from .rows import BANNED, CONVERGED, RHS, SEG, SINGULAR, XF, XI

MOVE_CONVERGED, MOVE_MAX_ITER, MOVE_QP_FAILED = 0, 1, 2
""":func:`move_pose`'s statuses."""

ARMIJO = 1e-4
"""The merit function's decrease a step must reach, of the one its QP predicts."""


@_jit
def _cholesky(A: np.ndarray, L: np.ndarray) -> bool:
    """Lower Cholesky factor ``L`` of the small dense ``A`` (its solves by
    :func:`~.linalg._chol_solve`); False if not positive."""
    n = A.shape[0]
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        L[j, j] = sqrt(d)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
        for i in range(j):
            L[i, j] = 0.0
    return True


@_jit
def _constraints(
    x: np.ndarray,
    q0: np.ndarray,
    free: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's distance to each object (O, S) [mm] at the pose ``q0`` with its free
    joints at ``x``, and its derivative in them (O, S, n)."""
    q = q0.copy()
    for j in range(free.size):
        q[free[j]] = x[j]
    d, g = pose_distances(q, finger, scene)
    n_obj, n_bone = d.shape
    gf = np.empty((n_obj, n_bone, free.size))
    for o in range(n_obj):
        for b in range(n_bone):
            for j in range(free.size):
                gf[o, b, j] = g[o, b, free[j]]
    return d, gf


@_jit
def _violation(
    x: np.ndarray,
    d: np.ndarray,
    pad: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    clearance: float,
) -> float:
    """Every row's violation, summed (the bounds in rad, the distances in mm)."""
    v = 0.0
    n_obj, n_bone = d.shape
    for o in range(n_obj):
        for b in range(n_bone):
            if pad[o, b]:
                v += abs(d[o, b])
            else:
                v += max(clearance - d[o, b], 0.0)
    for j in range(x.size):
        v += max(lo[j] - x[j], 0.0) + max(x[j] - hi[j], 0.0)
    return v


@_jit
def _merit(
    x: np.ndarray,
    x0: np.ndarray,
    d: np.ndarray,
    pad: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    clearance: float,
    mu: float,
) -> float:
    """The L1 merit: the objective plus ``mu`` times the rows' violation."""
    return _objective(x, x0) + mu * _violation(x, d, pad, lo, hi, clearance)


@_jit
def _step_qp(
    x: np.ndarray,
    x0: np.ndarray,
    d: np.ndarray,
    gf: np.ndarray,
    pad: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    clearance: float,
    B: np.ndarray,
    step: np.ndarray,
    lam_rows: np.ndarray,
) -> bool:
    """The SQP step ``step``: least ``1/2 s' B s + g' s`` on the rows linearised at ``x``
    (pads ``d + G s = 0``, the others ``d + G s >= clearance``, the bounds), and each
    row's multiplier in ``lam_rows`` (O S rows of the distances, then the bounds: 2 n).
    False when the QP fails (dependent or infeasible rows)."""
    n = x.size
    n_obj, n_bone = d.shape
    m_d = n_obj * n_bone
    n_pad = 0
    for o in range(n_obj):
        for b in range(n_bone):
            n_pad += pad[o, b]
    cap = m_d + 2 * n
    ri = np.zeros((cap, XI), dtype=np.int64)
    rf = np.zeros((cap, XF))
    which = np.empty(cap, dtype=np.int64)  # each table row's multiplier slot
    r_eq, r_in = 0, n_pad
    for o in range(n_obj):
        for b in range(n_bone):
            r = r_eq if pad[o, b] else r_in
            for j in range(n):
                ri[r, j] = j
                rf[r, j] = gf[o, b, j] if pad[o, b] else -gf[o, b, j]
            rf[r, RHS] = -d[o, b] if pad[o, b] else d[o, b] - clearance
            ri[r, SEG] = -1 if pad[o, b] else 0
            which[r] = o * n_bone + b
            if pad[o, b]:
                r_eq += 1
            else:
                r_in += 1
    r = r_in
    for j in range(n):
        for side in range(2):
            ri[r, 0] = j
            rf[r, 0] = 1.0 if side == 0 else -1.0
            rf[r, RHS] = hi[j] - x[j] if side == 0 else x[j] - lo[j]
            which[r] = m_d + 2 * j + side
            r += 1
    n_rows = r
    L = np.zeros((n, n))
    if not _cholesky(B, L):
        return False
    cols = np.zeros((cap, n))
    a = np.zeros(n)
    for i in range(n_rows):
        for j in range(n):
            a[j] = 0.0
        for k in range(6):
            if rf[i, k] != 0.0:
                a[ri[i, k]] += rf[i, k]
        _chol_solve(L, n, a, cols[i])
    g = np.empty(n)
    for j in range(n):
        g[j] = -2.0 * (x[j] - x0[j])
    zu = np.empty(n)
    _chol_solve(L, n, g, zu)  # -B^-1 grad f
    info = np.zeros(6, dtype=np.int64)
    w = _qp_work(n_rows + 8)
    for i in range(n_pad):
        w.act[i] = i
    na, status = _dual_start(
        w.act, n_pad, n_pad, ri, rf, cols, zu, w.L, w.lam, step, w.work, w.work2, info
    )
    if status != CONVERGED:
        return False
    for _ in range(4 * n_rows + 20):
        p, viol = _most_violated(ri, rf, n_pad, n_rows, w.act, na, step, VIOLATION_ADD)
        if p < 0:
            break
        na, dependent = _add_row(p, viol, w, na, n_pad, ri, rf, cols, info)
        if dependent:
            rf[p, BANNED] = 1.0
            na, status = _dual_start(
                w.act, na, n_pad, ri, rf, cols, zu, w.L, w.lam, step, w.work, w.work2, info
            )
            if status == SINGULAR:
                return False
            continue
        _multipliers(w.act, na, ri, rf, cols, zu, w.L, w.lam, step, w.work, w.work2, 1)
    else:
        return False
    for i in range(lam_rows.size):
        lam_rows[i] = 0.0
    for i in range(na):
        lam_rows[which[w.act[i]]] = w.lam[i]
    return True


@_jit_inline
def _feasible(
    d: np.ndarray, pad: np.ndarray, clearance: float, clear_tol: float, contact_tol: float
) -> bool:
    """Whether the distances ``d`` (O, S) [mm] keep every bone at least ``clearance``
    less ``clear_tol`` out of every object and every pad of ``pad`` (O, S) on its surface to
    ``contact_tol`` [mm]."""
    for o in range(d.shape[0]):
        for b in range(d.shape[1]):
            if pad[o, b]:
                if not abs(d[o, b]) <= contact_tol:
                    return False
            elif not d[o, b] >= clearance - clear_tol:
                return False
    return True


@_jit
def move_pose(
    q0: np.ndarray,
    x0: np.ndarray,
    start: np.ndarray,
    free: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    pad: np.ndarray,
    clearance: float,
    max_iter: int,
    step_tol: float,
    clear_tol: float,
    contact_tol: float,
) -> tuple[np.ndarray, int, int]:
    """The pose nearest ``x0`` (the free joints ``free`` of pose ``q0`` (n_joints,) [rad])
    with every bone at least ``clearance`` [mm] out of every object, the (object, bone)
    pairs ``pad`` (O, S) on their surfaces, within ``lo`` .. ``hi``, by SQP from ``start``
    (see the module docstring). Returns the free joints' angles, the status and the
    iterations."""
    n = x0.size
    n_obj, n_bone = pad.shape
    m = n_obj * n_bone + 2 * n
    x = np.empty(n)
    for j in range(n):
        x[j] = min(max(start[j], lo[j]), hi[j])
    B = np.zeros((n, n))
    for j in range(n):
        B[j, j] = 2.0
    d, gf = _constraints(x, q0, free, finger, scene)
    step = np.zeros(n)
    lam = np.zeros(m)
    mu = 1.0
    x_new = np.empty(n)
    grad_l, grad_l_new = np.empty(n), np.empty(n)
    for it in range(1, max_iter + 1):
        if not _step_qp(x, x0, d, gf, pad, lo, hi, clearance, B, step, lam):
            return x, MOVE_QP_FAILED, it
        largest = 0.0
        for i in range(m):
            largest = max(largest, abs(lam[i]))
        mu = max(mu, 2.0 * largest)
        size = 0.0
        for j in range(n):
            size = max(size, abs(step[j]))
        if size <= step_tol and _feasible(d, pad, clearance, clear_tol, contact_tol):
            return x, MOVE_CONVERGED, it
        # the Lagrangian's gradient at x (with the step's multipliers), for BFGS
        _lagrangian_gradient(x, x0, gf, pad, lam, grad_l)
        phi0 = _merit(x, x0, d, pad, lo, hi, clearance, mu)
        # the merit's directional derivative along the step, as the QP predicts it
        slope = 0.0
        for j in range(n):
            slope += 2.0 * (x[j] - x0[j]) * step[j]
        slope -= mu * _violation(x, d, pad, lo, hi, clearance)
        alpha = 1.0
        for _ in range(30):
            for j in range(n):
                x_new[j] = x[j] + alpha * step[j]
            d_new, gf_new = _constraints(x_new, q0, free, finger, scene)
            decrease = ARMIJO * alpha * min(slope, 0.0)
            if _merit(x_new, x0, d_new, pad, lo, hi, clearance, mu) <= phi0 + decrease:
                break
            alpha *= 0.5
        _lagrangian_gradient(x_new, x0, gf_new, pad, lam, grad_l_new)
        _bfgs(B, x_new, x, grad_l_new, grad_l)
        x[:] = x_new
        d, gf = d_new, gf_new
        if alpha * size <= step_tol and _feasible(d, pad, clearance, clear_tol, contact_tol):
            return x, MOVE_CONVERGED, it  # stalled where no cut lowers the merit (rounding)
    return x, MOVE_MAX_ITER, max_iter


@_jit
def move_pose_flat(
    q0: np.ndarray,
    x0: np.ndarray,
    start: np.ndarray,
    free: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    finger: tuple[Any, ...],
    scene: tuple[Any, ...],
    pad: np.ndarray,
    clearance: float,
    max_iter: int,
    step_tol: float,
    clear_tol: float,
    contact_tol: float,
) -> tuple[np.ndarray, int, int]:
    """:func:`move_pose` with the finger and the scene as plain tuples
    (:func:`~.grasp.finger_of`)."""
    return move_pose(q0, x0, start, free, lo, hi, finger_of(finger), scene_of(scene), pad,
                     clearance, max_iter, step_tol, clear_tol, contact_tol)  # fmt: skip


@_jit
def choose_move(
    q0: np.ndarray,
    x0: np.ndarray,
    starts: np.ndarray,
    free: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    pad: np.ndarray,
    previous: np.ndarray,
    span: np.ndarray,
    path_samples: int,
    path_mm: float,
    clearance: float,
    max_iter: int,
    step_tol: float,
    clear_tol: float,
    contact_tol: float,
) -> tuple[np.ndarray, bool, int]:
    """A key frame's move, as :func:`ocp_hand.objects.correct._correct_angles` chooses it
    among the poses :func:`move_pose` finds from each of ``starts`` (m, n) in turn (each
    answer clipped to ``lo`` .. ``hi``): of the feasible ones (:func:`_feasible` of their
    distances, :func:`~.grasp.pose_distances`, a moving object where its path has it at
    the key frame's time ``span[0, 1]``), those whose straight path in joint space from
    ``previous`` (n_joints,; empty: none) goes no deeper into an object than ``path_mm``
    (:func:`~.grasp.path_depths`, ``path_samples`` poses, a moving object along its path
    over ``span`` (1, 2) [s]; (0, 2): fixed objects) come first, then
    the least sum of squared changes from ``x0``; the starts after the first are not
    tried where the first answered on that side. Returns the free joints' angles of the
    choice, whether one was feasible, and the first start's status."""
    n, nq = x0.size, q0.size
    best = x0.copy()
    found, best_through, best_change = False, True, inf
    first = MOVE_CONVERGED
    q = q0.copy()
    ends = np.empty((2, nq))
    at = placed_scene(scene, span[0, 1]) if span.shape[0] else scene  # the key frame's
    for k in range(starts.shape[0]):
        x, status, _ = move_pose(q0, x0, starts[k], free, lo, hi, finger, at, pad, clearance,
                                 max_iter, step_tol, clear_tol, contact_tol)  # fmt: skip
        if k == 0:
            first = status
        for j in range(n):
            x[j] = min(max(x[j], lo[j]), hi[j])
            q[free[j]] = x[j]
        d, _ = pose_distances(q, finger, at)
        if _feasible(d, pad, clearance, clear_tol, contact_tol):
            through = False
            if previous.size:
                ends[0], ends[1] = previous, q
                through = (
                    path_depths(ends[:1], ends[1:], path_samples, finger, scene, span)[0][0]
                    > path_mm
                )
            change = _objective(x, x0)
            if (not through and best_through) or (through == best_through and change < best_change):
                best[:] = x
                found, best_through, best_change = True, through, change
        if k == 0 and found and not best_through:
            break  # the key frame's own neighbourhood answered, on its side: the least change
    return best, found, first


@_jit
def correct_poses_flat(
    q_all: np.ndarray,
    need: np.ndarray,
    pads: np.ndarray,
    free: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    finger: tuple[Any, ...],
    scene: tuple[Any, ...],
    time_s: np.ndarray,
    path_samples: int,
    path_mm: float,
    clearance: float,
    max_iter: int,
    step_tol: float,
    clear_tol: float,
    contact_tol: float,
) -> tuple[int, int]:
    """A finger's key frames moved in turn (:func:`choose_move` of each key frame ``k`` with
    ``need[k]``, from the starts of :func:`ocp_hand.objects.correct._correct_angles`: the
    key frame itself, the key frame before as moved, the bounds' middle, the rest pose and
    either bound; ``pads[k]`` (O, B) its pads), the poses ``q_all`` (K, n_joints) [rad]
    moved in place, the key frame before's as moved; a moving object where its path has it
    at the key frames' times ``time_s`` (K,) [s] (and between them, along the path from
    the key frame before). Returns ``(-1, 0)``, or the first key frame that no feasible
    pose takes out and its first start's status (the rest unmoved).
    """
    fa, sa = finger_of(finger), scene_of(scene)
    K, n = q_all.shape[0], free.size
    none = np.zeros(0)
    moving = sa.moves.any()
    span = np.zeros((1 if moving else 0, 2))
    for k in range(K):
        if not need[k]:
            continue
        q0 = q_all[k].copy()
        m = 5 if k == 0 else 6
        starts = np.empty((m, n))
        for j in range(n):
            x = min(max(q0[free[j]], lo[j]), hi[j])
            starts[0, j] = x
            r = 1
            if k > 0:
                starts[1, j] = min(max(q_all[k - 1, free[j]], lo[j]), hi[j])
                r = 2
            starts[r, j] = 0.5 * (lo[j] + hi[j])
            starts[r + 1, j] = min(max(q0[free[j]] * 0.0, lo[j]), hi[j])
            starts[r + 2, j] = lo[j]
            starts[r + 3, j] = hi[j]
        previous = q_all[k - 1].copy() if k > 0 else none
        if moving:
            span[0, 0], span[0, 1] = time_s[k - 1] if k > 0 else time_s[k], time_s[k]
        x, found, status = choose_move(q0, starts[0].copy(), starts, free, lo, hi, fa, sa,
                                       pads[k], previous, span, path_samples, path_mm,
                                       clearance, max_iter, step_tol, clear_tol,
                                       contact_tol)  # fmt: skip
        if not found:
            return k, status
        for j in range(n):
            q_all[k, free[j]] = x[j]
    return -1, 0


@_jit
def _objective(x: np.ndarray, x0: np.ndarray) -> float:
    """The sum of squared changes [rad^2]."""
    f = 0.0
    for j in range(x.size):
        f += (x[j] - x0[j]) ** 2
    return f


@_jit
def _lagrangian_gradient(
    x: np.ndarray,
    x0: np.ndarray,
    gf: np.ndarray,
    pad: np.ndarray,
    lam: np.ndarray,
    out: np.ndarray,
) -> None:
    """``grad f - sum lam_i grad c_i`` over the distance rows (the bounds' are constant:
    they cancel in BFGS's difference)."""
    n = x.size
    n_obj, n_bone = pad.shape
    for j in range(n):
        out[j] = 2.0 * (x[j] - x0[j])
    for o in range(n_obj):
        for b in range(n_bone):
            li = lam[o * n_bone + b]
            if li == 0.0:
                continue
            sign = 1.0 if pad[o, b] else -1.0  # a pad's row is G s = -d: its sign as given
            for j in range(n):
                out[j] += sign * li * gf[o, b, j]


@_jit
def _bfgs(B: np.ndarray, x1: np.ndarray, x0: np.ndarray, g1: np.ndarray, g0: np.ndarray) -> None:
    """``B`` updated by damped BFGS (Powell): stays positive definite."""
    n = x1.size
    s = x1 - x0
    y = g1 - g0
    bs = np.zeros(n)
    for i in range(n):
        for j in range(n):
            bs[i] += B[i, j] * s[j]
    sbs = 0.0
    sy = 0.0
    for j in range(n):
        sbs += s[j] * bs[j]
        sy += s[j] * y[j]
    if not sbs > 1e-300:
        return
    theta = 1.0
    if sy < 0.2 * sbs:
        theta = 0.8 * sbs / (sbs - sy)
    r = theta * y + (1.0 - theta) * bs
    sr = 0.0
    for j in range(n):
        sr += s[j] * r[j]
    if not sr > 1e-300:
        return
    for i in range(n):
        for j in range(n):
            B[i, j] += r[i] * r[j] / sr - bs[i] * bs[j] / sbs


__all__ = [
    "MOVE_CONVERGED",
    "MOVE_MAX_ITER",
    "MOVE_QP_FAILED",
    "choose_move",
    "correct_poses_flat",
    "move_pose",
    "move_pose_flat",
]
