"""Key frames moved out of the objects, and onto them where a contact says so
(:func:`correct_keyframes`).

A glove puts fingertips inside the object (its error, its calibration, a hand larger than
the model). Each key frame of joint angles in which a bone is inside an object (its
capsule's signed distance below 0, :mod:`.scene`) is moved by the least change of its free
joints (the sum of squared angle changes) that takes every bone out of every object (to
:data:`CLEARANCE_MM` from its surface), within the joint bounds; a key frame at or after a
contact's ``from_s`` is moved the least that
also puts the contact's pad on the surface (distance 0). Each key frame's small problem (a
few joints, a row per bone and object) is solved by SQP in the compiled kernel
(:func:`~ocp_hand.ocp.kernel.moves.move_pose`) where every object has a closed form, by
scipy's SLSQP where one is a mesh; the answer is checked
(every bone out to :data:`CLEAR_TOL_MM`, each pad on the surface to
:data:`CONTACT_TOL_MM`) before it is taken.

Fingertip key frames (targets, not angles) are moved the same way as points: a target
inside an object (within the distal bone's radius of it) goes out along the distance's
gradient until it is that radius from the surface; a contact puts it there.

Every move is counted and reported (:class:`Correction`, :class:`CorrectionReport`: how
many key frames were inside, the deepest, how far each moved). With ``strict_mm`` a key
frame deeper than that is an error instead (``ocp-hand solve --strict``: the tolerance is
:data:`STRICT_DEPTH_MM`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import InputError
from ..keyframes import FingerKeyFrames, KeyFrames
from ..kinematics import chain_arrays
from ..model import Finger, Hand
from .scene import (
    Contact,
    GraspObject,
    bone_names,
    bone_radii,
    bone_segments,
    compiled_chain,
    compiled_scene,
    fingertips,
    object_distances,
)

CLEAR_TOL_MM = 1e-9
"""How far inside a bone may be after the move [mm]."""

CLEARANCE_MM = 0.01
"""How far out of an object a moved key frame's bones go (its contact pads: onto the
surface) [mm]: a key frame moved exactly onto the surface leaves the motion through it no
room but tangency, and IPOPT can then find the optimisation with the object rows infeasible
(measured on random balls in the index finger's way)."""

CONTACT_TOL_MM = 1e-6
"""How far off the surface a contact's pad may be after the move [mm]."""

STRICT_DEPTH_MM = 1.0
"""``--strict``: a key frame deeper in an object than this is an error [mm]."""

PATH_DEPTH_MM = 1.0
"""A moved key frame is on the other side of an object from the key frame before it when
the straight path in joint space between them goes deeper than this into it [mm]: no
motion between them then stays out (the least change of a key frame deep in a small ball
can be through it; measured on random balls in the index finger's way, the straight paths
of those went 14-29 mm through, of the others 0.01 mm at most)."""

PATH_SAMPLES = 33
"""Poses along the straight path between two key frames where its depth is taken."""


@dataclass(frozen=True)
class Correction:
    """One key frame moved."""

    finger: str
    time_s: float
    depth_mm: float
    """How deep its deepest bone was inside an object before [mm] (0 if none was)."""
    object: str
    """The object it was deepest in (or the contact's)."""
    moved_deg: float
    """The largest change of a joint [deg] (0 for a fingertip target)."""
    moved_mm: float
    """How far the fingertip moved [mm]."""
    contact: bool
    """Whether a contact put its pad on the surface."""


@dataclass(frozen=True)
class Crossing:
    """Two consecutive key frames (as moved) on opposite sides of an object: the straight
    path in joint space between them goes deeper into it than :data:`PATH_DEPTH_MM`, and
    a motion between them that stays out of it has to go round it, if one can."""

    finger: str
    from_s: float
    to_s: float
    object: str
    depth_mm: float
    """How deep the straight path between them goes [mm]."""

    def phrase(self) -> str:
        return (
            f"{self.finger}'s key frames at {self.from_s:g} s and {self.to_s:g} s (as moved) "
            f"are on opposite sides of {self.object}: the straight path between them goes "
            f"{self.depth_mm:.3g} mm through it"
        )


@dataclass(frozen=True)
class CorrectionReport:
    """Every key frame moved, and what was found."""

    keyframes: int
    """Key frames checked (every finger's)."""
    inside: int
    """How many had a bone inside an object."""
    deepest_mm: float
    """The deepest bone before the moves [mm] (0 if none was inside)."""
    corrections: tuple[Correction, ...]
    crossings: tuple[Crossing, ...] = ()
    """Consecutive key frames (as moved) on opposite sides of an object."""

    def crossing_line(self, finger: str | None = None) -> str:
        """The crossings (of ``finger``, or all) in one phrase; ``""`` if none."""
        mine = [c for c in self.crossings if finger is None or c.finger == finger]
        return "; ".join(c.phrase() for c in mine)

    def as_dict(self) -> dict[str, Any]:
        """For the trajectory JSON's result."""
        return {
            "keyframes": self.keyframes,
            "inside": self.inside,
            "deepest_mm": self.deepest_mm,
            "on_contact": sum(c.contact for c in self.corrections),
            "moved": [c.__dict__ for c in self.corrections],
            "crossings": [c.__dict__ for c in self.crossings],
        }

    def note(self) -> str:
        """One line for the result's notes."""
        contact = sum(c.contact for c in self.corrections)
        moved = max((c.moved_mm for c in self.corrections), default=0.0)
        return (
            f"objects: {self.inside} of {self.keyframes} key frames were inside an object "
            f"(deepest {self.deepest_mm:.3g} mm) and were moved out; {contact} put on a "
            f"contact; the largest fingertip move {moved:.3g} mm"
        ) + (f"; {self.crossing_line()}" if self.crossings else "")


def path_depth(
    finger: Finger,
    q_from: np.ndarray,
    q_to: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    times_s: tuple[float, float] | None = None,
    kernel: KernelScene | None = None,
) -> tuple[float, int]:
    """How deep [mm] (0: out of every object) the finger goes into an object on the
    straight path in joint space from pose ``q_from`` to ``q_to`` (full angles [rad]),
    at :data:`PATH_SAMPLES` poses along it (a moving object along its path from the first
    of ``times_s`` to the second), and the object it is deepest in (where it goes into
    none, any). ``kernel``: :func:`kernel_scene` of the finger and the objects, when the
    caller has it."""
    spans = None if times_s is None else np.asarray([times_s], dtype=float)
    depth, obj = path_depths(finger, q_from[None], q_to[None], objects, radii, spans, kernel)
    return float(depth[0]), int(obj[0])


KernelScene = tuple[tuple[Any, ...], tuple[Any, ...]]
"""A finger's chain and the objects with its capsules as the compiled kernel takes them
(the fields of :class:`~ocp_hand.ocp.kernel.args.FingerArgs` and of
:class:`~ocp_hand.ocp.kernel.args.ObjectArgs`)."""


def kernel_scene(
    finger: Finger,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    t_s: float | None = None,
    paths: bool = False,
) -> KernelScene | None:
    """A 3D finger among objects of closed-form shapes as the compiled kernel takes them, a
    moving object where it is at ``t_s`` [s], or with its path (``paths``: for what places
    it at each time itself, the key frames' moves and the paths between them); None for a
    planar finger, a mesh, or a moving object with neither."""
    moving = any(o.moves for o in objects)
    if finger.chain is None or (t_s is None and moving and not paths):
        return None
    scene = compiled_scene(objects, radii, chain_arrays(finger.chain)[5], t_s, paths)
    return None if scene is None else (tuple(compiled_chain(finger)), tuple(scene))


def path_depths(
    finger: Finger,
    q_from: np.ndarray,
    q_to: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    spans_s: np.ndarray | None = None,
    kernel: KernelScene | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`path_depth` of each of n paths at once, from poses ``q_from`` (n, n_joints)
    to ``q_to`` [rad] (a moving object from ``spans_s[:, 0]`` to ``spans_s[:, 1]`` [s]):
    each path's depth [mm] (n,) and the object it is deepest in (n,; where it goes into
    none, any), in one call: of the compiled kernel for a 3D finger among closed-form
    objects (:func:`~ocp_hand.ocp.kernel.grasp.path_depths`, which skips the poses where
    every bone is kept clear of fixed objects), else of :func:`~.scene.object_distances`.
    ``kernel``: :func:`kernel_scene` of the finger and the objects (with their paths where
    ``spans_s`` are given), when the caller has it."""
    if kernel is None:
        kernel = kernel_scene(finger, objects, radii, paths=spans_s is not None)
    moving = any(o.moves for o in objects)
    if kernel is not None and (spans_s is not None or not moving):
        from ..ocp.kernel import path_depths_flat

        spans = np.zeros((0, 2)) if spans_s is None else spans_s
        return path_depths_flat(
            np.ascontiguousarray(q_from, dtype=float), np.ascontiguousarray(q_to, dtype=float),
            PATH_SAMPLES, *kernel, np.ascontiguousarray(spans, dtype=float),
        )  # fmt: skip
    s = np.linspace(0.0, 1.0, PATH_SAMPLES)
    n = q_from.shape[0]
    poses = q_from[:, None] + s[None, :, None] * (q_to - q_from)[:, None]
    t = None if spans_s is None else (spans_s[:, :1] + s[None] * np.diff(spans_s, axis=1)).ravel()
    d, _ = object_distances(finger, poses.reshape(n * PATH_SAMPLES, -1), objects, radii, t)
    per_object = d.reshape(len(objects), n, -1).min(axis=2)  # (O, n)
    obj = per_object.argmin(axis=0)
    depth = np.maximum(-per_object[obj, np.arange(n)], 0.0)
    return depth, obj


class _Distances:
    """Each bone's signed distance to each object at a pose of the free joints, and its
    derivative, cached for the last pose asked (SLSQP asks for the rows and their normals
    at one pose in turn).

    The derivative holds the deepest point's place along the bone fixed (at a minimum over
    the segment its own derivative is zero). A 3D finger against closed-form shapes takes
    both from the compiled kernel (:func:`~ocp_hand.ocp.kernel.grasp.pose_distances`: the
    shape's closed-form gradient dotted with the point's motion by each joint, ``w_i x (p -
    p_i)``); a mesh takes the point's motion by central differences of the forward
    kinematics (one vectorised call), dotted with the distance's gradient there (central
    differences of the mesh's distance)."""

    STEP = 1e-6
    """Central-difference step [rad] (and [mm] for the shape's gradient)."""

    def __init__(
        self,
        finger: Finger,
        q0: np.ndarray,
        free: list[int],
        objects: tuple[GraspObject, ...],
        radii: np.ndarray,
        t_s: float | None = None,
        kernel: KernelScene | None = None,
    ) -> None:
        self.finger, self.q0, self.free, self.objects, self.radii = finger, q0, free, objects, radii
        self.t_s = t_s  # the key frame's time: where a moving object is
        # the fixed objects' scene when the caller has it, else made here (at t_s)
        self._compiled = kernel if kernel is not None else kernel_scene(finger, objects, radii, t_s)
        self._x: np.ndarray | None = None
        self._d = np.zeros(0)
        self._jac = np.zeros(0)

    def _pose(self, x: np.ndarray) -> np.ndarray:
        q = self.q0.copy()
        q[self.free] = x
        return q

    def _eval(self, x: np.ndarray) -> None:
        if self._x is not None and np.array_equal(x, self._x):
            return
        q = self._pose(x)
        if self._compiled is not None:  # closed-form shapes: analytic, in the kernel
            from ..ocp.kernel import pose_distances_flat

            d, jac = pose_distances_flat(q, *self._compiled)
            self._x = x.copy()
            self._d, self._jac = d, jac[:, :, self.free]
            return
        h = self.STEP
        nf = len(self.free)
        qs = np.repeat(q[None, :], 1 + 2 * nf, axis=0)
        for k, j in enumerate(self.free):
            qs[1 + 2 * k, j] += h
            qs[2 + 2 * k, j] -= h
        a, b = bone_segments(self.finger, qs)  # (1 + 2 nf, S, 3)
        d_all, jac_all = [], []
        for o in self.objects:
            d, s = o.capsule_distance(a[:1], b[:1], self.radii[None, :], self.t_s)
            p = a + s[..., None] * (b - a)  # the deepest points, moved by each joint
            near = o.signed_distance(p, self.t_s)  # (1 + 2 nf, S)
            jac_all.append(((near[1::2] - near[2::2]) / (2 * h)).T)  # (S, nf)
            d_all.append(d[0])
        self._x = x.copy()
        self._d = np.stack(d_all)  # (O, S)
        self._jac = np.stack(jac_all)  # (O, S, nf)

    def value(self, x: np.ndarray) -> np.ndarray:
        self._eval(x)
        return self._d

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        self._eval(x)
        return self._jac


