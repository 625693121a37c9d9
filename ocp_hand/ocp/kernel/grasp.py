"""A finger kept out of the objects in the compiled kernel (:func:`solve_objects`): the
exchange of :mod:`ocp_hand.ocp.objects` (its fast solver's) in one call.

* **Rows.** An object row says that one bone's capsule is out of one object at one time:
  ``sdf(R^T (p - c)) - r >= 0``, ``p`` at a fixed place ``s`` along the bone. Each SQP
  iteration linearises it at the iterate with its analytic gradient (the shape's
  closed-form gradient, :func:`~.capsules._sdf_gradient`, dotted with the point's motion
  by each joint, ``w_i x (p - p_i)`` of the chain, :func:`~.kinematics._chain`), in metres
  (:data:`~ocp_hand.ocp.tolerances.ROW_SCALE`). The row lies on every joint's unknowns of
  its segment: the row table's wide rows (:data:`~.rows.NX`).
* **Working set.** The rows are kept by their definitions (time, object, bone, place); at
  each iteration those active at the last QP start the next one's working set, the others
  and the contact knots' rate inequalities are its candidates.
* **Tracking.** A row the last QP held moves onto its touch before the next: to the time
  where its bone is least far from the object near it and to the place along the bone
  there (:func:`_track_rows`), and the QP's Hessian gets the row's second-order change as
  the touch moves with the splines (a rank-one term a row, by the Woodbury identity,
  :mod:`~.curvature`). A row at a fixed time instead holds the bone there only, and the
  next search finds the touch beside it, a round each (measured on the handrail's thumb:
  7 rounds and 33 rows against 2 and 4).
* **Exchange.** When the SQP settles, the splines are searched for each bone's worst point
  in each object (:func:`object_search`, as :func:`ocp_hand.ocp.objects.violations`:
  samples, then Brent's method in time), rows added there, and the SQP goes on; until the
  search of a settled answer finds none. Once a round the search runs before the steps
  settle, at the first below :data:`~ocp_hand.ocp.tolerances.EARLY_SEARCH_STEP_RAD` (its
  rows then come an iteration sooner). A search after the first works out no pose at a
  sample where the change of the splines since the last cannot bring any bone within 1 mm
  of an object (:func:`_search`, :func:`_reach`): it finds the same points, tested. The
  answer's rows come with companions beside the held ones (:func:`_with_companions`).

Only fixed objects and the multiplier view (up to :data:`~ocp_hand.ocp.kernel.MAX_KNOTS`
key frames); the contact knots' pins and rate rows come from the caller."""

from __future__ import annotations

from math import cos, inf, sin, sqrt
from typing import Any

import numpy as np

from ..spline import TIME_SCALE_S
from ..tolerances import (
    BESIDE_MIN_S,
    EARLY_SEARCH_STEP_RAD,
    JOINT_SAME_S,
    REFINE_BELOW_MM,
    ROW_SCALE,
    SEARCH_SAMPLES,
    TIME_BRENT_ITERATIONS,
    TIME_TOL_S,
    TIP_TOL_MM,
    TRACK_BRACKETS,
    TRACK_COMPANION_S,
    TRACK_EPS_S,
    TRACK_ITERATIONS,
    TRACK_MERGE_S,
    TRACK_NEWTON_STEPS,
)
from ._jit import _jit, _jit_inline
from .args import BoundArgs, FingerArgs, KeyRows, ObjectArgs, SplineTables
from .bones import _pose_points
from .capsules import _INV_PHI, _closed_place, _convex_depth, _sdf_gradient
from .curvature import (
    Curvature,
    curve_columns,
    curved_minimum,
    no_curvature,
    uncurve_columns,
    woodbury,
)
from .kinematics import _Q, _T, _chain, tip_work
from .linalg import _band_solve
from .qp import solve_qp
from .rows import (
    CONVERGED,
    JOINT,
    MAX_ITER,
    NOT_FINITE,
    NX,
    OBJECT_ROW,
    ORDER,
    RATE_ROW,
    RHS,
    SEG,
    SIDE,
    TAU,
    XF,
    XI,
    _fill_columns,
    _fill_value_columns,
    _grow,
    _scatter_row,
    _set_linear_row,
    spline_pose,
)
from .sqp import _keep_active, _linearise_tips, _report, _row_table, _take_step
from .stagewise import stage_work

ROUNDS_LEFT = 6
"""Status: the object rows did not settle in the rounds given."""

_GOLDEN_PART = 1.0 - _INV_PHI
"""A golden-section step's part of the larger side of the bracket."""


@_jit_inline
def _pose_at(scene: ObjectArgs, o: int, t_s: float, rot: np.ndarray, cen: np.ndarray) -> None:
    """Object ``o``'s rotation (3, 3) and centre (3,) [mm] at time ``t_s`` [s], written
    into ``rot[o]`` and ``cen[o]`` (``rot`` (O, 3, 3), ``cen`` (O, 3)): its fixed pose, or
    where its path has it (as :meth:`ocp_hand.objects.scene.ObjectPath.at`: the centre's
    cubic spline, the key frame's rotation turned by the rotation vector's spline, held
    outside the path). Element by element and on scalars: a view costs a reference count
    each time, and an array made here a call (whose caller then counts a reference for
    each of its arrays)."""
    if not scene.moves[o]:
        for r in range(3):
            cen[o, r] = scene.centre[o, r]
            for c in range(3):
                rot[o, r, c] = scene.rot[o, r, c]
        return
    n = scene.path_n[o]
    x = scene.path_x[o]
    t = min(max(t_s, x[0]), x[n - 1])
    i = 0
    while i < n - 2 and x[i + 1] <= t:
        i += 1
    dt = t - x[i]
    pc, rc = scene.pos_c[o], scene.rot_c[o]
    for r in range(3):
        cen[o, r] = ((pc[0, i, r] * dt + pc[1, i, r]) * dt + pc[2, i, r]) * dt + pc[3, i, r]
    kx = ((rc[0, i, 0] * dt + rc[1, i, 0]) * dt + rc[2, i, 0]) * dt + rc[3, i, 0]
    ky = ((rc[0, i, 1] * dt + rc[1, i, 1]) * dt + rc[2, i, 1]) * dt + rc[3, i, 1]
    kz = ((rc[0, i, 2] * dt + rc[1, i, 2]) * dt + rc[2, i, 2]) * dt + rc[3, i, 2]
    th = sqrt(kx * kx + ky * ky + kz * kz)
    a = 1.0 if th < 1e-8 else sin(th) / th  # Rodrigues: I + a K + b K^2
    b = 0.5 if th < 1e-8 else (1.0 - cos(th)) / (th * th)
    e00, e11, e22 = (
        1.0 - b * (ky * ky + kz * kz),
        1.0 - b * (kx * kx + kz * kz),
        1.0 - b * (kx * kx + ky * ky),
    )
    e01, e10 = -a * kz + b * kx * ky, a * kz + b * kx * ky
    e02, e20 = a * ky + b * kx * kz, -a * ky + b * kx * kz
    e12, e21 = -a * kx + b * ky * kz, a * kx + b * ky * kz
    key = scene.rot_key[o, i]
    for r in range(3):
        k0, k1, k2 = key[r, 0], key[r, 1], key[r, 2]
        rot[o, r, 0] = k0 * e00 + k1 * e10 + k2 * e20
        rot[o, r, 1] = k0 * e01 + k1 * e11 + k2 * e21
        rot[o, r, 2] = k0 * e02 + k1 * e12 + k2 * e22


@_jit
def _in_object_frame(
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
    r00: float,
    r01: float,
    r02: float,
    r10: float,
    r11: float,
    r12: float,
    r20: float,
    r21: float,
    r22: float,
    cx: float,
    cy: float,
    cz: float,
) -> tuple[float, float, float, float, float, float]:
    """A segment from ``a`` to ``b`` [mm] in the frame of an object at the rotation ``r``
    (its rows) and centre ``c`` [mm]: its start and its direction there [mm]."""
    ux, uy, uz = ax - cx, ay - cy, az - cz
    vx, vy, vz = bx - cx, by - cy, bz - cz
    lax = ux * r00 + uy * r10 + uz * r20
    lay = ux * r01 + uy * r11 + uz * r21
    laz = ux * r02 + uy * r12 + uz * r22
    lbx = vx * r00 + vy * r10 + vz * r20
    lby = vx * r01 + vy * r11 + vz * r21
    lbz = vx * r02 + vy * r12 + vz * r22
    return lax, lay, laz, lbx - lax, lby - lay, lbz - laz


