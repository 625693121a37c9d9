"""A phalanx's capsule against a closed-form shape in the compiled kernel: the place
along each segment of its least signed distance and that distance, by the steps of
:mod:`ocp_hand.objects.distance` (exact for a sphere, a capsule, and a cylinder where the
segment's point nearest the axis attains the axis bound; false position on the
closed-form gradient elsewhere, with the cylinder's kinks), which calls it
(:func:`~ocp_hand.objects.distance.segment_signed_distance`). The object rows' search and
the key frames' moves ask for thousands of these a solve, a few segments at a time.

Shapes by number (:data:`SHAPE_KINDS`), with their dimensions ``prm`` [mm]: sphere
(radius), capsule (radius, length), cylinder (radius, length), box (x, y, z edges).
Lengths in a plane are ``sqrt(x * x + y * y)``, not ``hypot``: the values are millimetres,
far from its overflow, and ``hypot`` took about an eighth of a search's time."""

from __future__ import annotations

from math import isfinite, nan, sqrt

import numpy as np

from ._jit import _jit, _jit_inline

SPHERE, CAPSULE, CYLINDER, BOX = 0, 1, 2, 3
SHAPE_KINDS = {"sphere": SPHERE, "capsule": CAPSULE, "cylinder": CYLINDER, "box": BOX}
"""The shapes this module takes, by the number it knows them by."""

_INV_PHI = (sqrt(5.0) - 1.0) / 2.0


@_jit
def _sdf_of(kind: int, p0: float, p1: float, p2: float, x: float, y: float, z: float) -> float:
    """The shape's signed distance [mm] at the point (x, y, z) of its frame (as
    :mod:`ocp_hand.objects.shapes`), its dimensions ``p0``, ``p1``, ``p2`` [mm] as
    scalars."""
    if kind == SPHERE:
        return sqrt(x * x + y * y + z * z) - p0
    if kind == CAPSULE:
        h = p1 / 2
        zc = min(max(z, -h), h)
        dz = z - zc
        return sqrt(x * x + y * y + dz * dz) - p0
    if kind == CYLINDER:
        d_r = sqrt(x * x + y * y) - p0
        d_z = abs(z) - p1 / 2
        u, w = max(d_r, 0.0), max(d_z, 0.0)
        return sqrt(u * u + w * w) + min(max(d_r, d_z), 0.0)
    qx, qy, qz = abs(x) - p0 / 2, abs(y) - p1 / 2, abs(z) - p2 / 2
    ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
    return sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)


@_jit
def _dims(prm: np.ndarray) -> tuple[float, float, float]:
    """The dimensions ``prm`` (up to 3,) [mm] as three scalars (0 for those it lacks)."""
    return (
        prm[0],
        prm[1] if prm.size > 1 else 0.0,
        prm[2] if prm.size > 2 else 0.0,
    )


