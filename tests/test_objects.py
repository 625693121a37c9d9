"""Grasped objects: each shape's signed distance against an independent one (trimesh on a
mesh of the shape, and the closed forms written here), a phalanx capsule's distance against
a dense walk along its segment, the problem file's ``[[objects]]`` and ``[[contacts]]`` and
their bad input in one line."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh
from helpers import assert_one_line, run

from ocp_hand.objects.distance import segment_signed_distance
from ocp_hand.objects.shapes import Box, Capsule, Cylinder, MeshShape, Sphere
from ocp_hand.problem import parse_problem

ROOT = Path(__file__).resolve().parents[1]
RNG = np.random.default_rng(20261224)


def meshes():
    """Each analytic shape and a fine trimesh mesh of it, with the mesh's own error bound
    [mm] (a chord's sag: r (1 - cos(pi / sections)))."""
    yield Sphere(20.0), trimesh.creation.icosphere(subdivisions=6, radius=20.0), 0.01
    sag = 16.5 * (1 - np.cos(np.pi / 512))
    yield (Cylinder(16.5, 80.0), trimesh.creation.cylinder(radius=16.5, height=80.0,
                                                           sections=512), sag)  # fmt: skip
    sag = 10.0 * (1 - np.cos(np.pi / 128))
    yield (Capsule(10.0, 40.0), trimesh.creation.capsule(height=40.0, radius=10.0,
                                                         count=[128, 128]), 2 * sag)  # fmt: skip
    yield Box((30.0, 20.0, 50.0)), trimesh.creation.box(extents=(30.0, 20.0, 50.0)), 1e-9


@pytest.mark.parametrize("shape,mesh,tol", list(meshes()), ids=lambda v: getattr(v, "name", ""))
def test_each_shape_is_the_signed_distance_trimesh_gives_its_mesh(shape, mesh, tol):
    """Points inside, near and outside: our closed form and trimesh's signed distance on a
    fine mesh of the shape (its sign turned: trimesh's is positive inside) agree to the
    mesh's sag."""
    p = RNG.normal(scale=25.0, size=(400, 3))
    ours = shape.signed_distance(p)
    theirs = -trimesh.proximity.signed_distance(mesh, p)
    assert (ours < 0).sum() > 20 and (ours > 0).sum() > 20  # both sides are tested
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=tol * 1.001 + 1e-9)


def test_the_closed_forms_on_points_whose_distance_is_known():
    """A few points whose distance is plain geometry."""
    assert Sphere(10).signed_distance(np.array([[0, 0, 0], [13, 4, 0]])) == pytest.approx(
        [-10, np.hypot(13, 4) - 10]
    )
    cyl = Cylinder(5, 20)
    assert cyl.signed_distance(np.array([[0, 0, 0], [8, 0, 0], [0, 0, 13], [8, 0, 14]])) == (
        pytest.approx([-5, 3, 3, np.hypot(3, 4)])
    )
    box = Box((2, 4, 6))
    assert box.signed_distance(np.array([[0, 0, 0], [0.5, 0, 0], [4, 5, 3]])) == pytest.approx(
        [-1, -0.5, np.hypot(3, 3)]
    )
    cap = Capsule(2, 10)
    assert cap.signed_distance(np.array([[3, 0, 4], [0, 0, 9]])) == pytest.approx([1, 2])


def _dense(shape, a, b, r, n=20001):
    s = np.linspace(0.0, 1.0, n)
    pts = a[:, None, :] + s[None, :, None] * (b - a)[:, None, :]
    d = shape.signed_distance(pts) - r
    return d.min(axis=1)


@pytest.mark.parametrize(
    "shape", [Sphere(20.0), Capsule(10.0, 40.0), Cylinder(16.5, 80.0), Box((30.0, 20.0, 50.0))],
    ids=lambda s: s.name,
)  # fmt: skip
def test_a_capsule_is_as_deep_as_the_deepest_point_of_its_segment(shape):
    """Random phalanges (segments up to 60 mm, radius 8 mm) near the shape: the distance is
    the least over a 20001-point walk along the segment, less the radius; never above it (it
    is a minimum) and below it by no more than the walk's spacing allows."""
    a = RNG.normal(scale=25.0, size=(300, 3))
    b = a + RNG.normal(scale=25.0, size=(300, 3))
    # and ones through a cylinder near its ends (its kinks) and along its axis
    ends = np.array([[0.0, -30.0, 38.0], [0.0, 30.0, 41.0], [5.0, 0.0, -45.0]])
    a = np.vstack([a, ends, [[0.0, 0.0, -60.0]], [[3.0, 4.0, -10.0]]])
    b = np.vstack([b, ends[:, ::-1] * [1, -1, 1], [[0.0, 0.0, 60.0]], [[3.0, 4.0, 10.0]]])
    d, s = segment_signed_distance(shape, a, b, 8.0)
    dense = _dense(shape, a, b, 8.0)
    seg = np.linalg.norm(b - a, axis=1)
    assert np.all(d <= dense + 1e-9)
    assert np.all(dense - d <= seg / 20000 + 1e-9)
    assert np.all((s >= 0) & (s <= 1))
    assert (d < 0).sum() > 30 and (d > 0).sum() > 30


