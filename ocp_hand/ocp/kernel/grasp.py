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
  7 rounds and 33 rows at fixed times, 2 rounds and 4 held rows tracking).
* **Exchange.** When the SQP settles, the splines are searched for each bone's worst point
  in each object (:func:`~.worst_points.object_search`, as :func:`ocp_hand.ocp.objects.violations`:
  samples, then Brent's method in time), rows added there, and the SQP goes on; until the
  search of a settled answer finds none. Once a round the search runs before the steps
  settle, at the first below :data:`~ocp_hand.ocp.tolerances.EARLY_SEARCH_STEP_RAD` (its
  rows then come an iteration sooner). A search after the first works out no pose at a
  sample where the change of the splines since the last cannot bring any bone within 1 mm
  of an object (:func:`~.worst_points._search`, :func:`~.worst_points._reach`): it finds
  the same points, tested. The answer's rows come with companions beside the held ones
  (:func:`_with_companions`).

Only fixed objects and the multiplier view (up to :data:`~ocp_hand.ocp.kernel.MAX_KNOTS`
key frames); the contact knots' pins and rate rows come from the caller."""

from __future__ import annotations

from math import inf, sqrt
from typing import Any

import numpy as np

from ..spline import TIME_SCALE_S
from ..tolerances import (
    BESIDE_MIN_S,
    EARLY_SEARCH_STEP_RAD,
    ROW_SCALE,
    SEARCH_SAMPLES,
    TIME_TOL_S,
    TIP_TOL_MM,
    TRACK_BRACKETS,
    TRACK_COMPANION_S,
    TRACK_EPS_S,
    TRACK_ITERATIONS,
    TRACK_MERGE_S,
    TRACK_NEWTON_STEPS,
)
from ._jit import _jit
from .args import BoundArgs, FingerArgs, KeyRows, ObjectArgs, SplineTables
from .bones import _pose_points
from .capsules import _sdf_gradient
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
from .worst_points import (
    _bone_depth_at,
    _bone_shifts,
    _pose_at,
    _reach,
    _search,
    _segment_depth,
    _worst_time,
)

ROUNDS_LEFT = 6
"""Status: the object rows did not settle in the rounds given."""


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
    t_first: float,
    t_last: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """The rows found (``f_*``) added to the object rows (grown as needed), with ``beside``
    the rows halfway to the nearest row of the same bone and object on both sides of each
    (one past an end of the clip ``t_first`` .. ``t_last`` [s] at that end), as
    :meth:`ocp_hand.ocp.objects.ObjectRows.add_beside` (the exchange's rounds once its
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
            at = t if a == 0 else (max(t - half, t_first) if a == 1 else min(t + half, t_last))
            if a > 0 and not abs(at - t) > BESIDE_MIN_S:
                continue  # t at that end of the clip
            ot[n_obj] = at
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
    q: np.ndarray, finger: FingerArgs, scene: ObjectArgs, t_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's capsule against each object at the poses ``q`` (n, n_joints) [rad]:
    the signed distances (O, n, S) [mm] and the places along the bones of their deepest
    points (as :func:`ocp_hand.objects.scene.object_distances`), every object at ``rot``,
    ``centre``, a moving one where its path has it at the poses' times ``t_s`` (n,) [s]
    (empty: at ``rot``, ``centre`` too)."""
    n = q.shape[0]
    n_obj, n_bone = scene.kind.size, scene.radii.size
    R, p, pts = np.zeros((3, 3)), np.zeros(3), np.zeros((n_bone + 1, 3))
    dist = np.empty((n_obj, n, n_bone))
    place = np.empty((n_obj, n, n_bone))
    kinds, prm, radii, settings = scene.kind, scene.prm, scene.radii, scene.settings
    rots, cens = scene.rot.copy(), scene.centre.copy()
    timed = t_s.size == n
    for i in range(n):
        if timed:
            for o in range(n_obj):
                if scene.moves[o]:
                    _pose_at(scene, o, t_s[i], rots, cens)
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
    q_from: np.ndarray,
    q_to: np.ndarray,
    samples: int,
    finger: FingerArgs,
    scene: ObjectArgs,
    spans: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """How deep [mm] (n,) (0: out of every object) the finger goes into the objects on
    each straight path in joint space from the pose ``q_from[i]`` to ``q_to[i]`` (n,
    n_joints) [rad], at ``samples`` poses evenly along it (as
    :func:`ocp_hand.objects.correct.path_depths`), and the object (n,) it is deepest in
    (where it goes into none, the nearest of the poses worked out). A moving object is
    where its path has it, from ``spans[i, 0]`` to ``spans[i, 1]`` [s] along path ``i``
    (``spans`` (n, 2); (0, 2): the objects where ``scene`` places them). A pose is worked
    out only where the last one worked out does not keep every bone clear of every object
    up to it: along a path each bone end moves by at most ``sum_i |dq_i| reach[i]`` a unit
    of the path (:func:`_reach`), and the signed distance is 1-Lipschitz, so the depth is
    the one every pose gives (where an object moves along the path, every pose is worked
    out)."""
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
    rots, cens = scene.rot.copy(), scene.centre.copy()
    moving = spans.shape[0] == n and scene.moves.any()
    for i in range(n):
        _bone_shifts(q_to[i] - q_from[i], reach, move, speed)  # [mm] a unit of the path
        best, best_o, s_last = inf, 0, -1.0
        for k in range(samples):
            s = k / (samples - 1)
            if moving:
                t = spans[i, 0] + s * (spans[i, 1] - spans[i, 0])
                for o in range(n_obj):
                    if scene.moves[o]:
                        _pose_at(scene, o, t, rots, cens)
            elif s_last >= 0.0:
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
    spans: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`path_depths` with the finger and the scene as plain tuples."""
    return path_depths(q_from, q_to, samples, finger_of(finger), scene_of(scene), spans)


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
def placed_scene(scene: ObjectArgs, t_s: float) -> ObjectArgs:
    """``scene`` with each moving object's pose where its path has it at ``t_s`` [s]
    (:func:`~.worst_points._pose_at`), for what takes the objects where ``rot`` and
    ``centre`` place them (:func:`pose_distances`); ``scene`` itself where none moves."""
    if not scene.moves.any():
        return scene
    rot, cen = scene.rot.copy(), scene.centre.copy()
    for o in range(scene.kind.size):
        if scene.moves[o]:
            _pose_at(scene, o, t_s, rot, cen)
    return ObjectArgs(scene.kind, scene.prm, rot, cen, scene.radii, scene.owned,
                      scene.settings, scene.moves, scene.path_n, scene.path_x, scene.pos_c,
                      scene.rot_c, scene.rot_key)  # fmt: skip


@_jit
def placed_scene_flat(scene: tuple[Any, ...], t_s: float) -> ObjectArgs:
    """:func:`placed_scene` of the scene as a plain tuple."""
    return placed_scene(scene_of(scene), t_s)


@_jit
def pose_depths_flat(
    q: np.ndarray, finger: tuple[Any, ...], scene: tuple[Any, ...], t_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pose_depths` with the finger and the scene as plain tuples."""
    return pose_depths(q, finger_of(finger), scene_of(scene), t_s)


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
    t_first, t_last = knot_s[0], knot_s[K - 1]
    ot, oi, os, oact, n_obj = _add_rows(ot, oi, os, oact, 0, f_t, f_i, f_s, False, t_first,
                                        t_last)  # fmt: skip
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
                                                not tracking, t_first, t_last)  # fmt: skip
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
    "placed_scene",
    "placed_scene_flat",
    "pose_distances",
    "solve_objects",
]
