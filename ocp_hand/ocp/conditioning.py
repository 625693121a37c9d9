"""Conditioning of the key frames for the trajectory optimisation.

* Fingertip-only key frames get angles by IK (IPOPT), so that every key frame has a
  pose to start from and a glove angle to aim at.
* With the DIP/PIP coupling, key frames are mapped onto the coupled chain by its
  closed form (the same fingertip); one the coupled finger cannot reach is an error.
* A key frame whose fingertip Jacobian is (near) singular at its angles (the stretched
  finger, the open hand at 0 deg) makes the fingertip equality degenerate: no
  constraint qualification holds there. Such key frames are pinned to their angles,
  which reach the same fingertip exactly.
* So is a key frame whose angles sit on joint bounds that, with its fingertip equality,
  leave them no way to move (glove angles clipped on two bounds at once): no constraint
  qualification holds there either (:func:`held_keyframes`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..ik import IKProblem, solve_ik
from ..ik.closed_form import closed_form
from ..ik.reach import nearest_reachable
from ..keyframes import KeyFrames
from ..model import Finger
from .tolerances import HELD_TOL, ON_BOUND_RAD, SINGULAR_RATIO


@dataclass(frozen=True)
class FingerKeys:
    """One finger's key frames, conditioned for the optimisation.

    Attributes
    ----------
    time_s : ndarray, shape (K,)
        Key-frame times [s].
    q_rad : ndarray, shape (K, n_joints)
        Key-frame angles of every joint [rad], on the coupled chain when coupled.
    tip_mm : ndarray, shape (K, dim)
        Key-frame fingertip targets [mm].
    pinned : ndarray of bool, shape (K,)
        Degenerate key frames, pinned to their angles.
    """

    time_s: np.ndarray
    q_rad: np.ndarray
    tip_mm: np.ndarray
    pinned: np.ndarray


def condition(
    finger: Finger, keyframes: KeyFrames, couple: float | None, free: tuple[int, ...]
) -> FingerKeys:
    """Angles, targets and pinning of one finger's key frames (see the module docstring)."""
    kf = keyframes[finger.name]
    q = keyframe_angles(finger, keyframes)
    if couple is None:  # one FK call gives the glove's fingertips and the Jacobians
        tips, jac = finger.tips_and_jacobians(q)
        if kf.tip_mm is not None:
            tips = kf.tip_mm
        if finger.tip_basis is not None:  # a 3D finger in a plane: the plane's two rows
            jac = finger.task_tips_and_jacobians(q)[1]
        pinned = _degenerate(jac, list(free)) | held_keyframes(finger, q, jac, couple, free)
        return FingerKeys(kf.time_s.copy(), q, tips, pinned)
    tips = kf.tips(finger)
    q = coupled_keyframes(finger, couple, kf.time_s, tips, q, keyframes.source)
    jac = finger.task_tips_and_jacobians(q)[1]
    pinned = _degenerate(jac, list(free)) | held_keyframes(finger, q, jac, couple, free)
    return FingerKeys(kf.time_s.copy(), q, tips, pinned)


def keyframe_angles(finger: Finger, keyframes: KeyFrames) -> np.ndarray:
    """Key-frame angles [rad]: the glove's, or IK of fingertip-only key frames (IPOPT for
    the planar finger; in 3D the bounded least squares that checked the targets' reach,
    :func:`ocp_hand.ik.reach.nearest_reachable`, from the previous key frame's pose)."""
    fg = finger
    name = finger.name
    kf = keyframes[name]
    if kf.angles_deg is not None:
        return kf.angles_rad(fg.fixed_deg, fg.rest_deg)
    assert kf.tip_mm is not None
    if fg.dim == 3:
        out = np.zeros((len(kf), fg.n_joints))
        q_prev = None
        for k in range(len(kf)):
            out[k], d = nearest_reachable(fg, kf.tip_mm[k], q_prev)
            q_prev = out[k]
            if d > 1e-6:
                raise InputError(
                    f"{keyframes.source}: {name} key frame at t={kf.time_s[k]:g} s: fingertip "
                    f"target is not reachable within the joint bounds; the closest reachable "
                    f"point is {d:.3g} mm away"
                )
        return out
    prob = IKProblem(fg)
    q = np.zeros((len(kf), 4))
    x = 0.5 * (prob.lb + prob.ub)
    for k in range(len(kf)):
        prob.set_target(kf.tip_mm[k], x)
        r = solve_ik("ipopt", prob, x)
        if not r.success:
            raise InputError(
                f"{keyframes.source}: {name} key frame at t={kf.time_s[k]:g} s: fingertip target "
                f"({kf.tip_mm[k, 0]:.3f}, {kf.tip_mm[k, 1]:.3f}) mm is not reachable within the "
                f"joint bounds; the closest reachable point is {r.residual_mm:.3g} mm away"
            )
        q[k] = r.q
        x = r.x
    return q


