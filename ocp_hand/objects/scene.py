"""Grasped objects placed in the palm frame, the fingers' volume, and contacts
(``[[objects]]`` and ``[[contacts]]`` of a problem file).

**An object** is a shape (:mod:`.shapes`) at a pose in the palm frame: ``position_mm`` (its
centre) and ``rotation_deg`` (intrinsic rotations about its own x, y, then z axes, from the
palm's axes), so that a point ``p`` of the palm frame is ``R^T (p - position)`` in the
object's frame. The pose is fixed over the grasp, or given by key frames of its own
(``[[objects.path]]``: ``time_s``, ``position_mm``, optionally ``rotation_deg``;
:class:`ObjectPath`): the object moving in the palm frame, as it does while the hand
reaches for it.

**The fingers have volume**: each bone of the 3D hand (:mod:`ocp_hand.trajectory.skeleton`:
metacarpal, proximal, intermediate, distal) is a capsule about the segment between its
joints, of radius :data:`~ocp_hand.anthropometry.PHALANX_RADIUS_MM` (or ``[hand]
phalanx_radius_mm``). A bone's signed distance to an object is its capsule's
(:mod:`.distance`): negative when it is inside by that much.

**A contact** names a finger, its pad (a bone, the distal by default), the object (the
only one by default) and the time from which it touches: at every key frame from then on
the pad lies on the surface (signed distance 0). With ``stay = true`` the trajectory
optimisation holds it there in between too, at
:data:`~ocp_hand.ocp.objects.STAY_SAMPLES` times in each knot interval (between those it
is out of the object, and off the surface by what the result reports).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, RotationSpline

from ..anthropometry import PHALANX_RADIUS_MM
from ..errors import InputError, unknown_name
from ..kinematics import chain_arrays
from ..model import Finger, Hand
from .distance import _SETTINGS, _shape_args, segment_signed_distance
from .shapes import SHAPE_KEYS, Box, Capsule, Cylinder, MeshShape, Shape, Sphere, make_shape

BONES: dict[int, tuple[str, ...]] = {
    3: ("metacarpal", "proximal", "distal"),
    4: ("metacarpal", "proximal", "intermediate", "distal"),
}
"""A finger's bones by its number of segments (the thumb has three)."""

OBJECT_KEYS = {"name", "shape", "position_mm", "rotation_deg", "path"} | {
    k for keys in SHAPE_KEYS.values() for k in keys
}
"""The keys of an ``[[objects]]`` entry."""

CONTACT_KEYS = {"finger", "object", "pad", "from_s", "stay"}
"""The keys of a ``[[contacts]]`` entry."""


PATH_KEYS = {"time_s", "position_mm", "rotation_deg"}
"""The keys of an ``[[objects.path]]`` entry (one key frame of an object's pose)."""


