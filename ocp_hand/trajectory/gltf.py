"""glTF 2.0 binary (``.glb``): the hand's skeleton as nodes with a skin, a hand mesh of one
box per bone skinned to it, and one animation with a rotation channel per bone
(:func:`write_glb`).

**Units and axes.** Metres and glTF's axes (+Y up, +Z toward the viewer, right-handed).
The root node ``hand`` is the palm frame (:mod:`.skeleton`) turned onto them: the fingers
point up (+Y = the palm frame's y, distal), the palm faces +Z (= x, palmar), and +X =
-z (the little finger toward -X, the thumb toward +X: a right hand seen from its palm).

**Nodes.** ``hand``, then every bone of :func:`~.skeleton.hand_skeleton` (its translation
the bone's offset from its parent, its rotation the parent-relative orientation at the
model's rest pose), a leaf ``<finger>_tip`` at each fingertip, and the mesh's node. The
skin's joints are every one of them but the mesh's; its inverse bind matrices are those
of the rest pose.

**Mesh.** A box per bone (its width an estimate of a finger's, see :data:`BONE_HALF_WIDTH_MM`;
a bone of zero length has none), each vertex weighted 1 to its bone, in the rest pose.

**Animation.** One sampler per bone, ``LINEAR`` on the trajectory's output frames (times
from 0 s at the first frame), of the bone's parent-relative rotation (unit quaternions,
each frame's sign nearest the frame before). Every position follows from those rotations
and the fixed translations through the model's forward kinematics.

The file is built with pygltflib (the glTF schema's objects and the GLB container; the
binary chunk is numpy's), which writes skins and animations; trimesh's glTF export writes
neither.
"""

from __future__ import annotations

import os

import numpy as np
import pygltflib as gl
from scipy.spatial.transform import Rotation

from .._versions import package_versions
from .motion import FingerMotion
from .openxr import continuous
from .skeleton import HandSkeleton, hand_skeleton

TO_GLTF = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
"""Palm-frame coordinates to glTF's: ``X = -z, Y = y, Z = x``."""

BONE_HALF_WIDTH_MM: dict[str, float] = {
    "metacarpal": 9.0,
    "proximal": 9.0,
    "intermediate": 8.0,
    "distal": 7.0,
}
"""Half the width of each bone's box [mm] (an adult finger's, estimated; the little finger's
is 0.85 of it)."""

_FLOAT, _USHORT, _UBYTE = 5126, 5123, 5121