@_jit_inline
def _bone_in_frame(
    pts: np.ndarray, b: int, rot: np.ndarray, cen: np.ndarray, o: int
) -> tuple[float, float, float, float, float, float]:
    """Bone ``b`` (``pts[b]`` to ``pts[b + 1]``) in object ``o``'s frame (``rot[o]``,
    ``cen[o]``, as :func:`_segment_depth` takes them): :func:`_in_object_frame`."""
    return _in_object_frame(
        pts[b, 0], pts[b, 1], pts[b, 2], pts[b + 1, 0], pts[b + 1, 1], pts[b + 1, 2],
        rot[o, 0, 0], rot[o, 0, 1], rot[o, 0, 2], rot[o, 1, 0], rot[o, 1, 1], rot[o, 1, 2],
        rot[o, 2, 0], rot[o, 2, 1], rot[o, 2, 2], cen[o, 0], cen[o, 1], cen[o, 2],
    )  # fmt: skip


@_jit_inline
def _segment_depth(
    pts: np.ndarray,
    b: int,
    rot: np.ndarray,
    cen: np.ndarray,
    o: int,
    kind: int,
    prm: np.ndarray,
    radius: float,
    settings: np.ndarray,
) -> tuple[float, float]:
    """Bone ``b``'s capsule (its ends ``pts[b]``, ``pts[b + 1]``, its ``radius`` [mm])
    against object ``o`` (its shape ``kind``, its row of the dimensions ``prm`` (O, 3)) at
    the pose ``rot[o]``, ``cen[o]`` (``rot`` (O, 3, 3), ``cen`` (O, 3), as
    :func:`_pose_at` leaves them): the signed distance [mm] and the place
    along the bone of its deepest point. The arrays it takes, not the scene: every array
    of a named tuple passed in costs a reference count (measured in the search's sample
    loop: 450 against 310 us)."""
    ax, ay, az, dx, dy, dz = _bone_in_frame(pts, b, rot, cen, o)
    s, dist = _closed_place(kind, prm[o, 0], prm[o, 1], prm[o, 2], ax, ay, az, dx, dy, dz)
    if not s == s:
        dist, s = _convex_depth(kind, prm[o], settings, (ax, ay, az, dx, dy, dz))
    return dist - radius, s


@_jit
def _pose_arrays(finger: FingerArgs) -> tuple[Any, ...]:
    """The finger's fields that :func:`~.rows.spline_pose` and :func:`~.bones._pose_points`
    take (free joints, fixed angles, coupling, its pair; axes, signs, offsets, base, tip
    offset), out of the named tuple once, for :func:`_bone_depth_at`'s callers."""
    return (finger.free, finger.fixed_q, finger.couple, finger.pair[0], finger.pair[1],
            finger.axes, finger.signs, finger.offsets, finger.base, finger.tip_offset)  # fmt: skip


@_jit_inline
def _bone_depth_at(
    z: np.ndarray,
    t_s: float,
    ts: np.ndarray,
    h: np.ndarray,
    free: np.ndarray,
    fixed_q: np.ndarray,
    couple: float,
    pip: int,
    dip: int,
    unit: np.ndarray,
    axes: np.ndarray,
    signs: np.ndarray,
    offsets: np.ndarray,
    base: np.ndarray,
    tip_offset: np.ndarray,
    owned: np.ndarray,
    row: np.ndarray,
    q: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    pts: np.ndarray,
    b: int,
    rot: np.ndarray,
    cen: np.ndarray,
    o: int,
    kind: int,
    prm: np.ndarray,
    radius: float,
    settings: np.ndarray,
) -> tuple[float, float]:
    """Bone ``b``'s signed distance to object ``o`` [mm] and its place, at time ``t_s`` [s]
    of the splines ``z`` (the bones' ends into ``pts``, by :func:`~.rows.spline_pose` and
    :func:`~.bones._pose_points`; the object at ``rot[o]``, ``cen[o]``). Inlined into
    :func:`_worst_time`'s steps; the finger's and the scene's arrays one by one, not their
    named tuples: a function inlined with a named tuple counts a reference for each of its
    arrays (see :mod:`~ocp_hand.ocp.kernel._jit`)."""
    spline_pose(z, ts, h, t_s, free, fixed_q, couple, pip, dip, unit, row, q)
    _pose_points(q, axes, signs, offsets, base, tip_offset, owned, R, p, pts)
    return _segment_depth(pts, b, rot, cen, o, kind, prm, radius, settings)


@_jit
def _worst_time(
    z: np.ndarray,
    lo: float,
    x: float,
    hi: float,
    fx: float,
    o: int,
    b: int,
    ts: np.ndarray,
    h: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    unit: np.ndarray,
    row: np.ndarray,
    q: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    pts: np.ndarray,
    rot: np.ndarray,
    cen: np.ndarray,
) -> tuple[float, float, float]:
    """Bone ``b``'s worst time [s] in object ``o`` in the bracket ``lo <= x <= hi``, its
    signed distance there ``fx`` [mm] no more than at the ends, by Brent's method (golden
    section and parabolic steps, as :func:`scipy.optimize.brent`) to
    :data:`~ocp_hand.ocp.tolerances.TIME_TOL_S`: the time, its signed distance [mm] and
    its place along the bone. Where ``x`` is an end of the bracket (a knot's sample) and
    the distance one step of that tolerance inside is higher, ``x`` is the answer with no
    steps: Brent's method steps at least that far from its best point, and on a bracket
    where the distance has one minimum (what the method takes) every such step is higher,
    so it would answer ``x`` too."""
    free, fixed_q, couple, pip, dip, axes, signs, offsets, base, tip_offset = _pose_arrays(finger)
    owned, moving = scene.owned, scene.moves[o]
    kind, prm, radius, settings = scene.kind[o], scene.prm, scene.radii[b], scene.settings
    a, c = lo, hi
    w, v, fw, fv = x, x, fx, fx
    step, last = 0.0, 0.0
    steps = TIME_BRENT_ITERATIONS
    if x == lo or x == hi:  # a sample at the bracket's end: is it lower just inside?
        u = x + TIME_TOL_S if x == lo else x - TIME_TOL_S
        if moving:
            _pose_at(scene, o, u, rot, cen)
        fu = _bone_depth_at(z, u, ts, h, free, fixed_q, couple, pip, dip, unit, axes, signs,
                            offsets, base, tip_offset, owned, row, q, R, p, pts, b, rot, cen, o,
                            kind, prm, radius, settings)[0]  # fmt: skip
        if fu > fx:
            steps = 0
    for _ in range(steps):
        mid = 0.5 * (a + c)
        if abs(x - mid) <= 2 * TIME_TOL_S - 0.5 * (c - a):
            break
        parabolic = False
        if abs(last) > TIME_TOL_S:
            r1 = (x - w) * (fx - fv)
            r2 = (x - v) * (fx - fw)
            num = (x - v) * r2 - (x - w) * r1
            den = 2.0 * (r2 - r1)
            if den > 0:
                num = -num
            den = abs(den)
            if den * (a - x) < num < den * (c - x) and abs(num) < abs(0.5 * den * last):
                last, step = step, num / den
                parabolic = True
                u = x + step
                if u - a < 2 * TIME_TOL_S or c - u < 2 * TIME_TOL_S:
                    step = TIME_TOL_S if mid >= x else -TIME_TOL_S
        if not parabolic:
            last = (a - x) if x >= mid else (c - x)
            step = _GOLDEN_PART * last
        if abs(step) < TIME_TOL_S:
            u = x + (TIME_TOL_S if step >= 0 else -TIME_TOL_S)
        else:
            u = x + step
        if moving:
            _pose_at(scene, o, u, rot, cen)
        fu = _bone_depth_at(z, u, ts, h, free, fixed_q, couple, pip, dip, unit, axes, signs,
                            offsets, base, tip_offset, owned, row, q, R, p, pts, b, rot, cen, o,
                            kind, prm, radius, settings)[0]  # fmt: skip
        if fu <= fx:
            if u >= x:
                a = x
            else:
                c = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                c = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    if moving:
        _pose_at(scene, o, x, rot, cen)
    d, s = _bone_depth_at(z, x, ts, h, free, fixed_q, couple, pip, dip, unit, axes, signs,
                          offsets, base, tip_offset, owned, row, q, R, p, pts, b, rot, cen, o,
                          kind, prm, radius, settings)  # fmt: skip
    return x, d, s


