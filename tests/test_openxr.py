"""OpenXR hand joints (``XR_EXT_hand_tracking``'s 26) from the 3D hand: every joint where the
model's forward kinematics puts it, orientations whose axes follow the bones (checked
against the joint positions, not the code's own frames), unit and continuous quaternions,
the CSV read back exactly, and bad input in one line."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from helpers import run
from scipy.spatial.transform import Rotation

from ocp_hand.methods import solve
from ocp_hand.problem import load_problem
from ocp_hand.sources import load_keyframes
from ocp_hand.trajectory.motion import motion_of
from ocp_hand.trajectory.openxr import XR_JOINTS, hand_joints, read_openxr_csv

ROOT = Path(__file__).resolve().parents[1]
HAND_3D = ROOT / "problems" / "full_hand_3d_power_grasp.toml"
PAPER = ROOT / "problems" / "paper_single_finger.toml"

# the palm frame (x palmar, y distal, z ulnar) as the hand space's axes, written here
# independently of the module: X = z, Y = -x, Z = -y
PALM_TO_XR = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@pytest.fixture(scope="module")
def grasp():
    problem = load_problem(HAND_3D)
    return solve(problem, load_keyframes(problem), "ocp")


def test_there_are_the_26_joints_of_the_extension_in_its_order():
    assert len(XR_JOINTS) == 26
    assert XR_JOINTS[:2] == ("palm", "wrist")
    assert XR_JOINTS[2:6] == ("thumb_metacarpal", "thumb_proximal", "thumb_distal", "thumb_tip")
    assert XR_JOINTS[6] == "index_metacarpal" and XR_JOINTS[25] == "little_tip"


def test_every_joint_is_where_the_model_puts_it(grasp):
    """Each finger's joints at the model's points (Finger.points, in mm, turned to the hand
    space here), to 1e-9 m; the wrist at the origin; the palm midway along the middle
    metacarpal."""
    j = hand_joints(motion_of(grasp))
    for f, ft in grasp.fingers.items():
        pts = ft.finger.points(ft.q_rad)  # (n, P, 3) mm, tip first
        names = ft.finger.point_names
        bones = {"cmc": "metacarpal", "mcp": "proximal", "tip": "tip"}
        bones |= {"ip": "distal"} if f == "thumb" else {"pip": "intermediate", "dip": "distal"}
        for point, bone in bones.items():
            got = j.position_m[:, XR_JOINTS.index(f"{f}_{bone}")]
            want = pts[:, names.index(point)] @ PALM_TO_XR.T / 1000.0
            np.testing.assert_allclose(got, want, atol=1e-9)
    np.testing.assert_allclose(j.position_m[:, XR_JOINTS.index("wrist")], 0.0, atol=1e-12)
    mid = grasp.fingers["middle"]
    pm = mid.finger.points(mid.q_rad)
    n = mid.finger.point_names
    palm = 0.5 * (pm[:, n.index("cmc")] + pm[:, n.index("mcp")]) @ PALM_TO_XR.T / 1000.0
    np.testing.assert_allclose(j.position_m[:, 0], palm, atol=1e-9)


def test_orientations_follow_the_bones_unit_and_continuous(grasp):
    """A joint's -Z points along its bone to the next joint (OpenXR's convention), its X is
    the bone's flexion axis (perpendicular to it); quaternions are unit and never flip sign
    between frames."""
    j = hand_joints(motion_of(grasp))
    q = j.orientation
    np.testing.assert_allclose(np.linalg.norm(q, axis=2), 1.0, atol=1e-12)
    assert np.all(np.einsum("njk,njk->nj", q[1:], q[:-1]) >= 0.0)
    rot = Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(*q.shape[:2], 3, 3)
    for f in grasp.fingers:
        chain = [n for n in XR_JOINTS if n.startswith(f"{f}_")]
        for a, b in itertools.pairwise(chain):
            ka, kb = XR_JOINTS.index(a), XR_JOINTS.index(b)
            bone = j.position_m[:, kb] - j.position_m[:, ka]
            bone /= np.linalg.norm(bone, axis=1, keepdims=True)
            np.testing.assert_allclose(-rot[:, ka, :, 2], bone, atol=1e-9)
            np.testing.assert_allclose(
                np.einsum("nk,nk->n", rot[:, ka, :, 0], bone), 0.0, atol=1e-9
            )


def test_the_csv_reads_back_exactly_and_the_json_holds_the_same(grasp, tmp_path, capsys):
    """``solve -o X.xrhand.csv`` and ``.xrhand.json``: the CSV read back gives the numbers
    written, bit for bit; the JSON the same arrays."""
    csv_path, json_path = tmp_path / "h.xrhand.csv", tmp_path / "h.xrhand.json"
    for path in (csv_path, json_path):
        status, err, _ = run(capsys, "solve", str(HAND_3D), "-o", str(path))
        assert status == 0, err
    j = hand_joints(motion_of(grasp))
    back = read_openxr_csv(csv_path)
    np.testing.assert_array_equal(back.time_s, j.time_s)
    np.testing.assert_array_equal(back.position_m, j.position_m)
    np.testing.assert_array_equal(back.orientation, j.orientation)
    np.testing.assert_array_equal(back.radius_m, j.radius_m)
    doc = json.loads(json_path.read_text())
    assert doc["joints"] == list(XR_JOINTS)
    assert doc["mapping"]["index_intermediate"] == "index pip"
    # the fixed metacarpals (bounds [0, 0]) are listed, and every listed joint is at its rest
    # value at every frame of the solve
    assert {"index.cmc", "middle.cmc"} <= set(doc["at_rest"])
    for item in doc["at_rest"]:
        f, joint = item.split(".")
        fg = grasp.fingers[f].finger
        q = np.degrees(grasp.fingers[f].q_rad[:, fg.joints.index(joint)])
        assert np.all(q == fg.rest_deg[joint]), item
    np.testing.assert_array_equal(np.array(doc["position_m"]), j.position_m)
    np.testing.assert_array_equal(np.array(doc["orientation"]), j.orientation)


def test_the_planar_paper_finger_is_on_the_palm_and_the_others_at_rest(tmp_path, capsys):
    """The paper's planar index: its joints are its planar chain turned onto the palm where
    the 3D hand has its base (computed here from the planar points and the 3D finger's base),
    the four fingers it lacks the default 3D hand's at rest, and the JSON says so."""
    from ocp_hand.model import make_finger_3d

    problem = load_problem(PAPER)
    traj = solve(problem, load_keyframes(problem), "joint-pchip")
    j = hand_joints(motion_of(traj))
    ft = traj.fingers["index"]
    base = make_finger_3d("index").chain
    rot = np.asarray(base.base_rotation).reshape(3, 3)
    planar = ft.finger.points(ft.q_rad)  # (n, 4, 2): tip, dip, pip, mcp
    for k, bone in enumerate(("tip", "distal", "intermediate", "proximal")):
        p3 = np.column_stack([planar[:, k], np.zeros(len(planar))])
        want = (p3 @ rot.T + base.base_mm) @ PALM_TO_XR.T / 1000.0
        np.testing.assert_allclose(j.position_m[:, XR_JOINTS.index(f"index_{bone}")], want,
                                   atol=1e-12)  # fmt: skip
    rest = make_finger_3d("little")
    pts = rest.points(np.radians([list(rest.rest_deg.values())]))[0]
    want = pts[rest.point_names.index("tip")] @ PALM_TO_XR.T / 1000.0
    np.testing.assert_allclose(j.position_m[:, XR_JOINTS.index("little_tip")],
                               np.tile(want, (len(planar), 1)), atol=1e-12)  # fmt: skip
    out = tmp_path / "p.xrhand.json"
    status, err, _ = run(capsys, "solve", str(PAPER), "--method", "joint-pchip", "-o", str(out))
    assert status == 0, err
    doc = json.loads(out.read_text())
    assert doc["at_rest"][:1] == ["thumb.*"] and "little.*" in doc["at_rest"]
    assert "index.mcp_abd" in doc["at_rest"]  # the planar finger has no abduction


def test_a_file_that_is_not_a_joints_csv_is_one_error(tmp_path):
    from ocp_hand.errors import InputError

    bad = tmp_path / "t.xrhand.csv"
    bad.write_text("time_s,finger\n0,index\n")
    with pytest.raises(InputError, match="not an OpenXR joints CSV"):
        read_openxr_csv(bad)
