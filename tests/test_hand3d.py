"""The 3D hand: its forward kinematics against an independent chain of 4x4 transforms,
the CasADi expression against the numpy path, the planar finger as a special case, and
what the anatomy promises (the palm frame, abduction's direction, opposition)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from ocp_hand.anthropometry import FINGERS
from ocp_hand.kinematics import chain_frames, chain_function
from ocp_hand.model import Finger, make_finger, make_finger_3d, planar_as_3d

AXES = np.eye(3)


def transforms_4x4(finger: Finger, q: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Every joint's 4x4 pose and the tip's position, from the chain's description, by
    homogeneous transforms and scipy's rotations (not the module's recursion)."""
    ch = finger.chain
    assert ch is not None
    T = np.eye(4)
    T[:3, :3] = np.asarray(ch.base_rotation).reshape(3, 3)
    T[:3, 3] = ch.base_mm
    poses = []
    for j, angle in zip(ch.joints, q, strict=True):
        shift = np.eye(4)
        shift[:3, 3] = j.offset_mm
        turn = np.eye(4)
        turn[:3, :3] = Rotation.from_rotvec(AXES[j.axis] * j.sign * angle).as_matrix()
        T = T @ shift
        poses.append(T.copy())
        T = T @ turn
    tip = T @ np.array([*ch.tip_offset_mm, 1.0])
    return [*poses, T], tip[:3]


