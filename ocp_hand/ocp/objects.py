"""No finger through an object anywhere on the spline, and the contacts' pads on its surface:
the OCP with object rows, solved by IPOPT on the one formulation (:func:`solve_with_objects`).

**Rows.** An object row says that one bone's capsule is out of one object at one time of
the spline: ``sdf(R^T (p - c)) - r >= 0`` with ``p`` the point at a fixed place ``s`` along
the bone (``a + s (b - a)``, its ends by the forward kinematics of the spline's joint angles
at that time), ``sdf`` the shape's closed form as a CasADi expression
(:func:`casadi_signed_distance`). **Contacts**: each contact key frame is pinned to its
key-frame angles, which the key frames' move put on the surface
(:func:`pinned_at_contacts`).

**Exchange.** As the joint bounds are (:meth:`~ocp_hand.ocp.formulation.FingerFormulation.
new_points`): solve, search the spline for the worst point of each bone in each object
(:func:`violations`: :data:`SEARCH_SAMPLES` times in each knot interval, the worst of every
bone within :data:`REFINE_BELOW_MM` refined by golden section in time, and along the bone by
:mod:`ocp_hand.objects.distance`), add a
row there for every one deeper than :data:`OBJECT_ADD_MM` (and, next to a row of the same
bone, rows halfway to it on both sides: the rows converge on a touch and each round's worst
point falls between them, and the gap around a touch then closes 16 times a round, not 4),
solve again; until no row is added and no bound is broken. The fast solver does not take
objects: a finger whose fast answer goes into an object, or misses a contact, is solved
again here from it (the answer's record says so).

Mesh objects have no closed form here: the OCP refuses them in one line.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from .._casadi import IPOPT_LOCK
from ..errors import InputError
from ..kinematics import chain_expression
from ..objects.distance import golden_min
from ..objects.scene import Contact, GraspObject, bone_names, bone_radii, object_distances
from ..objects.shapes import Box, Capsule, Cylinder, Shape, Sphere, check_ocp_shape
from .formulation import FingerFormulation, Rows
from .ipopt import _nlp, variable_bounds
from .tolerances import MAX_ROUNDS, VIOLATION_ADD

SEARCH_SAMPLES = 24
"""Times searched in each knot interval before the worst is refined."""

REFINE_BELOW_MM = 1.0
"""A bone whose sampled distance to an object is below this in a knot interval has its worst
time there refined (golden section between the samples next to its sampled worst) [mm]."""

OBJECT_ADD_MM = 1e-9
"""A bone deeper than this in an object at its worst point gets a row [mm]."""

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

    def add_beside(self, t: float, o: int, b: int, s: float) -> None:
        """A row at ``t``, and where a row of that bone and object is already near it (a
        touch the rows converge on: each round's worst point falls between the last ones),
        rows halfway to that neighbour on both sides of ``t`` too, so that the gap around
        the touch closes faster than one row a round closes it."""
        near = [self.time_s[i] for i in range(len(self)) if self.obj[i] == o and self.bone[i] == b]
        self.add(t, o, b, s)
        if near:
            gap = min(abs(v - t) for v in near) / 2
            if gap > 1e-9:
                self.add(t - gap, o, b, s)
                self.add(t + gap, o, b, s)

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
    q = form.full_angles(form.sample(z, np.asarray(t_s, dtype=float)))
    return object_distances(form.finger, q, objects, radii)


def violations(
    form: FingerFormulation,
    z: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    tol_mm: float = OBJECT_ADD_MM,
) -> list[tuple[float, int, int, float, float]]:
    """Every (time, object, bone, place, depth) where a bone is deeper than ``tol_mm`` at
    its worst point in a knot interval (see the module docstring)."""
    knots = form.keys.time_s
    out = []
    for i in range(knots.size - 1):
        t = np.linspace(knots[i], knots[i + 1], SEARCH_SAMPLES + 1)
        d, _ = distances(form, z, t, objects, radii)  # (O, n, S)
        worst = d.min(axis=1)  # (O, S)
        # every bone near an object is refined at each local minimum of its samples: its
        # worst point can lie between them, and rows leave several touches in an interval
        for o, b in zip(*np.nonzero(worst < REFINE_BELOW_MM), strict=True):
            v = d[o, :, b]
            left = np.r_[True, v[1:] <= v[:-1]]
            right = np.r_[v[:-1] <= v[1:], True]
            for k in np.flatnonzero(left & right & (v < REFINE_BELOW_MM)).tolist():
                lo, hi = float(t[max(k - 1, 0)]), float(t[min(k + 1, t.size - 1)])

                def depth(tt: np.ndarray, o: int = o, b: int = b) -> np.ndarray:
                    dd, _ = distances(form, z, tt, objects[o : o + 1], radii)
                    return dd[0, :, b]

                best_t = float(golden_min(depth, np.array([lo]), np.array([hi]))[0])
                dd, ss = distances(form, z, np.array([best_t]), objects[o : o + 1], radii)
                if dd[0, 0, b] < -tol_mm:
                    out.append((best_t, int(o), int(b), float(ss[0, 0, b]), float(-dd[0, 0, b])))
    return out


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


def _rows_nlp(
    form: FingerFormulation,
    rows: ObjectRows,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
) -> Any:
    """The extra rows for :func:`~ocp_hand.ocp.ipopt._nlp`: ``(x, angles) -> (g, lbg, ubg)``."""

    def extra(x: Any, angles: Any) -> tuple[list[Any], list[np.ndarray], list[np.ndarray]]:
        g: list[Any] = []
        if not len(rows):
            return g, [], []
        q_t = form.sample_symbolic(x, np.asarray(rows.time_s))
        lb, ub = [], []
        for i in range(len(rows)):
            a, b = _bones(form, angles(q_t[i]))
            k = rows.bone[i]
            p = a[k] + rows.s[i] * (b[k] - a[k])
            o = objects[rows.obj[i]]
            local = ca.mtimes(ca.DM(o.rotation.T), p - ca.DM(list(o.position_mm)))
            g.append(casadi_signed_distance(o.shape, local) - float(radii[k]))
            lb.append(0.0)
            ub.append(np.inf)
        return g, [np.array(lb)], [np.array(ub)]

    return extra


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
    return FingerFormulation(form.finger, keys, form.options, form.static, spacing=form.spacing)


def solve_with_objects(
    form: FingerFormulation,
    z0: np.ndarray,
    points: Rows,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...],
    radii_override: dict[str, list[float]] | None = None,
) -> tuple[np.ndarray, Rows, ObjectRows, ObjectStats]:
    """IPOPT on one finger with the object rows and the contacts pinned (see the module
    docstring), from ``z0`` and the bound rows ``points``; ``z0`` itself (no round,
    ``stats.rounds == 0``) where it goes into no object and meets every contact. One finger
    at a time in the process (:data:`~ocp_hand._casadi.IPOPT_LOCK`)."""
    for o in objects:
        check_ocp_shape(o.shape)  # a mesh: one line, before work
    radii = bone_radii(form.finger, radii_override)
    found = violations(form, z0, objects, radii)
    if not found and contacts_met(form, z0, objects, contacts, radii):
        stats = ObjectStats(converged=True, message="out of every object, on every contact")
        return z0, points, ObjectRows(), stats
    with IPOPT_LOCK:
        return _solve(form, z0, points, objects, contacts, radii, found)


def _solve(
    form: FingerFormulation,
    z0: np.ndarray,
    points: Rows,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...],
    radii: np.ndarray,
    found: list[tuple[float, int, int, float, float]],
) -> tuple[np.ndarray, Rows, ObjectRows, ObjectStats]:
    t0 = time.perf_counter()
    stats = ObjectStats()
    form = pinned_at_contacts(form, objects, contacts)
    lbx, ubx = variable_bounds(form)
    z = np.clip(np.asarray(z0, dtype=float), lbx, ubx)
    if not np.array_equal(z, z0):  # the pinned contact knots moved: search the start again
        found = violations(form, z, objects, radii)
    pts = points
    rows = ObjectRows()
    for t_at, o, b, s_at, _ in found:
        rows.add(t_at, o, b, s_at)
    for rnd in range(1, MAX_ROUNDS + 1):
        extra = _rows_nlp(form, rows, objects, radii)
        solver, lbg, ubg = _nlp(form, pts, None, extra=extra)
        sol = solver(x0=z, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        st = solver.stats()
        stats.iterations += int(st.get("iter_count", 0))
        if str(st.get("return_status", "")) == "Maximum_Iterations_Exceeded":
            # as the bound rows' solve does: again, stopping on a feasible plateau
            # (ocp.ipopt.PLATEAU_STOP; measured, the handrail's thumb in mode both)
            solver, lbg, ubg = _nlp(form, pts, None, plateau=True, extra=extra)
            sol = solver(x0=z, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            st = solver.stats()
            stats.iterations += int(st.get("iter_count", 0))
        stats.rounds = rnd
        z = np.asarray(sol["x"], dtype=float).ravel()
        status = str(st.get("return_status", ""))
        if not st.get("success", False) and status not in (
            "Solved_To_Acceptable_Level",
            "Search_Direction_Becomes_Too_Small",
        ):
            stats.message = f"IPOPT with objects: {status}"
            break
        new_b = form.new_points(z, pts, VIOLATION_ADD)
        new_o = violations(form, z, objects, radii)
        for t_at, o, b, s_at, _ in new_o:
            rows.add_beside(t_at, o, b, s_at)
        if len(new_b):
            pts = pts.concat(new_b)
        if not (len(new_b) or new_o):
            stats.converged = True
            stats.message = f"IPOPT with objects: {status} after {rnd} round(s)"
            break
    else:
        stats.message = f"object rows did not settle in {MAX_ROUNDS} rounds"
    stats.rows = len(rows)
    stats.pinned_contacts = len(contact_knots(form, objects, contacts))
    stats.wall_s = time.perf_counter() - t0
    return z, pts, rows, stats


def contacts_met(
    form: FingerFormulation,
    z: np.ndarray,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...],
    radii: np.ndarray,
    tol_mm: float = 1e-6,
) -> bool:
    """Whether every contact's pad is on its object's surface (to ``tol_mm``) at every
    contact key frame of ``z``."""
    knots = form.keys.time_s
    for k, o, b in contact_knots(form, objects, contacts):
        d, _ = distances(form, z, knots[k : k + 1], objects[o : o + 1], radii)
        if abs(float(d[0, 0, b])) > tol_mm:
            return False
    return True


__all__ = [
    "OBJECT_ADD_MM",
    "SEARCH_SAMPLES",
    "ObjectRows",
    "ObjectStats",
    "casadi_signed_distance",
    "contact_knots",
    "contacts_met",
    "distances",
    "pinned_at_contacts",
    "solve_with_objects",
    "violations",
]
