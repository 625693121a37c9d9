"""Signed distance of a phalanx (a capsule: a segment and a radius) to a shape, in the
shape's frame [mm]: the least signed distance of the segment's points, less the radius.

* sphere: the segment's closest point to the centre, exact;
* capsule: the closest points of two segments, exact;
* cylinder: its signed distance is never below the distance to its axis less its radius
  (inside it is the larger of that and the distance to an end plane; outside, at least its
  positive part), so where the segment's point closest to the axis has exactly that
  distance (it is beside the cylinder's side, not nearer an end), that point is the
  deepest, exact;
* cylinder elsewhere, box (convex: their signed distance is a convex function of the
  point, so along a segment it has one minimum, where its derivative along the segment,
  the closed-form gradient's component, changes sign): that sign change found by false
  position (Illinois), which brackets it to :data:`ROOT_TOL` of the segment in a few steps;
  where it has not closed in :data:`KINK_AFTER` steps, the shape's kink where the slope
  changes sign there (the derivative jumps at a kink, and false position stalls), and
  golden section on what is left after :data:`ROOT_ITERATIONS`;
* mesh (not convex): the best of :data:`MESH_SAMPLES` points along the segment, refined by
  golden section between its neighbours (a local minimum: a thin feature between samples
  can be missed; the tolerance is stated where it is used).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .shapes import Box, Capsule, Cylinder, MeshShape, Shape, Sphere

GOLDEN_ITERATIONS = 40
"""Golden-section steps: the bracket shrinks to 0.618^40 ~ 4e-9 of the segment (the distance, at
its minimum along it, is off by the square of that, times its curvature)."""

ROOT_ITERATIONS = 40
"""False-position steps on the derivative along a segment before golden section takes the
bracket left."""

ROOT_TOL = 1e-12
"""Where false position stops: the derivative's sign change bracketed to this fraction of
the segment, or the derivative within this of zero (per mm of segment)."""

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


def _side_attained(
    shape: Cylinder, a: np.ndarray, b: np.ndarray, s: np.ndarray, to_axis: np.ndarray
) -> np.ndarray:
    """Which segments' points closest to the axis (at ``s``, ``to_axis`` from it) have the
    signed distance ``to_axis - radius``: the least of the whole segment's, since no point's
    signed distance is below its distance to the axis less the radius."""
    p = a + s[..., None] * (b - a)
    bound = to_axis - shape.radius_mm
    return shape.signed_distance(p) <= bound + 1e-12 * max(shape.radius_mm, 1.0)


def _segment_line(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parameters s in [0, 1] of the points of segments a-b closest to the z axis, and
    their distances to it."""
    d = (b - a)[..., :2]
    p = a[..., :2]
    den = np.einsum("...k,...k->...", d, d)
    s = np.clip(-np.einsum("...k,...k->...", p, d) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    s = np.where(den > 0, s, 0.0)
    return s, np.linalg.norm(p + s[..., None] * d, axis=-1)


def golden_min(  # type: ignore[no-untyped-def]
    f, lo: np.ndarray, hi: np.ndarray, iterations: int = GOLDEN_ITERATIONS
) -> np.ndarray:
    """The minimiser of unimodal ``f(s)`` on [lo, hi], elementwise (golden section,
    ``iterations`` steps: the bracket shrinks to 0.618 to that power), with the bracket's
    ends compared at the end (a minimum on an end of the segment)."""
    a, b = lo.copy(), hi.copy()
    c = b - _INV_PHI * (b - a)
    d = a + _INV_PHI * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iterations):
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