STALL_STEP_RAD = 1e-10
"""SLSQP on a key frame's move stops once it is feasible and its steps have stayed below
this [rad] for :data:`STALL_STEPS` iterations: at ``ftol`` 1e-14 it can go on to its cap
of 200 iterations there (measured on the handrail's key frames with glove noise: one in 26,
its answer at 30 iterations 6e-9 deg from that at 200). The compiled SQP stops at a
feasible pose once a step is below it."""
STALL_STEPS = 3


class _Stalled:
    """SLSQP's callback: :class:`StopIteration` once the iterate is feasible and has
    stalled (:data:`STALL_STEP_RAD`)."""

    def __init__(self, feasible: Any) -> None:
        self.feasible = feasible
        self.last: np.ndarray | None = None
        self.small = 0

    def __call__(self, x: np.ndarray) -> None:
        step = np.inf if self.last is None else float(np.abs(x - self.last).max())
        self.last = np.array(x, dtype=float)
        self.small = self.small + 1 if step < STALL_STEP_RAD else 0
        if self.small >= STALL_STEPS and self.feasible(self.last):
            raise StopIteration


MOVE_ITERATIONS = 200
"""The compiled SQP's iteration cap on one key frame's move from one start."""

MOVE_MESSAGES = {0: "converged", 1: "iteration limit reached", 2: "its QP failed"}
"""The compiled SQP's statuses (:func:`~ocp_hand.ocp.kernel.moves.move_pose`)."""


