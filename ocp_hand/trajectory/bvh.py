"""BVH for animation tools (:func:`bvh_text`).

Units mm, frame time from the trajectory's (uniform) step. Hierarchy: ``ROOT Hand``
(channels ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``, all zero) and,
per finger, a chain ``<finger>_cmc -> _mcp -> _pip -> _dip -> End Site``, each joint with
channels ``Zrotation Xrotation Yrotation``. The finger lies in the x-y plane, y along the
straight finger; the fingers sit side by side along z, :data:`FINGER_SPACING_MM` apart
(thumb at z = 0). Rest offsets: the cmc joint at the hand's origin (plus its z), then each
link's length along +y (metacarpal, proximal, middle, distal; the End Site is the
fingertip). The model's angles are measured from +y toward +x (flexion); a BVH Zrotation
turns +y toward -x, so ``Zrotation = -angle`` and the other two channels are 0. Blender's
importer reads this as is.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .motion import JOINT_NAMES, FingerMotion

FINGER_SPACING_MM = 20.0
"""Distance between neighbouring fingers along z in the BVH [mm]."""


def bvh_text(motion: dict[str, FingerMotion], precision: int = 6) -> str:
    """The BVH file of a trajectory (see the module docstring).

    Raises
    ------
    InputError
        For the 3D hand: this skeleton is the planar fingers side by side, and the 3D hand's
        BVH is not written yet.
    """
    if any(m.points_mm is not None for m in motion.values()):
        raise InputError(
            "BVH of the 3D hand is not written yet (this writer's skeleton is the planar "
            "fingers side by side); write csv, json, gif, html or xrhand (OpenXR's hand joints)"
        )
    first = next(iter(motion.values()))
    t = first.time_s
    for m in motion.values():
        if m.time_s.shape != t.shape or not np.allclose(m.time_s, t):
            raise InputError("BVH needs every finger on the same frames")
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0 / 24.0
    lines = [
        "HIERARCHY",
        "ROOT Hand",
        "{",
        "  OFFSET 0.000000 0.000000 0.000000",
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    for k, (f, m) in enumerate(motion.items()):
        offsets = [
            (0.0, 0.0, k * FINGER_SPACING_MM),
            *((0.0, m.lengths_mm[i], 0.0) for i in range(3)),
        ]
        depth = 1
        for name, off in zip(JOINT_NAMES, offsets, strict=True):
            pad = "  " * depth
            lines += [
                f"{pad}JOINT {f}_{name}",
                f"{pad}{{",
                f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}",
                f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation",
            ]
            depth += 1
        pad = "  " * depth
        lines += [
            f"{pad}End Site",
            f"{pad}{{",
            f"{pad}  OFFSET 0.000000 {m.lengths_mm[3]:.6f} 0.000000",
            f"{pad}}}",
        ]
        for d in range(depth - 1, 0, -1):
            lines.append("  " * d + "}")
    lines += ["}", "MOTION", f"Frames: {t.size}", f"Frame Time: {dt:.6f}"]
    spec = f".{precision}f"
    for i in range(t.size):
        vals = [0.0] * 6
        for m in motion.values():
            for j in range(4):
                vals += [-float(m.angles_deg[i, j]), 0.0, 0.0]
        lines.append(" ".join(format(v + 0.0, spec) for v in vals))
    return "\n".join(lines) + "\n"


__all__ = ["FINGER_SPACING_MM", "bvh_text"]
