"""The hand's skeleton at every frame: the bones, their rest offsets and their world pose, for
the formats that carry a skeleton (BVH, glTF, OpenXR's joints).

**Bones** (:func:`hand_skeleton`). Bone 0 is ``hand``, the palm frame itself (x palmar, y
distal, z toward the little finger; origin at the distal wrist crease on the third
metacarpal's axis), at the origin with no rotation. Each finger is a chain of bones under
it, proximal to distal, one per segment of its kinematic chain
(:func:`~ocp_hand.kinematics.chain_frames`): ``<finger>_metacarpal``, ``_proximal``,
``_intermediate`` (not the thumb of the 3D hand), ``_distal``. A bone starts at its joint's
point (cmc, mcp, pip, dip; the thumb's ip) and has that segment's orientation: its local
+y runs along the bone to the next point (or the fingertip), its local +x is palmar (the
side flexion turns toward), z = x cross y. Its offset from its parent is fixed (the
parent's bone vector in the parent's frame; the metacarpal's is the finger's base on the
palm). ``tip_offset_mm`` is the fingertip in the distal bone's frame.

**The planar finger on the palm.** A planar finger (the paper's) is the same chain with
abduction 0 (:func:`~ocp_hand.model.planar_as_3d`) with its base where the 3D hand puts
that finger's base (:func:`~ocp_hand.model.make_finger_3d`, the default hand: its
position and orientation on the palm), its own link lengths; the thumb keeps its
zero-length middle link as a bone of length 0.

Every pose here is computed by the model's forward kinematics; the writers only change
units, axes and the way a rotation is written.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..kinematics import Chain, chain_frames
from ..model import make_finger, make_finger_3d, planar_as_3d
from .motion import FingerMotion

BONE_NAMES_3D: dict[int, tuple[str, ...]] = {
    3: ("metacarpal", "proximal", "distal"),
    4: ("metacarpal", "proximal", "intermediate", "distal"),
}
"""Bone names by a finger's number of segments (the thumb of the 3D hand has three)."""

ROOT = "hand"
"""The root bone: the palm frame."""


@dataclass(frozen=True)
class Bone:
    """One bone of the skeleton."""

    name: str
    parent: int
    """Index of the parent bone (-1 for the root)."""
    finger: str | None
    offset_mm: tuple[float, float, float]
    """The bone's start relative to its parent's start, in the parent's frame [mm]."""


@dataclass(frozen=True)
class HandSkeleton:
    """The bones and their pose at every frame (see the module docstring)."""

    time_s: np.ndarray
    """(n,) frame times [s]."""
    bones: tuple[Bone, ...]
    """The root first; a parent always before its children."""
    head_mm: np.ndarray
    """(n, B, 3) each bone's start in the palm frame [mm]."""
    rotation: np.ndarray
    """(n, B, 3, 3) each bone's orientation in the palm frame (columns: its x, y, z)."""
    tips: dict[str, tuple[int, tuple[float, float, float]]]
    """``finger -> (its distal bone, the fingertip in that bone's frame [mm])``."""
    rest_rotation: np.ndarray
    """(B, 3, 3) each bone's orientation at the model's rest pose (every joint at its rest
    value: :attr:`~ocp_hand.model.Finger.rest_deg`, 0 for the planar finger)."""

    def local_rotation(self) -> np.ndarray:
        """(n, B, 3, 3) each bone's orientation in its parent's frame (the root's: in the
        palm frame)."""
        return self._in_parent(self.rotation)

    def rest_local_rotation(self) -> np.ndarray:
        """(B, 3, 3) :meth:`local_rotation` at the rest pose."""
        return self._in_parent(self.rest_rotation[None])[0]

    def _in_parent(self, rotation: np.ndarray) -> np.ndarray:
        """Orientations (n, B, 3, 3) in the palm frame turned into each parent's frame."""
        parent = np.array([b.parent for b in self.bones])
        out = rotation.copy()
        kids = parent >= 0
        out[:, kids] = np.swapaxes(rotation[:, parent[kids]], -1, -2) @ rotation[:, kids]
        return out

    def tip_mm(self, finger: str) -> np.ndarray:
        """(n, 3) the fingertip in the palm frame [mm]."""
        bone, off = self.tips[finger]
        return self.head_mm[:, bone] + self.rotation[:, bone] @ np.asarray(off)