def _move_compiled(
    dist: _Distances,
    q0: np.ndarray,
    x0: np.ndarray,
    start: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    pad: np.ndarray,
) -> tuple[np.ndarray, int]:
    """One start's move by the compiled kernel's SQP
    (:func:`~ocp_hand.ocp.kernel.moves.move_pose`): the free joints' angles and the
    status."""
    from ..ocp.kernel import move_pose_flat

    assert dist._compiled is not None
    x, status, _ = move_pose_flat(
        np.ascontiguousarray(q0, dtype=float), np.ascontiguousarray(x0, dtype=float),
        np.ascontiguousarray(start, dtype=float), np.asarray(dist.free, dtype=np.int64),
        np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float),
        *dist._compiled, np.ascontiguousarray(pad, dtype=np.bool_), CLEARANCE_MM,
        MOVE_ITERATIONS, STALL_STEP_RAD, CLEAR_TOL_MM, CONTACT_TOL_MM,
    )  # fmt: skip
    return np.clip(x, lo, hi), int(status)


def _correct_angles(
    where: str,
    finger: Finger,
    q0: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    pads: list[tuple[int, int]],
    previous: np.ndarray | None = None,
    times_s: tuple[float, float] | None = None,
    free: list[int] | None = None,
) -> np.ndarray:
    """The pose nearest ``q0`` (free joints only) with every bone out of every object and
    each ``(object, bone)`` of ``pads`` on its surface, on the side of the objects that
    the key frame before it (``previous``, its pose as moved) is on: of the poses found,
    those whose straight path in joint space from ``previous`` goes no deeper into an
    object than :data:`PATH_DEPTH_MM` come first (the least change among them). ``times_s``
    (the key frame before's time and this one's) place a moving object; ``free``: the
    finger's free joints, when the caller has them. The choice is :func:`_choose`'s (the
    compiled kernel's for a whole finger among fixed closed-form objects,
    :func:`_move_poses`, makes the same, tested)."""
    free = list(finger.free_joints()) if free is None else free
    lo, hi = finger.lower_rad[free], finger.upper_rad[free]
    mask = np.ones((len(objects), len(radii)), dtype=bool)
    for o, b in pads:
        mask[o, b] = False
    x0 = np.clip(q0[free], lo, hi)
    # from the key frame itself, and from the key frame before (its side of the objects);
    # where the SQP cannot get out from there (a deep key frame, the way out far from it),
    # from the bounds' middle, the rest pose and either bound: the nearest feasible answer
    # of those on the side of the key frame before, else the nearest
    starts = [x0, 0.5 * (lo + hi), np.clip(q0[free] * 0.0, lo, hi), lo, hi]
    if previous is not None:
        starts.insert(1, np.clip(previous[free], lo, hi))
    best, message = _choose(finger, q0, free, starts, lo, hi, mask, pads, objects, radii,
                            previous, times_s)  # fmt: skip
    if best is None:
        raise _cannot_move(where, pads, message)
    q = q0.copy()
    q[free] = best
    return q


