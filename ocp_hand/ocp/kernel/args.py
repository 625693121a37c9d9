"""What the kernel's entry points take, as named tuples (numba compiles them as typed
tuples: each field keeps its name in the Python and its type in the compile)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class FingerArgs(NamedTuple):
    """The finger's kinematics: the planar finger's closed form (``axes`` empty), or the 3D
    hand's chain (:class:`ocp_hand.kinematics.Chain`) and the coordinates of its fingertip
    equality."""

    lengths: np.ndarray
    """Link lengths (4,) [mm] (cmc, mcp, pip, dip links) of the planar finger."""
    fixed_q: np.ndarray
    """Angles of the joints that are not unknowns (n_joints,) [rad]."""
    free: np.ndarray
    """The free joints' indices into the finger's joints (nj,), int."""
    couple: float
    """dip = couple * pip, or NaN: not coupled."""
    pair: np.ndarray
    """The (pip, dip) joint indices (2,), int."""
    axes: np.ndarray
    """Each joint's local axis (n_joints,), int (0 x, 2 z); empty for the planar finger."""
    signs: np.ndarray
    """The direction a positive angle turns (n_joints,)."""
    offsets: np.ndarray
    """Each joint's place in the previous joint's frame (n_joints, 3) [mm]."""
    base: np.ndarray
    """The base frame (4, 3): its rotation's rows, then its position [mm]."""
    tip_offset: np.ndarray
    """The fingertip in the last joint's frame (3,) [mm]."""
    basis: np.ndarray
    """The equality's coordinates (D, 3): the identity, or the plane of a 3D finger whose
    joints turn about parallel axes (:attr:`ocp_hand.model.Finger.tip_basis`)."""


class BoundArgs(NamedTuple):
    """The joint bounds on the spline."""

    table: np.ndarray
    """Lower and upper bounds of value, rate and acceleration (3, 2, nj) (rad and scaled
    time; inf: none)."""
    orders: np.ndarray
    """Which of value, rate, acceleration are bounded (3,), bool."""


class ShapeArgs(NamedTuple):
    """What the key-frame shape (the knots' spacing) fixes, kept by the solver object."""

    factor: np.ndarray
    """The Hessian's Cholesky factor in LAPACK's lower band storage (bw + 1, n)."""
    value_columns: np.ndarray
    """The value columns of ``H^-1`` (K nj, n) (:func:`~.rows.value_columns`; multiplier
    view), else empty."""
    diagonal_blocks: np.ndarray
    """The Hessian's diagonal blocks (K, B, B) for the stagewise view, else (0, B, B)."""
    lower_blocks: np.ndarray
    """The Hessian's blocks of each knot against the one before (K - 1, B, B), stagewise
    view, else empty."""
    cross_band: np.ndarray
    """Weighted quadrature band of the reference against the unknowns (the objective's
    linear term, :mod:`ocp_hand.ocp.objective`)."""
    gram_band: np.ndarray
    """Weighted quadrature band of the reference against itself (the constant)."""


class PreviousArgs(NamedTuple):
    """The previous solution of this finger, for a warm start (empty times: cold)."""

    time_s: np.ndarray
    """Its key-frame times (Kp,) [s]."""
    z: np.ndarray
    """Its unknowns."""
    glove: np.ndarray
    """Its free joints' glove angles (Kp, nj) [rad]."""
    rows: np.ndarray
    """Its working set's (segment, joint, order, side) (m, 4), int."""
    tau: np.ndarray
    """Where in its segment each working row sits (m,) [0, 1]."""


class SplineTables(NamedTuple):
    """Constants of the spline basis."""

    unit: np.ndarray
    """The unit segment's basis coefficients."""
    bern: np.ndarray
    """Bernstein conversion matrices (:func:`~.glove.bernstein_tables`)."""


class KeyRows(NamedTuple):
    """The key frames' equality rows of one solve."""

    pin_index: np.ndarray
    """Pinned rows: ``z[pin_index[i]] = pin_value[i]`` (value unknowns)."""
    pin_value: np.ndarray
    """Their values [rad]."""
    tip_keys: np.ndarray
    """Fingertip key frames (Kt,)."""
    tip_target: np.ndarray
    """Their targets (Kt, 2) [mm]."""
    all_target: np.ndarray
    """Every key frame's fingertip target (K, 2) [mm] (for the final error)."""


class ObjectArgs(NamedTuple):
    """The objects a finger is kept out of (fixed in the palm frame), and the finger's
    capsules."""

    kind: np.ndarray
    """Each object's shape by number (O,), int (:data:`~.capsules.SHAPE_KINDS`)."""
    prm: np.ndarray
    """Its dimensions (O, 3) [mm] (:mod:`~.capsules`; unused ones 0)."""
    rot: np.ndarray
    """Its axes in the palm frame, as columns (O, 3, 3)."""
    centre: np.ndarray
    """Its centre in the palm frame (O, 3) [mm]."""
    radii: np.ndarray
    """Each bone's capsule radius (S,) [mm], proximal to distal."""
    owned: np.ndarray
    """The joints whose places are the bones' proximal ends (S,), int (the last bone ends
    at the fingertip)."""
    settings: np.ndarray
    """The segment distance's steps and tolerances (:func:`~.capsules.segment_distances`)."""
    moves: np.ndarray
    """Whether each object moves along a path of its own (O,), bool (else ``rot`` and
    ``centre`` hold)."""
    path_n: np.ndarray
    """Each path's key frames (O,), int (M at most)."""
    path_x: np.ndarray
    """Their times (O, M) [s]."""
    pos_c: np.ndarray
    """The centre's cubic spline, by segment: its power-form coefficients, highest first
    (O, 4, M - 1, 3) (scipy's ``CubicSpline.c``)."""
    rot_c: np.ndarray
    """The rotation spline's rotation vectors from each key frame's rotation, likewise
    (O, 4, M - 1, 3) (scipy's ``RotationSpline.interpolator.c``)."""
    rot_key: np.ndarray
    """The key frames' rotations (O, M, 3, 3)."""


__all__ = [
    "BoundArgs",
    "FingerArgs",
    "KeyRows",
    "ObjectArgs",
    "PreviousArgs",
    "ShapeArgs",
    "SplineTables",
]
