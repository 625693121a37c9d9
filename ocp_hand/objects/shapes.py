"""Shapes of grasped objects and their signed distances, in the object's own frame [mm].

A signed distance is negative inside, zero on the surface, positive outside (the distance to
the surface, with that sign). Each shape's own frame has its centre at the origin and its
axis (capsule, cylinder) along z:

============  =====================================================================
``sphere``    ``radius_mm``
``capsule``   ``radius_mm``, ``length_mm`` (between the two cap centres, along z)
``cylinder``  ``radius_mm``, ``length_mm`` (flat ends at z = +-length/2)
``box``       ``size_mm`` = [x, y, z] (edge lengths)
``mesh``      ``file`` (STL, OBJ or PLY through trimesh, in mm, watertight)
============  =====================================================================

The analytic shapes' distances are exact (closed form, numpy, vectorised over points); the
mesh's is trimesh's (its sign turned to this convention). A phalanx's distance to each
(its least along a segment) is :mod:`.distance`'s.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..errors import InputError, unknown_name


class Shape(Protocol):
    """A solid with a signed distance."""

    @property
    def name(self) -> str:
        """The shape's kind (``sphere``, ...)."""
        ...

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        """(...,) signed distances [mm] of points ``p`` (..., 3) in the shape's frame."""
        ...

    def describe(self) -> str:
        """One line: the shape and its dimensions."""
        ...


@dataclass(frozen=True)
class Sphere:
    """A ball of ``radius_mm`` about the origin."""

    radius_mm: float
    name: str = "sphere"

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(p, axis=-1) - self.radius_mm

    def describe(self) -> str:
        return f"sphere of radius {self.radius_mm:g} mm"


@dataclass(frozen=True)
class Capsule:
    """Points within ``radius_mm`` of the segment from z = -length/2 to +length/2."""

    radius_mm: float
    length_mm: float
    name: str = "capsule"

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        h = self.length_mm / 2
        z = np.clip(p[..., 2], -h, h)
        q = p.copy()
        q[..., 2] = p[..., 2] - z
        return np.linalg.norm(q, axis=-1) - self.radius_mm

    def describe(self) -> str:
        return f"capsule of radius {self.radius_mm:g} mm, {self.length_mm:g} mm between caps"


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder of ``radius_mm`` about z, flat ends at z = +-length/2."""

    radius_mm: float
    length_mm: float
    name: str = "cylinder"

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        d_r = np.hypot(p[..., 0], p[..., 1]) - self.radius_mm
        d_z = np.abs(p[..., 2]) - self.length_mm / 2
        outside = np.hypot(np.maximum(d_r, 0.0), np.maximum(d_z, 0.0))
        return outside + np.minimum(np.maximum(d_r, d_z), 0.0)

    def describe(self) -> str:
        return f"cylinder of radius {self.radius_mm:g} mm, {self.length_mm:g} mm long"


@dataclass(frozen=True)
class Box:
    """A box of edge lengths ``size_mm`` centred on the origin, edges along the axes."""

    size_mm: tuple[float, float, float]
    name: str = "box"

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        q = np.abs(p) - np.asarray(self.size_mm) / 2
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        return outside + np.minimum(q.max(axis=-1), 0.0)

    def describe(self) -> str:
        x, y, z = self.size_mm
        return f"box of {x:g} x {y:g} x {z:g} mm"


@dataclass(frozen=True)
class MeshShape:
    """A watertight triangle mesh [mm] (trimesh's signed distance, sign turned)."""

    path: str
    mesh: Any = field(repr=False, compare=False)
    name: str = "mesh"

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        import trimesh  # only where a mesh is used

        flat = np.asarray(p, dtype=float).reshape(-1, 3)
        d = -trimesh.proximity.signed_distance(self.mesh, flat)  # trimesh: positive inside
        return np.asarray(d).reshape(np.shape(p)[:-1])

    def describe(self) -> str:
        return f"mesh {Path(self.path).name} ({len(self.mesh.faces)} triangles)"


def check_ocp_shape(shape: Shape) -> None:
    """The trajectory optimisation keeps fingers out of the closed-form shapes only.

    Raises
    ------
    InputError
        A mesh (one line, before any work).
    """
    if isinstance(shape, MeshShape):
        raise InputError(
            f"the OCP keeps fingers out of spheres, capsules, cylinders and boxes; a "
            f"{shape.name} object has no closed form for it (measure it with `ocp-hand "
            "report`, or use a box)"
        )


SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "sphere": ("radius_mm",),
    "capsule": ("radius_mm", "length_mm"),
    "cylinder": ("radius_mm", "length_mm"),
    "box": ("size_mm",),
    "mesh": ("file",),
}
"""The dimensions each shape takes (every one required)."""


def _positive(where: str, key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
        raise InputError(f"{where}: {key} must be a positive number [mm], got {v!r}")
    return float(v)


def make_shape(where: str, kind: str, dims: dict[str, Any], base_dir: Path | None) -> Shape:
    """The shape ``kind`` from its dimensions (see the module docstring).

    Raises
    ------
    InputError
        An unknown shape (the known ones named), a missing or bad dimension, a mesh file
        that cannot be read or is not watertight.
    """
    if kind not in SHAPE_KEYS:
        raise unknown_name("shape", kind, tuple(SHAPE_KEYS), where=where)
    missing = [k for k in SHAPE_KEYS[kind] if k not in dims]
    if missing:
        raise InputError(f"{where}: a {kind} needs {missing[0]}")
    if kind == "sphere":
        return Sphere(_positive(where, "radius_mm", dims["radius_mm"]))
    if kind in ("capsule", "cylinder"):
        r = _positive(where, "radius_mm", dims["radius_mm"])
        length = _positive(where, "length_mm", dims["length_mm"])
        return Capsule(r, length) if kind == "capsule" else Cylinder(r, length)
    if kind == "box":
        size = dims["size_mm"]
        if not isinstance(size, list) or len(size) != 3:
            raise InputError(f"{where}: size_mm must be [x, y, z] in mm, got {size!r}")
        x, y, z = (_positive(where, "size_mm", v) for v in size)
        return Box((x, y, z))
    return load_mesh(where, dims["file"], base_dir)


def load_mesh(where: str, file: Any, base_dir: Path | None) -> MeshShape:
    """A mesh from an STL, OBJ or PLY file [mm] (trimesh).

    Raises
    ------
    InputError
        A file that is missing, not a mesh, or not watertight.
    """
    if not isinstance(file, str):
        raise InputError(f"{where}: file must be a path, got {file!r}")
    path = Path(file) if base_dir is None or os.path.isabs(file) else base_dir / file
    if not path.is_file():
        raise InputError(f"{where}: mesh file {path} does not exist")
    import trimesh  # only where a mesh is used

    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many kinds on a bad file
        raise InputError(f"{where}: {path}: not a mesh trimesh reads ({exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{where}: {path}: no triangles")
    if not mesh.is_watertight:
        raise InputError(
            f"{where}: {path}: the mesh is not watertight (it has holes), so it has no inside"
        )
    return MeshShape(str(path), mesh)


__all__ = [
    "SHAPE_KEYS",
    "Box",
    "Capsule",
    "Cylinder",
    "MeshShape",
    "Shape",
    "Sphere",
    "check_ocp_shape",
    "load_mesh",
    "make_shape",
]