def _cannot_move(where: str, pads: list[tuple[int, int]], message: str) -> InputError:
    """The error of a key frame that no pose within the bounds takes out (``message``: how
    the move from the key frame itself ended)."""
    onto = " onto its contact" if pads else ""
    return InputError(
        f"{where}: cannot be moved out of the objects{onto} within the joint bounds ({message})"
    )


def _move_poses(
    finger: Finger,
    q_all: np.ndarray,
    moves: list[tuple[int, str, list[tuple[int, int]], float, str]],
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    time_s: np.ndarray,
    kernel: KernelScene | None,
    free: list[int],
) -> None:
    """The poses ``q_all`` (K, n_joints) [rad] of the key frames ``moves`` (index, where,
    pads, ...) moved in turn, in place (:func:`_correct_angles` of each, from the key frame
    before as moved; a moving object where it is at the key frames' times ``time_s``): for
    closed-form objects (``kernel``, :func:`kernel_scene` with their paths) in one call of
    the compiled kernel (:func:`~ocp_hand.ocp.kernel.moves.correct_poses_flat`, the same
    choices), else key frame by key frame."""
    if not moves:
        return
    if kernel is None:
        for i, where, pads, _, _ in moves:
            span = (float(time_s[i - 1]) if i else float(time_s[i]), float(time_s[i]))
            q_all[i] = _correct_angles(where, finger, q_all[i].copy(), objects, radii, pads,
                                       q_all[i - 1] if i else None, span, free)  # fmt: skip
        return
    from ..ocp.kernel import correct_poses_flat

    need = np.zeros(q_all.shape[0], dtype=np.bool_)
    on = np.zeros((q_all.shape[0], len(objects), radii.size), dtype=np.bool_)
    for i, _, pads, _, _ in moves:
        need[i] = True
        for o, b in pads:
            on[i, o, b] = True
    lo, hi = finger.lower_rad[free], finger.upper_rad[free]
    assert q_all.flags.c_contiguous and q_all.dtype == np.float64  # moved in place
    k, status = correct_poses_flat(
        q_all, need, on, np.asarray(free, dtype=np.int64), np.ascontiguousarray(lo),
        np.ascontiguousarray(hi), *kernel, np.ascontiguousarray(time_s, dtype=float),
        PATH_SAMPLES, PATH_DEPTH_MM, CLEARANCE_MM,
        MOVE_ITERATIONS, STALL_STEP_RAD, CLEAR_TOL_MM, CONTACT_TOL_MM,
    )  # fmt: skip
    if k >= 0:
        where, pads = next((w, p) for i, w, p, _, _ in moves if i == k)
        raise _cannot_move(where, pads, MOVE_MESSAGES[status])


