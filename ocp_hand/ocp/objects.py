"""No finger through an object anywhere on the spline, and the contacts' pads on its surface:
the OCP with object rows (:func:`solve_with_objects`), solved by the fast solver with the rows
linearised at every iterate (its whole exchange in the compiled kernel where it takes the
finger, :func:`kernel_exchange`; else in numpy), and by IPOPT on the one formulation where
it fails (or asked).

**Rows.** An object row says that one bone's capsule is out of one object at one time of
the spline: ``sdf(R^T (p - c)) - r >= 0`` with ``p`` the point at a fixed place ``s`` along
the bone (``a + s (b - a)``, its ends by the forward kinematics of the spline's joint angles
at that time), ``sdf`` the shape's closed form (for the fast solver the linearisation at
the iterate: the kernel's with the analytic gradient,
:func:`~ocp_hand.ocp.kernel.grasp.linearised_object_rows`, the numpy path's by central
differences, :func:`linearised_rows`; a CasADi expression for IPOPT,
:func:`casadi_signed_distance`).
**Contacts**: each contact key frame is pinned to its key-frame angles, which the key
frames' move put on the surface (:func:`pinned_at_contacts`), and the pad's distance has
rate 0 there (:func:`contact_rate_rows`: it is 0 at the knot and >= 0 on either side; a
moving object's own rate made up by the joints'). A staying contact's pad is on the
surface at :data:`STAY_SAMPLES` times in each knot interval after it too (rows ``= 0``,
:func:`stay_times`), solved by IPOPT. A moving object is where its path has it at each
row's time.

**Exchange.** As the joint bounds are (:meth:`~ocp_hand.ocp.formulation.FingerFormulation.
new_points`): solve, search the spline for the worst point of each bone in each object
(:func:`violations`: :data:`SEARCH_SAMPLES` times in each knot interval, the worst of every
bone within :data:`REFINE_BELOW_MM` refined in time (golden section here, Brent's method in
the compiled kernel), and along the bone by :mod:`ocp_hand.objects.distance`), add a
row there for every one deeper than :data:`OBJECT_ADD_MM` (and, next to a row of the same
bone, rows halfway to it on both sides: the rows converge on a touch and each round's worst
point falls between them, and the gap around a touch then closes 16 times a round, not 4),
solve again; until no row is added and no bound is broken. A finger whose object-free
answer goes into no object and meets every contact keeps it.

Mesh objects have no closed form here: the OCP refuses them in one line.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import lru_cache
from math import inf
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from .._casadi import IPOPT_LOCK
from ..errors import InputError, unknown_name
from ..kinematics import chain_arrays, chain_expression
from ..objects.distance import golden_min
from ..objects.scene import (
    Contact,
    GraspObject,
    bone_names,
    bone_radii,
    bone_segments,
    compiled_chain,
    compiled_scene,
    ends_distances,
    object_distances,
)
from ..objects.shapes import Box, Capsule, Cylinder, Shape, Sphere, check_ocp_shape
from .fast import solve_finger
from .formulation import EXTRA_ROW, FingerFormulation, LinearTerm, Rows
from .ipopt import _nlp, variable_bounds
from .spline import TIME_SCALE_S, _unit_coefficients
from .tolerances import (
    BESIDE_MIN_S,
    JOINT_SAME_S,
    MAX_ROUNDS,
    OBJECT_ADD_MM,
    REFINE_BELOW_MM,
    ROW_SCALE,
    SEARCH_SAMPLES,
    TIME_GOLDEN_ITERATIONS,
    VIOLATION_ADD,
)

SOLVERS: tuple[str, ...] = ("auto", "fast", "ipopt")
"""Who solves a finger with object rows: ``auto`` the fast solver, IPOPT where it fails."""

_EPS = 1e-30
"""Inside a square root of a sum of squares that can be 0 (its derivative there)."""


def casadi_signed_distance(shape: Shape, p: Any) -> Any:
    """The shape's signed distance (:mod:`ocp_hand.objects.shapes`) of a point ``p`` (3,) in
    its frame, as a CasADi expression.

    Raises
    ------
    InputError
        A mesh (no closed form).
    """
    if isinstance(shape, Sphere):
        return ca.sqrt(ca.sumsqr(p) + _EPS) - shape.radius_mm
    if isinstance(shape, Capsule):
        h = shape.length_mm / 2
        z = ca.fmin(ca.fmax(p[2], -h), h)
        return ca.sqrt(p[0] ** 2 + p[1] ** 2 + (p[2] - z) ** 2 + _EPS) - shape.radius_mm
    if isinstance(shape, Cylinder):
        d_r = ca.sqrt(p[0] ** 2 + p[1] ** 2 + _EPS) - shape.radius_mm
        d_z = ca.fabs(p[2]) - shape.length_mm / 2
        outside = ca.sqrt(ca.fmax(d_r, 0) ** 2 + ca.fmax(d_z, 0) ** 2 + _EPS)
        return outside + ca.fmin(ca.fmax(d_r, d_z), 0)
    if isinstance(shape, Box):
        q = [ca.fabs(p[i]) - shape.size_mm[i] / 2 for i in range(3)]
        outside = ca.sqrt(sum(ca.fmax(v, 0) ** 2 for v in q) + _EPS)
        return outside + ca.fmin(ca.fmax(q[0], ca.fmax(q[1], q[2])), 0)
    check_ocp_shape(shape)
    raise InputError(f"no closed form of a {shape.name}")


@dataclass
class ObjectRows:
    """Object rows of one finger: each a time [s], an object, a bone and a place along it."""

    time_s: list[float] = field(default_factory=list)
    obj: list[int] = field(default_factory=list)
    bone: list[int] = field(default_factory=list)
    s: list[float] = field(default_factory=list)

    def add(self, t: float, o: int, b: int, s: float) -> None:
        self.time_s.append(float(t))
        self.obj.append(int(o))
        self.bone.append(int(b))
        self.s.append(float(s))

    def add_beside(
        self, t: float, o: int, b: int, s: float, span: tuple[float, float] = (-inf, inf)
    ) -> None:
        """A row at ``t``, and where a row of that bone and object is already near it (a
        touch the rows converge on: each round's worst point falls between the last ones),
        rows halfway to that neighbour on both sides of ``t`` too, so that the gap around
        the touch closes faster than one row a round closes it; a side row past an end of
        the clip ``span`` [s] at that end (none where ``t`` is there)."""
        near = [self.time_s[i] for i in range(len(self)) if self.obj[i] == o and self.bone[i] == b]
        self.add(t, o, b, s)
        if near:
            gap = min(abs(v - t) for v in near) / 2
            if gap > BESIDE_MIN_S:
                for side in (max(t - gap, span[0]), min(t + gap, span[1])):
                    if abs(side - t) > BESIDE_MIN_S:
                        self.add(side, o, b, s)

    def __len__(self) -> int:
        return len(self.time_s)


@dataclass
class ObjectStats:
    """What one finger's solve with objects did."""

    rounds: int = 0
    iterations: int = 0
    rows: int = 0
    pinned_contacts: int = 0
    converged: bool = False
    message: str = ""
    wall_s: float = 0.0
    kernel_s: float = 0.0
    """Of ``wall_s``, the compiled exchange's own call [s] (0: not run)."""
    solver: str = "ipopt"
    """Which solver gave the answer: ``fast`` (the SQP with linearised object rows) or
    ``ipopt`` (the fast one failed, or was not tried)."""
    keyframe_error_mm: float | None = None
    """The answer's largest fingertip error at its key frames [mm], where the compiled
    exchange worked it out (None: not worked out)."""
    violation_rad: float | None = None
    """The answer's largest value-bound violation anywhere on the splines [rad], where the
    compiled exchange searched for it (None: not searched)."""


def _bones(form: FingerFormulation, q: Any) -> tuple[list[Any], list[Any]]:
    """Each bone's ends (proximal, distal) as CasADi 3-vectors of the joint angles ``q``."""
    chain = form.finger.chain
    assert chain is not None
    pts, _ = chain_expression(chain, q)
    n = pts.shape[0] // 3
    base_to_tip = [pts[3 * i : 3 * i + 3] for i in reversed(range(n))]
    return base_to_tip[:-1], base_to_tip[1:]


def distances(
    form: FingerFormulation,
    z: np.ndarray,
    t_s: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's signed distance (O, n, S) [mm] to each object at spline times ``t_s``
    (n,), and the place of its deepest point along the bone."""
    t = np.asarray(t_s, dtype=float)
    a, b = spline_bones(form, z, t)
    return ends_distances(a, b, objects, radii, t)


def spline_bones(
    form: FingerFormulation, z: np.ndarray, t_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's ends (n, S, 3) ``a`` (proximal) and ``b`` (distal) [mm] at spline times
    ``t_s`` (n,) [s]: a 3D finger's by the compiled kernel's sampler and chain
    (:func:`~ocp_hand.ocp.kernel.spline_points`, tested equal to the formulation's
    ``sample`` and :func:`~ocp_hand.objects.scene.bone_segments`)."""
    chain = form.finger.chain
    if chain is None:
        return bone_segments(form.finger, form.full_angles(form.sample(z, t_s)))
    from .kernel import spline_points  # numba, when objects are solved

    pip, dip = form.pair if form.pair is not None else (0, 0)
    pts = spline_points(
        np.ascontiguousarray(z, dtype=float),
        form.ts,
        form.h,
        np.ascontiguousarray(t_s, dtype=float),
        np.asarray(form.free, dtype=np.int64),
        np.asarray(form.fixed_q, dtype=float),
        np.nan if form.couple is None else float(form.couple),
        int(pip),
        int(dip),
        _unit_table(),
        *chain_arrays(chain),
    )
    return pts[:, :-1], pts[:, 1:]


@lru_cache(maxsize=1)
def _unit_table() -> np.ndarray:
    """The spline basis's monomial coefficients, as the kernel's sampler takes them."""
    return np.ascontiguousarray(_unit_coefficients(), dtype=float)


def violations(
    form: FingerFormulation,
    z: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    tol_mm: float = OBJECT_ADD_MM,
) -> list[tuple[float, int, int, float, float]]:
    """Every (time, object, bone, place, depth) where a bone is deeper than ``tol_mm`` at
    its worst point in a knot interval (see the module docstring): every bone near an
    object is refined at each local minimum of its samples in each interval (its worst
    point can lie between them, and rows leave several touches in an interval), all of
    them in one golden section. A 3D finger among closed-form objects is searched by the
    compiled kernel (:func:`~ocp_hand.ocp.kernel.worst_points.object_search`: the same samples,
    each worst time by Brent's method; the numpy steps, :func:`_violations_numpy`, its
    oracle in the tests)."""
    chain, static = form.finger.chain, form.static
    scene = None
    if chain is not None and static is not None:
        scene = compiled_scene(objects, radii, chain_arrays(chain)[5], paths=True)
    if scene is None or static is None:
        return _violations_numpy(form, z, objects, radii, tol_mm)
    from .kernel import FingerArgs, object_search

    t, ob, s, d = object_search(
        np.ascontiguousarray(z, dtype=float), form.keys.time_s, form.ts, form.h,
        FingerArgs(*static.kernel_fields()), scene, _unit_table(), float(tol_mm),
    )  # fmt: skip
    return [(float(t[i]), int(ob[i, 0]), int(ob[i, 1]), float(s[i]), float(d[i]))
            for i in range(t.size)]  # fmt: skip


def _violations_numpy(
    form: FingerFormulation,
    z: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    tol_mm: float = OBJECT_ADD_MM,
) -> list[tuple[float, int, int, float, float]]:
    """:func:`violations` in numpy (any closed-form object, moving or fixed): where the
    kernel takes no such finger, and the kernel's search's oracle."""
    knots = form.keys.time_s
    grid = np.linspace(0.0, 1.0, SEARCH_SAMPLES + 1)
    t = knots[:-1, None] + (knots[1:] - knots[:-1])[:, None] * grid[None, :]  # (I, S+1)
    d, _ = distances(form, z, t.ravel(), objects, radii)  # (O, I (S+1), B)
    n_obj, _, n_bone = d.shape
    v = d.reshape(n_obj, *t.shape, n_bone)  # (O, I, S+1, B)
    ones = np.ones((n_obj, t.shape[0], 1, n_bone), dtype=bool)
    left = np.concatenate([ones, v[:, :, 1:] <= v[:, :, :-1]], axis=2)
    right = np.concatenate([v[:, :, :-1] <= v[:, :, 1:], ones], axis=2)
    o, i, k, b = np.nonzero(left & right & (v < REFINE_BELOW_MM))
    if o.size == 0:
        return []
    lo = t[i, np.maximum(k - 1, 0)]
    hi = t[i, np.minimum(k + 1, SEARCH_SAMPLES)]
    rows = np.arange(o.size)

    def depth_at(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # each candidate's own bone and object only (not every bone in every object)
        ends_a, ends_b = spline_bones(form, z, tt)
        pa, pb = ends_a[rows, b], ends_b[rows, b]
        dist, place = np.empty(rows.size), np.empty(rows.size)
        for oo in np.unique(o):
            m = o == oo
            dist[m], place[m] = objects[int(oo)].capsule_distance(pa[m], pb[m], radii[b[m]],
                                                                  tt[m])  # fmt: skip
        return dist, place

    best_t = golden_min(lambda tt: depth_at(tt)[0], lo, hi, TIME_GOLDEN_ITERATIONS)
    deep, place = depth_at(best_t)
    found = [
        (float(best_t[m]), int(o[m]), int(b[m]), float(place[m]), float(-deep[m]))
        for m in np.flatnonzero(deep < -tol_mm)
    ]
    return _one_at_each_joint(found)


def _one_at_each_joint(
    found: list[tuple[float, int, int, float, float]],
) -> list[tuple[float, int, int, float, float]]:
    """``found`` without the shallower of two worst points at the same joint and time: one
    bone's distal end and the next bone's proximal end are one point, and two rows there
    differ only by the bones' radii (the deeper implies the other; both in the working set
    make it singular, measured on random balls)."""
    drop = set()
    for i, (t1, o1, b1, s1, d1) in enumerate(found):
        for j, (t2, o2, b2, s2, d2) in enumerate(found):
            if (o1 == o2 and b2 == b1 + 1 and s1 >= 1.0 - 1e-12 and s2 <= 1e-12
                    and abs(t1 - t2) <= JOINT_SAME_S):  # fmt: skip
                drop.add(j if d1 >= d2 else i)
    return [f for k, f in enumerate(found) if k not in drop]


def contact_knots(
    form: FingerFormulation, objects: tuple[GraspObject, ...], contacts: tuple[Contact, ...]
) -> list[tuple[int, int, int]]:
    """``(knot, object, pad bone)`` of every contact key frame of this finger."""
    names = [o.name for o in objects]
    bones = bone_names(form.finger)
    out = []
    for c in contacts:
        if c.finger != form.finger.name:
            continue
        for k, t in enumerate(form.keys.time_s):
            if t >= c.from_s - 1e-9:
                out.append((k, names.index(c.object), bones.index(c.pad)))
    return out


STAY_SAMPLES = 3
"""Times evenly inside each knot interval after a staying contact's ``from_s`` at which its
pad is on the surface (the contact knots at the interval's ends are pinned there too):
between them the pad is out of the object (the object rows) and off the surface by what
:func:`ocp_hand.objects.measure.contact_errors` reports (``stay_max_mm``)."""


@dataclass(frozen=True)
class StayTimes:
    """Where a staying contact's pad is held on its object's surface: times [s], object
    and pad bone of each."""

    time_s: np.ndarray
    obj: np.ndarray
    bone: np.ndarray

    def __len__(self) -> int:
        return int(self.time_s.size)

    def rows_at(
        self,
        form: FingerFormulation,
        z: np.ndarray,
        objects: tuple[GraspObject, ...],
        radii: np.ndarray,
    ) -> ObjectRows:
        """The equality rows at these times, each at its pad's deepest (or nearest) point
        along the bone at ``z``."""
        _, place = distances(form, z, self.time_s, objects, radii)  # (O, n, S)
        n = np.arange(len(self))
        s = place[self.obj, n, self.bone]
        return ObjectRows(list(map(float, self.time_s)), list(map(int, self.obj)),
                          list(map(int, self.bone)), list(map(float, s)))  # fmt: skip


def stay_times(
    form: FingerFormulation, objects: tuple[GraspObject, ...], contacts: tuple[Contact, ...]
) -> StayTimes:
    """:data:`STAY_SAMPLES` times inside each knot interval from each staying contact's
    ``from_s`` on (``stay = true``), for this finger."""
    names = [o.name for o in objects]
    bones = bone_names(form.finger)
    knots = form.keys.time_s
    inner = np.arange(1, STAY_SAMPLES + 1) / (STAY_SAMPLES + 1)
    t, o, b = [], [], []
    for c in contacts:
        if c.finger != form.finger.name or not c.stay:
            continue
        for k in range(knots.size - 1):
            if knots[k] >= c.from_s - 1e-9:
                tt = knots[k] + inner * (knots[k + 1] - knots[k])
                t.extend(tt)
                o.extend([names.index(c.object)] * tt.size)
                b.extend([bones.index(c.pad)] * tt.size)
    return StayTimes(np.asarray(t, dtype=float), np.asarray(o, dtype=int),
                     np.asarray(b, dtype=int))  # fmt: skip


def _rows_nlp(
    form: FingerFormulation,
    rows: ObjectRows,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    linear: tuple[Rows, Rows] = (Rows.empty(), Rows.empty()),
    on_surface: ObjectRows | None = None,
) -> Any:
    """The extra rows for :func:`~ocp_hand.ocp.ipopt._nlp`: ``(x, angles) -> (g, lbg, ubg)``:
    the object rows (``>= 0``), the ``linear`` equalities and inequalities (``coef . x <=
    rhs``; the contact knots' rates, :func:`contact_rate_rows`) and the rows
    ``on_surface`` (``= 0``: a staying contact's, :class:`StayTimes`)."""
    held = on_surface if on_surface is not None else ObjectRows()

    def extra(x: Any, angles: Any) -> tuple[list[Any], list[np.ndarray], list[np.ndarray]]:
        g: list[Any] = []
        lin_lb, lin_ub = [], []
        for r, is_eq in ((linear[0], True), (linear[1], False)):
            for i in range(len(r)):
                terms = zip(r.coef[i], r.idx[i], strict=True)
                g.append(sum(float(c) * x[int(j)] for c, j in terms if c))
                lin_lb.append(float(r.rhs[i]) if is_eq else -np.inf)
                lin_ub.append(float(r.rhs[i]))
        lb, ub = [], []
        for part, upper in ((rows, np.inf), (held, 0.0)):
            if not len(part):
                continue
            q_t = form.sample_symbolic(x, np.asarray(part.time_s))
            for i in range(len(part)):
                a, b = _bones(form, angles(q_t[i]))
                k = part.bone[i]
                p = a[k] + part.s[i] * (b[k] - a[k])
                o = objects[part.obj[i]]
                rot, centre = o.pose(part.time_s[i])  # a moving object where it is then
                local = ca.mtimes(ca.DM(rot.T), p - ca.DM(centre.tolist()))
                g.append(casadi_signed_distance(o.shape, local) - float(radii[k]))
                lb.append(0.0)
                ub.append(upper)
        return g, [np.array(lin_lb + lb)], [np.array(lin_ub + ub)]

    return extra


GRADIENT_STEP_RAD = 1e-6
"""Central-difference step of an object row's gradient in the joint angles [rad]."""
CONTACT_RATE_ROW = EXTRA_ROW + 1
"""The order column of a contact knot's rate inequality (:func:`contact_rate_rows`)."""


def row_values(
    form: FingerFormulation,
    q_free: np.ndarray,
    rows: ObjectRows,
    sel: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
) -> np.ndarray:
    """Each selected row's ``sdf - r`` [mm] at free-joint angles ``q_free`` (len(sel), nj)
    [rad] (its point at its place along its bone)."""
    a, b = bone_segments(form.finger, form.full_angles(q_free))  # (n, S, 3)
    bone = np.asarray(rows.bone)[sel]
    s = np.asarray(rows.s)[sel][:, None]
    n = np.arange(sel.size)
    p = a[n, bone] + s * (b[n, bone] - a[n, bone])
    out = np.empty(sel.size)
    obj = np.asarray(rows.obj)[sel]
    t = np.asarray(rows.time_s)[sel]
    for o in np.unique(obj):
        m = obj == o
        out[m] = objects[int(o)].signed_distance(p[m], t[m]) - radii[bone[m]]
    return out


def row_gradients(
    form: FingerFormulation,
    q_free: np.ndarray,
    rows: ObjectRows,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Every row's ``sdf - r`` [mm] at its free-joint angles ``q_free`` (len(rows), nj)
    [rad], and its gradient in them [mm/rad] by central differences
    (:data:`GRADIENT_STEP_RAD`)."""
    sel = np.arange(len(rows))
    h = GRADIENT_STEP_RAD
    grad = np.empty(q_free.shape)
    for j in range(q_free.shape[1]):
        qp, qm = q_free.copy(), q_free.copy()
        qp[:, j] += h
        qm[:, j] -= h
        grad[:, j] = (
            row_values(form, qp, rows, sel, objects, radii)
            - row_values(form, qm, rows, sel, objects, radii)
        ) / (2 * h)
    return row_values(form, q_free, rows, sel, objects, radii), grad


def linearised_rows(
    form: FingerFormulation,
    z: np.ndarray,
    rows: ObjectRows,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
) -> Rows:
    """The object rows linearised at ``z``, for the fast solver: ``-grad . z <= g(z_now) -
    grad . z_now`` (``g = (sdf - r) * ROW_SCALE``, its gradient by central differences in
    the joint angles), each over its segment's unknowns of every joint, ``key[:, 2]``
    :data:`~ocp_hand.ocp.formulation.EXTRA_ROW` and ``key[:, 4]`` the row's number."""
    m = len(rows)
    if m == 0:
        return Rows.empty()
    nj = form.nj
    seg, basis = form.sample_basis(np.asarray(rows.time_s))
    g0, grad = row_gradients(form, form.sample_on(z, seg, basis), rows, objects, radii)
    g0, grad = g0 * ROW_SCALE, grad * ROW_SCALE
    idx = np.concatenate([form.segment_vars(seg, np.full(m, j)) for j in range(nj)], axis=1)
    coef = -(grad[:, :, None] * basis[:, None, :]).reshape(m, nj * 6)
    rhs = g0 + np.einsum("mi,mi->m", coef, z[idx])
    key = np.column_stack(
        [seg, np.zeros(m, int), np.full(m, EXTRA_ROW), np.zeros(m, int), np.arange(m)]
    )
    return Rows(idx, coef, rhs, seg + 1, key, np.zeros(m))


def contact_rate_rows(
    form: FingerFormulation,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...],
    radii: np.ndarray,
) -> tuple[Rows, Rows]:
    """Rows on the rates at each pinned contact knot (``form`` pinned there,
    :func:`pinned_at_contacts`): the pad is on the surface at the knot and out of the object
    on either side, so the pad's distance does not change there, ``grad g . v = 0``
    (``grad g`` at the pinned pose, ``v`` the knot's rates); at the first knot only
    ``>= 0``, at the last ``<= 0``. Implied by the object rows; without them the rows
    converge on the knot ever closer and ever more alike (the fast solver's QP then fails,
    measured on the handrail's index finger). Returns the equalities and the inequalities."""
    knots = contact_knots(form, objects, contacts)
    if not knots:
        return Rows.empty(), Rows.empty()
    nj = form.nj
    q = np.clip(form.q_glove[[k for k, _, _ in knots]], form.lo, form.hi)  # the pinned poses
    t_knot = form.keys.time_s[[k for k, _, _ in knots]]
    poses = form.full_angles(q)
    place = object_distances(form.finger, poses, objects, radii, t_knot)[1]  # (O, n, S)
    rows = ObjectRows()
    for i, (k, o, b) in enumerate(knots):  # each pad's deepest point, at its pinned pose
        rows.add(float(form.keys.time_s[k]), o, b, float(place[o, i, b]))
    grad = _pad_gradients(form, poses, knots, t_knot, objects, radii)
    if grad is None:
        _, grad = row_gradients(form, q, rows, objects, radii)
    # a moving object's own rate: the pad's distance changes by it at a fixed pose, and the
    # joints' rates make up for it (in the spline's scaled time: TIME_SCALE_S a unit)
    own = _object_rates(form, q, rows, objects, radii) * TIME_SCALE_S
    kn = np.array([k for k, _, _ in knots], dtype=np.int64)
    idx = np.repeat(form.var(kn, 0, 1)[:, None], 6, axis=1)
    idx[:, :nj] = form.var(kn[:, None], np.arange(nj)[None, :], 1)
    norm = np.maximum(np.abs(grad).max(axis=1), 1e-300)
    coef = np.zeros((kn.size, 6))
    coef[:, :nj] = grad / norm[:, None]
    rhs = -own / norm  # grad . v + own = 0
    # out of it after the first knot: -(grad . v + own) <= 0; before the last: <= 0
    first = kn == 0
    coef[first], rhs[first] = -coef[first], -rhs[first]
    inner = (kn > 0) & (kn < form.K - 1)
    eq, ineq = inner, ~inner
    m = int(ineq.sum())
    keys = np.column_stack([np.clip(kn[ineq], 0, form.K - 2), np.zeros(m, int),
                            np.full(m, CONTACT_RATE_ROW), np.zeros(m, int),
                            -1 - np.arange(m)])  # fmt: skip
    return (
        Rows(idx[eq], coef[eq], rhs[eq], kn[eq], np.full((int(eq.sum()), 5), -1),
             np.where(kn[eq] == 0, 0.0, 1.0)),
        Rows(idx[ineq], coef[ineq], rhs[ineq], kn[ineq], keys, np.where(kn[ineq] == 0, 0.0, 1.0)),
    )  # fmt: skip


def _pad_gradients(
    form: FingerFormulation,
    poses: np.ndarray,
    knots: list[tuple[int, int, int]],
    t_knot: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
) -> np.ndarray | None:
    """Each contact knot's pad distance's gradient in the free joints (len(knots), nj)
    [mm/rad] at its pose ``poses`` (the full angles), its deepest point's place held: the
    compiled kernel's analytic one (:func:`~ocp_hand.ocp.kernel.grasp.pose_distances`, the
    coupled dip's through the pip); None where the kernel takes no such objects."""
    chain, st = form.finger.chain, form.static
    if chain is None or st is None:
        return None
    from .kernel import pose_distances_flat

    owned = chain_arrays(chain)[5]
    finger = tuple(compiled_chain(form.finger))
    out = np.empty((len(knots), form.nj))
    for i, (_, o, b) in enumerate(knots):
        scene = compiled_scene(objects, radii, owned, float(t_knot[i]))
        if scene is None:
            return None
        _, g = pose_distances_flat(np.ascontiguousarray(poses[i], dtype=float), finger,
                                   tuple(scene))  # fmt: skip
        full = g[o, b]
        out[i] = full[st.free_index]
        if st.couple is not None and st.pair is not None:
            out[i, list(st.free).index(st.pair[0])] += st.couple * full[st.pair[1]]
    return out


OBJECT_RATE_STEP_S = 1e-5
"""Central-difference step of a moving object's own rate of a row's distance [s]."""


def _object_rates(
    form: FingerFormulation,
    q_free: np.ndarray,
    rows: ObjectRows,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
) -> np.ndarray:
    """Each row's ``sdf - r`` rate [mm/s] from its object's own motion alone, at the
    free-joint angles ``q_free`` (len(rows), nj) (0 for a fixed object): central
    differences in time (:data:`OBJECT_RATE_STEP_S`)."""
    if not any(objects[o].moves for o in rows.obj):
        return np.zeros(len(rows))
    sel = np.arange(len(rows))
    h = OBJECT_RATE_STEP_S
    later = replace(rows, time_s=[t + h for t in rows.time_s])
    earlier = replace(rows, time_s=[t - h for t in rows.time_s])
    return (
        row_values(form, q_free, later, sel, objects, radii)
        - row_values(form, q_free, earlier, sel, objects, radii)
    ) / (2 * h)


def pinned_at_contacts(
    form: FingerFormulation, objects: tuple[GraspObject, ...], contacts: tuple[Contact, ...]
) -> FingerFormulation:
    """The formulation with every contact key frame pinned to its key-frame angles (which
    the key frames' move put on the surface, :mod:`ocp_hand.objects.correct`): the pad is on
    the surface there, exactly as the moved key frame has it. (A row ``= 0`` with the
    fingertip's three instead makes the knot's pose the one point of a degenerate set:
    IPOPT then reports the problem infeasible, measured on the handrail's index finger.)"""
    knots = [k for k, _, _ in contact_knots(form, objects, contacts)]
    pinned = form.keys.pinned.copy()
    pinned[knots] = True
    if form.options.keyframe_mode == "joint" or np.array_equal(pinned, form.keys.pinned):
        return form
    keys = replace(form.keys, pinned=pinned)
    linear = LinearTerm(form.slopes, form.g, form.c)  # the glove's angles' part: unchanged
    return FingerFormulation(form.finger, keys, form.options, form.static, linear, form.spacing)


def solve_with_objects(
    form: FingerFormulation,
    z0: np.ndarray,
    points: Rows,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...],
    radii_override: dict[str, list[float]] | None = None,
    solver: str = "auto",
    kernel: KernelInputs | None = None,
) -> tuple[np.ndarray, Rows, ObjectRows, ObjectStats]:
    """One finger with the object rows and the contacts pinned (see the module docstring),
    from ``z0`` and the bound rows ``points``; ``z0`` itself (no round, ``stats.rounds ==
    0``) where it goes into no object and meets every contact. ``solver`` (:data:`SOLVERS`):
    the fast solver, then IPOPT where it fails (``auto``), or only one of them; IPOPT one
    finger at a time in the process (:data:`~ocp_hand._casadi.IPOPT_LOCK`). The fast
    solver's exchange runs in the compiled kernel (:func:`kernel_exchange`) where it takes
    the finger (:func:`kernel_takes`) and ``kernel`` (what the solver object keeps for it)
    is given, else (or where it fails) in numpy."""
    for o in objects:
        check_ocp_shape(o.shape)  # a mesh: one line, before work
    radii = bone_radii(form.finger, radii_override)
    # z0 itself where it is out of the objects and on its contacts; a finger off its
    # contacts is solved again whatever the search finds, so it is searched only where the
    # numpy exchange needs it (the kernel's exchange searches its pinned start itself)
    found = None
    if contacts_met(form, z0, objects, contacts, radii):
        found = violations(form, z0, objects, radii)
        if not found:
            stats = ObjectStats(converged=True, message="out of every object, on every contact")
            return z0, points, ObjectRows(), stats
    if solver not in SOLVERS:
        raise unknown_name("solver with objects", solver, SOLVERS)
    if len(stay_times(form, objects, contacts)):
        # a pad held on the surface at many times: the fast solver's Gauss-Newton SQP leaves
        # the rows' curvature out and does not converge in 200 iterations (measured on the
        # pinch and the handrail); IPOPT, with it, does
        if solver == "fast":
            raise InputError(f"{form.finger.name}: the fast solver does not take staying "
                             "contacts (stay = true); solver auto or ipopt")  # fmt: skip
        solver = "ipopt"
    fast = None
    if solver != "ipopt" and kernel is not None and kernel_takes(form, objects):
        fast = kernel_exchange(form, z0, points, objects, contacts, radii, kernel)
        if fast[3].converged:
            return fast
    if solver != "ipopt" and (fast is None or not fast[3].converged):
        failed = fast
        fast = _exchange("fast", _fast_step(objects, radii), form, z0, points, objects,
                         contacts, radii, found)  # fmt: skip
        if failed is not None:
            fast[3].message += f" (the compiled kernel's: {failed[3].message})"
            fast[3].wall_s += failed[3].wall_s
            fast[3].kernel_s += failed[3].kernel_s
        if fast[3].converged or solver == "fast":
            return fast
    with IPOPT_LOCK:
        out = _exchange("ipopt", _ipopt_step(objects, contacts, radii), form, z0, points, objects,
                        contacts, radii, found)  # fmt: skip
    if fast is not None:
        out[3].message += f" (the fast solver's: {fast[3].message})"
        out[3].wall_s += fast[3].wall_s
        out[3].kernel_s += fast[3].kernel_s
    return out


class KernelInputs(NamedTuple):
    """What the compiled exchange (:func:`kernel_exchange`) takes of the solver object for
    one finger (:meth:`~ocp_hand.ocp.solver.OcpSolver.kernel_inputs`)."""

    shape: Any
    """The key-frame shape's data (:class:`~ocp_hand.ocp.compiled.ShapeData`)."""
    finger: tuple[Any, ...]
    """The finger's kinematics (the fields of :class:`~ocp_hand.ocp.kernel.args.FingerArgs`)."""
    bounds: tuple[Any, ...]
    """Its bounds (the fields of :class:`~ocp_hand.ocp.kernel.args.BoundArgs`)."""
    tables: tuple[Any, ...]
    """The spline's constants (the fields of :class:`~ocp_hand.ocp.kernel.args.SplineTables`)."""


def kernel_takes(form: FingerFormulation, objects: tuple[GraspObject, ...]) -> bool:
    """Whether the compiled kernel's exchange (:func:`kernel_exchange`) takes this finger:
    a 3D finger of up to :data:`~ocp_hand.ocp.kernel.MAX_KNOTS` key frames (the multiplier
    view), objects of closed-form shapes (fixed in the palm frame, or along their paths)."""
    from .kernel import MAX_KNOTS  # numba, as the compiled path's

    return (
        form.finger.chain is not None
        and form.K <= MAX_KNOTS
        and form.tip_keys.size + int(form.pinned.sum()) == form.K
        and all(isinstance(o.shape, (Sphere, Capsule, Cylinder, Box)) for o in objects)
    )


def _linear_arrays(rows: Rows) -> tuple[np.ndarray, np.ndarray]:
    """Linear rows of six unknowns as the kernel takes them: unknowns (m, 6), and the
    coefficients with the right-hand side (m, 7)."""
    if not len(rows):
        return np.zeros((0, 6), dtype=np.int64), np.zeros((0, 7))
    return (
        np.ascontiguousarray(rows.idx, dtype=np.int64),
        np.ascontiguousarray(np.column_stack([rows.coef, rows.rhs]), dtype=float),
    )


KERNEL_MESSAGES = {
    1: "the SQP ran out of iterations",
    2: "singular KKT matrix (dependent rows)",
    3: "working set did not settle",
    4: "the iterate is not finite",
    5: "bounds broken",
    6: f"object rows did not settle in {MAX_ROUNDS} rounds",
}
"""The compiled exchange's failures, by status."""


def kernel_exchange(
    form: FingerFormulation,
    z0: np.ndarray,
    points: Rows,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...],
    radii: np.ndarray,
    kernel: KernelInputs,
) -> tuple[np.ndarray, Rows, ObjectRows, ObjectStats]:
    """The fast solver's exchange (:func:`_exchange` with :func:`_fast_step`) in the
    compiled kernel (:func:`~ocp_hand.ocp.kernel.grasp.solve_objects`), from ``z0`` (its
    contact knots pinned) and the bound rows ``points``: the same rows, their gradients
    analytic."""
    from .kernel import BoundArgs, FingerArgs, KeyRows, SplineTables, knot_tips, solve_objects

    t0 = time.perf_counter()
    pinned = pinned_at_contacts(form, objects, contacts)
    z = np.asarray(z0, dtype=float).copy()
    z[pinned.pin_index] = pinned.pin_value
    eq, ineq = contact_rate_rows(pinned, objects, contacts, radii)
    targets = np.ascontiguousarray(pinned.tip_targets, dtype=float)
    tip_keys = np.ascontiguousarray(pinned.tip_keys, dtype=np.int64)
    keys = KeyRows(np.ascontiguousarray(pinned.pin_index, dtype=np.int64),
                   np.ascontiguousarray(pinned.pin_value, dtype=float), tip_keys,
                   np.ascontiguousarray(targets[tip_keys]), targets)  # fmt: skip
    chain = form.finger.chain
    assert chain is not None and pinned.static is not None
    shape = kernel.shape
    scene = compiled_scene(objects, radii, chain_arrays(chain)[5], paths=True)
    assert scene is not None  # closed-form shapes only (kernel_takes)
    max_iter = int(form.options.max_iter or 200)
    finger = FingerArgs(*kernel.finger)
    held = pinned.held_values(z, knot_tips(z, tip_keys, pinned.nj, finger)[1])
    t_kernel = time.perf_counter()
    out = solve_objects(
        z, np.ascontiguousarray(pinned.g, dtype=float), shape.factor, shape.value_columns, keys,
        finger, pinned.h, np.ascontiguousarray(pinned.pinned, dtype=np.bool_),
        np.ascontiguousarray(held, dtype=np.bool_), BoundArgs(*kernel.bounds),
        SplineTables(*kernel.tables),
        np.ascontiguousarray(points.key[:, :4], dtype=np.int64),
        np.ascontiguousarray(points.tau, dtype=float), max_iter * MAX_ROUNDS,
        scene, pinned.keys.time_s,
        *_linear_arrays(eq), *_linear_arrays(ineq), MAX_ROUNDS, OBJECT_ADD_MM,
    )  # fmt: skip
    kernel_s = time.perf_counter() - t_kernel
    z, w_int, w_f, info_i, info_f, row_t, row_i, row_s = out
    status = int(info_i[0])
    key = np.zeros((w_int.shape[0], 5), dtype=np.int64)
    key[:, :4] = w_int[:, 6:10]
    working = Rows(w_int[:, :6], w_f[:, :6], w_f[:, 6], w_int[:, 6] + 1, key, w_f[:, 7])
    rows = ObjectRows(list(map(float, row_t)), list(map(int, row_i[:, 0])),
                      list(map(int, row_i[:, 1])), list(map(float, row_s)))  # fmt: skip
    stats = ObjectStats(
        rounds=int(info_i[6]),
        iterations=int(info_i[1]),
        rows=len(rows),
        pinned_contacts=len(contact_knots(form, objects, contacts)),
        converged=status == 0,
        solver="fast",
        keyframe_error_mm=float(info_f[2]),
        violation_rad=float(info_f[1]),
        kernel_s=kernel_s,
    )
    stats.message = (
        f"fast solver with objects (compiled): converged in {stats.iterations} SQP "
        f"iterations, {int(info_i[2])} QP solves, {stats.rounds} round(s)"
        if status == 0
        else f"fast solver with objects (compiled): {KERNEL_MESSAGES.get(status, status)}"
    )
    stats.wall_s = time.perf_counter() - t0
    return z, working, rows, stats


def _splitter(
    form: FingerFormulation,
    rows: ObjectRows,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    fixed: Rows,
) -> Any:
    """The fast solver's ``extra_rows``: the object rows linearised at an iterate, those
    active at the last QP apart (:data:`~ocp_hand.ocp.fast.ExtraRows`), and the linear
    ``fixed`` inequalities (the contact knots' rates) as candidates."""

    def split(z: np.ndarray, active: np.ndarray) -> tuple[Rows, Rows]:
        r = linearised_rows(form, z, rows, objects, radii)
        on = np.isin(r.key[:, 4], active)
        return r.take(on), r.take(~on).concat(fixed)

    return split


Step = Any
"""One round's solve of the exchange: ``(form, z, points, rows, rate) -> (z, points, ok,
message, iterations, new_bound_points)``."""


def _exchange(
    solver: str,
    step: Step,
    form: FingerFormulation,
    z0: np.ndarray,
    points: Rows,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...],
    radii: np.ndarray,
    found: list[tuple[float, int, int, float, float]] | None,
) -> tuple[np.ndarray, Rows, ObjectRows, ObjectStats]:
    """The exchange of the module docstring, each round's solve by ``step``: from ``z0``
    (its contact knots pinned) and the rows at ``found`` (the search of ``z0``; None: not
    searched), until no bone goes into an object and no bound point is added."""
    t0 = time.perf_counter()
    stats = ObjectStats(solver=solver)
    pinned = pinned_at_contacts(form, objects, contacts)
    z = np.asarray(z0, dtype=float).copy()
    z[pinned.pin_index] = pinned.pin_value
    if found is None or not np.array_equal(z, z0):  # the pinned knots moved: search again
        found = violations(pinned, z, objects, radii)
    rows = ObjectRows()
    for t_at, o, b, s_at, _ in found:
        rows.add(t_at, o, b, s_at)
    rate = contact_rate_rows(pinned, objects, contacts, radii)
    span = (float(form.keys.time_s[0]), float(form.keys.time_s[-1]))
    pts = points
    for rnd in range(1, MAX_ROUNDS + 1):
        z, pts, ok, message, iterations, new_bounds = step(pinned, z, pts, rows, rate)
        stats.rounds = rnd
        stats.iterations += iterations
        if not ok:
            stats.message = message
            break
        new_o = violations(pinned, z, objects, radii)
        for t_at, o, b, s_at, _ in new_o:
            rows.add_beside(t_at, o, b, s_at, span)
        if not (new_o or new_bounds):
            stats.converged = True
            stats.message = f"{message}, {rnd} round(s)"
            break
    else:
        stats.message = f"object rows did not settle in {MAX_ROUNDS} rounds ({solver})"
    stats.rows = len(rows)
    stats.pinned_contacts = len(contact_knots(form, objects, contacts))
    stats.wall_s = time.perf_counter() - t0
    return z, pts, rows, stats