@pytest.mark.parametrize(
    "shape",
    [Sphere(20.0), Capsule(12.0, 40.0), Cylinder(16.5, 80.0), Box((30.0, 20.0, 50.0))],
    ids=lambda s: s.name,
)
def test_a_shapes_compiled_distance_and_gradient_are_its_closed_forms(shape):
    """The compiled kernel's signed distance with its gradient (what the object rows'
    linearisation takes) at random points inside and out: the distance the shape's numpy
    closed form gives (to 1e-12 mm), the gradient its central differences (away from the
    kinks), a unit vector everywhere."""
    from ocp_hand.objects.distance import _shape_args
    from ocp_hand.ocp.kernel.capsules import _sdf_gradient

    kind, prm = _shape_args(shape)
    dims = np.zeros(3)
    dims[: prm.size] = prm
    p = RNG.normal(scale=25.0, size=(2000, 3))
    got = np.array([_sdf_gradient(kind, *dims, *x) for x in p])
    np.testing.assert_allclose(got[:, 0], shape.signed_distance(p), rtol=0, atol=1e-12)
    h = 1e-5
    fd = np.stack([(shape.signed_distance(p + h * e) - shape.signed_distance(p - h * e)) / (2 * h)
                   for e in np.eye(3)], axis=-1)  # fmt: skip
    np.testing.assert_allclose(np.linalg.norm(got[:, 1:], axis=-1), 1.0, atol=1e-12)
    smooth = np.linalg.norm(fd, axis=-1) > 1 - 1e-6
    assert smooth.sum() > 1900
    np.testing.assert_allclose(got[smooth, 1:], fd[smooth], atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("finger", ["thumb", "index", "little"])
def test_the_kernels_object_rows_are_the_numpy_paths_linearisation(finger):
    """The compiled kernel's object rows (analytic gradients: the shape's closed-form
    gradient through the chain's ``w_i x (p - p_i)``) at random times, bones and places on
    the handrail problem's object-free answer: the values and the coefficients of the numpy
    path's rows (central differences of the forward kinematics, 1e-6 rad), to 1e-7 of
    the largest coefficient, on the same unknowns."""
    from ocp_hand.kinematics import chain_arrays
    from ocp_hand.objects.scene import bone_radii, compiled_scene
    from ocp_hand.ocp import compiled
    from ocp_hand.ocp.kernel import FingerArgs, linearised_object_rows
    from ocp_hand.ocp.objects import ObjectRows, linearised_rows
    from ocp_hand.ocp.solver import OcpSolver
    from ocp_hand.ocp.tolerances import ROW_SCALE
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(HANDRAIL)
    free = replace(problem, objects=(), contacts=())
    fs = OcpSolver(free, problem.ocp).solve(load_keyframes(problem)).fingers[finger]
    form, objs = fs.form, problem.objects
    radii = bone_radii(form.finger)
    rng = np.random.default_rng(7)
    m = 40
    rows = ObjectRows()
    for _ in range(m):
        rows.add(float(rng.uniform(form.keys.time_s[0], form.keys.time_s[-1])), 0,
                 int(rng.integers(0, radii.size)), float(rng.uniform(0.0, 1.0)))  # fmt: skip
    ref = linearised_rows(form, fs.z, rows, objs, radii)
    fa, _ = compiled._finger_args(form.static)
    scene = compiled_scene(objs, radii, chain_arrays(form.finger.chain)[5])
    values, ri, rf = linearised_object_rows(
        fs.z, form.ts, form.h, FingerArgs(*fa), scene,
        compiled._constants()[0], np.asarray(rows.time_s), np.column_stack([rows.obj, rows.bone]),
        np.asarray(rows.s),
    )  # fmt: skip
    n = fs.z.size
    dense_ref, dense = np.zeros((m, n)), np.zeros((m, n))
    for i in range(m):
        np.add.at(dense_ref[i], ref.idx[i], ref.coef[i])
        width = 6 + ri[i, 10]
        idx = np.concatenate([ri[i, :6], ri[i, 11 : 11 + width - 6]])
        coef = np.concatenate([rf[i, :6], rf[i, 9 : 9 + width - 6]])
        np.add.at(dense[i], idx, coef)
    scale = np.abs(dense_ref).max()
    assert scale > 1e-3
    np.testing.assert_allclose(dense, dense_ref, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(rf[:, 6], ref.rhs, rtol=0, atol=1e-7 * scale)
    value_ref = (ref.rhs - np.einsum("mi,mi->m", ref.coef, fs.z[ref.idx])) / ROW_SCALE
    np.testing.assert_allclose(values, value_ref, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_the_contact_knots_gradients_are_central_differences():
    """The pads' distance gradients at the contact knots of the handrail's fingers (the
    contact rate rows' coefficients), analytic from the compiled kernel, against the numpy
    path's central differences of the forward kinematics (1e-6 rad): to 1e-6 mm/rad."""
    from ocp_hand.objects.scene import bone_radii, object_distances
    from ocp_hand.ocp.objects import (
        ObjectRows,
        _pad_gradients,
        contact_knots,
        pinned_at_contacts,
        row_gradients,
    )
    from ocp_hand.ocp.solver import OcpSolver
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(HANDRAIL)
    free = replace(problem, objects=(), contacts=())
    sol = OcpSolver(free, problem.ocp).solve(load_keyframes(problem))
    compared = 0
    for fs in sol.fingers.values():
        form = pinned_at_contacts(fs.form, problem.objects, problem.contacts)
        knots = contact_knots(form, problem.objects, problem.contacts)
        if not knots:
            continue
        radii = bone_radii(form.finger)
        q = np.clip(form.q_glove[[k for k, _, _ in knots]], form.lo, form.hi)
        poses, t = form.full_angles(q), form.keys.time_s[[k for k, _, _ in knots]]
        got = _pad_gradients(form, poses, knots, t, problem.objects, radii)
        rows = ObjectRows()
        for i, (_, o, b) in enumerate(knots):
            place = object_distances(form.finger, poses[i : i + 1], problem.objects, radii)[1]
            rows.add(float(t[i]), o, b, float(place[o, 0, b]))
        _, ref = row_gradients(form, q, rows, problem.objects, radii)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6)
        compared += len(knots)
    assert compared >= 10


@pytest.mark.slow
@pytest.mark.parametrize("name", ["handrail_power_grasp_3d", "ball_handed_into_pinch_3d"])
def test_the_kernels_object_search_is_the_numpy_one(name):
    """The compiled kernel's search for each bone's worst points in the objects and the
    numpy one, on the object-free answers of the handrail problem (its fingers through the
    cylinder) and of the ball handed into the pinch (the kernel placing the moving ball on
    its path): the same points (depth to 1e-9 mm, place to 1e-6; time to 5e-8 s, the two
    refinements' own precisions, Brent's method to 1e-8 s against golden section's final
    bracket of 2.6e-8 s: the depth is quadratic at its worst, so its time is known far less
    well than its value), at the rows' threshold and for every worst point within 0.99 mm
    of the surface."""
    from ocp_hand.objects.scene import bone_radii
    from ocp_hand.ocp.objects import _violations_numpy, violations
    from ocp_hand.ocp.solver import OcpSolver
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(ROOT / "problems" / f"{name}.toml")
    free = replace(problem, objects=(), contacts=())
    sol = OcpSolver(free, problem.ocp).solve(load_keyframes(problem))
    for tol in (1e-7, -0.99):
        compared = 0
        for fs in sol.fingers.values():
            radii = bone_radii(fs.form.finger)
            got = violations(fs.form, fs.z, problem.objects, radii, tol)
            ref = _violations_numpy(fs.form, fs.z, problem.objects, radii, tol)
            assert len(got) == len(ref), (fs.form.finger.name, len(got), len(ref))
            for a, b in zip(sorted(got), sorted(ref), strict=True):
                assert a[1:3] == b[1:3]
                np.testing.assert_allclose(a[0], b[0], rtol=0, atol=5e-8)
                np.testing.assert_allclose(a[3], b[3], rtol=0, atol=1e-6)
                np.testing.assert_allclose(a[4], b[4], rtol=0, atol=1e-9)
                compared += 1
        assert compared >= (5 if tol < 0 else 1), (tol, compared)


def _kernel_search_args(form, objects, radii):
    """What the compiled search takes for one finger of a formulation."""
    from ocp_hand.kinematics import chain_arrays
    from ocp_hand.objects.scene import compiled_scene
    from ocp_hand.ocp.kernel import FingerArgs
    from ocp_hand.ocp.objects import _unit_table

    scene = compiled_scene(objects, radii, chain_arrays(form.finger.chain)[5], paths=True)
    return (form.keys.time_s, form.ts, form.h, FingerArgs(*form.static.kernel_fields()), scene,
            _unit_table())  # fmt: skip


@pytest.mark.slow
def test_a_bone_end_moves_no_further_than_its_reach_allows():
    """The compiled search's bound on how far a bone end moves when the angles change
    (``sum_i |dq_i| reach[i]``, :func:`ocp_hand.ocp.kernel.worst_points._reach`) against the
    chain's forward kinematics, on every finger of the 3D hand, at random poses and random
    changes from 1e-6 to 1 rad: never exceeded, and reached within a factor of 10 by some
    change (the bound is not vacuous)."""
    from ocp_hand.objects.scene import bone_radii, bone_segments
    from ocp_hand.ocp.kernel.worst_points import _reach
    from ocp_hand.ocp.solver import OcpSolver
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(HANDRAIL)
    free = replace(problem, objects=(), contacts=())
    sol = OcpSolver(free, problem.ocp).solve(load_keyframes(problem))
    for fs in sol.fingers.values():
        finger = fs.form.finger
        radii = bone_radii(finger)
        _, _, _, args, scene, _ = _kernel_search_args(fs.form, problem.objects, radii)
        reach = _reach(args, scene.owned)
        lo, hi = finger.lower_rad, finger.upper_rad
        tightest = np.inf
        for _ in range(300):
            q = RNG.uniform(lo, hi)
            dq = RNG.normal(size=q.size) * 10.0 ** RNG.uniform(-6, 0)
            a0, b0 = bone_segments(finger, q[None])
            a1, b1 = bone_segments(finger, (q + dq)[None])
            ends0 = np.vstack([a0[0], b0[0, -1:]])
            ends1 = np.vstack([a1[0], b1[0, -1:]])
            moved = np.linalg.norm(ends1 - ends0, axis=1)
            bound = np.abs(dq) @ reach
            assert np.all(moved <= bound * (1 + 1e-9) + 1e-12), (finger.name, moved, bound)
            with np.errstate(divide="ignore", invalid="ignore"):
                tightest = min(tightest, float(np.nanmin(np.where(moved > 0, bound / moved,
                                                                  np.inf))))  # fmt: skip
        assert tightest <= 10.0, (finger.name, tightest)


@pytest.mark.slow
def test_a_search_since_the_last_finds_what_a_fresh_search_finds():
    """The exchange's searches after its first (``_search`` with ``since``: a sample the
    change since the last search cannot bring within 1 mm of an object keeps its bound,
    with no pose worked out) find exactly the points a fresh search finds (the same
    arrays), on the handrail's fingers: from the object-free answer to the answer with the
    rows, halfway, and a change of 1e-6 rad in every unknown (where most samples keep their
    bounds)."""
    from ocp_hand.objects.scene import bone_radii
    from ocp_hand.ocp.kernel.worst_points import _reach, _search, object_search
    from ocp_hand.ocp.solver import OcpSolver
    from ocp_hand.ocp.tolerances import OBJECT_ADD_MM, SEARCH_SAMPLES
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(HANDRAIL)
    kf = load_keyframes(problem)
    free = replace(problem, objects=(), contacts=())
    start = OcpSolver(free, problem.ocp).solve(kf)
    answer = OcpSolver(problem, problem.ocp).solve(kf)
    compared = 0
    for name, fs in start.fingers.items():
        z0 = fs.z
        z1 = answer.fingers[name].z
        if z1.shape != z0.shape:
            continue
        form = fs.form
        args = _kernel_search_args(form, problem.objects, bone_radii(form.finger))
        reach = _reach(args[3], args[4].owned)
        v = np.empty((len(problem.objects), form.K - 1, SEARCH_SAMPLES + 1, len(args[4].radii)))
        last = z0.copy()
        _search(last, *args, OBJECT_ADD_MM, v, np.zeros(z0.size), reach, False)
        steps = [0.5 * (z0 + z1), z1, z1 + 1e-6 * RNG.choice([-1.0, 1.0], size=z1.size)]
        for z in steps:
            got = _search(z, *args, OBJECT_ADD_MM, v, z - last, reach, True)
            ref = object_search(z, *args, OBJECT_ADD_MM)
            for g, r in zip(got, ref, strict=True):
                np.testing.assert_array_equal(g, r)
            compared += len(ref[0])
            last = z
    assert compared >= 5


@pytest.mark.slow
@pytest.mark.parametrize("name", ["handrail_power_grasp_3d", "ball_handed_into_pinch_3d"])
def test_the_kernels_path_depths_are_every_poses(name):
    """The straight paths' depths by the compiled kernel (which works out a pose only where
    the last one does not keep every bone clear of fixed objects up to it; a moving object
    placed by its path's splines in the kernel along each path's span of time) against
    every pose's distances in numpy (the bones' ends against each shape's distance, a
    moving object where scipy's splines of its path have it: ``ends_distances`` at all
    33), on the fingers of the handrail and of the ball handed into the pinch: random paths
    within the bounds (through the object, by it and away from it) and the paths between
    the key frames as moved. The same depth to 1e-9 mm (1e-12 for the fixed rail), and the
    same object where the path goes in; the kernel's distances at the poses
    (``object_distances``) the numpy ones to 1e-9 mm."""
    from ocp_hand.keyframes import check_bounds
    from ocp_hand.objects.correct import PATH_SAMPLES, correct_keyframes, path_depths
    from ocp_hand.objects.scene import bone_radii, bone_segments, ends_distances, object_distances
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(ROOT / "problems" / f"{name}.toml")
    moving = any(o.moves for o in problem.objects)
    tol = 1e-9 if moving else 1e-12
    kf = check_bounds(load_keyframes(problem), problem.hand)
    moved, _ = correct_keyframes(problem.hand, kf, problem.objects, problem.contacts)
    inside = 0
    for f in problem.hand.names:
        finger = problem.hand[f]
        radii = bone_radii(finger)
        q = moved[f].angles_rad(finger.fixed_deg, finger.rest_deg)
        t_key = moved[f].time_s
        lo, hi = finger.lower_rad, finger.upper_rad
        q_from = np.vstack([q[:-1], RNG.uniform(lo, hi, size=(40, lo.size))])
        q_to = np.vstack([q[1:], RNG.uniform(lo, hi, size=(40, lo.size))])
        start = RNG.uniform(t_key[0], t_key[-1], size=40)
        spans = np.vstack([np.column_stack([t_key[:-1], t_key[1:]]),
                           np.column_stack([start, start + 0.08])])  # fmt: skip
        depth, obj = path_depths(finger, q_from, q_to, problem.objects, radii,
                                 spans if moving else None)  # fmt: skip
        s = np.linspace(0.0, 1.0, PATH_SAMPLES)
        for i in range(q_from.shape[0]):
            poses = q_from[i] + s[:, None] * (q_to[i] - q_from[i])
            t = spans[i, 0] + s * (spans[i, 1] - spans[i, 0]) if moving else None
            d, _ = ends_distances(*bone_segments(finger, poses), problem.objects, radii, t)
            np.testing.assert_allclose(
                object_distances(finger, poses, problem.objects, radii, t)[0], d, rtol=0,
                atol=1e-9,
            )  # fmt: skip
            want = max(-float(d.min()), 0.0)
            assert abs(depth[i] - want) <= tol, (f, i, depth[i], want)
            if want > tol:
                inside += 1
                assert obj[i] == np.unravel_index(d.argmin(), d.shape)[0]
    assert inside >= (20 if not moving else 5)


@pytest.mark.parametrize("shape", [Cylinder(16.5, 80.0), Box((30.0, 20.0, 50.0))],
                         ids=lambda s: s.name)  # fmt: skip
def test_a_shapes_gradient_is_its_distances_derivative(shape):
    """The compiled kernel's closed-form slope along each axis (its gradient, which the
    capsule distance's false position follows) against central differences of the signed
    distance at random points inside and out (away from the kinks, where it has none), and
    a unit vector everywhere."""
    from ocp_hand.objects.distance import _shape_args
    from ocp_hand.ocp.kernel.capsules import _slope

    kind, prm = _shape_args(shape)
    dims = np.zeros(3)
    dims[: prm.size] = prm
    p = RNG.normal(scale=25.0, size=(2000, 3))
    h = 1e-5
    fd = np.stack([(shape.signed_distance(p + h * e) - shape.signed_distance(p - h * e)) / (2 * h)
                   for e in np.eye(3)], axis=-1)  # fmt: skip
    g = np.array([[_slope(kind, tuple(dims), (*x, *e), 0.0) for e in np.eye(3)] for x in p])
    np.testing.assert_allclose(np.linalg.norm(g, axis=-1), 1.0, atol=1e-12)
    smooth = np.linalg.norm(fd, axis=-1) > 1 - 1e-6  # a kink between p - h and p + h: not
    assert smooth.sum() > 1900
    np.testing.assert_allclose(g[smooth], fd[smooth], atol=1e-6)


def test_a_cylinders_kinks_are_where_side_and_end_are_as_far():
    """Each kink the compiled kernel finds on random segments (where the capsule distance's
    slope turns from negative to positive) has the distance to the side equal to the
    distance to an end plane (to 1e-9 mm), and inside the cylinder there the signed
    distance is that common value; a segment from beside the cylinder's side out past its
    end has one where the two are as far."""
    from ocp_hand.ocp.kernel.capsules import _at_kink

    shape = Cylinder(16.5, 80.0)
    cyl = (16.5, 80.0, 0.0)
    d = RNG.normal(scale=60.0, size=(500, 3))
    a = RNG.normal(scale=30.0, size=(500, 3)) - d / 2
    s = np.array([_at_kink(cyl, (*a[i], *d[i]), 0.0, 1.0, 1e-13) for i in range(500)])
    found = np.isfinite(s)
    assert found.sum() > 10
    p = a[found] + s[found][:, None] * d[found]
    side = np.hypot(p[:, 0], p[:, 1]) - 16.5
    end = np.abs(p[:, 2]) - 40.0
    np.testing.assert_allclose(side, end, atol=1e-9)
    inside = (side <= 0) & (np.abs(p[:, 2]) <= 40.0)
    np.testing.assert_allclose(shape.signed_distance(p[inside]), side[inside], atol=1e-9)
    at = _at_kink(cyl, (0.0, -30.0, 20.0, 0.0, 60.0, 40.0), 0.0, 1.0, 1e-13)
    q = np.array([0.0, -30.0 + 60.0 * at, 20.0 + 40.0 * at])
    assert np.hypot(q[0], q[1]) - 16.5 == pytest.approx(q[2] - 40.0, abs=1e-9)


def test_a_mesh_object_takes_the_mesh_distance(tmp_path):
    """An STL through trimesh: the same distance as the closed form of the shape it meshes
    (to its sag), along a segment too."""
    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=5, radius=20.0).export(path)
    from ocp_hand.objects.shapes import load_mesh

    shape = load_mesh("test", str(path), None)
    assert isinstance(shape, MeshShape)
    p = RNG.normal(scale=25.0, size=(100, 3))
    np.testing.assert_allclose(shape.signed_distance(p), Sphere(20.0).signed_distance(p), atol=0.04)
    a = np.array([[-40.0, 5.0, 0.0]])
    b = np.array([[40.0, 5.0, 0.0]])
    d, _ = segment_signed_distance(shape, a, b, 2.0)
    assert d[0] == pytest.approx(-17.0, abs=0.05)


HAND = """
name = "grasp"
[hand]
fingers = ["thumb", "index", "middle", "ring", "little"]
model = "3d"
[keyframes]
file = "{kf}"
"""
CYLINDER = """
[[objects]]
name = "rail"
shape = "cylinder"
radius_mm = 16.5
length_mm = 200.0
position_mm = [32.0, 100.0, 0.0]
rotation_deg = [0.0, 0.0, 15.0]
"""


def test_objects_and_contacts_parse(tmp_path):
    text = (
        HAND.format(kf="k.csv")
        + CYLINDER
        + """
[[contacts]]
finger = "index"
from_s = 0.6
"""
    )
    p = parse_problem(text, "p.toml", tmp_path)
    (rail,) = p.objects
    assert rail.name == "rail" and rail.shape == Cylinder(16.5, 200.0)
    # across the palm (its axis, z, the palm's z), turned 15 deg about it
    np.testing.assert_allclose(rail.rotation @ [0, 0, 1], [0, 0, 1], atol=1e-12)
    c15, s15 = np.cos(np.radians(15)), np.sin(np.radians(15))
    np.testing.assert_allclose(rail.rotation @ [1, 0, 0], [c15, s15, 0], atol=1e-12)
    np.testing.assert_allclose(rail.to_local(rail.position_mm), 0.0, atol=1e-12)
    (c,) = p.contacts
    assert (c.finger, c.object, c.pad, c.from_s, c.stay) == ("index", "rail", "distal", 0.6, False)


@pytest.mark.parametrize(
    "extra,needle",
    [
        ('[[objects]]\nshape = "cylindre"\nradius_mm = 5\nposition_mm = [0, 0, 0]\n',
         "cylindre"),
        ('[[objects]]\nshape = "sphere"\nradius_mm = 30\nposition_mm = [0, 60, 0]\n',
         "overlaps the palm: it is"),
        ('[[objects]]\nshape = "sphere"\nradius_mm = -3\nposition_mm = [90, 60, 0]\n',
         "radius_mm must be a positive number"),
        ('[[objects]]\nshape = "box"\nsize_mm = [1, 2]\nposition_mm = [90, 60, 0]\n',
         "size_mm must be [x, y, z]"),
        ('[[objects]]\nshape = "sphere"\nradius_mm = 3\nlength_mm = 4\nposition_mm = [90, 0, 0]\n',
         "a sphere takes radius_mm, not length_mm"),
        (CYLINDER + '[[contacts]]\nfinger = "pinky"\n', "no finger 'pinky' in the problem"),
        (CYLINDER + '[[contacts]]\nfinger = "index"\npad = "nail"\n', "pad"),
        ('[[contacts]]\nfinger = "index"\n', "contacts need an object"),
        (CYLINDER + '[[contacts]]\nfinger = "index"\nstay = "yes"\n',
         "stay must be true or false"),
        ('[[objects]]\nshape = "mesh"\nfile = "open.stl"\nposition_mm = [90, 60, 0]\n',
         "not watertight"),
        ('[[objects]]\nshape = "sphere"\nradius_mm = 5\n[[objects.path]]\ntime_s = 0\n'
         'position_mm = [90, 60, 0]\n', "path needs at least two key frames, got 1"),
        ('[[objects]]\nshape = "sphere"\nradius_mm = 5\n[[objects.path]]\ntime_s = 0.5\n'
         'position_mm = [90, 60, 0]\n[[objects.path]]\ntime_s = 0.5\n'
         'position_mm = [90, 70, 0]\n', "path[1]: time_s 0.5 s is not after 0.5 s"),
        ('[[objects]]\nshape = "sphere"\nradius_mm = 5\n[[objects.path]]\ntime_s = 0\n'
         'position_mm = [90, 60, 0]\n[[objects.path]]\ntime_s = 1\nspeed = 3\n', "speed"),
        ('[[objects]]\nshape = "sphere"\nradius_mm = 5\n[[objects.path]]\ntime_s = 0\n'
         'position_mm = [90, 60, 0]\n[[objects.path]]\ntime_s = 1\n',
         "path[1]: position_mm is needed"),
        ('[[objects]]\nshape = "sphere"\nradius_mm = 30\n[[objects.path]]\ntime_s = 0\n'
         'position_mm = [90, 60, 0]\n[[objects.path]]\ntime_s = 1\n'
         'position_mm = [0, 60, 0]\n', "overlaps the palm at 1 s"),
    ],
)  # fmt: skip
def test_bad_objects_and_contacts_are_one_line(tmp_path, capsys, extra, needle):
    """Through ``ocp-hand solve``: one line, exit 2, nothing written."""
    open_box = trimesh.creation.box(extents=(10, 10, 10))
    open_box.faces = open_box.faces[:-2]  # a hole: two triangles gone
    open_box.export(tmp_path / "open.stl")
    (tmp_path / "k.csv").write_text("time_s,finger,mcp_deg\n")
    problem = tmp_path / "p.toml"
    problem.write_text(HAND.format(kf="k.csv") + extra)
    out = tmp_path / "out.csv"
    status, err, _ = run(capsys, "solve", str(problem), "-o", str(out))
    assert_one_line(status, err, needle)
    assert not out.exists()


def test_objects_need_the_3d_hand(tmp_path, capsys):
    paper = (ROOT / "problems" / "paper_single_finger.toml").read_text()
    problem = tmp_path / "p.toml"
    problem.write_text(
        paper.replace("../data/", str(ROOT / "data") + "/")
        + '\n[[objects]]\nshape = "sphere"\nradius_mm = 5\nposition_mm = [50, 50, 0]\n'
    )
    status, err, _ = run(capsys, "solve", str(problem), "-o", str(tmp_path / "o.csv"))
    assert_one_line(status, err, "objects need the 3D hand")


# -- key frames and the objects -------------------------------------------------------------

HANDRAIL = ROOT / "problems" / "handrail_power_grasp_3d.toml"


@pytest.fixture(scope="module")
def handrail():
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(HANDRAIL)
    return problem, load_keyframes(problem)


@pytest.mark.slow
@pytest.mark.parametrize("couple", [None, 0.8])
def test_the_compiled_bones_on_the_spline_are_the_formulations(handrail, couple):
    """The bones' ends at spline times by the compiled kernel's sampler and chain (what the
    object rows' search takes, :func:`~ocp_hand.ocp.objects.spline_bones`) equal the
    formulation's own sample, its joints filled in, through the numpy chain, at times
    inside the clip and outside it (held), with and without the coupling."""
    from ocp_hand.kinematics import chain_frames
    from ocp_hand.ocp import build
    from ocp_hand.ocp.objects import spline_bones

    problem, kf = handrail
    problem = replace(problem, objects=(), contacts=(),
                      ocp=replace(problem.ocp, couple_dip_pip=couple))  # fmt: skip
    sol = build(problem).solve(kf)
    t = np.linspace(-0.1, 1.1, 301)
    for name in problem.hand.names:
        f = sol.fingers[name]
        form = f.form
        a, b = spline_bones(form, f.z, t)
        pts = chain_frames(form.finger.chain, form.full_angles(form.sample(f.z, t)))[0][:, ::-1]
        np.testing.assert_allclose(a, pts[:, :-1], rtol=0, atol=1e-11)
        np.testing.assert_allclose(b, pts[:, 1:], rtol=0, atol=1e-11)


@pytest.mark.slow
@pytest.mark.parametrize("couple", [None, 0.8])
def test_the_compiled_fingertips_and_jacobians_are_the_formulations(handrail, couple):
    """The fingertips and Jacobians at the fingertip key frames by the compiled chain (what
    the object exchange's held values take, :func:`~ocp_hand.ocp.kernel.knot_tips`) equal
    the formulation's numpy ones, in the equality's coordinates and the free joints, with
    and without the coupling; the held values from them are the same; and the fingertips of
    whole poses (:func:`~ocp_hand.objects.scene.fingertips`) are the model's."""
    from ocp_hand.objects.scene import fingertips
    from ocp_hand.ocp import build
    from ocp_hand.ocp.kernel import FingerArgs, knot_tips

    problem, kf = handrail
    problem = replace(problem, objects=(), contacts=(),
                      ocp=replace(problem.ocp, couple_dip_pip=couple))  # fmt: skip
    solver = build(problem)
    sol = solver.solve(kf)
    rng = np.random.default_rng(5)
    for name in problem.hand.names:
        f = sol.fingers[name]
        form = f.form
        inputs = solver.kernel_inputs(form)
        assert inputs is not None
        z = f.z + rng.normal(0.0, 0.05, f.z.size)  # off the answer: bounds and all
        keys = np.ascontiguousarray(form.tip_keys, dtype=np.int64)
        tips, jac = knot_tips(z, keys, form.nj, FingerArgs(*inputs.finger))
        ref_tips, ref_jac = form.tips_and_jacobians(z)
        np.testing.assert_allclose(tips, ref_tips, rtol=0, atol=1e-11)
        np.testing.assert_allclose(jac, ref_jac, rtol=0, atol=1e-11)
        np.testing.assert_array_equal(form.held_values(z, jac), form.held_values(z))
        q = rng.uniform(
            form.finger.lower_rad, form.finger.upper_rad, (20, form.finger.lower_rad.size)
        )
        np.testing.assert_allclose(
            fingertips(form.finger, q), form.finger.tip(q), rtol=0, atol=1e-11
        )


def _distances_at_keyframes(problem, kf):
    from ocp_hand.objects import bone_distances, bone_radii

    out = {}
    for f in problem.hand.names:
        fg = problem.hand[f]
        q = kf[f].angles_rad(fg.fixed_deg, fg.rest_deg)
        out[f] = np.stack([bone_distances(fg, q, o, bone_radii(fg)) for o in problem.objects])
    return out  # finger -> (objects, key frames, bones)


def _as_fingertip_targets(problem, kf):
    """The key frames with each finger's fingertip (forward kinematics of its angles) in
    place of its angles."""
    fingers = {}
    for f, fk in kf.fingers.items():
        fg = problem.hand[f]
        tips = fg.tip(fk.angles_rad(fg.fixed_deg, fg.rest_deg))
        fingers[f] = replace(fk, angles_deg=None, tip_mm=tips)
    return replace(kf, fingers=fingers)


def test_fingertip_targets_with_contacts_are_put_on_the_surface(handrail):
    """Fingertip-target key frames of the handrail grasp with its contacts: every target is
    moved out of the rail to the fingertip's radius, and from each contact's time on the
    contact finger's target lies on the rail at that radius (1e-6 mm)."""
    from ocp_hand.objects import bone_radii
    from ocp_hand.objects.correct import CONTACT_TOL_MM, correct_keyframes

    problem, kf = handrail
    tips = _as_fingertip_targets(problem, kf)
    moved, report = correct_keyframes(problem.hand, tips, problem.objects, problem.contacts,
                                      problem.phalanx_radius_mm)  # fmt: skip
    assert report.inside > 0
    rail = problem.objects[0]
    on = 0
    for f in problem.hand.names:
        r = bone_radii(problem.hand[f], problem.phalanx_radius_mm)[-1]
        fk = moved[f]
        d = rail.signed_distance(fk.tip_mm, None) - r
        assert d.min() >= -1e-6, f
        for c in problem.contacts:
            if c.finger == f:
                at = fk.time_s >= c.from_s - 1e-9
                assert np.abs(d[at]).max() <= CONTACT_TOL_MM, f
                on += int(at.sum())
    assert on >= 4


def test_a_contact_off_the_distal_pad_with_fingertip_targets_is_one_line(handrail):
    """A fingertip target places the distal pad only: a contact on another bone of a
    finger whose key frames are fingertip targets is refused in one line."""
    from ocp_hand.errors import InputError
    from ocp_hand.objects.correct import correct_keyframes

    problem, kf = handrail
    contacts = tuple(replace(c, pad="intermediate") if c.finger == "index" else c
                     for c in problem.contacts)  # fmt: skip
    with pytest.raises(InputError, match="index's key frames are fingertip targets") as err:
        correct_keyframes(problem.hand, _as_fingertip_targets(problem, kf), problem.objects,
                          contacts, problem.phalanx_radius_mm)  # fmt: skip
    assert "\n" not in str(err.value) and "contact on its intermediate" in str(err.value)


@pytest.mark.slow
def test_key_frames_pushed_3_mm_into_a_ball_are_moved_out_by_the_least_change(handrail):
    """A 20 mm ball placed so that the index's distal bone is 3 mm inside it at the last
    key frame (the ball's centre on the bone's palmar normal through its midpoint): every key
    frame that was inside is moved out (every bone of every finger clear, to the stated
    clearance), the deepest is reported as 3 mm, the clear ones are untouched, and each move
    is the least: no smaller change of the joints would do (SLSQP's answer checked by
    scipy's trust-constr from another start, on the same clearance)."""
    from dataclasses import replace

    from ocp_hand.objects import GraspObject, bone_radii
    from ocp_hand.objects.correct import correct_keyframes
    from ocp_hand.objects.scene import bone_segments

    problem, kf = handrail
    fg = problem.hand["index"]
    q_last = kf["index"].angles_rad(fg.fixed_deg, fg.rest_deg)[-1:]
    a, b = bone_segments(fg, q_last)
    mid = 0.5 * (a[0, -1] + b[0, -1])
    along = (b[0, -1] - a[0, -1]) / np.linalg.norm(b[0, -1] - a[0, -1])
    from ocp_hand.kinematics import chain_frames

    _, rots = chain_frames(fg.chain, q_last)
    palmar = rots[0, -1][:, 0]  # the distal bone's own x: its palmar side
    assert abs(palmar @ along) < 1e-12
    r = bone_radii(fg)[-1]
    ball = GraspObject("ball", Sphere(20.0), tuple(mid + (20.0 + r - 3.0) * palmar))
    p = replace(problem, objects=(ball,), contacts=())
    before = _distances_at_keyframes(p, kf)
    assert before["index"][0, -1, -1] == pytest.approx(-3.0, abs=1e-9)
    moved_kf, report = correct_keyframes(p.hand, kf, p.objects)
    after = _distances_at_keyframes(p, moved_kf)
    inside = {f: (d.min(axis=(0, 2)) < 0) for f, d in before.items()}
    assert report.inside == sum(int(v.sum()) for v in inside.values()) >= 1
    assert report.deepest_mm == pytest.approx(max(-d.min() for d in before.values()), abs=1e-12)
    assert report.deepest_mm >= 3.0 - 1e-9
    for f in p.hand.names:
        assert after[f].min() >= -1e-9, f
        clear = ~inside[f]
        np.testing.assert_array_equal(moved_kf[f].angles_deg[clear], kf[f].angles_deg[clear])
    # the least change: the last index key frame, from another start, lands on the same pose
    from scipy.optimize import minimize

    from ocp_hand.objects.correct import CLEARANCE_MM, _Distances

    free = list(fg.free_joints())
    q0 = kf["index"].angles_rad(fg.fixed_deg, fg.rest_deg)[-1]
    dist = _Distances(fg, q0, free, (ball,), bone_radii(fg))
    alt = minimize(
        lambda x: np.sum((x - q0[free]) ** 2),
        q0[free] + 0.2,
        method="trust-constr",
        constraints=[{"type": "ineq", "fun": lambda x: dist.value(x).ravel() - CLEARANCE_MM}],
        bounds=list(zip(fg.lower_rad[free], fg.upper_rad[free], strict=True)),
    )
    cols = [kf["index"].joints.index(fg.joints[k]) for k in free]
    ours = np.radians(moved_kf["index"].angles_deg[-1][cols])
    assert np.sum((ours - q0[free]) ** 2) <= np.sum((alt.x - q0[free]) ** 2) + 1e-8


@pytest.mark.slow
def test_contacts_put_every_pad_on_the_handrail_from_their_time(handrail, tmp_path, capsys):
    """The shipped handrail: from 0.8 s every long finger's distal pad is on the surface to
    1e-6 mm in the moved key frames, every bone out; joint-space PCHIP through them, sampled
    at the key frames, keeps them there; the result counts what was moved (the
    optimisation's contacts: the slow handrail test below)."""
    from ocp_hand.methods import solve
    from ocp_hand.objects.correct import correct_keyframes
    from ocp_hand.objects.measure import contact_errors

    problem, kf = handrail
    moved, report = correct_keyframes(problem.hand, kf, problem.objects, problem.contacts)
    after = _distances_at_keyframes(problem, moved)
    for c in problem.contacts:
        on = moved[c.finger].time_s >= c.from_s - 1e-9
        assert on.sum() == 3
        pad = after[c.finger][0][on][:, -1]
        np.testing.assert_allclose(pad, 0.0, atol=1e-6)
    assert min(d.min() for d in after.values()) >= -1e-9
    assert report.inside >= 10 and report.deepest_mm > 5.0  # the glove's grasp is in the rail
    traj = solve(problem, kf, "joint-pchip", sample_at="keyframes")  # through the key frames
    err = contact_errors(traj, problem.objects, problem.contacts)
    assert err["max_error_mm"] <= 1e-6
    assert traj.result.details["objects"]["inside"] == report.inside


def test_strict_refuses_a_key_frame_deep_in_the_object(tmp_path, capsys):
    out = tmp_path / "t.csv"
    status, err, _ = run(capsys, "solve", str(HANDRAIL), "--strict", "-o", str(out))
    assert_one_line(status, err, "more than --strict allows (1 mm)")
    assert not out.exists()


@pytest.mark.slow
def test_the_report_measures_every_method_against_the_object(tmp_path):
    """``report`` on the handrail: each method's deepest penetration and contact error in
    metrics.json and the table, the objects drawn in the 3D figure, the moves in the
    findings."""
    import json

    from ocp_hand.cli import main

    out = tmp_path / "rep"
    argv = ["report", str(HANDRAIL), "--methods", "joint-pchip,joint-spline", "-o", str(out),
            "--quiet"]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads((out / "metrics.json").read_text())
    for m in ("joint-pchip", "joint-spline"):
        v = doc["methods"][m]
        assert v["penetration_mm"] >= 0 and v["contact_error_mm"] <= 1e-6, v
    md = (out / "report.md").read_text()
    assert "deepest into an object [mm]" in md and "key frames were inside an object" in md
    assert "orange, the objects' outlines" in md


# -- the trajectory optimisation with objects ------------------------------------------------

PINCH = ROOT / "problems" / "sphere_pinch_3d.toml"
HANDED = ROOT / "problems" / "ball_handed_into_pinch_3d.toml"


def _dense_check(problem, traj_method, n=4001):
    """The answer of ``traj_method`` resampled densely (``n`` times over the clip, far more
    than its frames): the deepest any bone goes into any object [mm], the largest bound
    violation [deg], and the contacts' pad distances at their key frames [mm]."""
    from ocp_hand.methods import solve
    from ocp_hand.objects.measure import contact_errors, penetration
    from ocp_hand.sources import load_keyframes

    kf = load_keyframes(problem)
    span = kf.span_s
    times = {f: np.union1d(np.linspace(span[0], span[1], n), kf[f].time_s)
             for f in problem.hand.names}  # fmt: skip
    dense = solve(problem, kf, traj_method, times=times)  # the key frames among the times
    pen = penetration(dense, problem.objects)
    con = contact_errors(dense, problem.objects, problem.contacts)
    return pen, dense.max_bound_violation_deg(), con, dense


@pytest.mark.slow
@pytest.mark.parametrize("method", ["ocp", "ocp-joint"])
def test_the_pinch_goes_into_the_ball_nowhere_in_time(method):
    """The sphere pinch (the glove's key frames 2-3 mm into the ball): resampled at 4001
    times, no bone of any finger is more than 1e-6 mm inside the ball, no bound is broken
    by more than 1e-9 deg, both pads are on the ball at their contact key frames to 1e-6 mm;
    the joint-space spline through the same key frames does go into it (the rows are what
    keep the optimisation out)."""
    from ocp_hand.problem import load_problem

    problem = load_problem(PINCH)
    pen, bound, con, traj = _dense_check(problem, method)
    assert pen["max_depth_mm"] <= 1e-6, pen
    assert bound <= 1e-9
    assert con["max_error_mm"] <= 1e-6, con
    solves = traj.result.details["object_solves"]
    assert set(solves) == {"thumb", "index"} and all(s["rows"] > 0 for s in solves.values())
    spline, *_ = _dense_check(problem, "joint-spline")
    assert spline["max_depth_mm"] > 0.01  # what the rows prevent


@pytest.mark.slow
def test_the_handrail_grasp_goes_into_the_rail_nowhere_in_time():
    """The handrail power grasp (key frames up to 15 mm into the rail): resampled at 4001
    times, every finger out of the rail to 1e-6 mm, bounds kept, the four pads on the rail at
    their contact key frames."""
    from ocp_hand.problem import load_problem

    problem = load_problem(HANDRAIL)
    pen, bound, con, _ = _dense_check(problem, "ocp")  # (ocp-joint: the pinch's test)
    assert pen["max_depth_mm"] <= 1e-6, pen
    assert bound <= 1e-9
    assert con["max_error_mm"] <= 1e-6, con


def test_a_mesh_object_is_refused_by_the_trajectory_optimisation_in_one_line(tmp_path, capsys):
    """The OCP keeps fingers out of the closed-form shapes; a mesh object (a ball's STL
    where the pinch's ball is) is measured and its key frames moved, but the OCP says in one
    line that it cannot hold the rows, and writes nothing."""
    ball = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=2, radius=20.0).export(ball)
    text = PINCH.read_text().replace('shape = "sphere"\nradius_mm = 20.0',
                                     f'shape = "mesh"\nfile = "{ball}"')  # fmt: skip
    text = text.replace("../data/", str(ROOT / "data") + "/")
    problem = tmp_path / "p.toml"
    problem.write_text(text)
    out = tmp_path / "o.csv"
    status, err, _ = run(capsys, "solve", str(problem), "--method", "ocp", "-o", str(out))
    assert_one_line(status, err, "a mesh object has no closed form for it", expected=2)
    assert not out.exists()


