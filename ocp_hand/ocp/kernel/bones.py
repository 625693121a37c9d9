"""The 3D finger's joint positions for many poses in the compiled kernel: the chain's
recursion (:func:`ocp_hand.kinematics.chain_expression`), as the object rows' search and
the key frames' moves need it for every bone at every time they look at (tested equal to
:func:`ocp_hand.kinematics.chain_frames`)."""

from __future__ import annotations

from math import cos, sin

import numpy as np

from ._jit import _jit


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
    n, nq = q.shape
    n_pts = owned.size + 1
    out = np.empty((n, n_pts, 3))
    R = np.empty((3, 3))
    p = np.empty(3)
    for f in range(n):
        for r in range(3):
            for c in range(3):
                R[r, c] = base[r, c]
            p[r] = base[3, r]
        k = 0
        for i in range(nq):
            for r in range(3):
                p[r] += R[r, 0] * offsets[i, 0] + R[r, 1] * offsets[i, 1] + R[r, 2] * offsets[i, 2]
            if k < owned.size and owned[k] == i:
                for r in range(3):
                    out[f, k, r] = p[r]
                k += 1
            a = axes[i]
            ang = signs[i] * q[f, i]
            ca, sa = cos(ang), sin(ang)
            b1, b2 = (a + 1) % 3, (a + 2) % 3
            for r in range(3):
                u, v = R[r, b1], R[r, b2]
                R[r, b1] = ca * u + sa * v
                R[r, b2] = -sa * u + ca * v
        for r in range(3):
            out[f, n_pts - 1, r] = (
                p[r] + R[r, 0] * tip_offset[0] + R[r, 1] * tip_offset[1] + R[r, 2] * tip_offset[2]
            )
    return out


__all__ = ["chain_points"]