def _fast_step(objects: tuple[GraspObject, ...], radii: np.ndarray) -> Step:
    """A round by the fast solver (Gauss-Newton SQP, the object rows linearised at every
    iterate: :func:`~ocp_hand.ocp.fast.solve_finger`); it keeps the bounds itself."""

    def step(
        form: FingerFormulation, z: np.ndarray, w: Rows, rows: ObjectRows, rate: tuple[Rows, Rows]
    ) -> tuple[np.ndarray, Rows, bool, str, int, bool]:
        split = _splitter(form, rows, objects, radii, rate[1])
        z, w, st = solve_finger(form, z, w, exact=False, extra_rows=split, extra_eq=rate[0])
        return (
            z,
            w,
            st.converged,
            f"fast solver with objects: {st.message}",
            st.sqp_iterations,
            False,
        )

    return step


IPOPT_OK = ("Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")
"""IPOPT statuses other than success that a round takes."""


def _ipopt_step(
    objects: tuple[GraspObject, ...], contacts: tuple[Contact, ...], radii: np.ndarray
) -> Step:
    """A round by IPOPT (:func:`ipopt_once`, with the staying contacts' rows at their pads'
    places at the round's start), the bound points it breaks added after it."""

    def step(
        form: FingerFormulation, z: np.ndarray, pts: Rows, rows: ObjectRows, rate: tuple[Rows, Rows]
    ) -> tuple[np.ndarray, Rows, bool, str, int, bool]:
        stay = stay_times(form, objects, contacts)
        on = stay.rows_at(form, z, objects, radii) if len(stay) else None
        z, st = ipopt_once(form, z, pts, rows, objects, radii, rate, on)
        status = str(st.get("return_status", ""))
        ok = bool(st.get("success", False)) or status in IPOPT_OK
        new_b = form.new_points(z, pts, VIOLATION_ADD) if ok else Rows.empty()
        pts = pts.concat(new_b) if len(new_b) else pts
        iters = int(st.get("iter_count", 0))
        return z, pts, ok, f"IPOPT with objects: {status}", iters, bool(len(new_b))

    return step