def test_the_live_loop_refuses_a_problem_with_objects_in_one_line(capsys):
    """The live loop holds the rig's start pose until its first solution (the handrail's
    thumb starts 5.5 mm inside the rail, measured) and its window with objects takes 5-15
    ms a key frame, which upsets the setpoints' timing: it says so before it starts."""
    status, err, _ = run(capsys, "live", str(HANDRAIL), "--demo")
    assert_one_line(status, err, "does not keep the rig's start pose and its holds out")


@pytest.mark.slow
@pytest.mark.parametrize("path", [HANDRAIL, PINCH, HANDED], ids=["handrail", "pinch", "handed"])
def test_a_warm_solve_with_objects_is_the_cold_one(path):
    """The solver object with objects, the same key frames solved again warm from its
    answer: the key frames' moves are the cold solve's (reused, not made again), the
    answer the cold one to 1e-6 deg on a 2001-time resampling (the solvers' equality;
    measured: 1.3e-7 deg, the object-free answer it starts from being the cold one's to
    the solver's tolerance, not to round-off), every finger that needed the rows solved
    with them again."""
    from ocp_hand.ocp import build
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(path)
    kf = load_keyframes(problem)
    solver = build(problem)
    cold = solver.solve(kf)
    warm = solver.solve(kf, warm_start=cold)
    assert warm.moved is not None and cold.moved is not None
    assert warm.moved.report == cold.moved.report and cold.moved.report.inside > 0
    t = np.linspace(0.0, kf.span_s[1], 2001)
    for f in problem.hand.names:
        assert np.abs(warm.sample(f, t) - cold.sample(f, t)).max() <= 1e-6, f
        st_c, st_w = cold.fingers[f].object_stats, warm.fingers[f].object_stats
        assert st_c is not None and st_w is not None
        assert bool(st_w.rounds) == bool(st_c.rounds), f


