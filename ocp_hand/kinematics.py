"""Serial kinematic chains of revolute joints in 3D: one finger of the 3D hand.

A chain starts at its base (a position and an orientation in the palm frame) and is a
sequence of revolute joints. Joint ``i`` sits at ``offset_i`` from the previous joint,
measured in the previous joint's frame after its rotation (the base frame for the
first joint), and turns its frame about one of its own axes::

    R_0 = R_base,  p_0 = p_base
    p_i = p_{i-1} + R_{i-1} offset_i
    R_i = R_{i-1} Rot(axis_i, sign_i q_i)
    tip = p_n + R_n tip_offset

Flexion turns about the local z axis with sign -1 (the local y axis, along the bone,
turns toward the local +x axis, the palmar side), which is the planar finger's
convention (:mod:`ocp_hand.model`: angles from the y axis, flexion toward +x);
abduction turns about the local x axis. Two joints at one place (the MCP's abduction
and flexion, the thumb CMC's two axes) have a zero offset between them.

The forward kinematics is written once, as a CasADi expression
(:func:`chain_expression`: every joint position and every segment's orientation). The
numeric path (:func:`chain_frames`, :func:`chain_tips_and_jacobians`) is the same
recursion in numpy, vectorised over frames; the tests hold it to the expression and to
an independent chain of 4x4 transforms. Lengths are mm, angles rad.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ._casadi import Symbolic

FLEXION_AXIS = 2
"""Local axis index of flexion (z)."""
ABDUCTION_AXIS = 0
"""Local axis index of abduction (x)."""


@dataclass(frozen=True)
class ChainJoint:
    """One revolute joint of a chain.

    Attributes
    ----------
    name : str
        Joint name with its axis (``mcp_abd``, ``mcp``, ...).
    axis : int
        Local axis it turns about: 0 (x, abduction) or 2 (z, flexion).
    sign : float
        +1 or -1: the direction a positive angle turns.
    offset_mm : tuple of 3 float
        Position relative to the previous joint (or the base) in its frame [mm].
    point : str or None
        Name of the point at this joint (``mcp``), or None when it shares the previous
        joint's point (a second axis at the same place).
    """

    name: str
    axis: int
    sign: float
    offset_mm: tuple[float, float, float]
    point: str | None


@dataclass(frozen=True)
class Chain:
    """A finger as a serial chain rooted on the palm.

    Attributes
    ----------
    base_mm : tuple of 3 float
        Position of the first joint in the palm frame [mm].
    base_rotation : tuple of 9 float
        Orientation of the base frame in the palm frame, a rotation matrix row-major.
    joints : tuple of ChainJoint
        Proximal to distal.
    tip_offset_mm : tuple of 3 float
        The fingertip relative to the last joint, in its frame [mm].
    """

    base_mm: tuple[float, float, float]
    base_rotation: tuple[float, ...]
    joints: tuple[ChainJoint, ...]
    tip_offset_mm: tuple[float, float, float]

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names, proximal to distal."""
        return tuple(j.name for j in self.joints)

    @property
    def point_names(self) -> tuple[str, ...]:
        """Point names distal to proximal: ``tip`` first, then each joint's point."""
        return ("tip", *(j.point for j in reversed(self.joints) if j.point is not None))

    @property
    def rotation(self) -> np.ndarray:
        """The base orientation as a (3, 3) array."""
        return np.asarray(self.base_rotation, dtype=float).reshape(3, 3)

    @property
    def segments(self) -> int:
        """Number of oriented segments: one after each joint that owns a point (the
        bone that starts there), in proximal-to-distal order."""
        return sum(j.point is not None for j in self.joints)


def _rot(axis: int, angle: Symbolic) -> Symbolic:
    c, s = ca.cos(angle), ca.sin(angle)
    if axis == 0:
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == 1:
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def chain_expression(chain: Chain, q: Symbolic) -> tuple[Symbolic, Symbolic]:
    """Forward kinematics of a chain as CasADi expressions.

    Parameters
    ----------
    chain : Chain
    q : casadi.SX or casadi.MX, shape (n_joints,)
        Joint angles [rad].

    Returns
    -------
    points : casadi expression, shape (3 P,)
        Positions [mm] in the palm frame of :attr:`Chain.point_names` (tip first), each
        (x, y, z).
    rotations : casadi expression, shape (9 S,)
        Each segment's orientation in the palm frame (row-major 3x3), proximal to distal:
        the frame after the last joint at each point.
    """
    R = ca.DM(chain.rotation)
    p = ca.DM(list(chain.base_mm))
    pts: list[Symbolic] = []
    rots: list[Symbolic] = []
    pending = False
    for i, j in enumerate(chain.joints):
        p = p + ca.mtimes(R, ca.DM(list(j.offset_mm)))
        if j.point is not None:
            if pending:
                rots.append(ca.reshape(R.T, 9, 1))
            pts.append(p)
            pending = True
        R = ca.mtimes(R, _rot(j.axis, j.sign * q[i]))
    rots.append(ca.reshape(R.T, 9, 1))
    tip = p + ca.mtimes(R, ca.DM(list(chain.tip_offset_mm)))
    pts.append(tip)
    return ca.vertcat(*reversed(pts)), ca.vertcat(*rots)


