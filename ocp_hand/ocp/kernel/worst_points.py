"""Each bone's worst points in the objects, for the compiled exchange (:mod:`~.grasp`):
where each object is at a time (a moving one on its path), a bone's signed distance at a
time of the splines, its worst time in a bracket by Brent's method
(:func:`_worst_time`), and the search of the splines for every bone deeper than a
threshold at its worst point in a knot interval (:func:`object_search`, :func:`_search`;
as :func:`ocp_hand.ocp.objects.violations`)."""

from __future__ import annotations

from math import cos, sin, sqrt
from typing import Any

import numpy as np

from ..tolerances import (
    JOINT_SAME_S,
    REFINE_BELOW_MM,
    SEARCH_SAMPLES,
    TIME_BRENT_ITERATIONS,
    TIME_TOL_S,
)
from ._jit import _jit, _jit_inline
from .args import FingerArgs, ObjectArgs
from .bones import _pose_points
from .capsules import _INV_PHI, _closed_place, _convex_depth
from .rows import (
    spline_pose,
)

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