@pytest.mark.slow
def test_a_staying_contact_holds_the_pads_on_the_ball_between_key_frames(tmp_path):
    """The pinch with ``stay = true`` on both contacts: from 0.8 s the pads are on the ball
    at every one of 4001 times (1e-6 mm; measured 3e-8), not only at the key frames as
    without it (there they leave it by 1e-3-1e-2 mm in between), nothing goes into it,
    and IPOPT solves the fingers that hold (the fast solver does not take the rows)."""
    from ocp_hand.methods import solve
    from ocp_hand.objects.measure import contact_errors, penetration
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    text = PINCH.read_text().replace("../data/", str(ROOT / "data") + "/")
    (tmp_path / "stay.toml").write_text(text.replace("from_s = 0.8", "from_s = 0.8\nstay = true"))
    gaps = {}
    for name, path in (("stay", tmp_path / "stay.toml"), ("keys", PINCH)):
        problem = load_problem(path)
        kf = load_keyframes(problem)
        t = np.linspace(0.0, kf.span_s[1], 4001)
        traj = solve(problem, kf, "ocp", times={f: t for f in problem.hand.names})
        assert penetration(traj, problem.objects)["max_depth_mm"] <= 1e-6
        held = replace(problem, contacts=tuple(replace(c, stay=True) for c in problem.contacts))
        gaps[name] = contact_errors(traj, held.objects, held.contacts)["stay_max_mm"]
        if name == "stay":
            assert traj.result.details["objects"]["stay_max_mm"] == gaps["stay"]
            solvers = {f: v["solver"] for f, v in traj.result.details["object_solves"].items()}
            assert solvers == {"thumb": "ipopt", "index": "ipopt"}
    assert gaps["stay"] <= 1e-6 and gaps["keys"] >= 1e-3, gaps


