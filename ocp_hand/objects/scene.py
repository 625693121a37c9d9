"""Grasped objects placed in the palm frame, the fingers' volume, and contacts
(``[[objects]]`` and ``[[contacts]]`` of a problem file).

**An object** is a shape (:mod:`.shapes`) at a pose fixed in the palm frame over the grasp:
``position_mm`` (its centre) and ``rotation_deg`` (intrinsic rotations about its own x, y,
then z axes, from the palm's axes), so that a point ``p`` of the palm frame is
``R^T (p - position)`` in the object's frame.

**The fingers have volume**: each bone of the 3D hand (:mod:`ocp_hand.trajectory.skeleton`:
metacarpal, proximal, intermediate, distal) is a capsule about the segment between its
joints, of radius :data:`~ocp_hand.anthropometry.PHALANX_RADIUS_MM` (or ``[hand]
phalanx_radius_mm``). A bone's signed distance to an object is its capsule's
(:mod:`.distance`): negative when it is inside by that much.

**A contact** names a finger, its pad (a bone, the distal by default), the object (the
only one by default) and the time from which it touches: at every key frame from then on
the pad lies on the surface (signed distance 0). (``stay = true``, the whole stretch after it
too, is refused in one line: not enforced yet.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ..anthropometry import PHALANX_RADIUS_MM
from ..errors import InputError, unknown_name
from ..model import Finger, Hand
from .distance import segment_signed_distance
from .shapes import SHAPE_KEYS, Box, Capsule, Cylinder, MeshShape, Shape, Sphere, make_shape

BONES: dict[int, tuple[str, ...]] = {
    3: ("metacarpal", "proximal", "distal"),
    4: ("metacarpal", "proximal", "intermediate", "distal"),
}
"""A finger's bones by its number of segments (the thumb has three)."""

OBJECT_KEYS = {"name", "shape", "position_mm", "rotation_deg"} | {
    k for keys in SHAPE_KEYS.values() for k in keys
}
"""The keys of an ``[[objects]]`` entry."""

CONTACT_KEYS = {"finger", "object", "pad", "from_s", "stay"}
"""The keys of a ``[[contacts]]`` entry."""


@dataclass(frozen=True)
class GraspObject:
    """A shape at a pose in the palm frame (see the module docstring)."""

    name: str
    shape: Shape
    position_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @cached_property
    def rotation(self) -> np.ndarray:
        """(3, 3) the object's axes in the palm frame (columns)."""
        return Rotation.from_euler("XYZ", self.rotation_deg, degrees=True).as_matrix()

    def to_local(self, p: np.ndarray) -> np.ndarray:
        """Palm-frame points (..., 3) [mm] in the object's frame."""
        return (np.asarray(p, dtype=float) - np.asarray(self.position_mm)) @ self.rotation

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        """(...,) signed distances [mm] of palm-frame points (..., 3)."""
        return self.shape.signed_distance(self.to_local(p))

    def capsule_distance(
        self, a: np.ndarray, b: np.ndarray, radius_mm: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances [mm] of capsules ``a``-``b`` (..., 3) (palm frame) of radius
        ``radius_mm``, and where along each its deepest point is (s in [0, 1])."""
        return segment_signed_distance(self.shape, self.to_local(a), self.to_local(b), radius_mm)


def surface_points(obj: GraspObject) -> np.ndarray:
    """(m, 3) points on the object's surface in the palm frame [mm] (a mesh's vertices; for
    the analytic shapes, a fine grid of them), for drawing."""
    import trimesh  # the shapes' meshes, for drawing only

    shape = obj.shape
    if isinstance(shape, Sphere):
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=shape.radius_mm)
    elif isinstance(shape, Capsule):
        mesh = trimesh.creation.capsule(height=shape.length_mm, radius=shape.radius_mm)
    elif isinstance(shape, Cylinder):
        mesh = trimesh.creation.cylinder(radius=shape.radius_mm, height=shape.length_mm,
                                         sections=64)  # fmt: skip
    elif isinstance(shape, Box):
        mesh = trimesh.creation.box(extents=shape.size_mm)
    else:
        assert isinstance(shape, MeshShape)
        mesh = shape.mesh
    return np.asarray(mesh.vertices) @ obj.rotation.T + np.asarray(obj.position_mm)


@dataclass(frozen=True)
class Contact:
    """A finger's pad on an object from a time on (see the module docstring)."""

    finger: str
    object: str
    pad: str = "distal"
    from_s: float = 0.0
    stay: bool = False


