"""3D motion out to the tools simulators use: BVH and glTF read back by Blender's own
importers (bpy) to the model's forward kinematics, every ``.glb`` passed by the Khronos
glTF validator, the glTF's nodes moved as the model by an evaluation written here, the
skeleton's offsets constant, and bad input to ``export`` in one line.

The reference positions are the joint positions ``ocp-hand solve`` writes in its JSON (the
model's forward kinematics); the planar finger's are turned onto the palm here by its 3D
finger's base, written in the test from the model's base pose."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from clients import blender_readback, validate_gltf
from conftest import CYBERGLOVE_DIR
from helpers import assert_one_line, run
from scipy.spatial.transform import Rotation

from ocp_hand.cli import main
from ocp_hand.model import make_finger_3d
from ocp_hand.trajectory.motion import read_trajectory
from ocp_hand.trajectory.skeleton import hand_skeleton

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
HAND_3D = PROBLEMS / "full_hand_3d_power_grasp.toml"
PAPER = PROBLEMS / "paper_single_finger.toml"
CASES = {"hand3d": HAND_3D, "paper": PAPER}

# glTF's axes from the palm frame's (x palmar, y distal, z ulnar), written here from the
# convention (+Y up = distal, +Z = palmar, +X = -z): g = PALM_TO_GLTF @ p
PALM_TO_GLTF = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
BONE_POINT = {"metacarpal": "cmc", "proximal": "mcp", "intermediate": "pip", "distal": "dip"}


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """Per case: solve's JSON, solve's .glb, and the BVH and .glb exported from the JSON."""
    out = {}
    for case, problem in CASES.items():
        d = tmp_path_factory.mktemp(case)
        suffixes = {"json": ".json", "glb": ".glb", "bvh": ".bvh", "glb_export": "-e.glb"}
        paths = {k: d / f"{case}{s}" for k, s in suffixes.items()}
        assert main(["solve", str(problem), "-o", str(paths["json"])]) == 0
        assert main(["solve", str(problem), "-o", str(paths["glb"])]) == 0
        for k, fmt in (("bvh", "bvh"), ("glb_export", "gltf")):
            assert main(["export", str(paths["json"]), "--format", fmt, "-o", str(paths[k])]) == 0
        out[case] = paths
    return out


def reference_mm(json_path: Path) -> tuple[np.ndarray, dict[str, dict[str, np.ndarray]]]:
    """Frame times and ``finger -> point -> (n, 3)`` positions in the palm frame [mm]."""
    doc = json.loads(json_path.read_text())
    out: dict[str, dict[str, np.ndarray]] = {}
    times = None
    for f, d in doc["fingers"].items():
        times = np.asarray(d["time_s"])
        names = [k.removesuffix("_x_mm") for k in d if k.endswith("_x_mm") and "target" not in k]
        if "tip_z_mm" in d:
            out[f] = {p: np.column_stack([d[f"{p}_{a}_mm"] for a in "xyz"]) for p in names}
            continue
        base = make_finger_3d(f).chain  # the planar finger on the palm at its 3D base
        rot = np.asarray(base.base_rotation).reshape(3, 3)
        pts = {p: np.column_stack([d[f"{p}_x_mm"], d[f"{p}_y_mm"], np.zeros(len(times))])
               for p in names}  # fmt: skip
        pts["cmc"] = np.zeros((len(times), 3))
        out[f] = {p: v @ rot.T + np.asarray(base.base_mm) for p, v in pts.items()}
    assert times is not None
    return times, out


def bone_points(fingers: dict[str, dict[str, np.ndarray]]):
    """``(finger, bone or "tip", point positions)`` for every bone of every finger."""
    for f, pts in fingers.items():
        for bone, point in BONE_POINT.items():
            point = "ip" if point == "dip" and "ip" in pts else point
            if point in pts and not (bone == "intermediate" and "ip" in pts):
                yield f, bone, pts[point]
        yield f, "tip", pts["tip"]


@pytest.mark.parametrize("case", CASES)
def test_blender_reads_the_bvh_back_to_the_model(solved, case, tmp_path):
    """Blender's BVH importer (axis conversion off, scale 1): every bone's start at every
    frame where the model puts its joint, the fingertip at the distal bone's end, within
    1e-3 mm; as many frames as ours at our rate."""
    times, ref = reference_mm(solved[case]["json"])
    fps = 1.0 / float(np.median(np.diff(times)))
    got = blender_readback("bvh", solved[case]["bvh"], fps, tmp_path / "b.json")
    assert got["keys"][2] == times.size and got["keys"][1] - got["keys"][0] + 1 == times.size
    assert got["fps"] == pytest.approx(fps, rel=1e-6)
    worst = 0.0
    for f, bone, want in bone_points(ref):
        have = got["tails"][f"{f}_distal"] if bone == "tip" else got["heads"][f"{f}_{bone}"]
        worst = max(worst, float(np.abs(np.asarray(have) - want).max()))
    assert worst <= 1e-3, worst


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("which", ["glb", "glb_export"])
def test_blender_reads_the_gltf_back_to_the_model(solved, case, which, tmp_path):
    """Blender's glTF importer: every joint node (the tips too) at every key of the
    animation where the model puts it, within 1e-3 mm, one key a frame at our times."""
    times, ref = reference_mm(solved[case]["json"])
    fps = 1.0 / float(np.median(np.diff(times)))
    got = blender_readback("gltf", solved[case][which], fps, tmp_path / "g.json")
    assert got["keys"] == [0, times.size - 1, times.size]  # frame = time * fps, from 0
    worst = 0.0
    for f, bone, want in bone_points(ref):
        have = np.asarray(got["heads"][f"{f}_{bone}"]) * 1000.0 @ PALM_TO_GLTF  # back to mm
        worst = max(worst, float(np.abs(have - want).max()))
    assert worst <= 1e-3, worst


def _accessor(doc: pygltflib.GLTF2, blob: bytes, index: int) -> np.ndarray:
    acc = doc.accessors[index]
    view = doc.bufferViews[acc.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    dtype = {5126: np.float32, 5123: np.uint16, 5121: np.uint8}[acc.componentType]
    start = view.byteOffset + (acc.byteOffset or 0)
    return np.frombuffer(blob, dtype, acc.count * width, start).reshape(acc.count, width)


@pytest.mark.parametrize("case", CASES)
def test_the_glb_nodes_move_as_the_model(solved, case):
    """The glTF's node tree evaluated here (each node's translation, its rotation from the
    animation at each key or its own, composed from the root) puts every joint where the
    model does, within 1e-3 mm (float32), and the skin's inverse bind matrices undo the
    rest pose's node transforms."""
    times, ref = reference_mm(solved[case]["json"])
    doc = pygltflib.GLTF2().load_binary(str(solved[case]["glb"]))
    blob = doc.binary_blob()
    anim = doc.animations[0]
    key_times = _accessor(doc, blob, anim.samplers[0].input)[:, 0]
    np.testing.assert_allclose(key_times, times - times[0], atol=1e-6)
    rotation = {}
    for ch in anim.channels:
        assert ch.target.path == "rotation"
        rotation[ch.target.node] = _accessor(doc, blob, anim.samplers[ch.sampler].output)
    parent = {c: i for i, node in enumerate(doc.nodes) for c in node.children or []}
    n = times.size

    def world(i: int, frame: int | None) -> np.ndarray:
        node = doc.nodes[i]
        m = np.eye(4)
        q = node.rotation or (0.0, 0.0, 0.0, 1.0)
        q = q if frame is None or i not in rotation else rotation[i][frame]
        m[:3, :3] = Rotation.from_quat(np.asarray(q, float)).as_matrix()
        m[:3, 3] = node.translation or (0.0, 0.0, 0.0)
        return m if i not in parent else world(parent[i], frame) @ m

    names = {node.name: i for i, node in enumerate(doc.nodes)}
    worst = 0.0
    for f, bone, want in bone_points(ref):
        i = names[f"{f}_{bone}"]
        have = np.array([world(i, k)[:3, 3] for k in range(n)]) * 1000.0 @ PALM_TO_GLTF
        worst = max(worst, float(np.abs(have - want).max()))
    assert worst <= 1e-3, worst
    skin = doc.skins[0]
    ibm = _accessor(doc, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    for j, i in enumerate(skin.joints):
        np.testing.assert_allclose(ibm[j] @ world(i, None), np.eye(4), atol=1e-5)


def _glb_cases():
    for p in sorted(PROBLEMS.glob("*.toml")):
        # the real data's problems, and the objects' (their exchange runs in the kernel)
        slow = p.stem.startswith("cyberglove") or "[[objects]]" in p.read_text()
        yield pytest.param(p, id=p.stem, marks=[pytest.mark.slow] if slow else [])


@pytest.mark.parametrize("problem", list(_glb_cases()))
def test_the_gltf_validator_accepts_every_glb_we_write(problem, tmp_path):
    """Every shipped problem's ``.glb`` (joint-space PCHIP: the file, not the method, is
    under test): 0 errors, 0 warnings from the Khronos validator."""
    if problem.stem.startswith("cyberglove") and not CYBERGLOVE_DIR.exists():
        pytest.skip("../shared/data/cyberglove-reach-to-grasp is not present")
    out = tmp_path / "t.glb"
    argv = ["solve", str(problem), "--method", "joint-pchip", "-o", str(out)]
    assert main(argv) == 0
    report = validate_gltf(out)
    issues = report["issues"]
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues["messages"][:5]
    assert report["info"]["animationCount"] == 1 and report["info"]["hasSkins"]


@pytest.mark.parametrize("case", CASES)
def test_each_bone_starts_at_its_offset_from_its_parent_at_every_frame(solved, case):
    """The skeleton's law (what BVH and glTF rely on): a bone's start is its parent's start
    plus the parent's orientation applied to the fixed offset, at every frame; orientations
    are rotations."""
    sk = hand_skeleton(read_trajectory(solved[case]["json"]))
    r = sk.rotation
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    for i, b in enumerate(sk.bones[1:], 1):
        want = sk.head_mm[:, b.parent] + r[:, b.parent] @ np.asarray(b.offset_mm)
        np.testing.assert_allclose(sk.head_mm[:, i], want, atol=1e-9)


def test_export_refuses_a_format_that_does_not_exist_and_a_suffix_of_another(
    solved, tmp_path, capsys
):
    """One line, exit 2, nothing written: a misspelt format (the nearest named), an output
    whose suffix is another format's, an output with no suffix, a file that is not a
    trajectory."""
    src = str(solved["hand3d"]["json"])
    cases = [
        (["--format", "gltff", "-o", str(tmp_path / "a.glb")], "did you mean 'gltf'"),
        (["--format", "gltf", "-o", str(tmp_path / "a.bvh")], "which writes a *.glb file"),
        (["--format", "xrhand", "-o", str(tmp_path / "a.xrhand.json")], "*.xrhand.csv"),
        (["--format", "bvh", "-o", str(tmp_path / "a")], "does not match --format bvh"),
    ]
    for argv, needle in cases:
        status, err, _ = run(capsys, "export", src, *argv)
        assert_one_line(status, err, needle)
    not_traj = tmp_path / "kf.csv"
    not_traj.write_text("time_s,finger,mcp_deg\n0,index,1\n")
    status, err, _ = run(capsys, "export", str(not_traj), "--format", "gltf", "-o",
                         str(tmp_path / "b.glb"))  # fmt: skip
    assert_one_line(status, err, "not a trajectory CSV")
    assert sorted(os.listdir(tmp_path)) == ["kf.csv"]