def _choose(
    finger: Finger,
    q0: np.ndarray,
    free: list[int],
    starts: list[np.ndarray],
    lo: np.ndarray,
    hi: np.ndarray,
    mask: np.ndarray,
    pads: list[tuple[int, int]],
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    previous: np.ndarray | None,
    times_s: tuple[float, float] | None,
) -> tuple[np.ndarray | None, str]:
    """:func:`_correct_angles`'s choice (``starts[0]`` the key frame's own free joints,
    ``mask`` (O, S) the rows kept clear, the others its pads) move by move: each start's
    by the compiled kernel's SQP (:func:`_move_compiled`) for closed-form shapes (a moving
    object where it is at the key frame), else by SLSQP. Returns the free joints' angles
    chosen (None: none feasible) and the first start's message. (For a 3D finger among
    closed-form shapes the correction makes the whole choice in one compiled call,
    :func:`_move_poses`; this start-by-start one is its check, tested equal bit for bit.)"""
    x0 = starts[0]
    t_s = None if times_s is None else times_s[1]
    dist = _Distances(finger, q0, free, objects, radii, t_s)
    pad_o = [o for o, _ in pads]
    pad_b = [b for _, b in pads]
    cons: list[dict[str, Any]] = [
        {
            "type": "ineq",
            "fun": lambda x: dist.value(x)[mask] - CLEARANCE_MM,
            "jac": lambda x: dist.jacobian(x)[mask],
        }
    ]
    if pads:
        cons.append(
            {
                "type": "eq",
                "fun": lambda x: dist.value(x)[pad_o, pad_b],
                "jac": lambda x: dist.jacobian(x)[pad_o, pad_b],
            }
        )
    from scipy.optimize import minimize  # only where a key frame is moved (0.1 s of import)

    def feasible(x: np.ndarray) -> bool:
        d = dist.value(x)
        return not (
            d[mask].min(initial=np.inf) < CLEARANCE_MM - CLEAR_TOL_MM
            or (pads and np.abs(d[pad_o, pad_b]).max() > CONTACT_TOL_MM)
        )

    def rank(x: np.ndarray) -> tuple[bool, float]:
        through = previous is not None and (
            path_depth(finger, previous, dist._pose(x), objects, radii, times_s)[0] > PATH_DEPTH_MM
        )
        return through, float(np.sum((x - x0) ** 2))

    best: np.ndarray | None = None
    best_rank = (True, np.inf)
    message = ""
    for start in starts:
        if dist._compiled is not None:  # closed-form shapes: the kernel's SQP
            x, status = _move_compiled(dist, q0, x0, start, lo, hi, ~mask)
            message = message or MOVE_MESSAGES[status]
        else:
            res = minimize(
                lambda x: float(np.sum((x - x0) ** 2)),
                start,
                jac=lambda x: 2.0 * (x - x0),
                method="SLSQP",
                bounds=list(zip(lo, hi, strict=True)),
                constraints=cons,
                callback=_Stalled(feasible),
                options={"ftol": 1e-14, "maxiter": 200},
            )
            x = np.clip(res.x, lo, hi)
            message = message or str(res.message)
        if feasible(x) and (r := rank(x)) < best_rank:
            best, best_rank = x, r
        if best is not None and not best_rank[0] and start is x0:
            break  # the key frame's own neighbourhood answered, on its side: the least change
    return best, message