@_jit
def object_search(
    z: np.ndarray,
    knot_s: np.ndarray,
    ts: np.ndarray,
    h: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    unit: np.ndarray,
    tol_mm: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every (time [s]; object, bone; place; depth [mm]) where a bone is deeper than
    ``tol_mm`` at its worst point in a knot interval (what
    :func:`ocp_hand.ocp.objects.violations` gives): the bones' distances at
    :data:`~ocp_hand.ocp.tolerances.SEARCH_SAMPLES` times an interval, each local minimum
    below :data:`~ocp_hand.ocp.tolerances.REFINE_BELOW_MM` refined in time between its
    neighbours (:func:`_worst_time`), the shallower of two at one joint left out."""
    v = np.empty((scene.kind.size, knot_s.size - 1, SEARCH_SAMPLES + 1, scene.radii.size))
    nq = finger.fixed_q.size
    return _search(z, knot_s, ts, h, finger, scene, unit, tol_mm, v, np.zeros(z.size),
                   np.zeros((nq, scene.radii.size + 1)), False)  # fmt: skip


@_jit
def _reach(finger: FingerArgs, owned: np.ndarray) -> np.ndarray:
    """How far (nq, S + 1) [mm] each bone end (``owned``'s joints, then the tip) can be
    from each joint's pivot in any pose: the lengths of the links between them, summed (0
    for an end the joint does not move). A change of ``dq`` [rad] in the angles moves an
    end by ``sum_i |dq_i| reach[i]`` at most (each joint's turn moves it along an arc of
    that radius or less)."""
    nq = finger.fixed_q.size
    n_end = owned.size + 1
    length = np.zeros(nq + 1)  # length[m]: |offsets[m]|, then the tip's offset
    for m in range(nq):
        length[m] = sqrt(finger.offsets[m, 0] ** 2 + finger.offsets[m, 1] ** 2
                         + finger.offsets[m, 2] ** 2)  # fmt: skip
    length[nq] = sqrt(finger.tip_offset[0] ** 2 + finger.tip_offset[1] ** 2
                      + finger.tip_offset[2] ** 2)  # fmt: skip
    out = np.zeros((nq, n_end))
    for e in range(n_end):
        last = owned[e] if e < owned.size else nq  # the end is at joint owned[e], or the tip
        for i in range(min(last, nq)):
            r = 0.0
            for m in range(i + 1, last + 1):
                r += length[m]
            out[i, e] = r * abs(finger.signs[i])
    return out


@_jit_inline
def _bone_shifts(dq: np.ndarray, reach: np.ndarray, move: np.ndarray, shift: np.ndarray) -> None:
    """``shift`` (S,): how far [mm] each bone's capsule can move when the angles change by
    ``dq`` (n_joints,) [rad], the farther of its two ends (``move`` (S + 1,), each end's
    ``sum_i |dq_i| reach[i]``, :func:`_reach`): its signed distance to any object changes
    by no more (each point of the bone moves by an affine mix of its ends' moves)."""
    for e in range(move.size):
        m = 0.0
        for j in range(dq.size):
            m += abs(dq[j]) * reach[j, e]
        move[e] = m
    for b in range(shift.size):
        shift[b] = max(move[b], move[b + 1])


@_jit
def _search(
    z: np.ndarray,
    knot_s: np.ndarray,
    ts: np.ndarray,
    h: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    unit: np.ndarray,
    tol_mm: float,
    v: np.ndarray,
    dz: np.ndarray,
    reach: np.ndarray,
    since: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`object_search`, each sample's distances left in ``v`` (O, K - 1, S + 1, B)
    [mm]. With ``since``, ``v`` holds them (or lower bounds of them) at ``z - dz``, and a
    bone the change cannot bring within
    :data:`~ocp_hand.ocp.tolerances.REFINE_BELOW_MM` of an object at a sample (its ends move
    by ``sum_i |dq_i| reach[i]`` at most, :func:`_reach`, ``dq`` the change of the angles
    there; the distance is 1-Lipschitz in them) keeps its bound less that, with no pose or
    distance worked out: such a sample is no local minimum below that threshold either
    way, and its neighbours compare with it as with its distance, so the points found are
    the same."""
    K = knot_s.size
    n_obj = scene.kind.size
    n_bone = scene.radii.size
    N = SEARCH_SAMPLES
    nq = finger.fixed_q.size
    row, q = np.zeros(6), np.zeros(nq)
    R, p, pts = np.zeros((3, 3)), np.zeros(3), np.zeros((n_bone + 1, 3))
    rot, cen = scene.rot.copy(), scene.centre.copy()
    dq, no_fixed, move = np.zeros(nq), np.zeros(nq), np.zeros(n_bone + 1)
    shift = np.zeros(n_bone)
    tt = np.empty((K - 1, N + 1))
    kinds, prm, radii, settings = scene.kind, scene.prm, scene.radii, scene.settings
    moves, owned = scene.moves, scene.owned
    free, fixed_q, couple, pip, dip, axes, signs, offsets, base, tip_offset = _pose_arrays(finger)
    for i in range(K - 1):
        for k in range(N + 1):
            t = knot_s[i] + (knot_s[i + 1] - knot_s[i]) * (k / N)
            tt[i, k] = t
            if since:
                spline_pose(dz, ts, h, t, free, no_fixed, couple, pip, dip, unit, row, dq)
                _bone_shifts(dq, reach, move, shift)
                far = True
                for b in range(n_bone):
                    for o in range(n_obj):
                        if not v[o, i, k, b] - shift[b] >= REFINE_BELOW_MM:
                            far = False
                if far:
                    for o in range(n_obj):
                        for b in range(n_bone):
                            v[o, i, k, b] -= shift[b]
                    continue
            spline_pose(z, ts, h, t, free, fixed_q, couple, pip, dip, unit, row, q)
            _pose_points(q, axes, signs, offsets, base, tip_offset, owned, R, p, pts)
            for o in range(n_obj):
                if moves[o]:  # a fixed one stays where rot and cen have it
                    _pose_at(scene, o, t, rot, cen)
                r00, r01, r02 = rot[o, 0, 0], rot[o, 0, 1], rot[o, 0, 2]
                r10, r11, r12 = rot[o, 1, 0], rot[o, 1, 1], rot[o, 1, 2]
                r20, r21, r22 = rot[o, 2, 0], rot[o, 2, 1], rot[o, 2, 2]
                cx, cy, cz = cen[o, 0], cen[o, 1], cen[o, 2]
                for b in range(n_bone):
                    if since and v[o, i, k, b] - shift[b] >= REFINE_BELOW_MM:
                        v[o, i, k, b] -= shift[b]
                    else:  # the closed form on scalars (no array passed: no counts)
                        ax, ay, az, ex, ey, ez = _in_object_frame(
                            pts[b, 0], pts[b, 1], pts[b, 2], pts[b + 1, 0], pts[b + 1, 1],
                            pts[b + 1, 2], r00, r01, r02, r10, r11, r12, r20, r21, r22, cx, cy, cz,
                        )  # fmt: skip
                        s, dist = _closed_place(kinds[o], prm[o, 0], prm[o, 1], prm[o, 2], ax,
                                                ay, az, ex, ey, ez)  # fmt: skip
                        if not s == s:
                            seg = (ax, ay, az, ex, ey, ez)
                            dist = _convex_depth(kinds[o], prm[o], settings, seg)[0]
                        v[o, i, k, b] = dist - radii[b]
    cap = n_obj * (K - 1) * (N + 1) * n_bone
    f_t, f_d, f_s = np.empty(cap), np.empty(cap), np.empty(cap)
    f_i = np.empty((cap, 2), dtype=np.int64)
    m = 0
    for o in range(n_obj):
        for i in range(K - 1):
            for k in range(N + 1):
                for b in range(n_bone):
                    val = v[o, i, k, b]
                    if not val < REFINE_BELOW_MM:
                        continue
                    if k > 0 and not val <= v[o, i, k - 1, b]:
                        continue
                    if k < N and not val <= v[o, i, k + 1, b]:
                        continue
                    lo, hi = tt[i, max(k - 1, 0)], tt[i, min(k + 1, N)]
                    best_t, best_d, best_s = _worst_time(z, lo, tt[i, k], hi, val, o, b, ts,
                                                         h, finger, scene, unit, row, q, R, p,
                                                         pts, rot, cen)  # fmt: skip
                    if best_d < -tol_mm:
                        f_t[m], f_d[m], f_s[m] = best_t, -best_d, best_s
                        f_i[m, 0], f_i[m, 1] = o, b
                        m += 1
    keep = np.ones(m, dtype=np.bool_)
    for i in range(m):  # one worst point at a joint: the deeper one's row implies the other's
        for j in range(m):
            if (f_i[i, 0] == f_i[j, 0] and f_i[j, 1] == f_i[i, 1] + 1 and f_s[i] >= 1.0 - 1e-12
                    and f_s[j] <= 1e-12 and abs(f_t[i] - f_t[j]) <= JOINT_SAME_S):  # fmt: skip
                keep[j if f_d[i] >= f_d[j] else i] = False
    n = 0
    for i in range(m):
        if keep[i]:
            f_t[n], f_s[n], f_d[n] = f_t[i], f_s[i], f_d[i]
            f_i[n] = f_i[i]
            n += 1
    return f_t[:n].copy(), f_i[:n].copy(), f_s[:n].copy(), f_d[:n].copy()


@_jit
def _add_rows(
    ot: np.ndarray,
    oi: np.ndarray,
    os: np.ndarray,
    oact: np.ndarray,
    n_obj: int,
    f_t: np.ndarray,
    f_i: np.ndarray,
    f_s: np.ndarray,
    beside: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """The rows found (``f_*``) added to the object rows (grown as needed), with ``beside``
    the rows halfway to the nearest row of the same bone and object on both sides of each,
    as :meth:`ocp_hand.ocp.objects.ObjectRows.add_beside` (the exchange's rounds once its
    rows no longer track their touches). Returns the rows and their count."""
    need = n_obj + 3 * f_t.size
    if need > ot.size:
        cap = max(need, 2 * ot.size)
        ot2, os2 = np.zeros(cap), np.zeros(cap)
        oi2 = np.zeros((cap, 2), dtype=np.int64)
        oact2 = np.zeros(cap, dtype=np.bool_)
        ot2[:n_obj], os2[:n_obj], oi2[:n_obj], oact2[:n_obj] = (
            ot[:n_obj], os[:n_obj], oi[:n_obj], oact[:n_obj],
        )  # fmt: skip
        ot, oi, os, oact = ot2, oi2, os2, oact2
    for f in range(f_t.size):
        t = f_t[f]
        gap = inf
        for r in range(n_obj):
            if oi[r, 0] == f_i[f, 0] and oi[r, 1] == f_i[f, 1]:
                gap = min(gap, abs(ot[r] - t))
        half = gap / 2
        n_add = 3 if (beside and gap < inf and half > BESIDE_MIN_S) else 1
        for a in range(n_add):
            ot[n_obj] = t if a == 0 else (t - half if a == 1 else t + half)
            oi[n_obj, 0], oi[n_obj, 1] = f_i[f, 0], f_i[f, 1]
            os[n_obj] = f_s[f]
            oact[n_obj] = False
            n_obj += 1
    return ot, oi, os, oact, n_obj


@_jit
def _point_gradient(
    work: np.ndarray,
    nq: int,
    o: int,
    b: int,
    s: float,
    scene: ObjectArgs,
    rot: np.ndarray,
    cen: np.ndarray,
    full: np.ndarray,
) -> float:
    """Bone ``b``'s capsule against object ``o`` at its point at place ``s``, at the pose
    whose chain :func:`~.kinematics._chain` left in ``work``: its signed distance [mm], and
    ``full`` (n_joints,) its derivative in each joint's angle [mm/rad] (the object at
    ``rot``, ``cen``; the shape's
    closed-form gradient dotted with each end's motion ``w_i x (end - p_i)``, weighted by
    the place). On scalars: no array made, no call."""
    pos0 = _Q + nq
    ax0 = pos0 + 3 * nq
    owned = scene.owned
    ja = owned[b]
    jb = owned[b + 1] if b + 1 < owned.size else nq
    ax, ay, az = work[pos0 + 3 * ja], work[pos0 + 3 * ja + 1], work[pos0 + 3 * ja + 2]
    if jb < nq:
        bx, by, bz = work[pos0 + 3 * jb], work[pos0 + 3 * jb + 1], work[pos0 + 3 * jb + 2]
    else:
        bx, by, bz = work[_T], work[_T + 1], work[_T + 2]
    px, py, pz = (
        ax + s * (bx - ax) - cen[0],
        ay + s * (by - ay) - cen[1],
        az + s * (bz - az) - cen[2],
    )
    lx = px * rot[0, 0] + py * rot[1, 0] + pz * rot[2, 0]
    ly = px * rot[0, 1] + py * rot[1, 1] + pz * rot[2, 1]
    lz = px * rot[0, 2] + py * rot[1, 2] + pz * rot[2, 2]
    prm = scene.prm
    dist, gx, gy, gz = _sdf_gradient(scene.kind[o], prm[o, 0], prm[o, 1], prm[o, 2], lx, ly, lz)
    wx = rot[0, 0] * gx + rot[0, 1] * gy + rot[0, 2] * gz
    wy = rot[1, 0] * gx + rot[1, 1] * gy + rot[1, 2] * gz
    wz = rot[2, 0] * gx + rot[2, 1] * gy + rot[2, 2] * gz
    for i in range(nq):  # each end moved by w_i x (end - p_i), weighted by the place
        full[i] = 0.0
        a0, a1, a2 = work[ax0 + 3 * i], work[ax0 + 3 * i + 1], work[ax0 + 3 * i + 2]
        ox, oy, oz = work[pos0 + 3 * i], work[pos0 + 3 * i + 1], work[pos0 + 3 * i + 2]
        for end in range(2):
            if (end == 0 and i >= ja) or (end == 1 and i >= jb):
                continue
            ex, ey, ez = (ax, ay, az) if end == 0 else (bx, by, bz)
            wgt = 1.0 - s if end == 0 else s
            dx, dy, dz = ex - ox, ey - oy, ez - oz
            cx, cy, cz = a1 * dz - a2 * dy, a2 * dx - a0 * dz, a0 * dy - a1 * dx
            full[i] += wgt * (wx * cx + wy * cy + wz * cz)
    return dist - scene.radii[b]


@_jit
def pose_distances(
    q: np.ndarray, finger: FingerArgs, scene: ObjectArgs
) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's capsule against each object at the pose ``q`` (n_joints,) [rad]: the
    signed distance (O, S) [mm] and its derivative in each joint's angle (O, S, n_joints)
    [mm/rad], the deepest point's place along the bone held (at a minimum over the bone
    its own derivative is zero), as the key frames' moves ask for them; every object at
    ``rot``, ``centre`` (a moving one where the caller placed it)."""
    nq = finger.axes.size
    nj = finger.free.size
    D = finger.basis.shape[0]
    n_obj, n_bone = scene.kind.size, scene.radii.size
    work, jac, tip = tip_work(finger), np.zeros((D, nj)), np.zeros(D)
    _chain(q, 0, nj, finger, jac, tip, work)
    pos0 = _Q + nq
    pts = np.empty((n_bone + 1, 3))
    for k in range(n_bone + 1):
        for r in range(3):
            pts[k, r] = work[pos0 + 3 * scene.owned[k] + r] if k < n_bone else work[_T + r]
    dist = np.empty((n_obj, n_bone))
    grad = np.empty((n_obj, n_bone, nq))
    for o in range(n_obj):
        r_o, c_o = scene.rot[o], scene.centre[o]
        for b in range(n_bone):
            s = _segment_depth(pts, b, scene.rot, scene.centre, o, scene.kind[o], scene.prm,
                               scene.radii[b], scene.settings)[1]  # fmt: skip
            dist[o, b] = _point_gradient(work, nq, o, b, s, scene, r_o, c_o, grad[o, b])
    return dist, grad


@_jit
def pose_depths(
    q: np.ndarray, finger: FingerArgs, scene: ObjectArgs
) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's capsule against each object at the poses ``q`` (n, n_joints) [rad]:
    the signed distances (O, n, S) [mm] and the places along the bones of their deepest
    points (as :func:`ocp_hand.objects.scene.object_distances`), every object at ``rot``,
    ``centre``."""
    n = q.shape[0]
    n_obj, n_bone = scene.kind.size, scene.radii.size
    R, p, pts = np.zeros((3, 3)), np.zeros(3), np.zeros((n_bone + 1, 3))
    dist = np.empty((n_obj, n, n_bone))
    place = np.empty((n_obj, n, n_bone))
    kinds, prm, radii, settings = scene.kind, scene.prm, scene.radii, scene.settings
    rots, cens = scene.rot, scene.centre
    for i in range(n):
        _pose_points(q[i], finger.axes, finger.signs, finger.offsets, finger.base,
                     finger.tip_offset, scene.owned, R, p, pts)  # fmt: skip
        for o in range(n_obj):
            for b in range(n_bone):
                dist[o, i, b], place[o, i, b] = _segment_depth(
                    pts, b, rots, cens, o, kinds[o], prm, radii[b], settings
                )
    return dist, place


@_jit
def path_depths(
    q_from: np.ndarray, q_to: np.ndarray, samples: int, finger: FingerArgs, scene: ObjectArgs
) -> tuple[np.ndarray, np.ndarray]:
    """How deep [mm] (n,) (0: out of every object) the finger goes into the fixed objects on
    each straight path in joint space from the pose ``q_from[i]`` to ``q_to[i]`` (n,
    n_joints) [rad], at ``samples`` poses evenly along it (as
    :func:`ocp_hand.objects.correct.path_depths`), and the object (n,) it is deepest in
    (where it goes into none, the nearest of the poses worked out). A pose is worked out
    only where the last one worked out does not keep every bone clear of every object up
    to it: along a path each bone end moves by at most ``sum_i |dq_i| reach[i]`` a unit of
    the path (:func:`_reach`), and the signed distance is 1-Lipschitz, so the depth is the
    one every pose gives."""
    n, nq = q_from.shape
    n_obj, n_bone = scene.kind.size, scene.radii.size
    reach = _reach(finger, scene.owned)
    R, p, pts = np.zeros((3, 3)), np.zeros(3), np.zeros((n_bone + 1, 3))
    q = np.zeros(nq)
    last = np.zeros((n_obj, n_bone))
    move, speed = np.zeros(n_bone + 1), np.zeros(n_bone)
    depth = np.zeros(n)
    obj = np.zeros(n, dtype=np.int64)
    kinds, prm, radii, settings = scene.kind, scene.prm, scene.radii, scene.settings
    rots, cens = scene.rot, scene.centre
    for i in range(n):
        _bone_shifts(q_to[i] - q_from[i], reach, move, speed)  # [mm] a unit of the path
        best, best_o, s_last = inf, 0, -1.0
        for k in range(samples):
            s = k / (samples - 1)
            if s_last >= 0.0:
                clear = True
                for o in range(n_obj):
                    for b in range(n_bone):
                        if not last[o, b] - (s - s_last) * speed[b] > 0.0:
                            clear = False
                if clear:
                    continue
            for j in range(nq):
                q[j] = q_from[i, j] + s * (q_to[i, j] - q_from[i, j])
            _pose_points(q, finger.axes, finger.signs, finger.offsets, finger.base,
                         finger.tip_offset, scene.owned, R, p, pts)  # fmt: skip
            for o in range(n_obj):
                for b in range(n_bone):
                    d = _segment_depth(pts, b, rots, cens, o, kinds[o], prm, radii[b],
                                       settings)[0]  # fmt: skip
                    last[o, b] = d
                    if d < best:
                        best, best_o = d, o
            s_last = s
        depth[i] = max(-best, 0.0)
        obj[i] = best_o
    return depth, obj


@_jit
def path_depths_flat(
    q_from: np.ndarray,
    q_to: np.ndarray,
    samples: int,
    finger: tuple[Any, ...],
    scene: tuple[Any, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`path_depths` with the finger and the scene as plain tuples."""
    return path_depths(q_from, q_to, samples, finger_of(finger), scene_of(scene))


@_jit
def finger_of(t: tuple[Any, ...]) -> FingerArgs:
    """The named :class:`~.args.FingerArgs` of its fields as a plain tuple: numba's
    dispatcher types a plain tuple's fields in C and a named tuple's in Python (measured on
    one pose's :func:`pose_depths`: 23 against 3 us a call), so the entry points called a
    key frame at a time take plain tuples and name them inside."""
    return FingerArgs(t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8], t[9], t[10])


@_jit
def scene_of(t: tuple[Any, ...]) -> ObjectArgs:
    """The named :class:`~.args.ObjectArgs` of its fields as a plain tuple (see
    :func:`finger_of`)."""
    return ObjectArgs(t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8], t[9], t[10], t[11],
                      t[12])  # fmt: skip