def placed_chain(m: FingerMotion) -> tuple[Chain, np.ndarray, np.ndarray]:
    """A finger's 3D chain, its angles at every frame and at rest [rad].

    The 3D finger's own chain; the planar finger's on the palm (see the module docstring).

    Raises
    ------
    InputError
        A 3D finger read from a file that does not carry its chain.
    """
    if m.chain is not None:
        rest = np.radians(m.rest_deg) if m.rest_deg is not None else np.zeros(m.angles_deg.shape[1])
        return m.chain, np.radians(m.angles_deg), rest
    if m.points_mm is not None:
        raise InputError(
            f"{m.finger}: this trajectory file does not carry the 3D hand's skeleton; export "
            "from its JSON (`ocp-hand solve ... -o traj.json`), which does"
        )
    planar = planar_as_3d(make_finger(m.finger, lengths=tuple(m.lengths_mm))).chain
    on_palm = make_finger_3d(m.finger).chain
    assert planar is not None and on_palm is not None
    chain = Chain(on_palm.base_mm, on_palm.base_rotation, planar.joints, planar.tip_offset_mm)
    q = np.radians(m.angles_deg)
    q3 = np.column_stack([q[:, 0], np.zeros(q.shape[0]), q[:, 1:]])  # mcp_abd = 0
    return chain, q3, np.zeros(5)


def hand_skeleton(motion: dict[str, FingerMotion]) -> HandSkeleton:
    """The skeleton of every finger of ``motion`` at its frames.

    Raises
    ------
    InputError
        Fingers on different frames, or a 3D finger without its chain.
    """
    first = next(iter(motion.values()))
    times = first.time_s
    for m in motion.values():
        if m.time_s.shape != times.shape or not np.allclose(m.time_s, times, atol=1e-12):
            raise InputError(f"{m.finger}'s frames are not the other fingers': a skeleton "
                             "needs every finger on the same frames")  # fmt: skip
    n = times.size
    bones = [Bone(ROOT, -1, None, (0.0, 0.0, 0.0))]
    heads = [np.zeros((n, 3))]
    rots = [np.broadcast_to(np.eye(3), (n, 3, 3))]
    rest_rots = [np.eye(3)]
    tips: dict[str, tuple[int, tuple[float, float, float]]] = {}
    for f, m in motion.items():
        chain, q, q_rest = placed_chain(m)
        points, segments = chain_frames(chain, q)
        _, rest_segments = chain_frames(chain, q_rest[None, :])
        starts = points[:, ::-1][:, :-1]  # base to tip, without the tip
        names = BONE_NAMES_3D.get(segments.shape[1])
        if names is None:
            raise InputError(f"{f}: a chain of {segments.shape[1]} segments has no bone names")
        parent = 0
        for k, name in enumerate(names):
            if k == 0:
                off = np.asarray(chain.base_mm, float)
            else:  # the parent's bone vector, in the parent's frame (constant: tested)
                off = segments[0, k - 1].T @ (starts[0, k] - starts[0, k - 1])
            bones.append(Bone(f"{f}_{name}", parent, f, (float(off[0]), float(off[1]),
                                                        float(off[2]))))  # fmt: skip
            heads.append(starts[:, k])
            rots.append(segments[:, k])
            rest_rots.append(rest_segments[0, k])
            parent = len(bones) - 1
        tx, ty, tz = (float(v) for v in chain.tip_offset_mm)
        tips[f] = (parent, (tx, ty, tz))
    return HandSkeleton(
        times.copy(),
        tuple(bones),
        np.stack(heads, axis=1),
        np.stack(rots, axis=1),
        tips,
        np.stack(rest_rots),
    )


__all__ = ["BONE_NAMES_3D", "ROOT", "Bone", "HandSkeleton", "hand_skeleton", "placed_chain"]