def correct_keyframes(
    hand: Hand,
    keyframes: KeyFrames,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...] = (),
    radii_override: dict[str, list[float]] | None = None,
    strict_mm: float | None = None,
    known: MovedKeyFrames | None = None,
) -> tuple[KeyFrames, CorrectionReport]:
    """The key frames with every bone out of every object and the contacts' pads on their
    surfaces (see the module docstring). A key frame of ``known`` (an earlier correction,
    a sliding window's last) at the same time with the same angles and targets takes its
    move from there, as does the path from one such key frame to the next.

    Raises
    ------
    InputError
        A key frame deeper than ``strict_mm``, or one that no pose within the bounds
        takes out (file, finger and time named).
    """
    fingers: dict[str, FingerKeyFrames] = {}
    corrections: list[Correction] = []
    crossings: list[Crossing] = []
    deepest, inside, checked = 0.0, 0, 0
    names = [o.name for o in objects]
    for f, fkf in keyframes.fingers.items():
        finger = hand[f]
        bones = bone_names(finger)
        radii = bone_radii(finger, radii_override)
        mine = [c for c in contacts if c.finger == f]
        if fkf.angles_deg is None and any(c.pad != bones[-1] for c in mine):
            c = next(c for c in mine if c.pad != bones[-1])
            raise InputError(
                f"{keyframes.source}: {f}'s key frames are fingertip targets, which place its "
                f"distal pad only; the contact on its {c.pad} needs joint-angle key frames"
            )
        angles = None if fkf.angles_deg is None else fkf.angles_deg.copy()
        tips = None if fkf.tip_mm is None else fkf.tip_mm.copy()
        q_all = fkf.angles_rad(finger.fixed_deg, finger.rest_deg) if angles is not None else None
        reuse = _known_moves(known, finger, fkf)
        kernel = kernel_scene(finger, objects, radii, paths=True)  # closed-form: one for all
        free = list(finger.free_joints())
        # every key frame's distances as given, in one call (a move changes only its own)
        given = (None if q_all is None else
                 object_distances(finger, q_all, objects, radii, fkf.time_s)[0])  # fmt: skip
        moves: list[tuple[int, str, list[tuple[int, int]], float, str]] = []
        deep_at: tuple[int, float, str] | None = None  # the first key frame too deep to move
        on = [(names.index(c.object), bones.index(c.pad), c.from_s) for c in mine]
        if given is not None:
            depths, deep_of, needs = _needs(given, fkf.time_s, on)
        for i, t in enumerate(fkf.time_s):
            checked += 1
            if i in reuse:  # moved as before
                q_done, row_done, tip_done, record = reuse[i]
                if q_all is not None and angles is not None and row_done is not None:
                    q_all[i] = q_done
                    angles[i] = row_done
                if tips is not None and tip_done is not None:
                    tips[i] = tip_done
                if record is not None:
                    corrections.append(record)
                    inside += record.depth_mm > 0
                    deepest = max(deepest, record.depth_mm)
                continue
            pads = [(o, b) for o, b, from_s in on if t >= from_s - 1e-9]
            if given is not None:
                depth, deep_obj, need = float(depths[i]), names[deep_of[i]], bool(needs[i])
            else:  # a fingertip target: its one column the fingertip's (the distal pad's end)
                assert tips is not None
                d = np.array([[o.signed_distance(tips[i], t) - radii[-1]] for o in objects])
                pads = [(o, 0) for o, _ in pads]
                depth = float(max(-d.min(), 0.0))
                deep_obj = names[int(np.unravel_index(d.argmin(), d.shape)[0])]
                need = depth > 0 or any(abs(d[o, b]) > CONTACT_TOL_MM for o, b in pads)
            if depth > 0:
                inside += 1
                deepest = max(deepest, depth)
                if strict_mm is not None and depth > strict_mm:
                    deep_at = (i, depth, deep_obj)  # raised once the key frames before moved
                    break
            if not need:
                continue  # clear of every object, and every pad already on its surface
            moves.append((i, f"{keyframes.source}: {f} key frame at {t:g} s", pads, depth,
                          deep_obj))  # fmt: skip
        # each moved key frame's largest joint change [deg] and its fingertip's shift [mm]
        turned, shifted = np.zeros(len(moves)), np.zeros(len(moves))
        if moves and q_all is not None and angles is not None:
            q_given = q_all.copy()
            _move_poses(finger, q_all, moves, objects, radii, fkf.time_s, kernel, free)
            at = np.array([m[0] for m in moves], dtype=np.int64)
            turned = np.degrees(np.abs(q_all[at] - q_given[at])).max(axis=1, initial=0.0)
            ends = fingertips(finger, np.concatenate([q_all[at], q_given[at]]))
            shifted = np.linalg.norm(ends[: at.size] - ends[at.size :], axis=1)
            cols, joints = _angle_columns(finger, fkf)
            angles[at[:, None], cols] = np.degrees(q_all[at][:, joints])
            if tips is not None:  # angles and targets both: the target follows the pose
                tips[at] = ends[: at.size, : tips.shape[1]]
        elif moves:  # fingertip targets only: each moved as a point
            assert tips is not None
            for n, (i, _, pads, _, _) in enumerate(moves):
                new = _move_point(tips[i], objects, float(radii[-1]),
                                  [names[o] for o, _ in pads], float(fkf.time_s[i]))  # fmt: skip
                shifted[n] = float(np.linalg.norm(new - tips[i]))
                tips[i] = new
        for (i, _, pads, depth, deep_obj), moved_deg, tip_move in zip(
            moves, turned.tolist(), shifted.tolist(), strict=True
        ):
            if tip_move > 0 or moved_deg > 0 or depth > 0:
                obj = deep_obj if depth > 0 else names[pads[0][0]]
                corrections.append(Correction(f, float(fkf.time_s[i]), depth, obj, moved_deg,
                                              tip_move, bool(pads)))  # fmt: skip
        if deep_at is not None:
            i, depth, o = deep_at
            raise InputError(
                f"{keyframes.source}: {f} key frame at {fkf.time_s[i]:g} s: {depth:.3g} mm "
                f"inside {o}, more than --strict allows ({strict_mm:g} mm)"
            )
        fingers[f] = replace(fkf, angles_deg=angles, tip_mm=tips)
        if q_all is not None:
            again = [k for k in range(len(fkf.time_s) - 1) if not (k in reuse and k + 1 in reuse)]
            crossings.extend(_crossings(finger, fkf.time_s, q_all, objects, radii, names, again,
                                        kernel))  # fmt: skip
            if known is not None:  # between key frames moved as before: as before
                times = {float(fkf.time_s[k]) for k in reuse}
                crossings.extend(c for c in known.report.crossings if c.finger == f
                                 and c.from_s in times and c.to_s in times
                                 and float(fkf.time_s[0]) <= c.from_s)  # fmt: skip
    crossings.sort(key=lambda c: (hand.names.index(c.finger), c.from_s))
    report = CorrectionReport(checked, inside, deepest, tuple(corrections), tuple(crossings))
    notes = keyframes.notes + ((report.note(),) if corrections else ())
    return replace(keyframes, fingers=fingers, notes=notes), report


