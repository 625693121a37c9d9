"""The 26 hand joints of OpenXR's ``XR_EXT_hand_tracking``, per frame: position, orientation
and radius, as CSV (``time_s,joint,x_m,y_m,z_m,qx,qy,qz,qw,radius_m``) and JSON.

**Joints** (:data:`XR_JOINTS`, in ``XrHandJointEXT`` order, ``XR_HAND_JOINT_PALM_EXT`` = 0 to
``XR_HAND_JOINT_LITTLE_TIP_EXT`` = 25; the file's names are the enum's without its prefix
and suffix, lower case), from the hand's skeleton (:mod:`.skeleton`, the model's forward
kinematics):

==========================  =====================================================
``wrist``                   the palm frame's origin (the distal wrist crease on the
                            third metacarpal's axis), the palm frame's orientation
``palm``                    midway along the middle finger's metacarpal, its
                            orientation
``<finger>_metacarpal``     the finger's ``cmc`` point, the metacarpal's orientation
``<finger>_proximal``       ``mcp``, the proximal phalanx's
``<finger>_intermediate``   ``pip``, the middle phalanx's (not the thumb)
``<finger>_distal``         ``dip`` (the thumb: ``ip``), the distal phalanx's
``<finger>_tip``            ``tip``, the distal phalanx's
==========================  =====================================================

**What the model does not move keeps the rest pose** (the JSON's ``at_rest`` lists it): a
joint whose angle is its rest value at every frame (one the problem holds fixed: the palm
arch with ``palm_arch = false``, the index's and middle's metacarpals), and every joint of a
finger the trajectory does not have, which is the default 3D hand's finger
(:func:`~ocp_hand.model.make_finger_3d`) at its rest pose. A planar finger is placed on the
palm (:mod:`.skeleton`) and has no abduction (listed too); its thumb's zero-length middle
link is not a joint of the extension.

**Axes.** OpenXR's convention for a joint: +Z points back along its bone toward the wrist,
+Y out of the back of the hand, +X = Y x Z (toward the little finger on a right hand).
Positions and orientations are in the hand's own space: the palm frame (x palmar, y distal,
z toward the little finger) turned to those axes, ``X = z, Y = -x, Z = -y``, in metres; a
straight hand at rest has every joint's orientation the identity, its fingers along -Z.
An application places the hand in its world by the wrist's pose. Quaternions are unit, in
``(x, y, z, w)`` order (scipy's rotations make them), each the sign nearest the frame
before (no flips between frames).

**Radii** (:data:`XR_RADIUS_M`) are a fixed estimate of an adult hand (the bones' half
thickness, not measured: the model has no flesh), the same at every frame.
"""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .._io import read_text
from ..anthropometry import FINGERS
from ..errors import InputError
from ..model import make_finger_3d
from .motion import FingerMotion
from .skeleton import hand_skeleton

XR_JOINTS: tuple[str, ...] = (
    "palm",
    "wrist",
    "thumb_metacarpal",
    "thumb_proximal",
    "thumb_distal",
    "thumb_tip",
    *(
        f"{f}_{b}"
        for f in FINGERS[1:]
        for b in ("metacarpal", "proximal", "intermediate", "distal", "tip")
    ),
)
"""The 26 joints, in ``XrHandJointEXT`` order (index = the enum's value)."""

XR_BONES: tuple[str, ...] = ("metacarpal", "proximal", "intermediate", "distal")
"""A finger's joints of the extension that start a bone of the skeleton (:mod:`.skeleton`)
of the same name; ``tip`` is the fingertip, with the distal bone's orientation."""

XR_SOURCE: dict[str, str] = {
    "metacarpal": "cmc",
    "proximal": "mcp",
    "intermediate": "pip",
    "distal": "dip (the thumb: ip)",
    "tip": "the fingertip",
}
"""The model's point at each of a finger's joints (the JSON's ``mapping``)."""

_FINGER_RADII = (0.012, 0.010, 0.009, 0.008, 0.007)
XR_RADIUS_M: dict[str, float] = {
    "palm": 0.020,
    "wrist": 0.020,
    "thumb_metacarpal": 0.016,
    "thumb_proximal": 0.011,
    "thumb_distal": 0.009,
    "thumb_tip": 0.008,
    **{
        f"{f}_{b}": r * (0.85 if f == "little" else 1.0)
        for f in FINGERS[1:]
        for b, r in zip(
            ("metacarpal", "proximal", "intermediate", "distal", "tip"), _FINGER_RADII, strict=True
        )
    },
}
"""Each joint's radius [m] (an estimate; see the module docstring)."""

TO_XR = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""Palm-frame coordinates to the hand space's: ``X = z, Y = -x, Z = -y``."""

