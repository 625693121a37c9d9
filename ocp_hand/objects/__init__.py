"""Grasped objects: their shapes and signed distances (:mod:`.shapes`), a phalanx's distance
to a shape (:mod:`.distance`), objects placed in the palm frame, the fingers' volume and
contacts (:mod:`.scene`, ``[[objects]]`` and ``[[contacts]]`` of a problem file), how deep a
trajectory goes into them (:mod:`.measure`), and key frames moved out of them
(:mod:`.correct`)."""

from .scene import Contact, GraspObject, bone_distances, bone_names, bone_radii
from .shapes import SHAPE_KEYS, Box, Capsule, Cylinder, MeshShape, Sphere

__all__ = [
    "SHAPE_KEYS",
    "Box",
    "Capsule",
    "Contact",
    "Cylinder",
    "GraspObject",
    "MeshShape",
    "Sphere",
    "bone_distances",
    "bone_names",
    "bone_radii",
]