@dataclass(frozen=True)
class ObjectPath:
    """An object's pose at its own key frames [s] in the palm frame, between them a cubic
    spline of the position (its velocity 0 at the first and last key frame: clamped) and
    scipy's rotation spline of the rotation (angular rate and acceleration continuous);
    before the first key frame and after the last, held."""

    time_s: tuple[float, ...]
    position_mm: tuple[tuple[float, float, float], ...]
    rotation_deg: tuple[tuple[float, float, float], ...]

    @cached_property
    def _splines(self) -> tuple[Any, Any]:
        from scipy.interpolate import CubicSpline  # only for a moving object

        t = np.asarray(self.time_s)
        pos = CubicSpline(t, np.asarray(self.position_mm), bc_type="clamped")
        rot = RotationSpline(t, Rotation.from_euler("XYZ", self.rotation_deg, degrees=True))
        return pos, rot

    def at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rotation matrices (..., 3, 3) and centres (..., 3) [mm] at times ``t_s``
        (...,) [s]."""
        t = np.asarray(t_s, dtype=float)
        flat = np.clip(t.ravel(), self.time_s[0], self.time_s[-1])
        pos, rot = self._splines
        return (rot(flat).as_matrix().reshape(*t.shape, 3, 3),
                np.asarray(pos(flat)).reshape(*t.shape, 3))  # fmt: skip


@dataclass(frozen=True)
class GraspObject:
    """A shape at a pose in the palm frame, fixed or along a path (see the module
    docstring). Where a method takes times ``t_s`` (broadcast against the points' leading
    shape), a moving object is where its path has it then; without them (or for a fixed
    object), at ``position_mm`` and ``rotation_deg``."""

    name: str
    shape: Shape
    position_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    path: ObjectPath | None = None

    @cached_property
    def rotation(self) -> np.ndarray:
        """(3, 3) the object's axes in the palm frame (columns), at ``rotation_deg``."""
        return Rotation.from_euler("XYZ", self.rotation_deg, degrees=True).as_matrix()

    @property
    def moves(self) -> bool:
        """Whether the object has a path of its own."""
        return self.path is not None

    def pose(self, t_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The rotation (3, 3) and centre (3,) [mm] at time ``t_s`` [s] (None: the fixed
        pose)."""
        if self.path is None or t_s is None:
            return self.rotation, np.asarray(self.position_mm, dtype=float)
        r, c = self.path.at(np.array([float(t_s)]))
        return r[0], c[0]

    def to_local(self, p: np.ndarray, t_s: np.ndarray | float | None = None) -> np.ndarray:
        """Palm-frame points (..., 3) [mm] in the object's frame (at times ``t_s``)."""
        p = np.asarray(p, dtype=float)
        if self.path is None or t_s is None:
            return (p - np.asarray(self.position_mm)) @ self.rotation
        t = np.broadcast_to(np.asarray(t_s, dtype=float), p.shape[:-1])
        r, c = self.path.at(t)
        return np.einsum("...k,...kj->...j", p - c, r)

    def signed_distance(self, p: np.ndarray, t_s: np.ndarray | float | None = None) -> np.ndarray:
        """(...,) signed distances [mm] of palm-frame points (..., 3) (at times ``t_s``)."""
        return self.shape.signed_distance(self.to_local(p, t_s))

    def capsule_distance(
        self,
        a: np.ndarray,
        b: np.ndarray,
        radius_mm: np.ndarray | float,
        t_s: np.ndarray | float | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances [mm] of capsules ``a``-``b`` (..., 3) (palm frame) of radius
        ``radius_mm`` (at times ``t_s``), and where along each its deepest point is (s in
        [0, 1])."""
        return segment_signed_distance(
            self.shape, self.to_local(a, t_s), self.to_local(b, t_s), radius_mm
        )


def surface_points(obj: GraspObject, t_s: float | None = None) -> np.ndarray:
    """(m, 3) points on the object's surface in the palm frame [mm] (a mesh's vertices; for
    the analytic shapes, a fine grid of them), at time ``t_s`` (a moving object), for
    drawing."""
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
    rot, centre = obj.pose(t_s)
    return np.asarray(mesh.vertices) @ rot.T + centre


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


_COMPILED_SCENES: dict[tuple[Any, ...], tuple[tuple[GraspObject, ...], Any]] = {}
"""The latest compiled scenes, by the objects' identity, the radii and the time."""
_SCENES_KEPT = 64


def compiled_scene(
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    owned: np.ndarray,
    t_s: float | None = None,
    paths: bool = False,
) -> Any | None:
    """The objects and a finger's capsules (its bones' ``radii``, the joints ``owned`` that
    start them) as the compiled kernel's object rows take them
    (:class:`~ocp_hand.ocp.kernel.args.ObjectArgs`): a moving object with its path
    (``paths``: the kernel places it at each time), or where it is at ``t_s`` (its fixed
    pose without); None where an object has no closed form (a mesh)."""
    moving = any(o.moves for o in objects)
    at = None if t_s is None or not moving or paths else float(t_s)
    key = (id(objects), np.asarray(radii, dtype=float).tobytes(), owned.tobytes(), at,
           paths and moving)  # fmt: skip
    hit = _COMPILED_SCENES.get(key)
    if hit is not None and hit[0] is objects:
        return hit[1]
    scene = _make_scene(objects, radii, owned, at, paths and moving)
    if len(_COMPILED_SCENES) >= _SCENES_KEPT:
        _COMPILED_SCENES.clear()
    _COMPILED_SCENES[key] = (objects, scene)
    return scene


def _make_scene(
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    owned: np.ndarray,
    t_s: float | None,
    paths: bool,
) -> Any | None:
    """:func:`compiled_scene`, made."""
    if not all(isinstance(o.shape, (Sphere, Capsule, Cylinder, Box)) for o in objects):
        return None
    from ..ocp.kernel import ObjectArgs  # numba, when objects are solved

    placed = t_s is not None and not paths and any(o.moves for o in objects)
    if placed:  # placed by the kernel's own path splines (as its rows place them)
        from ..ocp.kernel import placed_scene_flat

        whole = _make_scene(objects, radii, owned, None, True)
        assert t_s is not None and whole is not None
        scene = placed_scene_flat(tuple(whole), t_s)
        return scene._replace(moves=np.zeros(len(objects), dtype=np.bool_))
    kinds, prms = [], np.zeros((len(objects), 3))
    rots, centres = np.zeros((len(objects), 3, 3)), np.zeros((len(objects), 3))
    for i, o in enumerate(objects):
        assert isinstance(o.shape, (Sphere, Capsule, Cylinder, Box))
        kind, prm = _shape_args(o.shape)
        kinds.append(kind)
        prms[i, : prm.size] = prm
        rots[i], centres[i] = o.pose(t_s)
    n_obj = len(objects)
    m = max([len(o.path.time_s) for o in objects if o.path is not None and paths] + [2])
    moves = np.zeros(n_obj, dtype=np.bool_)
    path_n = np.full(n_obj, 2, dtype=np.int64)
    path_x = np.zeros((n_obj, m))
    path_x[:, 1] = 1.0
    pos_c, rot_c = np.zeros((n_obj, 4, m - 1, 3)), np.zeros((n_obj, 4, m - 1, 3))
    rot_key = np.tile(np.eye(3), (n_obj, m, 1, 1))
    for i, o in enumerate(objects):
        if o.path is None or not paths:
            continue
        pos, rot = o.path._splines
        n = len(o.path.time_s)
        moves[i], path_n[i] = True, n
        path_x[i, :n] = o.path.time_s
        pos_c[i, :, : n - 1] = pos.c
        rot_c[i, :, : n - 1] = rot.interpolator.c
        rot_key[i, :n] = rot.rotations.as_matrix()
    return ObjectArgs(
        np.asarray(kinds, dtype=np.int64),
        prms,
        rots,
        centres,
        np.ascontiguousarray(radii, dtype=float),
        np.ascontiguousarray(owned, dtype=np.int64),
        _SETTINGS,
        moves,
        path_n,
        path_x,
        pos_c,
        rot_c,
        rot_key,
    )


_COMPILED_CHAINS: dict[int, tuple[Finger, Any]] = {}
"""The latest compiled chains, by the finger's identity (a finger's hash walks its chain)."""


def compiled_chain(finger: Finger) -> Any:
    """A 3D finger's chain as the compiled kernel's :class:`~ocp_hand.ocp.kernel.args.
    FingerArgs` with every joint free and none coupled (a pose's joints, as the key frames'
    moves change them)."""
    from ..ocp.kernel import FingerArgs

    hit = _COMPILED_CHAINS.get(id(finger))
    if hit is not None and hit[0] is finger:
        return hit[1]
    assert finger.chain is not None
    axes, signs, offsets, base, tip_offset, _ = chain_arrays(finger.chain)
    nq = axes.size
    args = FingerArgs(np.zeros(4), np.zeros(nq), np.arange(nq, dtype=np.int64), math.nan,
                      np.zeros(2, dtype=np.int64), axes, signs, offsets, base, tip_offset,
                      np.eye(3))  # fmt: skip
    if len(_COMPILED_CHAINS) >= _SCENES_KEPT:
        _COMPILED_CHAINS.clear()
    _COMPILED_CHAINS[id(finger)] = (finger, args)
    return args


def bone_segments(finger: Finger, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's ends (n, S, 3) ``a`` (proximal) and ``b`` (distal) [mm] at angles
    ``q_rad`` (n, n_joints); a 3D finger's by the compiled kernel's chain
    (:func:`~ocp_hand.ocp.kernel.chain_points`, tested equal to
    :func:`~ocp_hand.kinematics.chain_frames`): the search and the key frames' moves ask
    for a few poses at a time, thousands of times a solve."""
    bone_names(finger)
    q = np.atleast_2d(np.asarray(q_rad, dtype=float))
    if finger.chain is None:
        pts = finger.points(q)[:, ::-1]  # base to tip
    else:
        from ..ocp.kernel import chain_points  # with numba, when objects are solved

        pts = chain_points(np.ascontiguousarray(q), *chain_arrays(finger.chain))
    return pts[:, :-1], pts[:, 1:]


def fingertips(finger: Finger, q_rad: np.ndarray) -> np.ndarray:
    """The fingertips (n, dim) [mm] at angles ``q_rad`` (n, n_joints): the distal bone's
    end (:func:`bone_segments`; :meth:`~ocp_hand.model.Finger.tip`'s, tested equal)."""
    return bone_segments(finger, q_rad)[1][:, -1]


def bone_distances(
    finger: Finger,
    q_rad: np.ndarray,
    obj: GraspObject,
    radii: np.ndarray,
    t_s: np.ndarray | None = None,
) -> np.ndarray:
    """(n, S) each bone's signed distance [mm] to ``obj`` at angles ``q_rad`` (n, nq) (at
    times ``t_s`` (n,) [s]: a moving object)."""
    a, b = bone_segments(finger, q_rad)
    t = None if t_s is None else np.asarray(t_s, dtype=float)[:, None]
    d, _ = obj.capsule_distance(a, b, radii[None, :], t)
    return d


def object_distances(
    finger: Finger,
    q_rad: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    t_s: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's signed distance (O, n, S) [mm] to each object at angles ``q_rad``
    (n, nq) (at times ``t_s`` (n,) [s]: the moving objects where their paths have them),
    and where along each bone its deepest point is (s in [0, 1]). A 3D finger among
    closed-form objects by the compiled kernel in one call
    (:func:`~ocp_hand.ocp.kernel.grasp.pose_depths`, the same steps; a moving object
    placed by its path's splines there, :func:`~ocp_hand.ocp.kernel.worst_points._pose_at`,
    equal to :meth:`ObjectPath.at` to rounding, tested)."""
    moving = any(o.moves for o in objects)
    if finger.chain is not None and (t_s is not None or not moving):
        scene = compiled_scene(objects, radii, chain_arrays(finger.chain)[5], paths=moving)
        if scene is not None:
            from ..ocp.kernel import pose_depths_flat

            q = np.ascontiguousarray(np.atleast_2d(q_rad), dtype=float)
            t = np.zeros(0) if t_s is None or not moving else np.asarray(t_s, dtype=float)
            t = np.ascontiguousarray(np.broadcast_to(t, (q.shape[0],)) if t.size else t)
            d, s = pose_depths_flat(q, tuple(compiled_chain(finger)), tuple(scene), t)
            return d, s
    a, b = bone_segments(finger, q_rad)
    return ends_distances(a, b, objects, radii, t_s)


def ends_distances(
    a: np.ndarray,
    b: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    t_s: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`object_distances` from the bones' ends ``a``, ``b`` (n, S, 3) [mm]."""
    t = None if t_s is None else np.asarray(t_s, dtype=float)[:, None]
    out = [o.capsule_distance(a, b, radii[None, :], t) for o in objects]
    return np.stack([d for d, _ in out]), np.stack([s for _, s in out])


def _check_keys(entry: dict[str, Any], keys: set[str], where: str) -> None:
    """An entry's keys are among ``keys``; else one line naming the first that is not."""
    for key in entry:
        if key not in keys:
            raise unknown_name("key", key, sorted(keys), where=where)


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
        _check_keys(e, OBJECT_KEYS, where)
        name = e.get("name", f"object{k}")
        if not isinstance(name, str) or not name:
            raise InputError(f"{where}: name must be a non-empty string")
        if name in {o.name for o in out}:
            raise InputError(f"{where}: a second object named {name!r}")
        kind = e.get("shape")
        if not isinstance(kind, str):
            raise InputError(f"{where}: shape must be one of {', '.join(SHAPE_KEYS)}")
        dims = {key: v for key, v in e.items() if key in SHAPE_KEYS.get(kind, ())}
        pose_keys = {"name", "shape", "position_mm", "rotation_deg", "path"}
        extra = [key for key in e if key not in pose_keys and key not in dims]
        if extra and kind in SHAPE_KEYS:
            raise InputError(f"{where}: a {kind} takes {', '.join(SHAPE_KEYS[kind])}, "
                             f"not {extra[0]}")  # fmt: skip
        shape = make_shape(f"{where} ({name})", kind, dims, base_dir)
        rotation = _vec3(where, "rotation_deg", e.get("rotation_deg", [0.0, 0.0, 0.0]))
        path = None if "path" not in e else _parse_path(f"{where} ({name})", e["path"], rotation)
        if "position_mm" not in e and path is None:
            raise InputError(f"{where} ({name}): position_mm is needed (its centre, palm frame)")
        position = (path.position_mm[0] if "position_mm" not in e and path is not None
                    else _vec3(where, "position_mm", e["position_mm"]))  # fmt: skip
        obj = GraspObject(name, shape, position, rotation, path)
        _check_clear_at_rest(where, obj, hand, radii)
        out.append(obj)
    return tuple(out)


def _parse_path(where: str, entries: Any, rotation: tuple[float, float, float]) -> ObjectPath:
    """``[[objects.path]]``: at least two key frames of the object's pose, in time order
    (``rotation_deg`` the object's where a key frame has none)."""
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise InputError(f"{where}: path must be an array of tables ([[objects.path]])")
    if len(entries) < 2:
        raise InputError(f"{where}: path needs at least two key frames, got {len(entries)}")
    times: list[float] = []
    pos: list[tuple[float, float, float]] = []
    rot: list[tuple[float, float, float]] = []
    for k, e in enumerate(entries):
        at = f"{where}: path[{k}]"
        _check_keys(e, PATH_KEYS, at)
        t = e.get("time_s")
        if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
            raise InputError(f"{at}: time_s must be a time [s], got {t!r}")
        if times and not t > times[-1]:
            raise InputError(f"{at}: time_s {t:g} s is not after {times[-1]:g} s")
        if "position_mm" not in e:
            raise InputError(f"{at}: position_mm is needed (the centre then, palm frame)")
        times.append(float(t))
        pos.append(_vec3(at, "position_mm", e["position_mm"]))
        rot.append(_vec3(at, "rotation_deg", e.get("rotation_deg", list(rotation))))
    return ObjectPath(tuple(times), tuple(pos), tuple(rot))


def _check_clear_at_rest(
    where: str, obj: GraspObject, hand: Hand, radii: dict[str, list[float]] | None
) -> None:
    """An object that overlaps the palm (the long fingers' metacarpals, at the rest pose;
    a moving object at any of its key frames) is an error: no motion of the fingers takes
    it out."""
    times: list[float | None] = [None] if obj.path is None else list(obj.path.time_s)
    for finger in hand.fingers:
        bone_names(finger)  # the planar hand: one line
        if finger.name == "thumb":
            continue  # its metacarpal moves (opposition): not the palm
        rest = np.radians([list(finger.rest_deg.values())])
        for t in times:
            at = None if t is None else np.array([t])
            d = bone_distances(finger, rest, obj, bone_radii(finger, radii), at)[0]
            if d[0] < 0:
                when = "" if t is None else f" at {t:g} s"
                raise InputError(
                    f"{where} ({obj.name}): overlaps the palm{when}: it is {-d[0]:.3g} mm "
                    f"into the {finger.name} metacarpal; place it clear of the palm"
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
        _check_keys(e, CONTACT_KEYS, where)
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
        out.append(Contact(finger, obj, pad, float(t), stay))
    return tuple(out)


__all__ = [
    "BONES",
    "CONTACT_KEYS",
    "OBJECT_KEYS",
    "PATH_KEYS",
    "Contact",
    "GraspObject",
    "ObjectPath",
    "bone_distances",
    "bone_names",
    "bone_radii",
    "bone_segments",
    "compiled_chain",
    "compiled_scene",
    "ends_distances",
    "fingertips",
    "object_distances",
    "parse_contacts",
    "parse_objects",
    "parse_radii",
    "surface_points",
]