def bone_names(finger: Finger) -> tuple[str, ...]:
    """The finger's bones, proximal to distal."""
    if finger.chain is None:
        raise InputError(f'{finger.name}: objects need the 3D hand ([hand] model = "3d")')
    return BONES[finger.chain.segments]


def bone_radii(finger: Finger, override: dict[str, list[float]] | None = None) -> np.ndarray:
    """Each bone's capsule radius [mm], proximal to distal."""
    names = bone_names(finger)
    if override and finger.name in override:
        radii = override[finger.name]
    else:
        radii = [PHALANX_RADIUS_MM[finger.name][b] for b in names]
    return np.asarray(radii, dtype=float)


def bone_segments(finger: Finger, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's ends (n, S, 3) ``a`` (proximal) and ``b`` (distal) [mm] at angles
    ``q_rad`` (n, n_joints)."""
    bone_names(finger)
    pts = finger.points(np.atleast_2d(q_rad))[:, ::-1]  # base to tip
    return pts[:, :-1], pts[:, 1:]


def bone_distances(
    finger: Finger, q_rad: np.ndarray, obj: GraspObject, radii: np.ndarray
) -> np.ndarray:
    """(n, S) each bone's signed distance [mm] to ``obj`` at angles ``q_rad`` (n, nq)."""
    a, b = bone_segments(finger, q_rad)
    d, _ = obj.capsule_distance(a, b, radii[None, :])
    return d


def object_distances(
    finger: Finger,
    q_rad: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's signed distance (O, n, S) [mm] to each object at angles ``q_rad``
    (n, nq), and where along each bone its deepest point is (s in [0, 1])."""
    a, b = bone_segments(finger, q_rad)
    out = [o.capsule_distance(a, b, radii[None, :]) for o in objects]
    return np.stack([d for d, _ in out]), np.stack([s for _, s in out])


def _vec3(where: str, key: str, v: Any) -> tuple[float, float, float]:
    if (
        not isinstance(v, list)
        or len(v) != 3
        or any(isinstance(x, bool) or not isinstance(x, int | float) for x in v)
        or not all(math.isfinite(x) for x in v)
    ):
        raise InputError(f"{where}: {key} must be three finite numbers, got {v!r}")
    return (float(v[0]), float(v[1]), float(v[2]))


def parse_objects(
    source: str,
    entries: Any,
    hand: Hand,
    base_dir: Path | None,
    radii: dict[str, list[float]] | None = None,
) -> tuple[GraspObject, ...]:
    """``[[objects]]``: each object's shape and pose, checked against the hand at rest.

    Raises
    ------
    InputError
        A bad entry (unknown key or shape, a missing or bad dimension, a mesh that is not
        watertight), a planar hand, or an object that overlaps the palm (the metacarpal and
        the depth named).
    """
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise InputError(f"{source}: objects must be an array of tables ([[objects]])")
    out: list[GraspObject] = []
    for k, e in enumerate(entries):
        where = f"{source}: objects[{k}]"
        for key in e:
            if key not in OBJECT_KEYS:
                raise unknown_name("key", key, sorted(OBJECT_KEYS), where=where)
        name = e.get("name", f"object{k}")
        if not isinstance(name, str) or not name:
            raise InputError(f"{where}: name must be a non-empty string")
        if name in {o.name for o in out}:
            raise InputError(f"{where}: a second object named {name!r}")
        kind = e.get("shape")
        if not isinstance(kind, str):
            raise InputError(f"{where}: shape must be one of {', '.join(SHAPE_KEYS)}")
        dims = {key: v for key, v in e.items() if key in SHAPE_KEYS.get(kind, ())}
        pose_keys = {"name", "shape", "position_mm", "rotation_deg"}
        extra = [key for key in e if key not in pose_keys and key not in dims]
        if extra and kind in SHAPE_KEYS:
            raise InputError(f"{where}: a {kind} takes {', '.join(SHAPE_KEYS[kind])}, "
                             f"not {extra[0]}")  # fmt: skip
        shape = make_shape(f"{where} ({name})", kind, dims, base_dir)
        if "position_mm" not in e:
            raise InputError(f"{where} ({name}): position_mm is needed (its centre, palm frame)")
        obj = GraspObject(
            name,
            shape,
            _vec3(where, "position_mm", e["position_mm"]),
            _vec3(where, "rotation_deg", e.get("rotation_deg", [0.0, 0.0, 0.0])),
        )
        _check_clear_at_rest(where, obj, hand, radii)
        out.append(obj)
    return tuple(out)


def _check_clear_at_rest(
    where: str, obj: GraspObject, hand: Hand, radii: dict[str, list[float]] | None
) -> None:
    """An object that overlaps the palm (the long fingers' metacarpals, at the rest pose)
    is an error: no motion of the fingers takes it out."""
    for finger in hand.fingers:
        bone_names(finger)  # the planar hand: one line
        if finger.name == "thumb":
            continue  # its metacarpal moves (opposition): not the palm
        rest = np.radians([list(finger.rest_deg.values())])
        d = bone_distances(finger, rest, obj, bone_radii(finger, radii))[0]
        if d[0] < 0:
            raise InputError(
                f"{where} ({obj.name}): overlaps the palm: it is {-d[0]:.3g} mm into the "
                f"{finger.name} metacarpal; place it clear of the palm"
            )


def parse_radii(source: str, table: Any, hand: Hand) -> dict[str, list[float]]:
    """``[hand] phalanx_radius_mm``: ``finger -> [radius per bone, proximal to distal]`` [mm].

    Raises
    ------
    InputError
        An unknown finger, or not one positive number per bone.
    """
    if not isinstance(table, dict):
        raise InputError(f"{source}: key hand.phalanx_radius_mm: must be a table of fingers")
    out = {}
    for f, v in table.items():
        if f not in hand.names:
            raise unknown_name(
                "finger", f, hand.names, where=f"{source}: key hand.phalanx_radius_mm"
            )
        n = len(bone_names(hand[f]))
        if (
            not isinstance(v, list)
            or len(v) != n
            or any(isinstance(x, bool) or not isinstance(x, int | float) or not x > 0 for x in v)
        ):
            raise InputError(
                f"{source}: key hand.phalanx_radius_mm.{f}: expected {n} positive radii [mm] "
                f"({', '.join(bone_names(hand[f]))}), got {v!r}"
            )
        out[f] = [float(x) for x in v]
    return out


def parse_contacts(
    source: str, entries: Any, hand: Hand, objects: tuple[GraspObject, ...]
) -> tuple[Contact, ...]:
    """``[[contacts]]``, checked against the hand's fingers and the objects.

    Raises
    ------
    InputError
        An unknown key, finger, pad or object, no objects, a bad time.
    """
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise InputError(f"{source}: contacts must be an array of tables ([[contacts]])")
    if entries and not objects:
        raise InputError(f"{source}: contacts need an object ([[objects]])")
    names = tuple(o.name for o in objects)
    out = []
    for k, e in enumerate(entries):
        where = f"{source}: contacts[{k}]"
        for key in e:
            if key not in CONTACT_KEYS:
                raise unknown_name("key", key, sorted(CONTACT_KEYS), where=where)
        finger = e.get("finger")
        if finger not in hand.names:
            raise InputError(
                f"{where}: no finger {finger!r} in the problem (its fingers: "
                f"{', '.join(hand.names)})"
            )
        obj = e.get("object", names[0] if len(names) == 1 else None)
        if obj is None:
            raise InputError(f"{where}: object is needed (the problem has {', '.join(names)})")
        if obj not in names:
            raise unknown_name("object", str(obj), names, where=where)
        pad = e.get("pad", "distal")
        bones = bone_names(hand[finger])
        if pad not in bones:
            raise unknown_name(f"{finger} pad", str(pad), bones, where=where)
        t = e.get("from_s", 0.0)
        if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
            raise InputError(f"{where}: from_s must be a time [s], got {t!r}")
        stay = e.get("stay", False)
        if not isinstance(stay, bool):
            raise InputError(f"{where}: stay must be true or false, got {stay!r}")
        if stay:
            raise InputError(
                f"{where}: stay = true (the pad on the surface all the way after from_s) is "
                "not enforced yet; the pad is on the surface at every key frame from from_s"
            )
        out.append(Contact(finger, obj, pad, float(t), stay))
    return tuple(out)


__all__ = [
    "BONES",
    "CONTACT_KEYS",
    "OBJECT_KEYS",
    "Contact",
    "GraspObject",
    "bone_distances",
    "bone_names",
    "bone_radii",
    "bone_segments",
    "object_distances",
    "parse_contacts",
    "parse_objects",
    "parse_radii",
    "surface_points",
]