def _needs(
    given: np.ndarray, time_s: np.ndarray, on: list[tuple[int, int, float]]
) -> tuple[np.ndarray, list[int], np.ndarray]:
    """Of key frames whose distances are ``given`` (O, K, S) [mm] at times ``time_s``
    (K,) [s]: how deep each is in an object (K,) [mm] (0: out of every one), the object
    it is deepest in (the nearest where none), and whether it needs a move (K,): inside an
    object, or a pad of ``on`` (object, bone, from [s]) off its surface from then on."""
    least = given.min(axis=2)  # (O, K)
    depth = np.maximum(-least.min(axis=0), 0.0)
    need = depth > 0
    for o, b, from_s in on:
        need |= (time_s >= from_s - 1e-9) & (np.abs(given[o, :, b]) > CONTACT_TOL_MM)
    return depth, least.argmin(axis=0).tolist(), need


@dataclass(frozen=True)
class MovedKeyFrames:
    """Key frames as given and as moved (:func:`correct_keyframes`), with the report: what a
    later correction of key frames that overlap them reuses (a sliding window's)."""

    given: KeyFrames
    moved: KeyFrames
    report: CorrectionReport
    wall_s: float = 0.0
    """The moves' wall time [s] (:func:`correct_keyframes`)."""


def _known_moves(
    known: MovedKeyFrames | None, finger: Finger, fkf: FingerKeyFrames
) -> dict[int, tuple[np.ndarray, np.ndarray | None, np.ndarray | None, Correction | None]]:
    """``key frame index -> (pose as moved (n_joints,) [rad], its key-frame row as moved
    [deg], target as moved, its record)`` for each key frame of ``fkf`` that ``known`` has
    at the same time with the same angles and targets."""
    if known is None or fkf.finger not in known.given.fingers:
        return {}
    old, done = known.given[fkf.finger], known.moved[fkf.finger]
    if old.joints != fkf.joints or len(old.time_s) != len(done.time_s):
        return {}
    where = {float(t): j for j, t in enumerate(old.time_s)}
    q_done = (
        done.angles_rad(finger.fixed_deg, finger.rest_deg) if done.angles_deg is not None else None
    )
    records = {c.time_s: c for c in known.report.corrections if c.finger == fkf.finger}
    pairs = [(i, where[float(t)]) for i, t in enumerate(fkf.time_s) if float(t) in where]
    if not pairs:
        return {}
    now, then = np.array([i for i, _ in pairs]), np.array([j for _, j in pairs])
    same = _same_rows(old.angles_deg, fkf.angles_deg, then, now) & _same_rows(
        old.tip_mm, fkf.tip_mm, then, now
    )
    out = {}
    for i, j in zip(now[same].tolist(), then[same].tolist(), strict=True):
        if q_done is None and fkf.angles_deg is not None:
            continue
        q = q_done[j] if q_done is not None else np.zeros(0)
        row = None if done.angles_deg is None else done.angles_deg[j]
        tip = None if done.tip_mm is None else done.tip_mm[j]
        out[i] = (q, row, tip, records.get(float(fkf.time_s[i])))
    return out