def test_an_objects_path_passes_its_key_frames_and_rests_at_its_ends():
    """ObjectPath: the pose at each of its key frames is the one given; held before the
    first and after the last; the centre's velocity 0 at both ends (clamped) and
    continuous at an inner key frame (central differences either side)."""
    from ocp_hand.objects.scene import ObjectPath

    path = ObjectPath((0.0, 0.4, 1.0), ((0.0, 0.0, 0.0), (10.0, 5.0, 0.0), (10.0, 20.0, -5.0)),
                      ((0.0, 0.0, 0.0), (0.0, 30.0, 0.0), (10.0, 30.0, 45.0)))  # fmt: skip
    from scipy.spatial.transform import Rotation

    rot, centre = path.at(np.array([0.0, 0.4, 1.0]))
    np.testing.assert_allclose(centre, path.position_mm, atol=1e-12)
    want = Rotation.from_euler("XYZ", path.rotation_deg, degrees=True).as_matrix()
    np.testing.assert_allclose(rot, want, atol=1e-12)
    r_out, c_out = path.at(np.array([-1.0, 3.0]))
    np.testing.assert_allclose(c_out, [path.position_mm[0], path.position_mm[-1]], atol=1e-12)
    np.testing.assert_allclose(r_out, want[[0, -1]], atol=1e-12)
    h = 1e-6
    for t in (0.0, 1.0):  # at rest: it moves by its acceleration's h^2 / 2 (1e-10 mm), not h
        _, c = path.at(np.array([t - h, t, t + h]))
        assert np.abs(c[[0, 2]] - c[1]).max() <= 1e-9
    _, c = path.at(np.array([0.4 - 2 * h, 0.4 - h, 0.4 + h, 0.4 + 2 * h]))
    np.testing.assert_allclose((c[1] - c[0]) / h, (c[3] - c[2]) / h, atol=1e-3)


