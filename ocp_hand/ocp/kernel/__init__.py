"""The fast solver's inner loop, compiled: SQP over a dual active set, in the space of
the active rows' multipliers, and the per-solve preparation before it.

The same algorithm as :mod:`ocp_hand.ocp.fast` (Gauss-Newton SQP with the objective's
constant Hessian; every QP by a dual active-set method (Goldfarb and Idnani 1983) over
a growing set of bound points, found by searching each segment's extremes), written
as loops over plain arrays so that numba compiles it (called through
:mod:`ocp_hand.ocp.compiled`). The difference is the linear algebra: the Hessian ``H`` is
positive definite in mode ``both`` (the angle target) and constant for a key-frame shape.

* **Multiplier view** (up to :data:`MAX_KNOTS` key frames): each QP works with the active
  rows' Gram matrix ``M = A H^-1 A'``; every row touches at most six unknowns, so an entry
  costs six products given ``H^-1 a_r`` (banded solves with the Cholesky factor of ``H``,
  which the solver object keeps per shape). A joining row is appended to the factor of
  ``M``, a leaving one removed by Givens rotations. The cost grows with the cube of the
  rows (the fingertip rows of every key frame among them).
* **Stagewise view** (longer clips): the equality rows (fingertips linearised, pinned
  knots) are eliminated knot by knot (an orthonormal basis of the directions each
  knot's rows leave free), the reduced Hessian is block tridiagonal and factored block
  by block, and only bound rows enter the multiplier space; cost linear in the clip.

Unlike the numpy path, every QP searches the splines for bound points (the search costs
microseconds here, and it saves SQP iterations), and with ``exact_touches`` the rows move
onto their touches between the SQP's QPs (:func:`~ocp_hand.ocp.kernel.search.settle_rows`),
not inside each QP's exchange: each move then costs one SQP iteration, and the moves ride
along with the iterations the fingertip rows need anyway.

The modules, from the bottom: :mod:`~.linalg` (banded and dense Cholesky),
:mod:`~.rows` (the constraint-row table), :mod:`~.kinematics` (the fingertip and its
Jacobian), :mod:`~.dual` (the dual active-set QP), :mod:`~.search` (bound points and
touches), :mod:`~.stagewise` (the long-clip view), :mod:`~.sqp` (the SQP on one finger)
and :mod:`~.glove` (a whole solve from glove angles: :func:`solve_glove`); beside them
:mod:`~.bones` (a 3D finger's points for many poses), :mod:`~.capsules` (a phalanx
against a closed-form shape), :mod:`~.worst_points` (each bone's worst points in the
objects), :mod:`~.grasp` (the object rows and their exchange: a finger kept out of the
objects, :func:`solve_objects`) and :mod:`~.moves` (a key frame
moved out of them, :func:`move_pose`, from each of its starts: :func:`choose_move`). Everything
runs uncompiled as well (the tests compare the two); :mod:`~._jit` keys numba's disk
cache on the whole package.
"""

from __future__ import annotations

from .args import (
    BoundArgs,
    FingerArgs,
    KeyRows,
    ObjectArgs,
    PreviousArgs,
    ShapeArgs,
    SplineTables,
)
from .bones import chain_points, spline_points
from .capsules import SHAPE_KINDS, segment_distances
from .glove import (
    bernstein_tables,
    condition_keys,
    condition_keys_3d,
    linear_term,
    pchip_slopes,
    solve_glove,
    solve_glove_flat,
    warm_start,
)
from .grasp import (
    linearised_object_rows,
    path_depths_flat,
    placed_scene_flat,
    pose_depths,
    pose_depths_flat,
    pose_distances,
    pose_distances_flat,
    solve_objects,
)
from .kinematics import knot_tips
from .moves import choose_move, correct_poses_flat, move_pose, move_pose_flat
from .rows import RHS, SEG, SIDE, TAU, sample_degrees, value_columns
from .search import _worst_point, touch_peaks, violations
from .worst_points import object_search

MAX_KNOTS = 32
"""Largest number of key frames a finger may have for the multiplier view (every row in
the dense Gram matrix, cubic in the clip); longer clips take the stagewise view (the
equality rows eliminated knot by knot, linear in the clip). Measure the crossing with
``ocp-hand bench ocp_long`` (its long clip takes the stagewise view)."""

__all__ = [
    "MAX_KNOTS",
    "RHS",
    "SEG",
    "SHAPE_KINDS",
    "SIDE",
    "TAU",
    "BoundArgs",
    "FingerArgs",
    "KeyRows",
    "ObjectArgs",
    "PreviousArgs",
    "ShapeArgs",
    "SplineTables",
    "_worst_point",
    "bernstein_tables",
    "chain_points",
    "choose_move",
    "condition_keys",
    "condition_keys_3d",
    "correct_poses_flat",
    "knot_tips",
    "linear_term",
    "linearised_object_rows",
    "move_pose",
    "move_pose_flat",
    "object_search",
    "path_depths_flat",
    "pchip_slopes",
    "placed_scene_flat",
    "pose_depths",
    "pose_depths_flat",
    "pose_distances",
    "pose_distances_flat",
    "sample_degrees",
    "segment_distances",
    "solve_glove",
    "solve_glove_flat",
    "solve_objects",
    "spline_points",
    "touch_peaks",
    "value_columns",
    "violations",
    "warm_start",
]