def coupled_keyframes(
    finger: Finger,
    couple: float,
    times: np.ndarray,
    tips: np.ndarray,
    q_key: np.ndarray,
    source: str,
) -> np.ndarray:
    """Key-frame angles on the coupled chain (dip = k pip) that reach the same fingertips.

    The closed form of the coupled chain, started from the measured angles; a key
    frame the coupled finger cannot reach within its bounds is an error.
    """
    prob = IKProblem(finger, couple=couple, cmc_rad=float(q_key[0, 0]))
    out = q_key.copy()
    pip, dip = finger.pip_dip or (2, 3)
    for k in range(q_key.shape[0]):
        prob.set_target(tips[k], prob.x_of(q_key[k]))
        if abs(q_key[k, dip] - couple * q_key[k, pip]) <= 1e-12:  # on the coupled chain
            continue
        if finger.dim == 3:  # no closed form: IPOPT
            r = solve_ik("ipopt", prob, prob.x_of(q_key[k]), tol_mm=1e-9)
        else:
            r = closed_form(prob, prob.x_of(q_key[k]), tol_mm=1e-9)
        if not r.success:
            best = solve_ik("ipopt", prob, prob.x_of(q_key[k]), tol_mm=1e-9)
            if best.success:
                out[k] = best.q
                continue
            raise InputError(
                f"{source}: {finger.name} key frame at t={times[k]:g} s: fingertip target "
                f"({', '.join(f'{v:.3f}' for v in tips[k])}) mm is not reachable with dip = "
                f"{couple:g} x pip inside the bounds; closest reachable point "
                f"{min(best.residual_mm, r.residual_mm):.3g} mm away"
            )
        out[k] = r.q
    return out


def _degenerate(jac: np.ndarray, free: list[int]) -> np.ndarray:
    """Mask of key frames whose Jacobians ``jac`` (K, D, n_joints) are near singular in
    ``free``: the smallest singular value below :data:`SINGULAR_RATIO` of the largest."""
    dim = jac.shape[1]
    if len(free) < dim:
        return np.ones(jac.shape[0], dtype=bool)
    j = jac[:, :, free]
    if dim == 3:  # the singular values' squares: the eigenvalues of J J' (3 x 3)
        w = np.linalg.eigvalsh(j @ j.transpose(0, 2, 1))
        return np.sqrt(np.maximum(w[:, 0], 0.0)) < SINGULAR_RATIO * np.sqrt(w[:, -1])
    # the singular values of a 2 x n matrix: square roots of the eigenvalues of J J'
    a = np.einsum("ki,ki->k", j[:, 0], j[:, 0])
    b = np.einsum("ki,ki->k", j[:, 0], j[:, 1])
    c = np.einsum("ki,ki->k", j[:, 1], j[:, 1])
    mid, rad = 0.5 * (a + c), np.sqrt(0.25 * (a - c) ** 2 + b**2)
    s_max, s_min = np.sqrt(mid + rad), np.sqrt(np.maximum(mid - rad, 0.0))
    return s_min < SINGULAR_RATIO * s_max


def _det3(m: np.ndarray) -> np.ndarray:
    """Determinants of (K, 3, 3) matrices, by the rule of Sarrus (numpy's LU costs more on so
    small a matrix)."""
    return (
        m[:, 0, 0] * (m[:, 1, 1] * m[:, 2, 2] - m[:, 1, 2] * m[:, 2, 1])
        - m[:, 0, 1] * (m[:, 1, 0] * m[:, 2, 2] - m[:, 1, 2] * m[:, 2, 0])
        + m[:, 0, 2] * (m[:, 1, 0] * m[:, 2, 1] - m[:, 1, 1] * m[:, 2, 0])
    )