@pytest.mark.slow
def test_a_ball_that_moves_while_held_keeps_the_pads_on_it(tmp_path):
    """The handed ball drifting 4.6 mm on (at about 10 mm/s) while the pinch holds it from
    0.8 s: every pad on its surface at the contact key frames (1e-6 mm), no bone in it on a
    4001-time resampling (1e-6 mm), and at an inner contact knot the pad's distance does not
    change (its rate below 0.01 mm/s: the joints' rates make up for the ball's own motion,
    which alone changes it by several mm/s)."""
    from ocp_hand.methods import solve
    from ocp_hand.objects.measure import contact_errors, penetration
    from ocp_hand.objects.scene import bone_distances, bone_radii
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    text = HANDED.read_text().replace("../data/", str(ROOT / "data") + "/")
    text = text.replace(
        "[[contacts]]",
        "[[objects.path]]\ntime_s = 1.2\nposition_mm = [76.8, 115.4, -47.9]\n\n[[contacts]]",
        1,
    )
    (tmp_path / "drift.toml").write_text(text)
    problem = load_problem(tmp_path / "drift.toml")
    kf = load_keyframes(problem)
    t = np.union1d(np.linspace(0.0, kf.span_s[1], 4001), kf["index"].time_s)
    traj = solve(problem, kf, "ocp", times={f: t for f in problem.hand.names})
    at_keys = solve(problem, kf, "ocp", sample_at="keyframes")
    assert penetration(traj, problem.objects)["max_depth_mm"] <= 1e-6
    assert contact_errors(at_keys, problem.objects, problem.contacts)["max_error_mm"] <= 1e-6
    ball = problem.objects[0]
    inner = kf["index"].time_s[(kf["index"].time_s > 0.8) & (kf["index"].time_s < kf.span_s[1])]
    assert inner.size
    for c in problem.contacts:
        fg = problem.hand[c.finger]
        ft = traj.fingers[c.finger]
        d = bone_distances(fg, ft.q_rad, ball, bone_radii(fg), ft.time_s)[:, -1]
        for tk in inner:
            i = int(np.argmin(np.abs(t - tk)))
            rate = (d[i + 1] - d[i - 1]) / (t[i + 1] - t[i - 1])
            still = bone_distances(fg, ft.q_rad[[i, i]], ball, bone_radii(fg),
                                   np.array([t[i - 1], t[i + 1]]))[:, -1]  # fmt: skip
            own = (still[1] - still[0]) / (t[i + 1] - t[i - 1])
            assert abs(rate) <= 1e-2 < abs(own), (c.finger, tk, rate, own)


def test_the_sliding_window_keeps_the_fingers_out_of_the_ball():
    """The pinch pushed key frame by key frame through a sliding window of 7: every
    window's answer keeps every bone out of the ball to 1e-6 mm on an 801-time
    resampling and keeps the bounds, and is a cold solve of the window's key frames to
    1e-6 deg (measured: 2e-8 deg)."""
    from ocp_hand.objects import bone_radii
    from ocp_hand.objects.scene import object_distances
    from ocp_hand.ocp import SlidingWindow, build
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(PINCH)
    kf = load_keyframes(problem)
    window = SlidingWindow(build(problem), 7)
    solved = 0
    for i, t in enumerate(kf[problem.hand.names[0]].time_s):
        sol = window.push(float(t), {f: kf[f].angles_deg[i] for f in problem.hand.names})
        if sol is None:
            continue
        tt = np.linspace(*window.keyframes.span_s, 801)
        cold = build(problem).solve(window.keyframes)
        for f in problem.hand.names:
            fg = problem.hand[f]
            q = sol.sample(f, tt)
            d, _ = object_distances(fg, np.radians(q), problem.objects, bone_radii(fg), tt)
            assert d.min() >= -1e-6, (t, f, d.min())
            assert np.all(q >= np.degrees(fg.lower_rad) - 1e-9), (t, f)
            assert np.all(q <= np.degrees(fg.upper_rad) + 1e-9), (t, f)
            assert np.abs(q - cold.sample(f, tt)).max() <= 1e-6, (t, f)
        solved += sum(bool(fs.object_stats and fs.object_stats.rounds)
                      for fs in sol.fingers.values())  # fmt: skip
    assert solved >= 5  # windows in which a finger needed the rows


def _index_only(tmp_path):
    """The 3D power grasp's index finger alone: its problem and key frames."""
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    src = (ROOT / "data" / "full_hand_3d_power_grasp_keyframes.csv").read_text().splitlines()
    rows = [ln for ln in src if ln.startswith(("#", "time_s")) or ",index," in ln]
    (tmp_path / "k.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "p.toml").write_text(
        'name = "ball"\n[hand]\nfingers = ["index"]\nmodel = "3d"\n'
        '[keyframes]\nfile = "k.csv"\n[output]\nfps = 120.0\n'
    )
    base = load_problem(tmp_path / "p.toml")
    return base, load_keyframes(base)


def _ball_in_the_way(rng, base, kf, first_key):
    """A random ball (radius 8-25 mm) on the index finger's closing path: one of its bones
    (proximal, intermediate or distal) 0.5-5 mm inside it at a random key frame from
    ``first_key``; ``(ball, key frame, radius)``, or None for a ball in the palm at rest."""
    from ocp_hand.kinematics import chain_frames
    from ocp_hand.objects import GraspObject, bone_distances, bone_radii

    fg = base.hand["index"]
    q = kf["index"].angles_rad(fg.fixed_deg, fg.rest_deg)
    k = int(rng.integers(first_key, q.shape[0]))  # a key frame of the closing
    radius = float(rng.uniform(8.0, 25.0))
    depth = float(rng.uniform(0.5, 5.0))
    pts = fg.points(q[k : k + 1])[0, ::-1]  # base to tip
    bone = int(rng.integers(1, 4))
    mid = 0.5 * (pts[bone] + pts[bone + 1])
    palmar = chain_frames(fg.chain, q[k : k + 1])[1][0, bone][:, 0]
    r = bone_radii(fg)[bone]
    ball = GraspObject("ball", Sphere(radius), tuple(mid + (radius + r - depth) * palmar))
    d = bone_distances(fg, np.radians([list(fg.rest_deg.values())]), ball, bone_radii(fg))
    return None if d[0, 0] < 0 else (ball, k, radius)


def _balls_in_the_way(rng, base, kf, first_key, n):
    """``n`` balls of :func:`_ball_in_the_way` in turn (those in the palm at rest passed
    over): ``(ball, key frame, radius)`` each."""
    placed = 0
    while placed < n:
        one = _ball_in_the_way(rng, base, kf, first_key)
        if one is None:  # a ball in the palm: not these tests' case
            continue
        placed += 1
        yield one


def _index_poses(base, kf):
    fg = base.hand["index"]
    return fg, kf["index"].angles_rad(fg.fixed_deg, fg.rest_deg)


def _slsqp_move(dist, x0, lo, hi, clearance):
    """scipy's SLSQP on a key frame's move (every bone ``clearance`` out, no pads)."""
    from scipy.optimize import minimize

    return minimize(lambda v: float(np.sum((v - x0) ** 2)), x0, jac=lambda v: 2 * (v - x0),
                    method="SLSQP", bounds=list(zip(lo, hi, strict=True)),
                    constraints=[{"type": "ineq", "jac": lambda v: dist.jacobian(v)[0],
                                  "fun": lambda v: dist.value(v)[0] - clearance}],
                    options={"ftol": 1e-14, "maxiter": 500})  # fmt: skip


def test_the_compiled_key_frame_move_is_slsqps(tmp_path):
    """The compiled kernel's SQP for a key frame's move (``kernel.moves.move_pose``) against
    scipy's SLSQP on the same problem (every bone 0.01 mm out of a random ball in the index
    finger's way, a key frame 0.5-5 mm inside, from the key frame itself): both feasible,
    the compiled one's change no larger than SLSQP's by more than 1e-9 rad^2 and the two
    poses the same to 1e-5 rad where SLSQP converged (30 balls)."""
    from ocp_hand.objects import bone_radii
    from ocp_hand.objects.correct import (
        CLEAR_TOL_MM,
        CLEARANCE_MM,
        _Distances,
        _move_compiled,
    )

    base, kf = _index_only(tmp_path)
    fg, q_all = _index_poses(base, kf)
    rng = np.random.default_rng(2026)
    free = list(fg.free_joints())
    lo, hi = fg.lower_rad[free], fg.upper_rad[free]
    for compared, (ball, k, _) in enumerate(_balls_in_the_way(rng, base, kf, 3, 30)):
        q0 = q_all[k]
        dist = _Distances(fg, q0, free, (ball,), bone_radii(fg))
        assert dist._compiled is not None
        x0 = np.clip(q0[free], lo, hi)
        x, status = _move_compiled(dist, q0, x0, x0, lo, hi, np.zeros((1, 4), dtype=bool))
        ref = _slsqp_move(dist, x0, lo, hi, CLEARANCE_MM)
        assert status == 0
        assert dist.value(x).min() >= CLEARANCE_MM - CLEAR_TOL_MM
        mine, theirs = float(np.sum((x - x0) ** 2)), float(np.sum((ref.x - x0) ** 2))
        if ref.success and dist.value(ref.x).min() >= CLEARANCE_MM - 1e-6:
            assert mine <= theirs + 1e-9, (compared, mine, theirs)
            np.testing.assert_allclose(x, ref.x, rtol=0, atol=1e-5)


def test_the_compiled_choice_of_a_key_frame_s_move_is_the_move_by_move_one(tmp_path):
    """A key frame's move chosen whole in the compiled kernel (``kernel.moves.choose_move``
    through ``correct_poses_flat``, what ``correct_keyframes`` asks for fixed closed-form
    objects) against the same choice made start by start in Python (``_choose``: each
    start's compiled move, then its feasibility and rank in numpy): the same pose, bit for
    bit, or the same error, on every key frame of the handrail grasp with glove noise (its
    contact pads on the rail) and on key frames inside 20 random balls, each ranked against
    the key frame before it."""
    from ocp_hand.errors import InputError
    from ocp_hand.objects import bone_names, bone_radii
    from ocp_hand.objects.correct import _correct_angles, _move_poses, kernel_scene
    from ocp_hand.synth import builtin_problem, glove_noise

    def both(where, fg, q0, objects, radii, pads, previous):
        kernel = kernel_scene(fg, objects, radii)
        assert kernel is not None
        free = list(fg.free_joints())
        q_all = np.stack([q0] if previous is None else [previous, q0])
        out = []
        try:
            _move_poses(fg, q_all, [(len(q_all) - 1, where, pads, 0.0, "")], objects, radii,
                        np.arange(len(q_all), dtype=float), kernel, free)  # fmt: skip
            out.append(q_all[-1])
        except InputError as exc:
            out.append(str(exc))
        try:
            out.append(_correct_angles(where, fg, q0, objects, radii, pads, previous))
        except InputError as exc:
            out.append(str(exc))
        return out

    problem, kf = builtin_problem("handrail_power_grasp_3d")
    rng = np.random.default_rng(7)
    names = [o.name for o in problem.objects]
    compared = 0
    for noisy in (glove_noise(kf, problem.hand, rng, sd) for sd in (0.5, 2.0, 4.0)):
        for f in problem.hand.names:
            fg = problem.hand[f]
            radii = bone_radii(fg, problem.phalanx_radius_mm)
            bones = list(bone_names(fg))
            q = noisy[f].angles_rad(fg.fixed_deg, fg.rest_deg)
            for k, t in enumerate(noisy[f].time_s):
                pads = [(names.index(c.object), bones.index(c.pad)) for c in problem.contacts
                        if c.finger == f and t >= c.from_s - 1e-9]  # fmt: skip
                a, b = both(f"{f} {t}", fg, q[k], problem.objects, radii, pads,
                            q[k - 1] if k else None)  # fmt: skip
                assert type(a) is type(b) and np.array_equal(a, b), (f, t)
                compared += 1
    base, kf_index = _index_only(tmp_path)
    fg, q_all = _index_poses(base, kf_index)
    for ball, k, _ in _balls_in_the_way(rng, base, kf_index, 3, 20):
        a, b = both("ball", fg, q_all[k], (ball,), bone_radii(fg), [], q_all[k - 1])
        assert type(a) is type(b) and np.array_equal(a, b), k
    assert compared >= 150