def _same_rows(
    a: np.ndarray | None, b: np.ndarray | None, j: np.ndarray, i: np.ndarray
) -> np.ndarray:
    """Whether each row ``j[k]`` of ``a`` equals row ``i[k]`` of ``b``, NaN equal to NaN
    (both absent: all equal; one absent: none)."""
    if a is None or b is None:
        return np.full(i.size, a is None and b is None)
    x, y = a[j], b[i]
    if x.shape != y.shape:
        return np.zeros(i.size, dtype=bool)
    return np.all((x == y) | (np.isnan(x) & np.isnan(y)), axis=1)


def _angle_columns(finger: Finger, fkf: FingerKeyFrames) -> tuple[np.ndarray, np.ndarray]:
    """Which columns of ``fkf``'s angles (m,) take which of the finger's joints (m,): its
    free joints that the key frames give (a moved pose's angles go there, the rest stay)."""
    pairs = [(fkf.joints.index(j), k) for k, j in enumerate(finger.joints)
             if j in fkf.joints and j not in finger.fixed_deg]  # fmt: skip
    cols = np.array([c for c, _ in pairs], dtype=np.int64)
    return cols, np.array([k for _, k in pairs], dtype=np.int64)


def _crossings(
    finger: Finger,
    time_s: np.ndarray,
    q: np.ndarray,
    objects: tuple[GraspObject, ...],
    radii: np.ndarray,
    names: list[str],
    pairs: list[int],
    kernel: KernelScene | None = None,
) -> list[Crossing]:
    """Which pairs ``k, k + 1`` of ``pairs`` of key frames of poses ``q`` (K, nq) [rad] are
    on opposite sides of an object (:class:`Crossing`)."""
    if not pairs:
        return []
    k = np.asarray(pairs, dtype=np.int64)
    spans = np.column_stack([time_s[k], time_s[k + 1]]).astype(float)
    depth, obj = path_depths(finger, q[k], q[k + 1], objects, radii, spans, kernel)
    return [
        Crossing(finger.name, float(time_s[a]), float(time_s[a + 1]), names[int(o)], float(d))
        for a, d, o in zip(k, depth, obj, strict=True)
        if d > PATH_DEPTH_MM
    ]


def _move_point(
    p: np.ndarray,
    objects: tuple[GraspObject, ...],
    radius: float,
    onto: list[str],
    t_s: float | None = None,
) -> np.ndarray:
    """A fingertip target moved out to ``radius`` from every object's surface (onto it for
    the objects named in ``onto``), along each distance's gradient (central differences);
    a moving object where it is at ``t_s``."""
    p = np.asarray(p, dtype=float).copy()
    for _ in range(50):
        moved = False
        for o in objects:
            d = float(o.signed_distance(p[None, :], t_s)[0]) - radius
            if d < -CLEAR_TOL_MM or (o.name in onto and abs(d) > CLEAR_TOL_MM):
                h = 1e-6
                g = np.array([(o.signed_distance((p + h * e)[None, :], t_s)[0]
                               - o.signed_distance((p - h * e)[None, :], t_s)[0]) / (2 * h)
                              for e in np.eye(3)])  # fmt: skip
                p -= d * g / max(float(np.dot(g, g)), 1e-12)
                moved = True
        if not moved:
            break
    return p


__all__ = [
    "CLEARANCE_MM",
    "CLEAR_TOL_MM",
    "PATH_DEPTH_MM",
    "STRICT_DEPTH_MM",
    "Correction",
    "CorrectionReport",
    "Crossing",
    "MovedKeyFrames",
    "correct_keyframes",
    "path_depth",
    "path_depths",
]