@_jit
def pose_depths_flat(
    q: np.ndarray, finger: tuple[Any, ...], scene: tuple[Any, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pose_depths` with the finger and the scene as plain tuples."""
    return pose_depths(q, finger_of(finger), scene_of(scene))


@_jit
def pose_distances_flat(
    q: np.ndarray, finger: tuple[Any, ...], scene: tuple[Any, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pose_distances` with the finger and the scene as plain tuples."""
    return pose_distances(q, finger_of(finger), scene_of(scene))


@_jit
def _set_object_row(
    ri: np.ndarray,
    rf: np.ndarray,
    m: int,
    number: int,
    t_s: float,
    o: int,
    b: int,
    s: float,
    z: np.ndarray,
    ts: np.ndarray,
    h: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    unit: np.ndarray,
    row: np.ndarray,
    q: np.ndarray,
    jac: np.ndarray,
    tip: np.ndarray,
    work: np.ndarray,
    full: np.ndarray,
    rot: np.ndarray,
    cen: np.ndarray,
) -> float:
    """Table row ``m``: object row ``number`` (bone ``b`` out of object ``o`` at time
    ``t_s`` [s], its point at place ``s``) linearised at ``z``, ``-grad . q(z) <= g(z_now) -
    grad . q(z_now)`` (``g`` in metres) over its segment's unknowns of every joint (``rot``
    (O, 3, 3), ``cen`` (O, 3): scratch for where the objects are then). Returns ``g(z_now)``
    [mm]. Makes no array and calls nothing it does not inline: called a row an iteration,
    it then counts no references."""
    nq = finger.axes.size
    nj = finger.free.size
    B = 3 * nj
    seg = spline_pose(
        z, ts, h, t_s, finger.free, finger.fixed_q, finger.couple, finger.pair[0],
        finger.pair[1], unit, row, q,
    )  # fmt: skip
    _chain(q, 0, nj, finger, jac, tip, work)
    _pose_at(scene, o, t_s, rot, cen)
    value = _point_gradient(work, nq, o, b, s, scene, rot[o], cen[o], full)
    coupled = finger.couple == finger.couple
    rhs = ROW_SCALE * value
    for j in range(nj):
        gj = full[finger.free[j]]
        if coupled and finger.free[j] == finger.pair[0]:
            gj += finger.couple * full[finger.pair[1]]
        gj *= ROW_SCALE
        for d in range(6):
            u = (seg + d // 3) * B + 3 * j + d % 3
            coef = -gj * row[d]
            if j == 0:
                ri[m, d] = u
                rf[m, d] = coef
            else:
                ri[m, XI + 6 * (j - 1) + d] = u
                rf[m, XF + 6 * (j - 1) + d] = coef
            rhs += coef * z[u]
    ri[m, SEG] = seg
    ri[m, JOINT] = number
    ri[m, ORDER] = OBJECT_ROW
    ri[m, SIDE] = 0
    ri[m, NX] = 6 * (nj - 1)
    rf[m, RHS] = rhs
    rf[m, TAU] = t_s
    return value


@_jit
def _row_depth(
    z: np.ndarray,
    t_s: float,
    o: int,
    b: int,
    ts: np.ndarray,
    h: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    unit: np.ndarray,
    row: np.ndarray,
    q: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    pts: np.ndarray,
    rot: np.ndarray,
    cen: np.ndarray,
) -> tuple[float, float]:
    """Bone ``b``'s signed distance to object ``o`` [mm] and its place, at time ``t_s`` [s]
    of the splines ``z`` (the object placed where it is then)."""
    if scene.moves[o]:
        _pose_at(scene, o, t_s, rot, cen)
    return _bone_depth_at(z, t_s, ts, h, finger.free, finger.fixed_q, finger.couple,
                          finger.pair[0], finger.pair[1], unit, finger.axes, finger.signs,
                          finger.offsets, finger.base, finger.tip_offset, scene.owned, row, q,
                          R, p, pts, b, rot, cen, o, scene.kind[o], scene.prm, scene.radii[b],
                          scene.settings)  # fmt: skip


@_jit
def _track_rows(
    z: np.ndarray,
    ot: np.ndarray,
    oi: np.ndarray,
    os: np.ndarray,
    oact: np.ndarray,
    lam: np.ndarray,
    n_obj: int,
    ts: np.ndarray,
    h: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    unit: np.ndarray,
    row: np.ndarray,
    q: np.ndarray,
    jac: np.ndarray,
    tip: np.ndarray,
    work: np.ndarray,
    full: np.ndarray,
    lb: np.ndarray,
    ri: np.ndarray,
    ne: int,
    n_rows: int,
) -> tuple[Curvature, int]:
    """The object rows the last QP held (multiplier ``lam[r] > 0``) moved to their touches
    at the splines ``z``, and the curvature they add to the next QP's Hessian.

    A held row moves to its bone's least distance in time near it (Newton's steps,
    :data:`~ocp_hand.ocp.tolerances.TRACK_NEWTON_STEPS`; Brent's method,
    :func:`_worst_time`, bracket by bracket where they would step more than a sample
    spacing or at the clip's ends), and to the place along the bone there: the row then
    stands for the least distance near it, whose gradient is the row's (the touch's time
    and place are where the distance is least). Its second-order change as the touch moves with the
    splines is ``- d_zt d_zt' / d_tt`` (``d_zt`` the row's change in time, ``d_tt`` the
    distance's second derivative, central differences over
    :data:`~ocp_hand.ocp.tolerances.TRACK_EPS_S`); times the multiplier, it is the
    Hessian's term (:mod:`~.curvature`). Without it the QP takes the row for one at a fixed
    time, and the next touch falls beside it, a round of the exchange each.

    Two held rows of one bone and object within
    :data:`~ocp_hand.ocp.tolerances.TRACK_MERGE_S` are one (their multipliers summed);
    a row not held within a sample spacing of a held one of its bone and object is
    dropped (the held one stands for the least distance there); the table's object rows
    ``ne`` .. ``n_rows`` (``ri``) are renumbered to match. Returns the curvature and the
    rows' count."""
    K = ts.size
    n = z.size
    t_first, t_last = ts[0] * TIME_SCALE_S, ts[K - 1] * TIME_SCALE_S
    R, p, pts = np.zeros((3, 3)), np.zeros(3), np.zeros((scene.radii.size + 1, 3))
    rot, cen = scene.rot.copy(), scene.centre.copy()
    spacing = np.empty(n_obj)
    for r in range(n_obj):
        t = ot[r]
        seg = min(max(np.searchsorted(ts, t / TIME_SCALE_S, side="right") - 1, 0), K - 2)
        spacing[r] = h[seg] * TIME_SCALE_S / SEARCH_SAMPLES
        if lam[r] <= 0.0:
            continue
        o, b = oi[r, 0], oi[r, 1]
        e = TRACK_EPS_S
        newton = True  # Newton's steps on the distance's central differences in time
        for _ in range(TRACK_NEWTON_STEPS):
            if t - e < t_first or t + e > t_last:
                newton = False
                break
            d0 = _row_depth(z, t, o, b, ts, h, finger, scene, unit, row, q, R, p, pts, rot,
                            cen)[0]  # fmt: skip
            dm = _row_depth(z, t - e, o, b, ts, h, finger, scene, unit, row, q, R, p, pts, rot,
                            cen)[0]  # fmt: skip
            dp = _row_depth(z, t + e, o, b, ts, h, finger, scene, unit, row, q, R, p, pts, rot,
                            cen)[0]  # fmt: skip
            bend = dp - 2.0 * d0 + dm
            step = -e * (dp - dm) / (2.0 * bend) if bend > 0.0 else inf
            if not abs(step) <= spacing[r]:
                newton = False
                break
            t += step
            if abs(step) <= TIME_TOL_S:
                break
        if not t_first <= t <= t_last:  # the last step left the clip
            newton = False
        if not newton:  # far from its touch, or at an end: Brent's method, bracket by bracket
            t = ot[r]
            fx = _row_depth(z, t, o, b, ts, h, finger, scene, unit, row, q, R, p, pts, rot,
                            cen)[0]  # fmt: skip
            for _ in range(TRACK_BRACKETS):
                lo, hi = max(t - spacing[r], t_first), min(t + spacing[r], t_last)
                x, fx, _ = _worst_time(z, lo, t, hi, fx, o, b, ts, h, finger, scene, unit, row,
                                       q, R, p, pts, rot, cen)  # fmt: skip
                at_end = (x - lo < 2 * TIME_TOL_S and lo > t_first) or (
                    hi - x < 2 * TIME_TOL_S and hi < t_last
                )
                t = x
                if not at_end:
                    break
        ot[r] = t
        os[r] = _row_depth(z, t, o, b, ts, h, finger, scene, unit, row, q, R, p, pts, rot,
                           cen)[1]  # fmt: skip
    into = np.arange(n_obj)  # the row each row is one with (itself when kept)
    for r in range(n_obj):
        if into[r] != r:
            continue
        for j in range(r + 1, n_obj):
            if into[j] != j or oi[j, 0] != oi[r, 0] or oi[j, 1] != oi[r, 1]:
                continue
            gap = abs(ot[j] - ot[r])
            if lam[r] > 0.0 and lam[j] > 0.0:
                if gap < TRACK_MERGE_S:
                    into[j] = r
                    lam[r] += lam[j]
            elif lam[r] > 0.0 and gap < spacing[r]:
                into[j] = r
            elif lam[j] > 0.0 and gap < spacing[j]:
                into[r] = j
                break
    m = 0
    for r in range(n_obj):
        if into[r] == r:
            ot[m], os[m], oi[m], oact[m], lam[m] = ot[r], os[r], oi[r], oact[r], lam[r]
            into[r] = m
            m += 1
        else:
            into[r] = -1 - into[r]
    for r in range(n_obj):  # the dropped rows' to their kept rows' new numbers
        j = r
        while into[j] < 0:
            j = -1 - into[j]
        into[r] = into[j]
    for r in range(ne, n_rows):
        if ri[r, ORDER] == OBJECT_ROW:
            ri[r, JOINT] = into[ri[r, JOINT]]
    n_obj = m
    n_held = 0
    for r in range(n_obj):
        if lam[r] > 0.0:
            n_held += 1
    v = np.zeros((max(n_held, 1), n))
    if n_held == 0:
        return no_curvature(n), n_obj
    ri2 = np.zeros((2, XI + 6 * (finger.free.size - 1)), dtype=np.int64)
    rf2 = np.zeros((2, XF + 6 * (finger.free.size - 1)))
    before, after = np.zeros(n), np.zeros(n)
    m = 0
    e = TRACK_EPS_S
    for r in range(n_obj):
        t = ot[r]
        if lam[r] <= 0.0 or t - e < t_first or t + e > t_last:
            continue
        o, b = oi[r, 0], oi[r, 1]
        d0 = _row_depth(z, t, o, b, ts, h, finger, scene, unit, row, q, R, p, pts, rot, cen)[0]
        dm, sm = _row_depth(z, t - e, o, b, ts, h, finger, scene, unit, row, q, R, p, pts, rot,
                            cen)  # fmt: skip
        dp, sp = _row_depth(z, t + e, o, b, ts, h, finger, scene, unit, row, q, R, p, pts, rot,
                            cen)  # fmt: skip
        dtt = (dp - 2.0 * d0 + dm) / (e * e)
        if not dtt > 0.0:
            continue
        _set_object_row(ri2, rf2, 0, r, t - e, o, b, sm, z, ts, h, finger, scene, unit, row, q,
                        jac, tip, work, full, rot, cen)  # fmt: skip
        _set_object_row(ri2, rf2, 1, r, t + e, o, b, sp, z, ts, h, finger, scene, unit, row, q,
                        jac, tip, work, full, rot, cen)  # fmt: skip
        _scatter_row(ri2, rf2, 0, before)
        _scatter_row(ri2, rf2, 1, after)
        c = sqrt(lam[r] / (ROW_SCALE * dtt)) / (2.0 * e)
        for u in range(n):
            v[m, u] = c * (after[u] - before[u])
        m += 1
    if m == 0:
        return no_curvature(n), n_obj
    return woodbury(v, m, lb), n_obj


