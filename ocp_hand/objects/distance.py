"""Signed distance of a phalanx (a capsule: a segment and a radius) to a shape, in the
shape's frame [mm]: the least signed distance of the segment's points, less the radius.

* sphere: the segment's closest point to the centre, exact;
* capsule: the closest points of two segments, exact;
* cylinder away from its ends (no point of the segment within a radius of an end plane,
  along the axis): the segment's closest point to the axis, exact;
* cylinder near an end, box (convex: their signed distance is a convex function of the
  point, so along a segment it has one minimum): golden-section search on the segment, to
  4e-9 of its length;
* mesh (not convex): the best of :data:`MESH_SAMPLES` points along the segment, refined by
  golden section between its neighbours (a local minimum: a thin feature between samples
  can be missed; the tolerance is stated where it is used).
"""

from __future__ import annotations

import numpy as np

from .shapes import Capsule, Cylinder, Shape, Sphere

GOLDEN_ITERATIONS = 40
"""Golden-section steps: the bracket shrinks to 0.618^40 ~ 4e-9 of the segment (the distance, at
its minimum along it, is off by the square of that, times its curvature)."""

MESH_SAMPLES = 17
"""Points along a segment where a mesh's distance is sampled before the refinement."""

_INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0


def _point_segment(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The parameter s in [0, 1] of the point of segments a-b (..., 3) closest to ``p``."""
    ab = b - a
    den = np.einsum("...k,...k->...", ab, ab)
    s = np.einsum("...k,...k->...", p - a, ab) / np.where(den > 0, den, 1.0)
    return np.clip(np.where(den > 0, s, 0.0), 0.0, 1.0)


def _segment_segment(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Parameters (s, u) of the closest points of segments a-b and c-d (..., 3), each in
    [0, 1] (Ericson, Real-Time Collision Detection, 5.1.9)."""
    d1, d2, r = b - a, d - c, a - c
    aa = np.einsum("...k,...k->...", d1, d1)
    ee = np.einsum("...k,...k->...", d2, d2)
    f = np.einsum("...k,...k->...", d2, r)
    cc = np.einsum("...k,...k->...", d1, r)
    bb = np.einsum("...k,...k->...", d1, d2)
    den = aa * ee - bb * bb
    safe_aa = np.where(aa > 0, aa, 1.0)
    safe_ee = np.where(ee > 0, ee, 1.0)
    general = np.clip((bb * f - cc * ee) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    s = np.where(den > 1e-12 * np.maximum(aa * ee, 1e-300), general, 0.0)  # not parallel
    u = (bb * s + f) / safe_ee
    # u outside [0, 1]: clamp it and recompute s for that u
    s = np.where(u < 0, np.clip(-cc / safe_aa, 0.0, 1.0), s)
    s = np.where(u > 1, np.clip((bb - cc) / safe_aa, 0.0, 1.0), s)
    u = np.clip(u, 0.0, 1.0)
    s = np.where(aa > 0, s, 0.0)
    u = np.where(ee > 0, u, np.clip(u, 0.0, 1.0))
    return s, u


def _beside(shape: Cylinder, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Which segments lie where a cylinder's distance is its distance to the axis less the
    radius: no point farther along the axis than its half length less its radius (there the
    flat ends' distance is the smaller, inside and out)."""
    z = np.maximum(np.abs(a[..., 2]), np.abs(b[..., 2]))
    return z <= shape.length_mm / 2 - shape.radius_mm


def _segment_line(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parameters s in [0, 1] of the points of segments a-b closest to the z axis, and
    their distances to it."""
    d = (b - a)[..., :2]
    p = a[..., :2]
    den = np.einsum("...k,...k->...", d, d)
    s = np.clip(-np.einsum("...k,...k->...", p, d) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    s = np.where(den > 0, s, 0.0)
    return s, np.linalg.norm(p + s[..., None] * d, axis=-1)


def golden_min(f, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The minimiser of unimodal ``f(s)`` on [lo, hi], elementwise (golden section), with
    the bracket's ends compared at the end (a minimum on an end of the segment)."""
    a, b = lo.copy(), hi.copy()
    c = b - _INV_PHI * (b - a)
    d = a + _INV_PHI * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(GOLDEN_ITERATIONS):
        left = fc <= fd  # the minimum is in [a, d]
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        new = np.where(left, b - _INV_PHI * (b - a), a + _INV_PHI * (b - a))
        fnew = f(new)
        d_next = np.where(left, c, new)
        c_next = np.where(left, new, d)
        fd_next = np.where(left, fc, fnew)
        fc_next = np.where(left, fnew, fd)
        c, d, fc, fd = c_next, d_next, fc_next, fd_next
    mid = (a + b) / 2
    cands = np.stack([mid, lo, hi])
    vals = np.stack([f(mid), f(lo), f(hi)])
    return np.take_along_axis(cands, vals.argmin(axis=0)[None], axis=0)[0]


def _golden_along(shape: Shape, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The place s along each segment of its least signed distance to ``shape``: golden
    section on a convex shape; on a mesh, the best of :data:`MESH_SAMPLES` then refined."""

    def along(t: np.ndarray) -> np.ndarray:
        return shape.signed_distance(a + t[..., None] * (b - a))

    zeros = np.zeros(a.shape[:-1])
    if shape.convex:
        return golden_min(along, zeros, zeros + 1.0)
    grid = np.linspace(0.0, 1.0, MESH_SAMPLES)
    vals = np.stack([along(zeros + g) for g in grid])
    k = vals.argmin(axis=0)
    step = 1.0 / (MESH_SAMPLES - 1)
    return golden_min(along, np.clip(grid[k] - step, 0, 1), np.clip(grid[k] + step, 0, 1))


def segment_signed_distance(
    shape: Shape, a: np.ndarray, b: np.ndarray, radius_mm: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance [mm] of capsules (segments ``a``-``b`` (..., 3) in the shape's frame,
    radius ``radius_mm``) to ``shape``, and the parameter s in [0, 1] along each segment of
    its deepest (or nearest) point."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if isinstance(shape, Sphere):
        s = _point_segment(a, b, np.zeros(3))
    elif isinstance(shape, Cylinder):
        # away from its ends the distance is to the axis less the radius: closest to the line
        s, _ = _segment_line(a, b)
        near_end = ~_beside(shape, a, b)
        if near_end.any():
            s = s.copy()
            s[near_end] = _golden_along(shape, a[near_end], b[near_end])
    elif isinstance(shape, Capsule):
        h = shape.length_mm / 2
        c = np.broadcast_to(np.array([0.0, 0.0, -h]), a.shape)
        d = np.broadcast_to(np.array([0.0, 0.0, h]), a.shape)
        s, _ = _segment_segment(a, b, c, d)
    else:
        s = _golden_along(shape, a, b)
    p = a + s[..., None] * (b - a)
    return shape.signed_distance(p) - radius_mm, s


__all__ = ["GOLDEN_ITERATIONS", "MESH_SAMPLES", "golden_min", "segment_signed_distance"]