CSV_HEADER = ("time_s", "joint", "x_m", "y_m", "z_m", "qx", "qy", "qz", "qw", "radius_m")
"""The CSV's columns."""


@dataclass(frozen=True)
class HandJoints:
    """The 26 joints at every frame."""

    time_s: np.ndarray
    """(n,) frame times [s]."""
    position_m: np.ndarray
    """(n, 26, 3) positions in the hand space [m]."""
    orientation: np.ndarray
    """(n, 26, 4) unit quaternions ``(x, y, z, w)``."""
    radius_m: np.ndarray
    """(26,) radii [m]."""


def hand_joints(motion: dict[str, FingerMotion]) -> HandJoints:
    """The 26 joints of a trajectory (see the module docstring).

    Raises
    ------
    InputError
        Fingers on different frames, a 3D finger whose file does not carry its skeleton, or
        a finger the extension does not have.
    """
    full = with_every_finger(motion)
    sk = hand_skeleton(full)
    index = {b.name: i for i, b in enumerate(sk.bones)}
    n = sk.time_s.size
    pos = np.zeros((n, len(XR_JOINTS), 3))
    rot = np.zeros((n, len(XR_JOINTS), 3, 3))
    rot[:, XR_JOINTS.index("wrist")] = np.eye(3)  # the palm frame, at its origin
    for f in FINGERS:
        for bone in XR_BONES:
            if f == "thumb" and bone == "intermediate":
                continue  # the extension's thumb has none (the planar thumb's is 0 mm long)
            k, i = XR_JOINTS.index(f"{f}_{bone}"), index[f"{f}_{bone}"]
            pos[:, k], rot[:, k] = sk.head_mm[:, i], sk.rotation[:, i]
        k = XR_JOINTS.index(f"{f}_tip")
        pos[:, k], rot[:, k] = sk.tip_mm(f), sk.rotation[:, sk.tips[f][0]]
    meta, prox = index["middle_metacarpal"], index["middle_proximal"]
    k = XR_JOINTS.index("palm")  # midway along the middle metacarpal
    pos[:, k] = 0.5 * (sk.head_mm[:, meta] + sk.head_mm[:, prox])
    rot[:, k] = sk.rotation[:, meta]
    # into the hand space: positions by TO_XR [mm -> m]; a joint's axes (X, Y, Z) are its
    # segment's (z, -x, -y), so its orientation is TO_XR R TO_XR^T
    pos_xr = np.einsum("ij,nkj->nki", TO_XR, pos) / 1000.0
    rot_xr = TO_XR @ rot @ TO_XR.T
    quat = Rotation.from_matrix(rot_xr.reshape(-1, 3, 3)).as_quat().reshape(n, -1, 4)
    quat = continuous(quat)
    radius = np.array([XR_RADIUS_M[j] for j in XR_JOINTS])
    return HandJoints(sk.time_s.copy(), pos_xr, quat, radius)


def with_every_finger(motion: dict[str, FingerMotion]) -> dict[str, FingerMotion]:
    """``motion`` in hand order with each finger it lacks as the default 3D hand's finger
    at rest, on the same frames.

    Raises
    ------
    InputError
        A finger that is not one of the hand's five.
    """
    unknown = [f for f in motion if f not in FINGERS]
    if unknown:
        raise InputError(f"OpenXR hand joints: no finger {unknown[0]!r} in the extension")
    times = next(iter(motion.values())).time_s
    out = {}
    for f in FINGERS:
        if f in motion:
            out[f] = motion[f]
            continue
        finger = make_finger_3d(f)
        rest = np.array(list(finger.rest_deg.values()))
        out[f] = FingerMotion(f, times, np.tile(rest, (times.size, 1)), finger.lengths_mm,
                              None, finger.chain, rest)  # fmt: skip
    return out


def at_rest(motion: dict[str, FingerMotion]) -> list[str]:
    """``finger.joint`` of every joint that keeps the rest pose (see the module docstring):
    a finger the motion lacks (``little.*``), a joint at its rest value at every frame, the
    abduction a planar finger does not have (``index.mcp_abd``)."""
    out = []
    for f in FINGERS:
        m = motion.get(f)
        if m is None:
            out.append(f"{f}.*")
        elif m.chain is None:  # the planar finger: it has no abduction
            out.append(f"{f}.mcp_abd")
        elif m.rest_deg is not None:
            still = np.all(np.abs(m.angles_deg - m.rest_deg) <= 1e-12, axis=0)
            out += [f"{f}.{j}" for j, s in zip(m.chain.joint_names, still, strict=True) if s]
    return out


