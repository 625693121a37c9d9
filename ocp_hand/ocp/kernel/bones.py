"""The 3D finger's joint positions for many poses in the compiled kernel: the chain's
recursion (:func:`ocp_hand.kinematics.chain_expression`), as the object rows' search and
the key frames' moves need it for every bone at every time they look at (tested equal to
:func:`ocp_hand.kinematics.chain_frames`)."""

from __future__ import annotations

from math import cos, sin

import numpy as np

from ._jit import _jit
from .rows import spline_pose


@_jit
def _pose_points(
    q: np.ndarray,
    axes: np.ndarray,
    signs: np.ndarray,
    offsets: np.ndarray,
    base: np.ndarray,
    tip_offset: np.ndarray,
    owned: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    out: np.ndarray,
) -> None:
    """One pose's points ``out`` (P, 3) [mm], base to tip, at the angles ``q`` (n_joints,)
    [rad] (see :func:`chain_points`); ``R`` (3, 3) and ``p`` (3,) are scratch."""
    for r in range(3):
        for c in range(3):
            R[r, c] = base[r, c]
        p[r] = base[3, r]
    k = 0
    for i in range(q.size):
        for r in range(3):
            p[r] += R[r, 0] * offsets[i, 0] + R[r, 1] * offsets[i, 1] + R[r, 2] * offsets[i, 2]
        if k < owned.size and owned[k] == i:
            for r in range(3):
                out[k, r] = p[r]
            k += 1
        a = axes[i]
        ang = signs[i] * q[i]
        ca, sa = cos(ang), sin(ang)
        b1, b2 = (a + 1) % 3, (a + 2) % 3
        for r in range(3):
            u, v = R[r, b1], R[r, b2]
            R[r, b1] = ca * u + sa * v
            R[r, b2] = -sa * u + ca * v
    last = owned.size
    for r in range(3):
        out[last, r] = (
            p[r] + R[r, 0] * tip_offset[0] + R[r, 1] * tip_offset[1] + R[r, 2] * tip_offset[2]
        )


@_jit
def chain_points(
    q: np.ndarray,
    axes: np.ndarray,
    signs: np.ndarray,
    offsets: np.ndarray,
    base: np.ndarray,
    tip_offset: np.ndarray,
    owned: np.ndarray,
) -> np.ndarray:
    """The finger's points (n, P, 3) [mm], base to tip, at the poses ``q`` (n, n_joints)
    [rad]: the positions of the joints ``owned`` (those with a point of their own,
    proximal to distal), then the fingertip.

    Parameters
    ----------
    q : ndarray, shape (n, n_joints)
        Joint angles [rad].
    axes, signs, offsets : ndarray
        Each joint's local axis (n_joints,), the direction a positive angle turns
        (n_joints,) and its place in the previous joint's frame (n_joints, 3) [mm].
    base : ndarray, shape (4, 3)
        The base frame: its rotation's rows, then its position [mm].
    tip_offset : ndarray, shape (3,)
        The fingertip in the last joint's frame [mm].
    owned : ndarray of int
        The joints whose points are the finger's (P - 1 of them).
    """
    n = q.shape[0]
    out = np.empty((n, owned.size + 1, 3))
    R = np.empty((3, 3))
    p = np.empty(3)
    for f in range(n):
        _pose_points(q[f], axes, signs, offsets, base, tip_offset, owned, R, p, out[f])
    return out


@_jit
def spline_points(
    z: np.ndarray,
    ts: np.ndarray,
    h: np.ndarray,
    t_s: np.ndarray,
    free: np.ndarray,
    fixed_q: np.ndarray,
    couple: float,
    pip: int,
    dip: int,
    unit: np.ndarray,
    axes: np.ndarray,
    signs: np.ndarray,
    offsets: np.ndarray,
    base: np.ndarray,
    tip_offset: np.ndarray,
    owned: np.ndarray,
) -> np.ndarray:
    """:func:`chain_points` at times ``t_s`` (n,) [s] of the splines ``z`` on knots ``ts``
    (scaled time, segment lengths ``h``), held at the ends outside them, the fixed joints
    and the coupling ``dip = couple * pip`` (NaN: none) filled in (as
    :meth:`~ocp_hand.ocp.formulation.FingerFormulation.sample` and ``full_angles``)."""
    n = t_s.size
    out = np.empty((n, owned.size + 1, 3))
    R = np.empty((3, 3))
    p = np.empty(3)
    row = np.zeros(6)
    q = np.empty(fixed_q.size)
    for i in range(n):
        spline_pose(z, ts, h, t_s[i], free, fixed_q, couple, pip, dip, unit, row, q)
        _pose_points(q, axes, signs, offsets, base, tip_offset, owned, R, p, out[i])
    return out


__all__ = ["chain_points", "spline_points"]