def _quat(rot: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions ``(x, y, z, w)`` of rotation matrices (..., 3, 3)."""
    shape = rot.shape[:-2]
    return Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_quat().reshape(*shape, 4)


def _box(length_mm: float, half_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box along +y from 0 to ``length_mm``, ``half_mm`` either side in x and z: vertex
    positions (24, 3) [mm], normals (24, 3) and triangles (12, 3), wound counterclockwise
    seen from outside."""
    centre = np.array([0.0, length_mm / 2, 0.0])
    half = np.array([half_mm, length_mm / 2, half_mm])
    pos: list[np.ndarray] = []
    nrm: list[np.ndarray] = []
    tri: list[tuple[int, int, int]] = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            u = np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            v = np.cross(n, u)  # u x v = n: counterclockwise seen from +n
            k = len(pos)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append(centre + half * (n + a * u + b * v))
                nrm.append(n)
            tri += [(k, k + 1, k + 2), (k, k + 2, k + 3)]
    return np.array(pos), np.array(nrm), np.array(tri)


def _matrix(rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = trans
    return m


class _Blob:
    """The binary chunk, buffer views appended 4-byte aligned."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.size = 0
        self.views: list[gl.BufferView] = []

    def view(self, data: np.ndarray, target: int | None = None) -> int:
        raw = np.ascontiguousarray(data).tobytes()
        self.views.append(
            gl.BufferView(buffer=0, byteOffset=self.size, byteLength=len(raw), target=target)
        )
        pad = (-len(raw)) % 4
        self.parts.append(raw + b"\0" * pad)
        self.size += len(raw) + pad
        return len(self.views) - 1


def glb_document(sk: HandSkeleton, title: str = "grasp") -> gl.GLTF2:
    """The glTF document of a skeleton's motion (see the module docstring)."""
    bones = sk.bones
    rest_local = sk.rest_local_rotation()
    local = sk.local_rotation()
    nodes: list[gl.Node] = []
    children: dict[int, list[int]] = {}
    for i, b in enumerate(bones):
        if b.parent >= 0:
            children.setdefault(b.parent, []).append(i)
    tip_of = {bone: (f, off) for f, (bone, off) in sk.tips.items()}
    tip_nodes: dict[int, int] = {}
    for bone in tip_of:
        tip_nodes[bone] = len(bones) + len(tip_nodes)
        children.setdefault(bone, []).append(tip_nodes[bone])
    # rest world matrices (the bind pose), in glTF's axes and metres
    world = np.zeros((len(bones) + len(tip_nodes), 4, 4))
    for i, b in enumerate(bones):
        rot = TO_GLTF if b.parent < 0 else rest_local[i]
        nodes.append(
            gl.Node(
                name=b.name,
                translation=None if b.parent < 0 else [v / 1000.0 for v in b.offset_mm],
                rotation=_quat(rot).tolist(),
                children=children.get(i, []) or None,
            )
        )
        m = _matrix(rot, np.asarray(b.offset_mm) / 1000.0)
        world[i] = m if b.parent < 0 else world[b.parent] @ m
    for bone, k in tip_nodes.items():
        f, off = tip_of[bone]
        nodes.append(gl.Node(name=f"{f}_tip", translation=[v / 1000.0 for v in off]))
        world[k] = world[bone] @ _matrix(np.eye(3), np.asarray(off) / 1000.0)
    blob = _Blob()
    accessors: list[gl.Accessor] = []

    def accessor(data: np.ndarray, kind: str, ctype: int, target: int | None = None,
                 bounds: bool = False) -> int:  # fmt: skip
        view = blob.view(data, target)
        flat = data.reshape(data.shape[0], -1)
        accessors.append(
            gl.Accessor(
                bufferView=view,
                componentType=ctype,
                count=int(data.shape[0]),
                type=kind,
                min=flat.min(axis=0).tolist() if bounds else None,
                max=flat.max(axis=0).tolist() if bounds else None,
            )
        )
        return len(accessors) - 1

    # the mesh: a box per bone of nonzero length, in the bind pose
    lengths = np.zeros(len(bones))
    for b in bones:
        if b.parent > 0:
            lengths[b.parent] = np.linalg.norm(b.offset_mm)
    for bone, (_, off) in tip_of.items():
        lengths[bone] = np.linalg.norm(off)
    pos: list[np.ndarray] = []
    nrm: list[np.ndarray] = []
    joints: list[np.ndarray] = []
    tris: list[np.ndarray] = []
    for i, b in enumerate(bones):
        if b.parent < 0 or lengths[i] <= 0:
            continue
        kind = b.name.rsplit("_", 1)[1]
        half = BONE_HALF_WIDTH_MM[kind] * (0.85 if b.finger == "little" else 1.0)
        p, n, t = _box(float(lengths[i]), half)
        tris.append(t + sum(x.shape[0] for x in pos))
        pos.append((world[i, :3, :3] @ (p.T / 1000.0)).T + world[i, :3, 3])
        nrm.append((world[i, :3, :3] @ n.T).T)
        joints.append(np.full(len(p), i))
    vertices = np.vstack(pos).astype(np.float32)
    normals = np.vstack(nrm)
    normals = (normals / np.linalg.norm(normals, axis=1, keepdims=True)).astype(np.float32)
    n_joints = len(nodes)
    jtype = _UBYTE if n_joints < 256 else _USHORT
    jdata = np.zeros((len(vertices), 4), dtype=np.uint8 if jtype == _UBYTE else np.uint16)
    jdata[:, 0] = np.concatenate(joints)
    weights = np.zeros((len(vertices), 4), dtype=np.float32)
    weights[:, 0] = 1.0
    attributes = gl.Attributes(
        POSITION=accessor(vertices, "VEC3", _FLOAT, gl.ARRAY_BUFFER, bounds=True),
        NORMAL=accessor(normals, "VEC3", _FLOAT, gl.ARRAY_BUFFER),
        JOINTS_0=accessor(jdata, "VEC4", jtype, gl.ARRAY_BUFFER),
        WEIGHTS_0=accessor(weights, "VEC4", _FLOAT, gl.ARRAY_BUFFER),
    )
    indices = accessor(
        np.vstack(tris).reshape(-1, 1).astype(np.uint16), "SCALAR", _USHORT,
        gl.ELEMENT_ARRAY_BUFFER, bounds=True,
    )  # fmt: skip
    material = gl.Material(
        name="skin",
        pbrMetallicRoughness=gl.PbrMetallicRoughness(
            baseColorFactor=[0.85, 0.64, 0.52, 1.0], metallicFactor=0.0, roughnessFactor=0.8
        ),
    )
    mesh = gl.Mesh(
        name="hand",
        primitives=[gl.Primitive(attributes=attributes, indices=indices, material=0)],
    )
    # column-major 4x4 inverse bind matrices
    ibm = np.linalg.inv(world).transpose(0, 2, 1).reshape(-1, 16).astype(np.float32)
    skin = gl.Skin(
        name="hand",
        joints=list(range(n_joints)),
        skeleton=0,
        inverseBindMatrices=accessor(ibm, "MAT4", _FLOAT),
    )
    mesh_node = len(nodes)
    nodes.append(gl.Node(name="hand_mesh", mesh=0, skin=0))
    # the animation: each bone's parent-relative rotation at every frame
    t = (sk.time_s - sk.time_s[0]).astype(np.float32).reshape(-1, 1)
    time_acc = accessor(t, "SCALAR", _FLOAT, bounds=True)
    quats = continuous(_quat(local[:, 1:]))  # (n, B-1, 4)
    samplers, channels = [], []
    for k in range(1, len(bones)):
        q = quats[:, k - 1]
        q = (q / np.linalg.norm(q, axis=1, keepdims=True)).astype(np.float32)
        samplers.append(gl.AnimationSampler(input=time_acc, output=accessor(q, "VEC4", _FLOAT),
                                            interpolation="LINEAR"))  # fmt: skip
        channels.append(
            gl.AnimationChannel(
                sampler=len(samplers) - 1, target=gl.AnimationChannelTarget(node=k, path="rotation")
            )
        )
    doc = gl.GLTF2(
        asset=gl.Asset(
            version="2.0",
            generator=f"ocp_hand {package_versions().get('ocp-hand', '')}".strip(),
            extras={"title": title, "units": "metres", "up": "+Y (the palm frame's y, distal)"},
        ),
        scene=0,
        scenes=[gl.Scene(name=title, nodes=[0, mesh_node])],
        nodes=nodes,
        meshes=[mesh],
        materials=[material],
        skins=[skin],
        animations=[gl.Animation(name=title, samplers=samplers, channels=channels)],
        accessors=accessors,
        bufferViews=blob.views,
        buffers=[gl.Buffer(byteLength=blob.size)],
    )
    doc.set_binary_blob(b"".join(blob.parts))
    return doc


def write_glb(motion: dict[str, FingerMotion], path: str | os.PathLike[str],
              title: str = "grasp") -> None:  # fmt: skip
    """Write the ``.glb`` of a trajectory (see the module docstring).

    Raises
    ------
    InputError
        Fingers on different frames, or a 3D finger whose file does not carry its skeleton.
    """
    glb_document(hand_skeleton(motion), title).save_binary(str(path))


__all__ = ["BONE_HALF_WIDTH_MM", "TO_GLTF", "glb_document", "write_glb"]
