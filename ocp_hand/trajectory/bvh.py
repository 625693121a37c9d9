"""BVH for animation tools (:func:`bvh_text`): the hand's skeleton (:mod:`.skeleton`) and its
motion.

**Units and axes.** Millimetres, in the palm frame: x palmar, y distal (the fingers point
up +y, BVH's usual up axis), z toward the little finger. Frame time: the trajectory's
(uniform) step.

**Hierarchy.** ``ROOT hand`` (the palm frame; channels ``Xposition Yposition Zposition
Xrotation Zrotation Yrotation``, all zero: a trajectory moves the fingers, not the hand)
and, per finger, its bones proximal to distal (``<finger>_metacarpal``, ``_proximal``,
``_intermediate``, ``_distal``; the 3D thumb has no ``_intermediate``) ending in an
``End Site`` at the fingertip. Each joint's ``OFFSET`` is its bone's start relative to its
parent's in the parent's frame: the metacarpal's is the finger's base on the palm, every
other is ``0 L 0`` with ``L`` the parent bone's length (a bone's own +y runs along it).

**Rotations.** Each joint has channels ``Xrotation Zrotation Yrotation`` [deg]: its bone's
orientation in its parent's frame is ``Rx(a) Rz(b) Ry(c)`` (axes of the rotating frame, in
that order), which is how BVH composes the channels and how Blender's importer reads them
back. Those are the model's own axes: a finger's MCP is ``Rx(abduction) Rz(-flexion)``,
its PIP and DIP ``Rz(-flexion)`` (flexion turns +y toward +x about -z), so those channels
are the model's angles (signed) and the others 0. The metacarpal's rotation also holds
the finger's fixed orientation on the palm (and the thumb's CMC its two axes), so its
three angles are that product's, each channel unwrapped over frames. At zero rotation
(BVH's rest pose) every bone points along +y from its place.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .motion import FingerMotion
from .skeleton import hand_skeleton

CHANNEL_ORDER = ("Xrotation", "Zrotation", "Yrotation")
"""Each joint's rotation channels, in order (see the module docstring)."""


def _euler_deg(local: np.ndarray) -> np.ndarray:
    """(n, B, 3) intrinsic X-Z-Y angles [deg] of local rotations (n, B, 3, 3), unwrapped
    over frames."""
    n, b = local.shape[:2]
    angles = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_euler("XZY", degrees=True)
    return np.unwrap(angles.reshape(n, b, 3), period=360.0, axis=0)


def bvh_text(motion: dict[str, FingerMotion], precision: int = 6) -> str:
    """The BVH file of a trajectory (see the module docstring).

    Raises
    ------
    InputError
        Fingers on different frames, or a 3D finger whose file does not carry its skeleton.
    """
    sk = hand_skeleton(motion)
    t = sk.time_s
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0 / 24.0
    children: dict[int, list[int]] = {}
    for i, b in enumerate(sk.bones):
        children.setdefault(b.parent, []).append(i)
    end_site = {bone: off for bone, off in sk.tips.values()}
    lines = ["HIERARCHY"]

    def write(i: int, depth: int) -> None:
        pad = "  " * depth
        b = sk.bones[i]
        head = f"ROOT {b.name}" if b.parent < 0 else f"JOINT {b.name}"
        chans = (
            "CHANNELS 6 Xposition Yposition Zposition " if b.parent < 0 else "CHANNELS 3 "
        ) + " ".join(CHANNEL_ORDER)
        off = [round(v, 6) + 0.0 for v in b.offset_mm]  # no "-0.000000"
        offset = f"OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}"
        lines.extend([f"{pad}{head}", f"{pad}{{", f"{pad}  {offset}", f"{pad}  {chans}"])
        for c in children.get(i, []):
            write(c, depth + 1)
        if i in end_site:
            e = [round(v, 6) + 0.0 for v in end_site[i]]
            tip = f"OFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}"
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    {tip}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    write(0, 0)
    lines += ["MOTION", f"Frames: {t.size}", f"Frame Time: {dt:.9f}"]
    angles = _euler_deg(sk.local_rotation())  # (n, B, 3); the root's are 0
    table = np.concatenate([np.zeros((t.size, 3)), angles.reshape(t.size, -1)], axis=1)
    table = np.round(table, precision) + 0.0  # no "-0.000000"
    fmt = " ".join([f"%.{precision}f"] * table.shape[1])
    lines.extend(fmt % tuple(row) for row in table.tolist())
    return "\n".join(lines) + "\n"


__all__ = ["CHANNEL_ORDER", "bvh_text"]