@pytest.mark.parametrize(
    "name", ["handrail_power_grasp_3d", "sphere_pinch_3d", "ball_handed_into_pinch_3d"]
)
def test_a_finger_s_key_frames_moved_in_one_compiled_call_are_moved_one_by_one(monkeypatch, name):
    """A finger's key frames moved in one call of the compiled kernel
    (``kernel.moves.correct_poses_flat``, what ``correct_keyframes`` asks for closed-form
    objects, fixed or moving) against the same moves made key frame by key frame in Python
    (``_correct_angles``: its starts, each start's compiled move, its feasibility and rank
    in numpy, the key frame before as moved, a moving object placed at each key frame's
    time): the same key frames and the same report, bit for bit, on the shipped problems
    with glove noise of 0 to 4.5 deg, each correction reusing the one before's moves."""
    import ocp_hand.objects.correct as correct
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes
    from ocp_hand.synth import glove_noise

    def one_by_one(finger, q_all, moves, objects, radii, time_s, kernel, free):
        assert kernel is not None  # closed-form objects: the compiled call's case
        for i, where, pads, _, _ in moves:
            span = (float(time_s[i - 1] if i else time_s[i]), float(time_s[i]))
            q_all[i] = correct._correct_angles(where, finger, q_all[i].copy(), objects, radii,
                                               pads, q_all[i - 1] if i else None, span,
                                               free)  # fmt: skip

    problem = load_problem(ROOT / "problems" / f"{name}.toml")
    kf = load_keyframes(problem)
    rng = np.random.default_rng(11)
    sets = [kf if k % 3 == 0 else glove_noise(kf, problem.hand, rng, 0.5 * k) for k in range(10)]

    def corrections():
        out, known = [], None
        for kk in sets:
            moved, report = correct.correct_keyframes(
                problem.hand, kk, problem.objects, problem.contacts,
                problem.phalanx_radius_mm, known=known,
            )  # fmt: skip
            out.append((moved, report))
            known = correct.MovedKeyFrames(kk, moved, report)
        return out

    whole = corrections()
    monkeypatch.setattr(correct, "_move_poses", one_by_one)
    single = corrections()
    moved_any = 0
    for (a, ra), (b, rb) in zip(whole, single, strict=True):
        assert ra == rb
        moved_any += len(ra.corrections)
        for f in problem.hand.names:
            for x, y in ((a[f].angles_deg, b[f].angles_deg), (a[f].tip_mm, b[f].tip_mm)):
                assert (x is None) == (y is None)
                assert x is None or np.array_equal(x, y, equal_nan=True), f
    assert moved_any >= 20


def test_deep_key_frames_are_moved_out_on_the_side_the_finger_came_from(tmp_path):
    """A 23.8 mm ball on the index finger's closing path, its key frames at 0.48-0.96 s up
    to 30 mm inside it: each moved key frame stays on the side of the one before it (the
    straight path in joint space between consecutive key frames, as moved, no deeper than
    PATH_DEPTH_MM), though the least change of some of them alone (measured: those from
    0.64 s) goes through the ball to its far side."""
    from ocp_hand.objects import GraspObject, bone_distances, bone_radii
    from ocp_hand.objects.correct import (
        PATH_DEPTH_MM,
        _correct_angles,
        correct_keyframes,
        path_depth,
    )

    base, kf = _index_only(tmp_path)
    ball = GraspObject("ball", Sphere(23.756), (61.169, 116.446, -29.481))
    moved, report = correct_keyframes(base.hand, kf, (ball,))
    fg, q = _index_poses(base, moved)
    radii = bone_radii(fg)
    assert report.inside >= 6 and report.deepest_mm > 25.0
    assert report.crossings == ()
    for k in range(q.shape[0] - 1):
        assert path_depth(fg, q[k], q[k + 1], (ball,), radii)[0] <= PATH_DEPTH_MM, k
    # key frames moved each on its own (no key frame before them): some to the far side
    _, q0 = _index_poses(base, kf)
    inside = np.flatnonzero(bone_distances(fg, q0, ball, radii).min(axis=1) < 0)
    alone = {k: _correct_angles("alone", fg, q0[k], (ball,), radii, []) for k in inside}
    through = [k for k in inside if path_depth(fg, q[k - 1], alone[k], (ball,), radii)[0] > 10.0]
    assert through, "no key frame's least change alone goes through the ball"


def test_key_frames_on_both_sides_of_a_ball_are_said_to_be(tmp_path):
    """A glove motion through a 17.6 mm ball (key frames from 0.8 s out of it on its far
    side): the key frames moved out of it cannot all be on one side; the report names the
    two on opposite sides and how deep the straight path between them goes, in its note
    and, when no solver keeps the finger out, in the solve's error."""
    from ocp_hand.objects import GraspObject
    from ocp_hand.objects.correct import PATH_DEPTH_MM, correct_keyframes

    base, kf = _index_only(tmp_path)
    ball = GraspObject("ball", Sphere(17.581), (36.151, 133.06, -35.79))
    moved, report = correct_keyframes(base.hand, kf, (ball,))
    assert len(report.crossings) == 1
    c = report.crossings[0]
    assert (c.finger, c.object) == ("index", "ball") and c.depth_mm > 10 * PATH_DEPTH_MM
    assert c.to_s > c.from_s
    assert "on opposite sides of ball" in report.note()
    assert "on opposite sides of ball" in moved.notes[-1]
    assert report.as_dict()["crossings"][0]["depth_mm"] == c.depth_mm


@pytest.mark.slow
def test_random_balls_in_the_index_finger_s_way_are_kept_out_of_everywhere(tmp_path):
    """Ten random balls (radius 8-25 mm) placed on the index finger's closing path so that
    its key frames go up to 5 mm into them: where `ocp` answers, it keeps every bone out of
    the ball to 1e-6 mm on a 2001-time resampling and keeps the bounds, its key frames moved
    out first. Where the glove's motion goes through the ball (key frames out of it on
    both sides), the solve fails saying so; no other failure is allowed (the message has
    the counts). (No equality of two solvers is tested here.)"""
    from ocp_hand.errors import SolverError
    from ocp_hand.methods import solve
    from ocp_hand.objects.measure import penetration

    base, kf = _index_only(tmp_path)
    rng = np.random.default_rng(7)
    tried, failed, crossed = 0, [], 0
    for case in range(10):
        placed = _ball_in_the_way(rng, base, kf, 4)
        if placed is None:  # a ball in the palm: not this test's case
            continue
        ball, k, radius = placed
        from dataclasses import replace

        problem = replace(base, objects=(ball,))
        times = {"index": np.union1d(np.linspace(0.0, kf.span_s[1], 2001), kf["index"].time_s)}
        tried += 1
        try:
            traj = solve(problem, kf, "ocp", times=times)
        except SolverError as exc:
            if "on opposite sides of ball" in str(exc):  # the glove's motion through it
                crossed += 1
                continue
            failed.append(f"case {case} (key frame {k}, r {radius:.1f} mm): {exc}")
            continue
        pen = penetration(traj, problem.objects)
        assert pen["max_depth_mm"] <= 1e-6, (case, pen)
        assert traj.max_bound_violation_deg() <= 1e-9
        assert traj.result.details["objects"]["inside"] >= 1, case
    assert tried - crossed >= 5
    assert not failed, (
        f"{len(failed)} of {tried} random balls unsolved ({crossed} more with key frames "
        f"on both sides of the ball, said so); first: {failed[0]}"
    )


FAST_PATHS = ("kernel", "numpy")
"""The fast solver's exchange with objects: in the compiled kernel, or in numpy."""


def _fast_and_ipopt(problem, kf, rescue=True, path="kernel"):
    """Per finger that needs object rows: the fast solver's answer with its exchange (by
    ``path``, :data:`FAST_PATHS`; the kernel's asserted to be the one answering), and
    IPOPT's on the same formulation (the fast solver's final object rows and pins, its
    bound rows and any bound point IPOPT's answer then breaks) from the same object-free
    start; their largest angle difference on a 2001-time
    resampling [deg] and relative objective difference. Where the fast solver fails:
    ``(None, why)`` (with the key frames on opposite sides of the ball, if they are), and
    whether IPOPT's own exchange (the fallback) answers (None: not
    tried, without ``rescue``)."""
    from dataclasses import replace

    from ocp_hand.keyframes import check_bounds
    from ocp_hand.objects.correct import correct_keyframes
    from ocp_hand.objects.scene import bone_radii
    from ocp_hand.ocp.objects import (
        contact_rate_rows,
        contacts_met,
        ipopt_once,
        kernel_takes,
        pinned_at_contacts,
        solve_with_objects,
        violations,
    )
    from ocp_hand.ocp.solver import OcpSolver
    from ocp_hand.ocp.tolerances import VIOLATION_ADD

    kf, report = correct_keyframes(problem.hand, check_bounds(kf, problem.hand),
                                   problem.objects, problem.contacts,
                                   problem.phalanx_radius_mm)  # fmt: skip
    free = replace(problem, objects=(), contacts=())  # the object-free answer: the start
    solver = OcpSolver(free, problem.ocp)
    sol = solver.solve(kf)
    objs, cons, radii_over = problem.objects, problem.contacts, problem.phalanx_radius_mm
    out = {}
    for name, fs in sol.fingers.items():
        radii = bone_radii(fs.form.finger, radii_over)
        if not violations(fs.form, fs.z, objs, radii) and contacts_met(fs.form, fs.z, objs, cons,
                                                                        radii):  # fmt: skip
            continue
        kernel = solver.kernel_inputs(fs.form) if path == "kernel" else None
        if path == "kernel":
            assert kernel is not None
        zf, wf, rows, st = solve_with_objects(fs.form, fs.z, fs.working, objs, cons, radii_over,
                                              solver="fast", kernel=kernel)  # fmt: skip
        if st.converged and path == "kernel" and kernel_takes(fs.form, objs):
            assert "(compiled)" in st.message, st.message
        if not st.converged:
            fallback = None
            crossed = report.crossing_line(name)
            if rescue and not crossed:  # key frames on both sides: no motion stays out
                fallback = solve_with_objects(fs.form, fs.z, fs.working, objs, cons, radii_over,
                                              solver="ipopt")[3].converged  # fmt: skip
            out[name] = (None, st.message + (f"; {crossed}" if crossed else ""), fallback)
            continue
        form = pinned_at_contacts(fs.form, objs, cons)
        rate = contact_rate_rows(form, objs, cons, radii)
        # IPOPT on the fast solver's rows, with the bounds everywhere: a bound point its
        # answer breaks is added and it solves again, as the fast solver's search adds them
        pts = wf
        for _ in range(5):
            zi, ist = ipopt_once(form, fs.z, pts, rows, objs, radii, rate)
            broken = form.new_points(zi, pts, VIOLATION_ADD)
            if not len(broken):
                break
            pts = pts.concat(broken)
        t = np.linspace(form.keys.time_s[0], form.keys.time_s[-1], 2001)
        diff = float(np.degrees(np.abs(form.sample(zf, t) - form.sample(zi, t))).max())
        of, oi = form.objective(zf), form.objective(zi)
        out[name] = (diff, (of - oi) / max(abs(oi), 1e-300), ist["return_status"])
    return out