def chain_tip_expression(chain: Chain, q: Symbolic) -> Symbolic:
    """The fingertip (3,) [mm] of :func:`chain_expression`."""
    return chain_expression(chain, q)[0][0:3]


@lru_cache(maxsize=64)
def chain_function(chain: Chain) -> ca.Function:
    """``fk(q) -> (points (3P,), rotations (9S,))`` as a :class:`casadi.Function`."""
    q = ca.SX.sym("q", len(chain.joints))
    pts, rots = chain_expression(chain, q)
    return ca.Function("chain_fk", [q], [pts, rots], ["q"], ["points", "rotations"])


def _rot_np(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3) about one local axis."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((angle.size, 3, 3))
    a, b = [(1, 2), (2, 0), (0, 1)][axis]
    out[:, axis, axis] = 1.0
    out[:, a, a] = c
    out[:, b, b] = c
    out[:, a, b] = -s
    out[:, b, a] = s
    return out


def _walk(
    chain: Chain, q: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray, np.ndarray]:
    """The recursion of :func:`chain_expression` in numpy over frames ``q`` (n, nq):
    each joint's position (n, 3), each joint's frame before its rotation (n, 3, 3), the
    frame after the last joint, and the fingertip (n, 3)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    n = q.shape[0]
    R = np.broadcast_to(chain.rotation, (n, 3, 3)).copy()
    p = np.broadcast_to(np.asarray(chain.base_mm, float), (n, 3)).copy()
    positions, frames = [], []
    for i, j in enumerate(chain.joints):
        p = p + R @ np.asarray(j.offset_mm, float)
        positions.append(p)
        frames.append(R)
        R = R @ _rot_np(j.axis, j.sign * q[:, i])
    return positions, frames, R, positions[-1] + R @ np.asarray(chain.tip_offset_mm, float)


def chain_arrays(chain: Chain) -> tuple[np.ndarray, ...]:
    """The chain as the compiled kernel takes it: each joint's local axis (n_joints,) int,
    its sign (n_joints,), its offset (n_joints, 3) [mm], the base (4, 3: its rotation's
    rows, then its position [mm]), the fingertip offset (3,) [mm], and the joints that
    own a point (proximal to distal) int. Made once a chain object (the object rows ask for
    it thousands of times a solve, and a chain's hash walks all its joints)."""
    hit = _CHAIN_ARRAYS.get(id(chain))
    if hit is not None and hit[0] is chain:
        return hit[1]
    arrays = (
        np.array([j.axis for j in chain.joints], dtype=np.int64),
        np.array([j.sign for j in chain.joints], dtype=float),
        np.array([j.offset_mm for j in chain.joints], dtype=float).reshape(-1, 3),
        np.vstack([chain.rotation, np.asarray(chain.base_mm, dtype=float)]),
        np.asarray(chain.tip_offset_mm, dtype=float),
        np.array([i for i, j in enumerate(chain.joints) if j.point is not None], dtype=np.int64),
    )
    if len(_CHAIN_ARRAYS) >= _CHAIN_ARRAYS_KEPT:
        _CHAIN_ARRAYS.clear()
    _CHAIN_ARRAYS[id(chain)] = (chain, arrays)
    return arrays


_CHAIN_ARRAYS: dict[int, tuple[Chain, tuple[np.ndarray, ...]]] = {}
""":func:`chain_arrays` by the chain object's identity (the chain kept, so that the
identity is not reused)."""
_CHAIN_ARRAYS_KEPT = 256


def chain_frames(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every point and segment orientation for many frames (numpy; equal to
    :func:`chain_expression`, tested).

    Parameters
    ----------
    q : ndarray, shape (n, n_joints)
        Joint angles [rad].

    Returns
    -------
    points : ndarray, shape (n, P, 3)
        Positions [mm] of :attr:`Chain.point_names`, tip first.
    rotations : ndarray, shape (n, S, 3, 3)
        Segment orientations, proximal to distal.
    """
    positions, frames, R_end, tip = _walk(chain, q)
    owned = [i for i, j in enumerate(chain.joints) if j.point is not None]
    pts = [tip] + [positions[i] for i in reversed(owned)]
    rots = [frames[i] for i in owned[1:]] + [R_end]
    return np.stack(pts, axis=1), np.stack(rots, axis=1)


def chain_tips_and_jacobians(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fingertips and their Jacobians for many frames (numpy; the geometric Jacobian of
    :func:`chain_expression`, tested equal to CasADi's derivative of it).

    Joint ``i`` turns everything distal to it about its world axis ``w_i = sign_i R_{i-1}
    e_axis`` through its position ``p_i``, so ``d tip / d q_i = w_i x (tip - p_i)``.

    Parameters
    ----------
    q : ndarray, shape (n, n_joints)
        Joint angles [rad].

    Returns
    -------
    tips : ndarray, shape (n, 3)
        [mm].
    jacobians : ndarray, shape (n, 3, n_joints)
        [mm/rad].
    """
    positions, frames, _, tip = _walk(chain, q)
    w = np.stack([j.sign * frames[i][:, :, j.axis] for i, j in enumerate(chain.joints)], 2)
    d = tip[:, :, None] - np.stack(positions, axis=2)  # (n, 3, n_joints)
    jac = np.empty_like(d)  # w x d, component by component (np.cross costs 10x here)
    jac[:, 0] = w[:, 1] * d[:, 2] - w[:, 2] * d[:, 1]
    jac[:, 1] = w[:, 2] * d[:, 0] - w[:, 0] * d[:, 2]
    jac[:, 2] = w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]
    return tip, jac


def chain_axes(chain: Chain, q: np.ndarray) -> np.ndarray:
    """Each joint's axis in the palm frame (n, n_joints, 3), signed as its angle turns,
    for frames ``q`` (n, n_joints) [rad]."""
    _, frames, _, _ = _walk(chain, q)
    return np.stack([j.sign * frames[i][:, :, j.axis] for i, j in enumerate(chain.joints)], 1)


def chain_as_dict(chain: Chain) -> dict[str, object]:
    """A chain as plain data (JSON): base, base rotation, joints, tip offset."""
    return {
        "base_mm": list(chain.base_mm),
        "base_rotation": list(chain.base_rotation),
        "joints": [
            {"name": j.name, "axis": j.axis, "sign": j.sign, "offset_mm": list(j.offset_mm),
             "point": j.point}
            for j in chain.joints
        ],
        "tip_offset_mm": list(chain.tip_offset_mm),
    }  # fmt: skip


def chain_from_dict(d: dict[str, object]) -> Chain:
    """The chain :func:`chain_as_dict` wrote.

    Raises
    ------
    ValueError, KeyError, TypeError
        Data that is not such a chain (the caller names the file).
    """

    def vec(v: object, n: int) -> tuple[float, ...]:
        out = tuple(float(x) for x in v)  # type: ignore[attr-defined]
        if len(out) != n or not all(np.isfinite(out)):
            raise ValueError(f"expected {n} finite numbers")
        return out

    joints = []
    for j in d["joints"]:  # type: ignore[attr-defined]
        axis = int(j["axis"])
        if axis not in (FLEXION_AXIS, ABDUCTION_AXIS, 1) or float(j["sign"]) not in (-1.0, 1.0):
            raise ValueError(f"joint {j['name']!r}: bad axis or sign")
        point = j["point"]
        joints.append(
            ChainJoint(str(j["name"]), axis, float(j["sign"]), vec(j["offset_mm"], 3),  # type: ignore[arg-type]
                       None if point is None else str(point))
        )  # fmt: skip
    rot = np.asarray(vec(d["base_rotation"], 9)).reshape(3, 3)
    if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-9):
        raise ValueError("base_rotation is not a rotation")
    return Chain(
        vec(d["base_mm"], 3),  # type: ignore[arg-type]
        vec(d["base_rotation"], 9),
        tuple(joints),
        vec(d["tip_offset_mm"], 3),  # type: ignore[arg-type]
    )


def rotation_from_axes(y_axis: np.ndarray, x_hint: np.ndarray) -> tuple[float, ...]:
    """A rotation (row-major 9-tuple) whose y column is ``y_axis`` and whose x column is
    ``x_hint`` made orthogonal to it (z = x cross y: right-handed)."""
    y = np.asarray(y_axis, float) / np.linalg.norm(y_axis)
    x = np.asarray(x_hint, float) - (np.dot(x_hint, y)) * y
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    return tuple(np.column_stack([x, y, z]).ravel().tolist())


__all__ = [
    "ABDUCTION_AXIS",
    "FLEXION_AXIS",
    "Chain",
    "ChainJoint",
    "chain_as_dict",
    "chain_axes",
    "chain_expression",
    "chain_frames",
    "chain_from_dict",
    "chain_function",
    "chain_tip_expression",
    "chain_tips_and_jacobians",
    "rotation_from_axes",
]