def random_q(finger: Finger, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(finger.lower_rad - 0.2, finger.upper_rad + 0.2, (n, finger.n_joints))


@pytest.mark.parametrize("name", FINGERS)
def test_fk_equals_a_chain_of_4x4_transforms(name: str) -> None:
    finger = make_finger_3d(name)
    q = random_q(finger, 20, 1)
    points, rotations = chain_frames(finger.chain, q)  # type: ignore[arg-type]
    owned = [i for i, j in enumerate(finger.chain.joints) if j.point is not None]  # type: ignore[union-attr]
    for k in range(q.shape[0]):
        poses, tip = transforms_4x4(finger, q[k])
        np.testing.assert_allclose(points[k, 0], tip, atol=1e-9)
        for p, i in enumerate(reversed(owned), start=1):
            np.testing.assert_allclose(points[k, p], poses[i][:3, 3], atol=1e-9)
        # each bone's orientation: the frame after the last joint at its start
        ends = [*owned[1:], len(poses) - 1]
        for s, i in enumerate(ends):
            np.testing.assert_allclose(rotations[k, s], poses[i][:3, :3], atol=1e-12)


@pytest.mark.parametrize("name", FINGERS)
def test_numpy_path_equals_the_casadi_expression(name: str) -> None:
    finger = make_finger_3d(name)
    q = random_q(finger, 10, 2)
    fk = chain_function(finger.chain)  # type: ignore[arg-type]
    points, rotations = chain_frames(finger.chain, q)  # type: ignore[arg-type]
    tips, jac = finger.tips_and_jacobians(q)
    qs = ca.SX.sym("q", finger.n_joints)
    jac_fn = ca.Function("j", [qs], [ca.jacobian(finger.tip_expression(qs), qs)])
    for k in range(q.shape[0]):
        p, r = fk(q[k])
        np.testing.assert_allclose(np.asarray(p).ravel(), points[k].ravel(), atol=1e-12)
        np.testing.assert_allclose(np.asarray(r).ravel(), rotations[k].ravel(), atol=1e-14)
        np.testing.assert_allclose(np.asarray(jac_fn(q[k])), jac[k], atol=1e-11)
    np.testing.assert_allclose(tips, points[:, 0], atol=1e-12)


@pytest.mark.parametrize("name", FINGERS)
def test_the_planar_finger_is_the_3d_chain_with_abduction_at_zero(name: str) -> None:
    planar = make_finger(name, lengths="anthropometric")
    chain = planar_as_3d(planar)
    q = np.random.default_rng(3).uniform(-0.5, 1.5, (30, 4))
    q3 = np.insert(q, 1, 0.0, axis=1)
    p3 = chain.points(q3)
    np.testing.assert_allclose(p3[:, :4, :2], planar.points(q), atol=1e-12)
    np.testing.assert_array_equal(p3[:, :, 2], 0.0)
    assert chain.free_joints() == tuple(i + (i > 0) for i in planar.free_joints())


def test_the_palm_frame_and_the_rest_pose() -> None:
    """At rest the long fingers lie in the palm's plane (x = 0) with the middle finger
    along y, reaching the hand length; the thumb is on the radial side (z < 0)."""
    hand_length = 189.0
    middle = make_finger_3d("middle", hand_length_mm=hand_length)
    tip = middle.tip(np.zeros(5))
    np.testing.assert_allclose(tip, [0.0, hand_length, 0.0], atol=1e-9)
    zs = []
    for name in ("index", "middle", "ring", "little"):
        f = make_finger_3d(name)
        pts = f.points(np.zeros(f.n_joints))
        np.testing.assert_allclose(pts[:, 0], 0.0, atol=1e-12)
        zs.append(pts[f.point_names.index("mcp"), 2])
    assert np.all(np.diff(zs) > 0)  # radial to ulnar along +z
    thumb = make_finger_3d("thumb")
    assert np.all(thumb.points(np.zeros(4))[:, 2] < zs[0])


@pytest.mark.parametrize(("name", "way"), [("index", -1), ("ring", 1), ("little", 1)])
def test_abduction_moves_away_from_the_middle_finger(name: str, way: int) -> None:
    f = make_finger_3d(name)
    q = np.zeros(f.n_joints)
    q[f.joints.index("mcp_abd")] = np.radians(10)
    assert way * (f.tip(q)[2] - f.tip(np.zeros(f.n_joints))[2]) > 5.0


def test_flexion_moves_every_fingertip_palmar() -> None:
    for name in FINGERS:
        f = make_finger_3d(name)
        q = np.zeros(f.n_joints)
        q[f.joints.index("mcp")] = np.radians(30)
        assert f.tip(q)[0] > f.tip(np.zeros(f.n_joints))[0] + 5.0


def test_thumb_palmar_abduction_lifts_it_off_the_palm() -> None:
    f = make_finger_3d("thumb")
    q = np.zeros(4)
    q[1] = np.radians(30)
    assert f.tip(q)[0] > f.tip(np.zeros(4))[0] + 5.0


@pytest.mark.parametrize("other", ["index", "middle", "ring", "little"])
def test_opposition_the_thumb_tip_reaches_every_fingertip_within_bounds(other: str) -> None:
    thumb, finger = make_finger_3d("thumb"), make_finger_3d(other)
    lo = np.concatenate([thumb.lower_rad, finger.lower_rad])
    hi = np.concatenate([thumb.upper_rad, finger.upper_rad])
    free = lo < hi

    def gap(x: np.ndarray) -> np.ndarray:
        q = lo.copy()
        q[free] = x
        return thumb.tip(q[:4]) - finger.tip(q[4:])

    rng = np.random.default_rng(4)
    best = min(
        (
            least_squares(gap, rng.uniform(lo[free], hi[free]), bounds=(lo[free], hi[free]))
            for _ in range(10)
        ),
        key=lambda r: r.cost,
    )
    assert np.linalg.norm(gap(best.x)) < 1e-4


def test_a_3d_finger_names_its_joints_in_errors() -> None:
    from ocp_hand.errors import InputError

    with pytest.raises(InputError, match="thumb joint"):
        make_finger_3d("thumb", bounds_deg={"pip": (0.0, 90.0)})
    with pytest.raises(InputError, match="3 bone lengths"):
        make_finger_3d("thumb", lengths_mm=(40.0, 30.0, 0.0, 20.0))


@pytest.mark.slow
@pytest.mark.parametrize("name", FINGERS)
@pytest.mark.parametrize("couple", [None, 0.7])
def test_the_kernels_3d_fingertip_and_jacobian_are_the_casadi_expression(name, couple) -> None:
    """The compiled kernel's 3D fingertip and Jacobian in the free joints (the coupling
    dip = couple * pip eliminating dip) equal the chain's CasADi expression and its Jacobian
    through the same elimination, at random poses; for a finger in a plane (abduction
    fixed) in the plane's two coordinates."""
    from ocp_hand.ocp.formulation import kernel_chain_arrays
    from ocp_hand.ocp.kernel.args import FingerArgs
    from ocp_hand.ocp.kernel.kinematics import _tip, tip_work

    for fixed_abd in (False, True):
        if couple is not None and name == "thumb":
            continue
        fixed_deg = {("cmc_abd" if name == "thumb" else "mcp_abd"): 0.0} if fixed_abd else {}
        finger = make_finger_3d(name, fixed_deg=fixed_deg)
        k = finger.coupling(couple)
        free = list(finger.free_joints(k))
        pair = finger.pip_dip
        rng = np.random.default_rng(7)
        for _ in range(10):
            q = rng.uniform(finger.lower_rad, finger.upper_rad)
            u = ca.SX.sym("u", len(free))
            full = [ca.DM(v) for v in q]
            for c, i in enumerate(free):
                full[i] = u[c]
            if k is not None and pair is not None:
                full[pair[1]] = k * full[pair[0]]
            tip = finger.task_tip_expression(ca.vertcat(*full))
            f = ca.Function("f", [u], [tip, ca.jacobian(tip, u)])
            ref_tip, ref_jac = (np.asarray(v) for v in f(q[free]))
            nj = len(free)
            B = 3 * nj
            z = np.zeros(2 * B)
            z[B + 3 * np.arange(nj)] = q[free]
            fixed = np.where(finger.upper_rad > finger.lower_rad, 0.0, finger.lower_rad)
            args = FingerArgs(
                np.zeros(4),
                fixed,
                np.asarray(free, dtype=np.int64),
                np.nan if k is None else k,
                *kernel_chain_arrays(finger),
            )
            D = finger.task_dim
            jac = np.zeros((D, nj))
            out = np.zeros(D)
            # the scratch's old contents are never read: NaN in it leaves the answer alone
            _tip(z, 1, B, nj, args, jac, out, np.full(tip_work(args).size, np.nan))
            assert D == (2 if fixed_abd else 3)
            np.testing.assert_allclose(out, ref_tip.ravel(), atol=1e-10)
            np.testing.assert_allclose(jac, ref_jac, atol=1e-10)


@pytest.mark.slow
@pytest.mark.parametrize("name", FINGERS)
def test_the_kernels_bone_points_are_the_numpy_chains(name) -> None:
    """The compiled chain's points for many poses (what the object rows' search and the key
    frames' moves take, :func:`~ocp_hand.objects.scene.bone_segments`) equal the numpy
    recursion's (:func:`~ocp_hand.kinematics.chain_frames`), base to tip, to round-off."""
    from ocp_hand.kinematics import chain_arrays
    from ocp_hand.ocp.kernel import chain_points

    finger = make_finger_3d(name)
    rng = np.random.default_rng(11)
    q = rng.uniform(finger.lower_rad - 0.3, finger.upper_rad + 0.3, (50, len(finger.joints)))
    ref = chain_frames(finger.chain, q)[0][:, ::-1]
    got = chain_points(q, *chain_arrays(finger.chain))
    assert got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