@pytest.mark.parametrize("fast_path", FAST_PATHS)
@pytest.mark.parametrize("path", [HANDRAIL, PINCH, HANDED], ids=["handrail", "pinch", "handed"])
def test_the_fast_solver_equals_ipopt_with_objects_on_the_shipped_problems(path, fast_path):
    """The fast solver with the object rows linearised (its exchange in the compiled kernel
    and in numpy) and IPOPT with them as CasADi expressions, on one formulation (the fast
    solver's rows) from the same start, on the shipped object problems: the same answer to
    1e-6 deg and the same objective to 1e-8 (relative), every finger that needs the rows
    (measured: 3e-8 deg at most)."""
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(path)
    got = _fast_and_ipopt(problem, load_keyframes(problem), path=fast_path)
    assert got, "no finger needed the rows"
    for name, (diff, rel, status) in got.items():
        assert diff is not None, (name, rel)
        assert diff <= 1e-6 and abs(rel) <= 1e-8, (name, diff, rel, status)


RANDOM_BALL_CASES = [(chunk, "kernel") for chunk in range(4)] + [(0, "numpy"), (3, "numpy")]
"""The random balls' chunks by fast path: all 100 balls through the compiled kernel (the
path that answers wherever it takes the finger); the numpy exchange, the fallback, on the
first chunk and on the chunk where it fails to converge (its expected failure)."""


@pytest.mark.slow
@pytest.mark.parametrize(("chunk", "fast_path"), RANDOM_BALL_CASES)
def test_the_fast_solver_equals_ipopt_with_random_balls(tmp_path, chunk, fast_path):
    """100 random balls (25 a chunk) in the index finger's way, its key frames up to 5 mm
    inside: where the fast solver answers, IPOPT on its formulation agrees to 1e-6 deg and
    1e-8 in the objective; a failure counts the cases where the fast solver fails (and
    whether IPOPT's own exchange, the fallback, answers) or they differ more. Balls with the
    key frames on both sides (the glove's motion goes through them) fail saying so, and are
    not compared. Chunks and paths: :data:`RANDOM_BALL_CASES`."""
    from dataclasses import replace

    base, kf = _index_only(tmp_path)
    rng = np.random.default_rng(1000 + chunk)
    compared, failed, apart = 0, [], []
    for ball, _, _ in _balls_in_the_way(rng, base, kf, 3, 25):
        # IPOPT's own exchange costs seconds a case: tried on the first two failures only
        got = _fast_and_ipopt(replace(base, objects=(ball,)), kf, rescue=len(failed) < 2,
                              path=fast_path)  # fmt: skip
        for diff, rel, extra in got.values():
            if diff is None:
                failed.append((rel, extra))
                continue
            compared += 1
            if diff > 1e-6 or abs(rel) > 1e-8:
                apart.append((round(diff, 9), rel, extra))
    assert compared >= 15
    # key frames on opposite sides of the ball (the glove's motion goes through it): no
    # motion between them stays out of it, and the failure says so
    crossed = [f for f in failed if "on opposite sides of ball" in f[0]]
    failed = [f for f in failed if f not in crossed]
    tried = [ok for _, ok in failed if ok is not None]
    if fast_path == "numpy" and failed and not apart and all(tried):
        # measured on chunk 3: the numpy path's exchange runs out (its working set
        # swapping, or 200 SQP iterations) on 2 of 25 balls where the compiled kernel's
        # converges and agrees with IPOPT; the solver's chain then takes IPOPT
        pytest.xfail(f"the numpy path's exchange did not converge on {len(failed)} balls "
                     f"({failed[0][0]}); IPOPT's answered each tried")  # fmt: skip
    assert not (failed or apart), (
        f"chunk {chunk}: {compared} compared, {len(apart)} more than 1e-6 deg or 1e-8 apart "
        f"({apart[:3]}); the fast solver failed on {len(failed)} ({failed[:1]}), IPOPT's "
        f"exchange answered {sum(tried)} of the {len(tried)} tried; {len(crossed)} with "
        f"key frames on both sides of the ball"
    )


@pytest.mark.slow
@pytest.mark.parametrize("path", [HANDRAIL, PINCH], ids=["handrail", "pinch"])
def test_the_compiled_exchange_s_rows_sit_where_their_bones_are_least_far(path):
    """The compiled exchange moves each row it holds onto its touch (``_track_rows``): on
    the shipped handrail and pinch, every answer row a bone touches the object at (within
    1e-9 mm) is where that bone is least far from it in the 6 ms around the row (a
    2401-time resampling, to 1e-9 mm), and the fingers that need rows have some. A row at
    a time fixed where an earlier search found it sits beside its touch instead (measured:
    1e-8 to 1e-7 mm deeper there, the rows' threshold)."""
    from ocp_hand.keyframes import check_bounds
    from ocp_hand.objects.correct import correct_keyframes
    from ocp_hand.objects.scene import bone_radii
    from ocp_hand.ocp.objects import distances, kernel_takes, solve_with_objects
    from ocp_hand.ocp.solver import OcpSolver
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes

    problem = load_problem(path)
    free = replace(problem, objects=(), contacts=())
    solver = OcpSolver(free, problem.ocp)
    kf = check_bounds(load_keyframes(problem), problem.hand)
    kf, _ = correct_keyframes(
        problem.hand, kf, problem.objects, problem.contacts, problem.phalanx_radius_mm
    )
    sol = solver.solve(kf)
    touches = 0
    for fs in sol.fingers.values():
        if not kernel_takes(fs.form, problem.objects):
            continue
        radii = bone_radii(fs.form.finger, problem.phalanx_radius_mm)
        kernel = solver.kernel_inputs(fs.form)
        z, _, rows, st = solve_with_objects(fs.form, fs.z, fs.working, problem.objects,
                                            problem.contacts, problem.phalanx_radius_mm,
                                            solver="fast", kernel=kernel)  # fmt: skip
        if not len(rows):  # its object-free answer is out of every object already
            continue
        assert st.converged and "(compiled)" in st.message, st.message
        t0, t1 = fs.form.keys.time_s[0], fs.form.keys.time_s[-1]
        for t, o, b in zip(rows.time_s, rows.obj, rows.bone, strict=True):
            at = distances(fs.form, z, np.array([t]), problem.objects, radii)[0][o, 0, b]
            if abs(at) > 1e-9:
                continue
            near = np.clip(t + np.linspace(-3e-3, 3e-3, 2401), t0, t1)
            least = distances(fs.form, z, near, problem.objects, radii)[0][o, :, b].min()
            assert least >= at - 1e-9, (fs.form.finger.name, t, o, b, at, least)
            touches += 1
    assert touches >= 2


@pytest.mark.slow
@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_every_object_row_lies_within_the_clip(kernel):
    """The exchange's rows, on both paths, lie at times of the clip: a row beside another
    (``ObjectRows.add_beside``, the kernel's ``_add_rows`` once rows stop tracking) that
    would fall past an end of the clip is put at that end, not on the splines'
    extrapolation outside the trajectory. On the handrail with glove noise of seeds 2 and
    3 the numpy path's thumb gets rows within 0.04 s of the clip's start, where a side row
    half a gap away would fall before it."""
    from ocp_hand.ocp import OcpSolver
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes
    from ocp_hand.synth import glove_noise

    problem = load_problem(HANDRAIL)
    kf = load_keyframes(problem)
    solver = OcpSolver(problem, replace(problem.ocp, kernel=kernel))
    rows_seen = 0
    for seed in (2, 3):
        sol = solver.solve(glove_noise(kf, problem.hand, np.random.default_rng(seed)))
        for name, fs in sol.fingers.items():
            rows = fs.object_rows
            if rows is None:
                continue
            t0, t1 = fs.form.keys.time_s[0], fs.form.keys.time_s[-1]
            outside = [t for t in rows.time_s if not t0 <= t <= t1]
            assert not outside, (name, seed, outside, (t0, t1))
            rows_seen += len(rows)
    assert rows_seen > 0


def test_a_warm_re_solve_s_parts_are_disjoint_pieces_of_its_time():
    """The bench's parts of a warm re-solve with objects (``bench.objects._parts``: the key
    frames' moves, the object-free solves, the compiled exchange's calls and the Python
    around them) are measured pieces of the whole call: each at least 0, the compiled
    calls within the exchanges, the moves and the exchanges there (the handrail, warm from
    a solve of other glove noise), and together no more than the call took."""
    import time

    from ocp_hand.bench.objects import _parts
    from ocp_hand.ocp import build
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes
    from ocp_hand.synth import glove_noise

    problem = load_problem(HANDRAIL)
    assert problem.ocp.threads == 1  # the parts are sequential pieces on one thread
    kf = load_keyframes(problem)
    rng = np.random.default_rng(5)
    solver = build(problem)
    prev = solver.solve(glove_noise(kf, problem.hand, rng))
    t0 = time.perf_counter()
    sol = solver.solve(glove_noise(kf, problem.hand, rng), warm_start=prev)
    total = time.perf_counter() - t0
    parts = _parts(sol, total)
    assert all(v >= 0.0 for v in parts.values()), parts
    assert parts["moves"] > 0.0 and parts["exchange_kernel"] > 0.0, parts
    assert sum(parts.values()) == pytest.approx(total, rel=1e-12)
    assert parts["rest"] < total