@_jit
def _sign(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@_jit_inline
def _sdf_gradient(
    kind: int, p0: float, p1: float, p2: float, x: float, y: float, z: float
) -> tuple[float, float, float, float]:
    """The shape's signed distance [mm] at the point (x, y, z) of its frame, and its
    closed-form gradient's three components there (where it has none, inside as far from
    two faces, on the axis or at the centre, one of its subgradients)."""
    if kind == SPHERE or kind == CAPSULE:
        zc = 0.0 if kind == SPHERE else min(max(z, -p1 / 2), p1 / 2)
        dz = z - zc
        r = sqrt(x * x + y * y + dz * dz)
        if r > 0.0:
            return r - p0, x / r, y / r, dz / r
        return r - p0, 0.0, 0.0, 1.0
    if kind == CYLINDER:
        rho = sqrt(x * x + y * y)
        d_r = rho - p0
        d_z = abs(z) - p1 / 2
        u, w = max(d_r, 0.0), max(d_z, 0.0)
        dist = sqrt(u * u + w * w)
        side = d_r >= d_z
        if dist == 0.0:
            g_r = 1.0 if side else 0.0
            g_z = 0.0 if side else 1.0
        else:
            g_r = u / dist
            g_z = w / dist
        g_z *= _sign(z)
        g_r /= rho if rho > 0 else 1.0
        return dist + min(max(d_r, d_z), 0.0), x * g_r, y * g_r, g_z
    qx, qy, qz = abs(x) - p0 / 2, abs(y) - p1 / 2, abs(z) - p2 / 2
    px, py, pz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
    dist = sqrt(px * px + py * py + pz * pz)
    if dist > 0:
        gx, gy, gz = px / dist, py / dist, pz / dist
    else:  # inside: the nearest face's normal (the first of equals, as argmax)
        face = 0 if qx >= qy and qx >= qz else (1 if qy >= qz else 2)
        gx = 1.0 if face == 0 else 0.0
        gy = 1.0 if face == 1 else 0.0
        gz = 1.0 if face == 2 else 0.0
    inside = min(max(qx, max(qy, qz)), 0.0)
    return dist + inside, _sign(x) * gx, _sign(y) * gy, _sign(z) * gz


Dims = tuple[float, float, float]
"""A shape's dimensions [mm] as :func:`_dims` gives them (scalars: a tuple of floats passes
by value, an array costs a reference count a call)."""

Segment = tuple[float, float, float, float, float, float]
"""A segment ``a + s d`` in a shape's frame: ``(ax, ay, az, dx, dy, dz)`` [mm]."""


@_jit
def _slope(kind: int, dims: Dims, seg: Segment, t: float) -> float:
    """The signed distance's derivative along the segment ``seg`` at ``t``: the
    closed-form gradient (:func:`_sdf_gradient`) dotted with its direction."""
    p0, p1, p2 = dims
    ax, ay, az, dx, dy, dz = seg
    _, gx, gy, gz = _sdf_gradient(kind, p0, p1, p2, ax + t * dx, ay + t * dy, az + t * dz)
    return gx * dx + gy * dy + gz * dz


@_jit
def _along(kind: int, dims: Dims, seg: Segment, t: float) -> float:
    """The signed distance at ``a + t d`` of the segment ``seg``."""
    p0, p1, p2 = dims
    ax, ay, az, dx, dy, dz = seg
    return _sdf_of(kind, p0, p1, p2, ax + t * dx, ay + t * dy, az + t * dz)


@_jit
def _golden(kind: int, dims: Dims, seg: Segment, lo: float, hi: float, steps: int) -> float:
    """Golden section on [lo, hi] along one segment (as
    :func:`ocp_hand.objects.distance.golden_min`), the bracket's middle and ends compared
    at the end."""
    ga, gb = lo, hi
    c = gb - _INV_PHI * (gb - ga)
    e = ga + _INV_PHI * (gb - ga)
    fc, fe = _along(kind, dims, seg, c), _along(kind, dims, seg, e)
    for _ in range(steps):
        if fc <= fe:  # the minimum is in [ga, e]
            gb = e
            new = gb - _INV_PHI * (gb - ga)
            fnew = _along(kind, dims, seg, new)
            e, fe = c, fc
            c, fc = new, fnew
        else:
            ga = c
            new = ga + _INV_PHI * (gb - ga)
            fnew = _along(kind, dims, seg, new)
            c, fc = e, fe
            e, fe = new, fnew
    return _best_of(kind, dims, seg, (ga + gb) / 2, lo, hi)


@_jit
def _best_of(kind: int, dims: Dims, seg: Segment, t0: float, t1: float, t2: float) -> float:
    """Of the three places, the one of least signed distance (the first of equals)."""
    f0 = _along(kind, dims, seg, t0)
    f1 = _along(kind, dims, seg, t1)
    f2 = _along(kind, dims, seg, t2)
    if f0 <= f1 and f0 <= f2:
        return t0
    return t1 if f1 <= f2 else t2


@_jit
def _at_kink(dims: Dims, seg: Segment, lo: float, hi: float, side_tol: float) -> float:
    """The cylinder's (``dims``: radius, length [mm]) kink in (lo, hi) along the segment
    ``seg``, ``a + s d``, where the slope is negative just before it and positive just
    after (``side_tol`` either side); NaN where none is. The kinks are where the distance
    to the side equals that to an end plane, ``rho(s) - R = +-z(s) - h``: a quadratic in s
    for each end, ``rho(s)^2 = (+-z(s) - h + R)^2``, with the right side's base >= 0."""
    ax, ay, az, dx, dy, dz = seg
    h, r = dims[1] / 2, dims[0]
    qa = dx**2 + dy**2
    qb = 2 * (ax * dx + ay * dy)
    qc = ax**2 + ay**2
    for e in range(2):
        sign = 1.0 if e == 0 else -1.0
        lin_a, lin_b = sign * dz, sign * az - h + r
        ca, cb, cc = qa - lin_a**2, qb - 2 * lin_a * lin_b, qc - lin_b**2
        disc = cb**2 - 4 * ca * cc
        if not (disc >= 0 and abs(ca) > 1e-300):
            continue
        root = sqrt(disc)
        for k in range(2):
            pm = 1.0 if k == 0 else -1.0
            s = (-cb + pm * root) / (2 * ca)
            if not (lin_a * s + lin_b >= 0 and isfinite(s) and lo < s < hi):
                continue
            before = _slope(CYLINDER, dims, seg, s - side_tol)
            after = _slope(CYLINDER, dims, seg, s + side_tol)
            if before < 0 and after > 0:
                return s
    return nan


@_jit
def _convex_place(
    kind: int,
    dims: Dims,
    seg: Segment,
    root_iterations: int,
    root_tol: float,
    kink_after: int,
    kink_side: float,
    golden_steps: int,
) -> float:
    """The place along one segment ``seg``, ``a + s d``, on a convex shape: an end
    where the derivative does not change sign, else its sign change by false position
    (Illinois), the cylinder's kink once ``kink_after`` steps have not closed it,
    golden section on what is left; the place, the bracket's ends compared at the end."""
    scale = max(sqrt(seg[3] ** 2 + seg[4] ** 2 + seg[5] ** 2), 1e-300)
    f_lo, f_hi = _slope(kind, dims, seg, 0.0), _slope(kind, dims, seg, 1.0)
    if not (f_lo < 0 and f_hi > 0):
        return 0.0 if f_lo >= 0 else 1.0
    lo, hi, g_lo, g_hi = 0.0, 1.0, f_lo, f_hi
    side = 0  # which end was kept last: -1 lo, +1 hi
    mid = 0.5
    done = False
    for it in range(root_iterations):
        if kind == CYLINDER and it == kink_after:
            at = _at_kink(dims, seg, lo, hi, kink_side)
            if isfinite(at):
                mid = at
                done = True
                break
        width = hi - lo
        x = min(max(lo - g_lo * width / (g_hi - g_lo), lo), hi)
        g = _slope(kind, dims, seg, x)
        mid = x
        right = g > 0  # the sign change is left of x: x is the new hi
        if right and side == -1:
            g_lo /= 2
        if not right and side == 1:
            g_hi /= 2
        if right:
            hi, g_hi = x, g
        else:
            lo, g_lo = x, g
        side = -1 if right else 1
        done = hi - lo <= root_tol or abs(g) <= root_tol * scale
        if done:
            break
    if not done:
        mid = _golden(kind, dims, seg, lo, hi, golden_steps)
    return _best_of(kind, dims, seg, mid, lo, hi)


@_jit
def _closed_place(
    kind: int,
    p0: float,
    p1: float,
    p2: float,
    ax: float,
    ay: float,
    az: float,
    dx: float,
    dy: float,
    dz: float,
) -> tuple[float, float]:
    """The place s in [0, 1] along the segment ``a + s d`` (its start and direction in the
    shape's frame) of its least signed distance to the shape, and that distance [mm], where
    a closed form gives it: a sphere's, a capsule's, and a cylinder's where the point
    nearest the axis attains the axis bound; NaN for both elsewhere (a box; a cylinder's
    other segments), which :func:`_convex_depth` takes.

    Scalars only: numba passes an array to a compiled call it does not inline as a
    structure of seven or more words, and a view costs a reference count; on arrays the
    same step is about 15x slower (the handrail's search, 1,200 segments: 360 against
    25 us)."""
    if kind == SPHERE:  # the point nearest the centre
        den = dx * dx + dy * dy + dz * dz
        s = min(max(-(ax * dx + ay * dy + az * dz) / den, 0.0), 1.0) if den > 0 else 0.0
        return s, _sdf_of(kind, p0, p1, p2, ax + s * dx, ay + s * dy, az + s * dz)
    if kind == CAPSULE:  # the closest points of two segments (Ericson 5.1.9)
        h = p1 / 2
        rx, ry, rz = ax, ay, az + h  # a - c, c = (0, 0, -h)
        aa = dx * dx + dy * dy + dz * dz
        ee = (2 * h) ** 2
        f = 2 * h * rz
        cc = dx * rx + dy * ry + dz * rz
        bb = dz * 2 * h
        den = aa * ee - bb * bb
        safe_aa = aa if aa > 0 else 1.0
        safe_ee = ee if ee > 0 else 1.0
        general = min(max((bb * f - cc * ee) / (den if den > 0 else 1.0), 0.0), 1.0)
        s = general if den > 1e-12 * max(aa * ee, 1e-300) else 0.0
        u = (bb * s + f) / safe_ee
        if u < 0:
            s = min(max(-cc / safe_aa, 0.0), 1.0)
        elif u > 1:
            s = min(max((bb - cc) / safe_aa, 0.0), 1.0)
        s = s if aa > 0 else 0.0
        return s, _sdf_of(kind, p0, p1, p2, ax + s * dx, ay + s * dy, az + s * dz)
    if kind == CYLINDER:  # the point nearest the axis, where it attains the axis bound
        den = dx * dx + dy * dy
        s = -(ax * dx + ay * dy) / (den if den > 0 else 1.0)
        s = min(max(s, 0.0), 1.0) if den > 0 else 0.0
        px, py = ax + s * dx, ay + s * dy
        bound = sqrt(px * px + py * py) - p0
        dist = _sdf_of(kind, p0, p1, p2, ax + s * dx, ay + s * dy, az + s * dz)
        if dist <= bound + 1e-12 * max(p0, 1.0):
            return s, dist
    return nan, nan


@_jit
def _convex_depth(
    kind: int, prm: np.ndarray, settings: np.ndarray, seg: Segment
) -> tuple[float, float]:
    """The segment's (``seg``) least signed distance [mm] and its place where
    :func:`_closed_place` has none: :func:`_convex_place`'s, its steps from ``settings``
    (see :func:`segment_distances`)."""
    dims = _dims(prm)
    iters, kink_after = int(settings[0]), int(settings[2])
    root_tol, kink_side, golden = settings[1], settings[3], int(settings[4])
    s = _convex_place(kind, dims, seg, iters, root_tol, kink_after, kink_side, golden)
    return _along(kind, dims, seg, s), s


@_jit
def segment_distances(
    kind: int, prm: np.ndarray, a: np.ndarray, b: np.ndarray, settings: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each segment's least signed distance [mm] to the shape (not less a radius) and its
    place s in [0, 1], for segments ``a``-``b`` (m, 3) in the shape's frame.

    ``settings``: false position's steps, its tolerance, the steps before the kink test,
    the kink's side distance and golden section's steps (those of
    :mod:`ocp_hand.objects.distance`)."""
    m = a.shape[0]
    dist = np.empty(m)
    place = np.empty(m)
    p0, p1, p2 = _dims(prm)
    for i in range(m):
        ax, ay, az = a[i, 0], a[i, 1], a[i, 2]
        dx, dy, dz = b[i, 0] - ax, b[i, 1] - ay, b[i, 2] - az
        place[i], dist[i] = _closed_place(kind, p0, p1, p2, ax, ay, az, dx, dy, dz)
        if not place[i] == place[i]:
            dist[i], place[i] = _convex_depth(kind, prm, settings, (ax, ay, az, dx, dy, dz))
    return dist, place


__all__ = ["SHAPE_KINDS", "segment_distances"]
