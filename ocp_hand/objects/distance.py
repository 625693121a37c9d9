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

The closed-form shapes' steps run in the compiled kernel
(:mod:`ocp_hand.ocp.kernel.capsules`, one segment at a time, with the steps and tolerances
of this module); the mesh's here, in numpy. The tests hold both to independent answers:
trimesh's distances, analytic ones, and a 20001-point walk along random segments.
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


def _mesh_place(shape: Shape, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The place s along each segment of its least signed distance to a mesh: the best of
    :data:`MESH_SAMPLES` places, then refined by golden section between its neighbours."""

    def along(t: np.ndarray) -> np.ndarray:
        return shape.signed_distance(a + t[..., None] * (b - a))

    zeros = np.zeros(a.shape[:-1])
    grid = np.linspace(0.0, 1.0, MESH_SAMPLES)
    vals = np.stack([along(zeros + g) for g in grid])
    k = vals.argmin(axis=0)
    step = 1.0 / (MESH_SAMPLES - 1)
    return golden_min(along, np.clip(grid[k] - step, 0, 1), np.clip(grid[k] + step, 0, 1))


KINK_AFTER = 8
"""False-position steps after which a bracket not yet closed is tested for a kink of the
signed distance (the kernel's ``_at_kink``): there its derivative jumps and only bisection closes
in, one bit a step (measured on random segments near a cylinder's end: 3-13 steps
otherwise, 43-50 at a kink)."""

KINK_SIDE = 1e-13
"""How far either side of a kink [fraction of the segment] its slopes are taken to tell
that the sign change is there."""


def segment_signed_distance(
    shape: Shape, a: np.ndarray, b: np.ndarray, radius_mm: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance [mm] of capsules (segments ``a``-``b`` (..., 3) in the shape's frame,
    radius ``radius_mm``) to ``shape``, and the parameter s in [0, 1] along each segment of
    its deepest (or nearest) point (the steps of the module docstring: a closed-form shape's
    by the compiled kernel's :func:`~ocp_hand.ocp.kernel.segment_distances`)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if not isinstance(shape, MeshShape):
        return _compiled_distance(shape, a, b, radius_mm)
    s = _mesh_place(shape, a, b)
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
