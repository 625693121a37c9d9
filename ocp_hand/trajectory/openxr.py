"""The 26 hand joints of OpenXR's ``XR_EXT_hand_tracking``, per frame: position, orientation
and radius, as CSV (``time_s,joint,x_m,y_m,z_m,qx,qy,qz,qw,radius_m``) and JSON.

**Joints** (:data:`XR_JOINTS`, in ``XrHandJointEXT`` order, ``XR_HAND_JOINT_PALM_EXT`` = 0 to
``XR_HAND_JOINT_LITTLE_TIP_EXT`` = 25; the file's names are the enum's without its prefix
and suffix, lower case), from the 3D hand's chains (:mod:`ocp_hand.kinematics`):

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

A joint the problem holds fixed (the palm arch with ``palm_arch = false``, the index's and
middle's metacarpals) is where the model's rest pose puts it, at every frame.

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
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .._io import read_text
from ..anthropometry import FINGERS
from ..errors import InputError
from ..kinematics import chain_frames
from .core import Trajectory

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

XR_POINTS: dict[str, tuple[tuple[str, str, int], ...]] = {
    "thumb": (("metacarpal", "cmc", 0), ("proximal", "mcp", 1), ("distal", "ip", 2),
              ("tip", "tip", 2)),
    **{f: (("metacarpal", "cmc", 0), ("proximal", "mcp", 1), ("intermediate", "pip", 2),
           ("distal", "dip", 3), ("tip", "tip", 3)) for f in FINGERS[1:]},
}  # fmt: skip
"""``finger -> ((XR bone, model point, segment), ...)``: each joint's place and the segment
(proximal to distal, :func:`~ocp_hand.kinematics.chain_frames`) whose orientation it has."""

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


def hand_joints(traj: Trajectory) -> HandJoints:
    """The joints of a trajectory of the 3D hand with all five fingers.

    Raises
    ------
    InputError
        A planar hand, or one without all five fingers (the joints of a missing finger have
        no pose to follow).
    """
    name = traj.problem or "the trajectory"
    if any(ft.finger.dim != 3 for ft in traj.fingers.values()):
        raise InputError(
            f"OpenXR hand joints: {name} has the planar hand; they need the 3D hand "
            f'([hand] model = "3d")'
        )
    missing = [f for f in FINGERS if f not in traj.fingers]
    if missing:
        raise InputError(
            f"OpenXR hand joints: {name} has no {', '.join(missing)}; the 26 joints need all "
            f"five fingers"
        )
    times = traj.fingers[FINGERS[0]].time_s
    n = times.size
    pos = np.zeros((n, len(XR_JOINTS), 3))
    rot = np.zeros((n, len(XR_JOINTS), 3, 3))
    rot[:, XR_JOINTS.index("wrist")] = np.eye(3)  # the palm frame, at its origin
    for f in FINGERS:
        ft = traj.fingers[f]
        if ft.time_s.shape != times.shape or not np.allclose(ft.time_s, times, atol=1e-12):
            raise InputError(f"OpenXR hand joints: {f}'s frames are not the other fingers'")
        chain = ft.finger.chain
        assert chain is not None  # a 3D finger
        points, segments = chain_frames(chain, ft.q_rad)
        names = ft.finger.point_names
        for bone, point, seg in XR_POINTS[f]:
            k = XR_JOINTS.index(f"{f}_{bone}")
            pos[:, k] = points[:, names.index(point)]
            rot[:, k] = segments[:, seg]
        if f == "middle":  # the palm: midway along the middle metacarpal
            k = XR_JOINTS.index("palm")
            pos[:, k] = 0.5 * (points[:, names.index("cmc")] + points[:, names.index("mcp")])
            rot[:, k] = segments[:, 0]
    # into the hand space: positions by TO_XR [mm -> m]; a joint's axes (X, Y, Z) are its
    # segment's (z, -x, -y), so its orientation is TO_XR R TO_XR^T
    pos_xr = np.einsum("ij,nkj->nki", TO_XR, pos) / 1000.0
    rot_xr = TO_XR @ rot @ TO_XR.T
    quat = Rotation.from_matrix(rot_xr.reshape(-1, 3, 3)).as_quat().reshape(n, -1, 4)
    quat = continuous(quat)
    radius = np.array([XR_RADIUS_M[j] for j in XR_JOINTS])
    return HandJoints(times.copy(), pos_xr, quat, radius)


def continuous(quat: np.ndarray) -> np.ndarray:
    """Quaternions ``(n, joints, 4)`` with each frame's sign the nearest to the frame
    before (``q`` and ``-q`` are one rotation)."""
    out = quat.copy()
    for i in range(1, out.shape[0]):
        flip = np.einsum("jk,jk->j", out[i], out[i - 1]) < 0.0
        out[i, flip] *= -1.0
    return out


def openxr_csv(traj: Trajectory, extra: Mapping[str, object] | None = None) -> str:
    """The joints as CSV, a row per frame and joint (see the module docstring)."""
    return joints_to_csv(hand_joints(traj))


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


def openxr_json(traj: Trajectory, extra: Mapping[str, object] | None = None) -> str:
    """The joints as JSON: the joint names once, then per frame the positions, orientations
    (and the radii once)."""
    j = hand_joints(traj)
    doc = {
        "format": "ocp_hand.openxr_hand_joints",
        "version": 1,
        "space": "the hand's: X toward the little finger, Y out of the back of the hand, Z "
        "toward the wrist (the palm frame's z, -x, -y), metres",
        "quaternion_order": "x, y, z, w",
        "joints": list(XR_JOINTS),
        "mapping": {
            "wrist": "the palm frame's origin and axes",
            "palm": "midway along the middle finger's metacarpal",
            **{
                f"{f}_{bone}": f"{f} {point}"
                for f, rows in XR_POINTS.items()
                for bone, point, _ in rows
            },
        },
        "at_rest": _at_rest(traj),
        "radius_m": j.radius_m.tolist(),
        "time_s": j.time_s.tolist(),
        "position_m": j.position_m.tolist(),
        "orientation": j.orientation.tolist(),
    }
    # every number is finite (positions, unit quaternions): json's own check suffices, and
    # no indent (json_text's walk and indent cost 1.3 s on an 11 s clip at 120 fps)
    return json.dumps(doc, allow_nan=False, separators=(",", ":")) + "\n"


def _at_rest(traj: Trajectory) -> list[str]:
    """``finger.joint`` of every joint the problem holds fixed: the file's joints that follow
    from it keep the rest pose there (the palm arch with ``palm_arch = false``)."""
    out = []
    for name, ft in traj.fingers.items():
        free = ft.finger.free_joints()
        out += [f"{name}.{j}" for i, j in enumerate(ft.finger.joints) if i not in free]
    return out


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
    "XR_JOINTS",
    "XR_POINTS",
    "XR_RADIUS_M",
    "HandJoints",
    "continuous",
    "hand_joints",
    "joints_to_csv",
    "openxr_csv",
    "openxr_json",
    "read_openxr_csv",
]