@_jit
def _with_companions(
    z: np.ndarray,
    ot: np.ndarray,
    oi: np.ndarray,
    os: np.ndarray,
    lam: np.ndarray,
    n_obj: int,
    ts: np.ndarray,
    h: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    unit: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The answer's object rows with, beside each the last QP held, rows
    :data:`~ocp_hand.ocp.tolerances.TRACK_COMPANION_S` before and after it (at the
    bone's least place then). The answer keeps them with room (the held row is at its
    touch, the least distance in time), so it is the answer of the rows with them too;
    but a row alone at a touch holds a bone that slides along the object only to second
    order, and another solver on these rows (IPOPT, within its tolerances) may slide it
    a long way for little objective: the companions hold it to first order."""
    K = ts.size
    t_first, t_last = ts[0] * TIME_SCALE_S, ts[K - 1] * TIME_SCALE_S
    n_held = 0
    for r in range(n_obj):
        if lam[r] > 0.0:
            n_held += 1
    m = n_obj + 2 * n_held
    t2, s2 = np.zeros(m), np.zeros(m)
    i2 = np.zeros((m, 2), dtype=np.int64)
    t2[:n_obj], s2[:n_obj], i2[:n_obj] = ot[:n_obj], os[:n_obj], oi[:n_obj]
    R, p, pts = np.zeros((3, 3)), np.zeros(3), np.zeros((scene.radii.size + 1, 3))
    rot, cen = scene.rot.copy(), scene.centre.copy()
    row, q = np.zeros(6), np.zeros(finger.fixed_q.size)
    m = n_obj
    for r in range(n_obj):
        if not lam[r] > 0.0:
            continue
        for side in (-1.0, 1.0):
            t = ot[r] + side * TRACK_COMPANION_S
            if t < t_first or t > t_last:
                continue
            o, b = oi[r, 0], oi[r, 1]
            t2[m], i2[m, 0], i2[m, 1] = t, o, b
            s2[m] = _row_depth(z, t, o, b, ts, h, finger, scene, unit, row, q, R, p, pts, rot,
                               cen)[1]  # fmt: skip
            m += 1
    return t2, i2, s2, m


@_jit
def linearised_object_rows(
    z: np.ndarray,
    ts: np.ndarray,
    h: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    unit: np.ndarray,
    time_s: np.ndarray,
    obj_bone: np.ndarray,
    place: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The object rows at times ``time_s`` (m,) [s] of (object, bone) ``obj_bone`` (m, 2)
    at places ``place`` (m,) as the SQP linearises them at ``z`` (:func:`_set_object_row`):
    their values [mm] and the row tables (unknowns and coefficients, the right-hand side
    at :data:`~.rows.RHS`)."""
    m = time_s.size
    nj = finger.free.size
    nq = finger.fixed_q.size
    D = finger.basis.shape[0]
    ri = np.zeros((m, XI + 6 * (nj - 1)), dtype=np.int64)
    rf = np.zeros((m, XF + 6 * (nj - 1)))
    values = np.empty(m)
    row, q, work = np.zeros(6), np.zeros(nq), tip_work(finger)
    jac, tip, full = np.zeros((D, nj)), np.zeros(D), np.zeros(nq)
    rot, cen = scene.rot.copy(), scene.centre.copy()
    for i in range(m):
        values[i] = _set_object_row(ri, rf, i, i, time_s[i], obj_bone[i, 0], obj_bone[i, 1],
                                    place[i], z, ts, h, finger, scene, unit, row, q, jac, tip,
                                    work, full, rot, cen)  # fmt: skip
    return values, ri, rf


@_jit
def _split_active(
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    ne: int,
    n_rows: int,
    oact: np.ndarray,
    n_obj: int,
    ract: np.ndarray,
) -> int:
    """The bound rows of table rows ``ne`` .. ``n_rows`` (the last QP's active ones) moved
    to the front, the object and rate rows among them marked active in ``oact`` and
    ``ract`` (the others cleared). Returns the end of the bound rows."""
    for i in range(n_obj):
        oact[i] = False
    for i in range(ract.size):
        ract[i] = False
    m = ne
    for r in range(ne, n_rows):
        code = ri[r, ORDER]
        if code == OBJECT_ROW:
            oact[ri[r, JOINT]] = True
        elif code == RATE_ROW:
            ract[ri[r, JOINT]] = True
        else:
            if m != r:
                ri[m] = ri[r]
                rf[m] = rf[r]
                cols[m] = cols[r]
            m += 1
    return m


@_jit
def _object_region(
    z: np.ndarray,
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    ne: int,
    n_rows: int,
    ot: np.ndarray,
    oi: np.ndarray,
    os: np.ndarray,
    oact: np.ndarray,
    n_obj: int,
    in_i: np.ndarray,
    in_f: np.ndarray,
    ract: np.ndarray,
    ts: np.ndarray,
    h: np.ndarray,
    finger: FingerArgs,
    scene: ObjectArgs,
    unit: np.ndarray,
    lb: np.ndarray,
    row: np.ndarray,
    q: np.ndarray,
    jac: np.ndarray,
    tip: np.ndarray,
    work: np.ndarray,
    full: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """The inequality rows of the next QP: the bound rows active at the last one, then the
    object and rate rows active there (the working set ends here), then the other object
    and rate rows (candidates); the object rows linearised at ``z``, with their columns.
    Returns the tables, the working set's end and the rows."""
    n_b = _split_active(ri, rf, cols, ne, n_rows, oact, n_obj, ract)
    rot, cen = scene.rot.copy(), scene.centre.copy()  # where each object is at a row's time
    need = n_b + n_obj + in_i.shape[0]
    if need > ri.shape[0]:
        ri, rf = _grow(ri, rf, need)
        wider = np.zeros((ri.shape[0], cols.shape[1]))
        wider[:n_b] = cols[:n_b]
        cols = wider
    m = n_b
    n_start = n_b
    for want in (True, False):
        for i in range(n_obj):
            if oact[i] == want:
                _set_object_row(ri, rf, m, i, ot[i], oi[i, 0], oi[i, 1], os[i], z, ts, h, finger,
                                scene, unit, row, q, jac, tip, work, full, rot, cen)  # fmt: skip
                m += 1
        for i in range(in_i.shape[0]):
            if ract[i] == want:
                _set_linear_row(ri, rf, m, in_i[i], in_f[i])
                ri[m, SEG] = 0
                ri[m, JOINT] = i
                ri[m, ORDER] = RATE_ROW
                ri[m, SIDE] = 0
                m += 1
        if want:
            n_start = m
    for r in range(n_b, m):  # the working set's columns now, the candidates' when taken
        ri[r, SIDE] = 1 if r < n_start else 0
    _fill_columns(ri, rf, cols, n_b, n_start, lb)
    return ri, rf, cols, n_start, m


@_jit
def solve_objects(
    z0: np.ndarray,
    g: np.ndarray,
    lb: np.ndarray,
    qcols: np.ndarray,
    keys: KeyRows,
    finger: FingerArgs,
    h: np.ndarray,
    pinned: np.ndarray,
    held: np.ndarray,
    bounds: BoundArgs,
    tables: SplineTables,
    warm_int: np.ndarray,
    warm_tau: np.ndarray,
    max_iter: int,
    scene: ObjectArgs,
    knot_s: np.ndarray,
    eq_i: np.ndarray,
    eq_f: np.ndarray,
    in_i: np.ndarray,
    in_f: np.ndarray,
    max_rounds: int,
    tol_mm: float,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]:
    """The SQP of :func:`~.sqp.solve_finger` (multiplier view, without ``exact_touches``)
    with the object rows, their tracking and their exchange (see the module docstring).

    Parameters
    ----------
    z0, g, lb, qcols, keys, finger, h, pinned, bounds, tables, warm_int, warm_tau, max_iter
        As :func:`~.sqp.solve_finger` (``keys`` with the contact knots pinned).
    held : ndarray of bool, shape (K, nj)
        The knot values the key frames' equalities hold (at the start:
        :meth:`~ocp_hand.ocp.formulation.FingerFormulation.held_values`), which get sign
        rows where they sit on a bound.
    scene : ObjectArgs
        The objects and the finger's capsules.
    knot_s : ndarray, shape (K,)
        The knots' times [s].
    eq_i, eq_f : ndarray
        The contact knots' rate equalities: unknowns (m, 6) and coefficients, then the
        right-hand side (m, 7).
    in_i, in_f : ndarray
        Their rate inequalities (``<=``), likewise.
    max_rounds : int
        Searches for object rows before the solve counts as failed.
    tol_mm : float
        A bone deeper than this at its worst point gets a row [mm].

    Returns
    -------
    z, working_int, working_float, info_int, info_f
        As :func:`~.sqp.solve_finger` (the bound rows of the working set; ``info_int[0]``
        :data:`ROUNDS_LEFT` when the rows did not settle), ``info_int[6]`` the rounds.
    row_time, row_int, row_place : ndarray
        The object rows: time [s], (object, bone) and place along the bone (with the held
        rows' companions, :func:`_with_companions`).
    """
    n = z0.size
    K = pinned.size
    nj = finger.free.size
    B = 3 * nj
    nq = finger.fixed_q.size
    lim, unit = bounds.table, tables.unit
    D = keys.tip_target.shape[1]
    n_pin = keys.pin_index.size
    n_tip = D * keys.tip_keys.size
    ri, rf, ne, n_rows = _row_table(
        keys, False, warm_int, warm_tau, nj, h, lim, unit, 6 * (nj - 1), eq_i, eq_f
    )
    cap = ri.shape[0]
    zu = -g  # the unconstrained minimum -H^-1 g
    _band_solve(lb, zu, 0)
    cols = np.zeros((cap, n))
    _fill_value_columns(ri, rf, cols, 0, n_pin, qcols, B)
    _fill_columns(ri, rf, cols, n_pin + n_tip, n_rows, lb)
    ts = knot_s / TIME_SCALE_S
    ot, os = np.zeros(64), np.zeros(64)
    oi = np.zeros((64, 2), dtype=np.int64)
    oact = np.zeros(64, dtype=np.bool_)
    ract = np.zeros(in_i.shape[0], dtype=np.bool_)
    reach = _reach(finger, scene.owned)
    seen = np.empty((scene.kind.size, K - 1, SEARCH_SAMPLES + 1, scene.radii.size))
    f_t, f_i, f_s, _ = _search(z0, knot_s, ts, h, finger, scene, unit, tol_mm, seen, np.zeros(n),
                               reach, False)  # fmt: skip
    z_seen = z0.copy()  # the splines the distances in seen are of
    ot, oi, os, oact, n_obj = _add_rows(ot, oi, os, oact, 0, f_t, f_i, f_s, False)
    row, q = np.zeros(6), np.zeros(nq)
    work = tip_work(finger)
    tip = np.zeros(D)
    full = np.zeros(nq)
    z = z0.copy()
    z_new = np.zeros(n)
    jac = np.zeros((D, nj))
    info = np.zeros(7, dtype=np.int64)
    info[5] = 1
    info[6] = 1
    stage = stage_work(False, K, nj, keys)
    vbuf = np.zeros((6 * K * nj + 6, 6))
    status = MAX_ITER
    prev_step = inf
    flat = 0
    tip_err = 0.0
    searched = False  # this round's rows searched for before the steps settled
    curv = no_curvature(n)
    tracking = True
    round_iterations = 0
    lam_o = np.zeros(ot.size)
    zc = np.zeros(n)
    for it in range(1, max_iter + 1):
        # the kept rows' columns back to the banded Hessian's, the rows the last QP held
        # moved to their touches, and their curvature for this QP (_track_rows)
        uncurve_columns(cols, 0, n_rows, curv)
        round_iterations += 1
        if tracking and round_iterations > TRACK_ITERATIONS:
            # the tracked rows cycling (no line search steadies the steps): the rows stay
            # where they are from here, as rows at fixed times
            tracking = False
            prev_step = inf
            flat = 0
        if tracking:
            curv, n_obj = _track_rows(z, ot, oi, os, oact, lam_o, n_obj, ts, h, finger, scene,
                                      unit, row, q, jac, tip, work, full, lb, ri, ne,
                                      n_rows)  # fmt: skip
        else:
            curv = no_curvature(n)
        _linearise_tips(z, ri, rf, n_pin, keys.tip_keys.size, keys, finger, jac)
        _fill_value_columns(ri, rf, cols, n_pin, n_pin + n_tip, qcols, B)
        ri, rf, cols, n_start, n_rows = _object_region(
            z, ri, rf, cols, ne, n_rows, ot, oi, os, oact, n_obj, in_i, in_f, ract, ts, h,
            finger, scene, unit, lb, row, q, jac, tip, work, full,
        )  # fmt: skip
        zc[:] = zu
        if curv.m > 0:
            curve_columns(cols, 0, n_start, curv)
            curved_minimum(zu, z, curv, zc)
        ri, rf, cols, n_rows, act, lam, na, qp_status = solve_qp(
            z_new, zc, ri, rf, cols, n_rows, n_start, ne, h, pinned, held, bounds, tables, lb,
            stage, vbuf, info, curv,
        )  # fmt: skip
        if qp_status != CONVERGED:
            status = qp_status
            break
        if lam_o.size < ot.size:
            lam_o = np.zeros(ot.size)
        lam_o[:] = 0.0
        for k in range(ne, na):
            if ri[act[k], ORDER] == OBJECT_ROW:
                lam_o[ri[act[k], JOINT]] = lam[k]
        n_rows = _keep_active(ri, rf, cols, act, ne, na)
        info[1] = it
        prev_step, flat, tip_err, finite, settled = _take_step(
            z, z_new, lb, keys, finger, jac, prev_step, flat
        )
        if not finite:
            status = NOT_FINITE
            break
        early = not searched and prev_step <= EARLY_SEARCH_STEP_RAD
        if (settled or early) and tip_err <= TIP_TOL_MM:
            # the samples the change since the last search cannot bring near keep their
            # bounds (_search); once a round before the steps settle (EARLY_SEARCH_STEP_RAD)
            f_t, f_i, f_s, _ = _search(z, knot_s, ts, h, finger, scene, unit, tol_mm, seen,
                                       z - z_seen, reach, True)  # fmt: skip
            z_seen[:] = z
            searched = True
            if f_t.size == 0:
                if settled:
                    status = CONVERGED
                    break
                continue
            if info[6] >= max_rounds:
                status = ROUNDS_LEFT
                break
            info[6] += 1
            ot, oi, os, oact, n_obj = _add_rows(ot, oi, os, oact, n_obj, f_t, f_i, f_s,
                                                not tracking)  # fmt: skip
            round_iterations = 0
            if lam_o.size < ot.size:
                grown = np.zeros(ot.size)
                grown[: lam_o.size] = lam_o
                lam_o = grown
            prev_step = inf
            flat = 0
            searched = False
    n_b = _split_active(ri, rf, cols, ne, n_rows, oact, n_obj, ract)
    z, w_int, w_f, info_i, info_f = _report(
        z, ri, rf, ne, n_b, status, tip_err, keys, finger, h, pinned, bounds, tables, vbuf, info
    )
    if status == ROUNDS_LEFT:
        info_i[0] = ROUNDS_LEFT
    if tracking:
        ot, oi, os, n_obj = _with_companions(z, ot, oi, os, lam_o, n_obj, ts, h, finger, scene,
                                             unit)  # fmt: skip
    return z, w_int[:, :XI].copy(), w_f[:, :XF].copy(), info_i, info_f, ot[:n_obj].copy(), \
        oi[:n_obj].copy(), os[:n_obj].copy()  # fmt: skip


__all__ = [
    "OBJECT_ROW",
    "RATE_ROW",
    "ROUNDS_LEFT",
    "linearised_object_rows",
    "path_depths",
    "pose_distances",
    "solve_objects",
]