def ipopt_once(
    form: FingerFormulation,
    z0: np.ndarray,
    points: Rows,
    rows: ObjectRows,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    rate: tuple[Rows, Rows],
    on_surface: ObjectRows | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """One IPOPT solve of ``form`` (pinned at its contacts) with the bound rows ``points``,
    the object rows ``rows``, the contact knots' ``rate`` rows and the staying contacts'
    rows ``on_surface`` (their places fixed), from ``z0``: the answer and IPOPT's stats
    (``iter_count`` summed over a second solve that stops on a feasible plateau where the
    first ran out of iterations)."""
    lbx, ubx = variable_bounds(form)
    z = np.clip(np.asarray(z0, dtype=float), lbx, ubx)
    extra = _rows_nlp(form, rows, objects, radii, rate, on_surface)
    solver, lbg, ubg = _nlp(form, points, None, extra=extra)
    sol = solver(x0=z, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    st = dict(solver.stats())
    if str(st.get("return_status", "")) == "Maximum_Iterations_Exceeded":
        # as the bound rows' solve does: again, stopping on a feasible plateau
        # (ocp.ipopt.PLATEAU_STOP; measured, the handrail's thumb in mode both)
        iters = int(st.get("iter_count", 0))
        solver, lbg, ubg = _nlp(form, points, None, plateau=True, extra=extra)
        sol = solver(x0=z, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        st = dict(solver.stats())
        st["iter_count"] = iters + int(st.get("iter_count", 0))
    return np.asarray(sol["x"], dtype=float).ravel(), st


def contacts_met(
    form: FingerFormulation,
    z: np.ndarray,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...],
    radii: np.ndarray,
    tol_mm: float = 1e-6,
) -> bool:
    """Whether every contact's pad is on its object's surface (to ``tol_mm``) at every
    contact key frame of ``z``, and a staying contact's at its :func:`stay_times` too."""
    pads = contact_knots(form, objects, contacts)
    if pads:
        d, _ = distances(form, z, form.keys.time_s[[k for k, _, _ in pads]], objects, radii)
        if max(abs(float(d[o, i, b])) for i, (_, o, b) in enumerate(pads)) > tol_mm:
            return False
    stay = stay_times(form, objects, contacts)
    if len(stay):
        d, _ = distances(form, z, stay.time_s, objects, radii)
        if np.abs(d[stay.obj, np.arange(len(stay)), stay.bone]).max() > tol_mm:
            return False
    return True


__all__ = [
    "OBJECT_ADD_MM",
    "SEARCH_SAMPLES",
    "SOLVERS",
    "STAY_SAMPLES",
    "KernelInputs",
    "ObjectRows",
    "ObjectStats",
    "StayTimes",
    "casadi_signed_distance",
    "contact_knots",
    "contacts_met",
    "distances",
    "pinned_at_contacts",
    "solve_with_objects",
    "stay_times",
    "violations",
]