def _held_in_a_wider_null_space(rows: np.ndarray, side: np.ndarray) -> np.ndarray:
    """:func:`held_keyframes` where the fingertip rows leave ``m >= 2`` directions (a 3D
    finger with five free joints): the key frame is held when the bounds its angles sit on
    forbid every direction of the Jacobian's null space ``N``, that is when the rows
    ``side_j N_j`` of those joints span it positively: of full rank ``m`` and with a
    combination of all of them, each weight at least 1, that is zero (a small LP, scipy's
    ``linprog``)."""
    from scipy.optimize import linprog  # heavy: only for a key frame on two bounds or more

    held = np.zeros(rows.shape[0], dtype=bool)
    m = rows.shape[2] - rows.shape[1]
    for k in np.flatnonzero((side != 0).sum(axis=1) >= m + 1):
        _, sv, vt = np.linalg.svd(rows[k])
        if sv[-1] <= HELD_TOL * sv[0]:
            continue  # singular: degenerate, pinned anyway
        null = vt[rows.shape[1] :].T  # (nj, m)
        on = np.flatnonzero(side[k])
        a = side[k, on, None] * null[on]  # (n_on, m)
        if np.linalg.matrix_rank(a, tol=HELD_TOL) < m:
            continue
        lp = linprog(np.zeros(on.size), A_eq=a.T, b_eq=np.zeros(m), bounds=(1.0, None))
        held[k] = lp.status == 0
    return held


def held_keyframes(
    finger: Finger,
    q_key: np.ndarray,
    jac: np.ndarray,
    couple: float | None,
    free: tuple[int, ...],
) -> np.ndarray:
    """Mask of key frames whose fingertip equality and the joint bounds their angles sit on
    leave the angles no way to move: the only pose near them that reaches the fingertip.

    With two free joints the fingertip equality alone fixes the pose (its Jacobian is
    regular where the key frame is not degenerate), so one angle on its bound holds it.
    With three it leaves one direction ``n`` (the cross product of the Jacobian's rows);
    two angles on bounds ``s_j q_j <= s_j lim_j`` hold the pose when they forbid both ways
    along it (``s_j n_j`` of both signs). No constraint qualification holds at such a key
    frame: its bound rows and fingertip rows are dependent, and their multipliers are not
    bounded. Left to the fingertip equality, the exchange holds the knot's rate at zero by
    pairs of point rows ever closer to it, with multipliers growing as one over their
    distance (1e7 to 1e9 measured), and IPOPT and the fast solver stopped up to 1.2e-5 deg
    apart (4 of the tests' 200 random grasps). Pinned to its angles, the knot gets sign
    rows on its rate, as any pinned knot on a bound. Four free joints, or a singular
    Jacobian (a degenerate key frame, pinned anyway): none is held.

    In 3D the same holds one dimension up: three fingertip rows, so three free joints
    are fixed by them and four leave one direction (the Jacobian's null vector); five (the
    ring and little with the palm arch) leave two, held when the bounds forbid all of them
    (:func:`_held_in_a_wider_null_space`).

    Parameters
    ----------
    q_key : ndarray, shape (K, n_joints)
        Key-frame angles [rad] (on the coupled chain when coupled).
    jac : ndarray, shape (K, D, n_joints)
        Their fingertip Jacobians in every joint [mm/rad].
    couple : float or None
        dip = couple * pip.
    free : tuple of int
        The free joints' indices into the finger's joints.
    """
    nj = len(free)
    dim = jac.shape[1]
    held = np.zeros(q_key.shape[0], dtype=bool)
    if nj < dim:
        return held
    lo, hi = finger.free_bounds_rad(couple)
    q = q_key[:, list(free)]
    side = np.where(
        np.abs(q - hi) <= ON_BOUND_RAD, 1, np.where(np.abs(q - lo) <= ON_BOUND_RAD, -1, 0)
    )
    if not side.any():  # no angle on a bound: none is held
        return held
    if nj == dim:
        return (side != 0).any(axis=1)
    j = jac.copy()
    pip, dip = finger.pip_dip or (2, 3)
    if couple is not None:  # dip = k pip: pip's column gains k times dip's
        j[:, :, pip] += couple * j[:, :, dip]
    rows = j[:, :, list(free)]
    if nj > dim + 1:
        return _held_in_a_wider_null_space(rows, side)
    if dim == 2:
        n = np.cross(rows[:, 0], rows[:, 1])
    else:  # the generalised cross product: signed 3x3 minors
        n = np.stack(
            [(-1) ** c * _det3(rows[:, :, [i for i in range(nj) if i != c]]) for c in range(nj)],
            axis=1,
        )
    size = np.linalg.norm(n, axis=1, keepdims=True)
    regular = size[:, 0] > HELD_TOL * np.prod(np.linalg.norm(rows, axis=2), axis=1)
    way = side * n / np.where(regular[:, None], size, 1.0)
    return regular & (way > HELD_TOL).any(axis=1) & (way < -HELD_TOL).any(axis=1)