def continuous(quat: np.ndarray) -> np.ndarray:
    """Quaternions ``(n, joints, 4)`` with each frame's sign the nearest to the frame
    before (``q`` and ``-q`` are one rotation)."""
    out = quat.copy()
    for i in range(1, out.shape[0]):
        flip = np.einsum("jk,jk->j", out[i], out[i - 1]) < 0.0
        out[i, flip] *= -1.0
    return out


def openxr_csv(motion: dict[str, FingerMotion], title: str = "") -> str:
    """The joints as CSV, a row per frame and joint (see the module docstring)."""
    return joints_to_csv(hand_joints(motion))


def joints_to_csv(joints: HandJoints) -> str:
    """:class:`HandJoints` as CSV text (17 significant digits: read back exactly)."""
    n, m = joints.position_m.shape[:2]
    radius = np.broadcast_to(joints.radius_m[None, :, None], (n, m, 1))
    table = np.concatenate([joints.position_m, joints.orientation, radius], axis=2)
    times = np.repeat(joints.time_s, m).tolist()
    names = XR_JOINTS * n
    # Python floats' repr (the shortest text that reads back the same), row by row
    lines = [
        f"{t!r},{name},{','.join(map(repr, row))}"
        for t, name, row in zip(times, names, table.reshape(n * m, -1).tolist(), strict=True)
    ]
    return ",".join(CSV_HEADER) + "\n" + "\n".join(lines) + ("\n" if lines else "")


def openxr_json(motion: dict[str, FingerMotion], title: str = "") -> str:
    """The joints as JSON: the joint names once, then per frame the positions, orientations
    (and the radii once)."""
    j = hand_joints(motion)
    doc = {
        "format": "ocp_hand.openxr_hand_joints",
        "version": 1,
        "title": title,
        "space": "the hand's: X toward the little finger, Y out of the back of the hand, Z "
        "toward the wrist (the palm frame's z, -x, -y), metres",
        "quaternion_order": "x, y, z, w",
        "joints": list(XR_JOINTS),
        "mapping": {
            "wrist": "the palm frame's origin and axes",
            "palm": "midway along the middle finger's metacarpal",
            **{
                f"{f}_{bone}": f"{f} {XR_SOURCE[bone]}"
                for f in FINGERS
                for bone in (*XR_BONES, "tip")
                if f"{f}_{bone}" in XR_JOINTS
            },
        },
        "at_rest": at_rest(motion),
        "radius_m": j.radius_m.tolist(),
        "time_s": j.time_s.tolist(),
        "position_m": j.position_m.tolist(),
        "orientation": j.orientation.tolist(),
    }
    # every number is finite (positions, unit quaternions): json's own check suffices, and
    # no indent (json_text's walk and indent cost 1.3 s on an 11 s clip at 120 fps)
    return json.dumps(doc, allow_nan=False, separators=(",", ":")) + "\n"


def read_openxr_csv(path: str | os.PathLike[str]) -> HandJoints:
    """Read a joints CSV back.

    Raises
    ------
    InputError
        Not such a file: its header, a row's joint or number, or a frame without all 26
        joints in order (file and line named).
    """
    text = read_text(path)
    rows = list(csv.reader(io.StringIO(text)))
    where = Path(path).name
    if not rows or tuple(rows[0]) != CSV_HEADER:
        raise InputError(f"{where}: not an OpenXR joints CSV (header {','.join(CSV_HEADER)})")
    body = rows[1:]
    if not body or len(body) % len(XR_JOINTS):
        raise InputError(f"{where}: {len(body)} rows, not a whole number of 26-joint frames")
    values = np.zeros((len(body), 8))
    times = np.zeros(len(body))
    for r, row in enumerate(body):
        line = r + 2
        if len(row) != len(CSV_HEADER):
            raise InputError(f"{where}: line {line}: {len(row)} cells, expected 10")
        want = XR_JOINTS[r % len(XR_JOINTS)]
        if row[1] != want:
            raise InputError(f"{where}: line {line}: joint {row[1]!r}, expected {want!r}")
        try:
            times[r] = float(row[0])
            values[r] = [float(v) for v in row[2:]]
        except ValueError:
            raise InputError(f"{where}: line {line}: a cell is not a number") from None
    n = len(body) // len(XR_JOINTS)
    frames = values.reshape(n, len(XR_JOINTS), 8)
    return HandJoints(
        times.reshape(n, len(XR_JOINTS))[:, 0],
        frames[:, :, 0:3],
        frames[:, :, 3:7],
        frames[0, :, 7],
    )


__all__ = [
    "CSV_HEADER",
    "TO_XR",
    "XR_BONES",
    "XR_JOINTS",
    "XR_RADIUS_M",
    "XR_SOURCE",
    "HandJoints",
    "at_rest",
    "continuous",
    "hand_joints",
    "joints_to_csv",
    "openxr_csv",
    "openxr_json",
    "read_openxr_csv",
    "with_every_finger",
]