def _place_along(shape: Shape, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The place s along each segment of its least signed distance to ``shape``: on a
    convex shape with a closed-form gradient (cylinder, box), :func:`_convex_along`; on a
    mesh, the best of :data:`MESH_SAMPLES` then refined by golden section."""
    if shape.convex:
        return _convex_along(shape, a, b)

    def along(t: np.ndarray) -> np.ndarray:
        return shape.signed_distance(a + t[..., None] * (b - a))

    zeros = np.zeros(a.shape[:-1])
    grid = np.linspace(0.0, 1.0, MESH_SAMPLES)
    vals = np.stack([along(zeros + g) for g in grid])
    k = vals.argmin(axis=0)
    step = 1.0 / (MESH_SAMPLES - 1)
    return golden_min(along, np.clip(grid[k] - step, 0, 1), np.clip(grid[k] + step, 0, 1))


def _convex_along(shape: Shape, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The place s in [0, 1] along each segment ``a``-``b`` (..., 3) of the least signed
    distance to a convex ``shape`` with a ``gradient``: an end where the derivative along
    the segment does not change sign, else its sign change by false position (Illinois:
    the end kept twice has its value halved), the bracket golden-searched where it has not
    closed; the place, the bracket's ends and the segment's compared at the end."""
    shape_a, ab = a.reshape(-1, 3), (b - a).reshape(-1, 3)
    n = shape_a.shape[0]
    scale = np.maximum(np.linalg.norm(ab, axis=-1), 1e-300)

    def slope(t: np.ndarray, rows: np.ndarray) -> np.ndarray:
        p = shape_a[rows] + t[:, None] * ab[rows]
        return np.einsum("ik,ik->i", shape.gradient(p), ab[rows])  # type: ignore[attr-defined]

    all_rows = np.arange(n)
    zeros, ones = np.zeros(n), np.ones(n)
    f_lo, f_hi = slope(zeros, all_rows), slope(ones, all_rows)
    s = np.where(f_lo >= 0, 0.0, 1.0)
    work = np.flatnonzero((f_lo < 0) & (f_hi > 0))
    lo, hi = zeros[work], ones[work]
    g_lo, g_hi = f_lo[work], f_hi[work]
    side = np.zeros(work.size, dtype=int)  # which end was kept last: -1 lo, +1 hi
    done = np.zeros(work.size, dtype=bool)
    mid = (lo + hi) / 2
    kinked = hasattr(shape, "kinks")
    for it in range(ROOT_ITERATIONS):
        live = np.flatnonzero(~done)
        if live.size == 0:
            break
        if kinked and it == KINK_AFTER:  # the sign change a jump of the slope: at a kink?
            at = _at_kink(shape, shape_a[work[live]], ab[work[live]], lo[live], hi[live], slope,
                          work[live])  # fmt: skip
            hit = np.isfinite(at)
            mid[live[hit]] = at[hit]
            done[live[hit]] = True
            live = live[~hit]
            if live.size == 0:
                break
        width = hi[live] - lo[live]
        x = lo[live] - g_lo[live] * width / (g_hi[live] - g_lo[live])
        x = np.clip(x, lo[live], hi[live])
        g = slope(x, work[live])
        mid[live] = x
        right = g > 0  # the sign change is left of x: x is the new hi
        keep_lo = right & (side[live] == -1)
        keep_hi = ~right & (side[live] == 1)
        g_lo[live[keep_lo]] /= 2
        g_hi[live[keep_hi]] /= 2
        hi[live[right]], g_hi[live[right]] = x[right], g[right]
        lo[live[~right]], g_lo[live[~right]] = x[~right], g[~right]
        side[live] = np.where(right, -1, 1)
        done[live] = (hi[live] - lo[live] <= ROOT_TOL) | (np.abs(g) <= ROOT_TOL * scale[work[live]])
    if work.size:
        rest = np.flatnonzero(~done)
        if rest.size:
            sub_a, sub_ab = shape_a[work[rest]], ab[work[rest]]
            mid[rest] = golden_min(
                lambda t: shape.signed_distance(sub_a + t[:, None] * sub_ab), lo[rest], hi[rest]
            )
        p_a = shape_a[work]
        cands = np.stack([mid, lo, hi])
        vals = np.stack([shape.signed_distance(p_a + c[:, None] * ab[work]) for c in cands])
        s[work] = np.take_along_axis(cands, vals.argmin(axis=0)[None], axis=0)[0]
    return s.reshape(a.shape[:-1])


KINK_AFTER = 8
"""False-position steps after which a bracket not yet closed is tested for a kink of the
signed distance (:func:`_at_kink`): there its derivative jumps and only bisection closes
in, one bit a step (measured on random segments near a cylinder's end: 3-13 steps
otherwise, 43-50 at a kink)."""

KINK_SIDE = 1e-13
"""How far either side of a kink [fraction of the segment] its slopes are taken to tell
that the sign change is there."""


def _at_kink(  # type: ignore[no-untyped-def]
    shape: Shape, a: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray, slope, rows
) -> np.ndarray:
    """For each segment ``a + s d`` with its derivative's sign change in [lo, hi]: the
    shape's kink there (``shape.kinks``) where the slope is negative just before it and
    positive just after (:data:`KINK_SIDE`): the place of the least distance; NaN where
    no kink is."""
    cand = shape.kinks(a, d)  # type: ignore[attr-defined]  # (n, 4)
    inside = np.isfinite(cand) & (cand > lo[:, None]) & (cand < hi[:, None])
    out = np.full(a.shape[0], np.nan)
    for k in range(cand.shape[1]):
        m = np.flatnonzero(inside[:, k] & ~np.isfinite(out))
        if m.size == 0:
            continue
        s = cand[m, k]
        before = slope(s - KINK_SIDE, rows[m])
        after = slope(s + KINK_SIDE, rows[m])
        ok = (before < 0) & (after > 0)
        out[m[ok]] = s[ok]
    return out


def segment_signed_distance(
    shape: Shape,
    a: np.ndarray,
    b: np.ndarray,
    radius_mm: np.ndarray | float,
    compiled: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance [mm] of capsules (segments ``a``-``b`` (..., 3) in the shape's frame,
    radius ``radius_mm``) to ``shape``, and the parameter s in [0, 1] along each segment of
    its deepest (or nearest) point: for a closed-form shape by the compiled kernel's
    :func:`~ocp_hand.ocp.kernel.segment_distances` (the steps of the module docstring, one
    segment at a time; tested equal to the numpy path here, ``compiled=False``)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if compiled and not isinstance(shape, MeshShape):
        return _compiled_distance(shape, a, b, radius_mm)
    if isinstance(shape, Sphere):
        s = _point_segment(a, b, np.zeros(3))
    elif isinstance(shape, Cylinder):
        # the distance to the axis less the radius bounds it below: where the point closest
        # to the axis attains that bound, it is the deepest
        s, to_axis = _segment_line(a, b)
        near_end = ~_side_attained(shape, a, b, s, to_axis)
        if near_end.any():
            s = s.copy()
            s[near_end] = _place_along(shape, a[near_end], b[near_end])
    elif isinstance(shape, Capsule):
        h = shape.length_mm / 2
        c = np.broadcast_to(np.array([0.0, 0.0, -h]), a.shape)
        d = np.broadcast_to(np.array([0.0, 0.0, h]), a.shape)
        s, _ = _segment_segment(a, b, c, d)
    else:
        s = _place_along(shape, a, b)
    p = a + s[..., None] * (b - a)
    return shape.signed_distance(p) - radius_mm, s


def _compiled_distance(
    shape: Shape, a: np.ndarray, b: np.ndarray, radius_mm: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`segment_signed_distance` of a closed-form shape by the compiled kernel."""
    from ..ocp.kernel import segment_distances  # numba, when objects are solved

    assert isinstance(shape, (Sphere, Capsule, Cylinder, Box))
    kind, prm = _shape_args(shape)
    if a.shape != b.shape:
        a, b = np.broadcast_arrays(a, b)
    lead = a.shape[:-1]
    flat_a = np.ascontiguousarray(a).reshape(-1, 3)
    flat_b = np.ascontiguousarray(b).reshape(-1, 3)
    dist, s = segment_distances(kind, prm, flat_a, flat_b, _SETTINGS)
    return dist.reshape(lead) - radius_mm, s.reshape(lead)


@lru_cache(maxsize=64)
def _shape_args(shape: Sphere | Capsule | Cylinder | Box) -> tuple[int, np.ndarray]:
    """The shape's number and dimensions [mm] as the compiled kernel takes them."""
    from ..ocp.kernel import SHAPE_KINDS

    if isinstance(shape, Box):
        prm = np.asarray(shape.size_mm, dtype=float)
    elif isinstance(shape, (Capsule, Cylinder)):
        prm = np.array([shape.radius_mm, shape.length_mm])
    else:
        prm = np.array([shape.radius_mm])
    return SHAPE_KINDS[shape.name], prm


_SETTINGS = np.array(
    [ROOT_ITERATIONS, ROOT_TOL, KINK_AFTER, KINK_SIDE, GOLDEN_ITERATIONS], dtype=float
)
"""The steps and tolerances above, as :func:`~ocp_hand.ocp.kernel.segment_distances` takes
them."""


__all__ = [
    "GOLDEN_ITERATIONS",
    "KINK_AFTER",
    "MESH_SAMPLES",
    "ROOT_ITERATIONS",
    "ROOT_TOL",
    "golden_min",
    "segment_signed_distance",
]
