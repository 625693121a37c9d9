"""The fingertip and its Jacobian in the compiled kernel: the planar finger's closed form
(:func:`ocp_hand.model.fk_expression`) and the 3D hand's chain
(:func:`ocp_hand.kinematics.chain_expression`, the same recursion), both tested equal to
their CasADi expressions.

Each takes a scratch array that its caller makes once (:func:`tip_work`), so that a
fingertip and its Jacobian allocate nothing, and the ones called at every key frame are
inlined into their callers (:func:`~._jit._jit_inline`): a 3D fingertip with its
Jacobian then takes about 0.12 us on this project's bench machine (measure: :func:`_tip`
timed in a compiled loop)."""

from __future__ import annotations

from math import cos, sin

import numpy as np

from ._jit import _jit, _jit_inline
from .args import FingerArgs

_R, _P, _T, _Q = 0, 9, 12, 15
"""Where the scratch array keeps the running rotation (3 x 3, row-major), the running
joint place (3), the fingertip (3) and the joints' angles; the joints' places, world axes
and Jacobian columns follow (:func:`tip_work`)."""
_PLANAR = 20
"""The planar closed form's scratch: the angles, then the links' x and y, then d tip /
d q in x and y (4 each)."""


@_jit
def tip_work(finger: FingerArgs) -> np.ndarray:
    """Scratch for :func:`_tip` and :func:`chain_tip_at` on ``finger`` (made once a
    solve, reused at every fingertip)."""
    return np.zeros(max(_PLANAR, _Q + 10 * finger.axes.size))


@_jit
def _fk(
    z: np.ndarray,
    k: int,
    B: int,
    nj: int,
    free: np.ndarray,
    fixed_q: np.ndarray,
    couple: float,
    lengths: np.ndarray,
    jac: np.ndarray,
    work: np.ndarray,
) -> tuple[float, float]:
    """Fingertip (x, y) [mm] at knot ``k`` and its Jacobian ``jac`` (2, nj) in the free
    joints (as :func:`ocp_hand.model.fk_expression`: angles accumulate from cmc);
    ``work`` is scratch (:data:`_PLANAR` entries)."""
    for i in range(4):
        work[i] = fixed_q[i]
    for j in range(nj):
        work[free[j]] = z[k * B + 3 * j]
    coupled = couple == couple  # not NaN
    if coupled:
        work[3] = couple * work[2]
    a = 0.0
    x = 0.0
    y = 0.0
    for i in range(4):  # the links: x at 4 + i, y at 8 + i
        a += work[i]
        work[4 + i] = lengths[i] * sin(a)
        work[8 + i] = lengths[i] * cos(a)
        x += work[4 + i]
        y += work[8 + i]
    accx, accy = 0.0, 0.0  # d tip / d q_i: the links from i outward turn
    for i in range(3, -1, -1):
        accx += work[8 + i]
        accy -= work[4 + i]
        work[12 + i] = accx
        work[16 + i] = accy
    for j in range(nj):
        i = free[j]
        jac[0, j] = work[12 + i]
        jac[1, j] = work[16 + i]
        if coupled and i == 2:
            jac[0, j] += couple * work[15]
            jac[1, j] += couple * work[19]
    return x, y


@_jit_inline
def _chain_tip(
    z: np.ndarray,
    k: int,
    B: int,
    nj: int,
    finger: FingerArgs,
    jac: np.ndarray,
    tip: np.ndarray,
    work: np.ndarray,
) -> None:
    """A 3D finger's fingertip at knot ``k`` in its equality's coordinates ``tip`` (D,) and
    its Jacobian ``jac`` (D, nj) in the free joints: the chain's recursion (each joint's
    world axis ``w_i`` through its place ``p_i`` turns the tip: ``w_i x (tip - p_i)``)."""
    nq = finger.axes.size
    for i in range(nq):  # the angles, in the scratch's angle slots
        work[_Q + i] = finger.fixed_q[i]
    for j in range(nj):
        work[_Q + finger.free[j]] = z[k * B + 3 * j]
    if finger.couple == finger.couple:  # not NaN
        work[_Q + finger.pair[1]] = finger.couple * work[_Q + finger.pair[0]]
    _chain(work, _Q, nj, finger, jac, tip, work)


@_jit
def chain_tip_at(
    q: np.ndarray,
    nj: int,
    finger: FingerArgs,
    jac: np.ndarray,
    tip: np.ndarray,
    work: np.ndarray,
) -> None:
    """:func:`_chain_tip` at every joint's angle ``q`` (n_joints,) [rad] (the coupled dip
    already filled in); ``work`` is scratch (:func:`tip_work`)."""
    _chain(q, 0, nj, finger, jac, tip, work)


@_jit
def knot_tips(
    z: np.ndarray, knots: np.ndarray, nj: int, finger: FingerArgs
) -> tuple[np.ndarray, np.ndarray]:
    """A 3D finger's fingertips (n, D) [mm] in its equality's coordinates and their
    Jacobians (n, D, nj) [mm/rad] in the free joints at the knots ``knots`` (n,) of the
    unknowns ``z`` (:func:`_chain_tip` at each: what
    :meth:`~ocp_hand.ocp.formulation.FingerFormulation.tips_and_jacobians` gives, tested
    equal)."""
    D = finger.basis.shape[0]
    n = knots.size
    tips = np.empty((n, D))
    jacs = np.empty((n, D, nj))
    work = tip_work(finger)
    jac = np.zeros((D, nj))
    tip = np.zeros(D)
    for i in range(n):
        _chain_tip(z, knots[i], 3 * nj, nj, finger, jac, tip, work)
        tips[i] = tip
        jacs[i] = jac
    return tips, jacs


@_jit_inline
def _chain(
    angles: np.ndarray,
    at: int,
    nj: int,
    finger: FingerArgs,
    jac: np.ndarray,
    tip: np.ndarray,
    work: np.ndarray,
) -> None:
    """:func:`chain_tip_at` at the angles ``angles[at : at + n_joints]`` (``angles`` may
    be ``work`` itself, its angle slots from :data:`_Q`)."""
    nq = finger.axes.size
    coupled = finger.couple == finger.couple  # not NaN
    pos0 = _Q + nq  # each joint's place (3 a joint), world axis, Jacobian column
    ax0 = pos0 + 3 * nq
    col0 = ax0 + 3 * nq
    w = work
    for r in range(3):
        for c in range(3):
            w[_R + 3 * r + c] = finger.base[r, c]
        w[_P + r] = finger.base[3, r]
    off = finger.offsets
    for i in range(nq):
        for r in range(3):
            w[_P + r] += (
                w[_R + 3 * r] * off[i, 0]
                + w[_R + 3 * r + 1] * off[i, 1]
                + w[_R + 3 * r + 2] * off[i, 2]
            )
            w[pos0 + 3 * i + r] = w[_P + r]
        a = finger.axes[i]
        sg = finger.signs[i]
        for r in range(3):
            w[ax0 + 3 * i + r] = sg * w[_R + 3 * r + a]
        ang = sg * angles[at + i]
        ca, sa = cos(ang), sin(ang)
        b1, b2 = (a + 1) % 3, (a + 2) % 3
        for r in range(3):
            u, v = w[_R + 3 * r + b1], w[_R + 3 * r + b2]
            w[_R + 3 * r + b1] = ca * u + sa * v
            w[_R + 3 * r + b2] = -sa * u + ca * v
    to = finger.tip_offset
    for r in range(3):
        w[_T + r] = (
            w[_P + r]
            + w[_R + 3 * r] * to[0]
            + w[_R + 3 * r + 1] * to[1]
            + w[_R + 3 * r + 2] * to[2]
        )
    for i in range(nq):
        dx = w[_T] - w[pos0 + 3 * i]
        dy = w[_T + 1] - w[pos0 + 3 * i + 1]
        dz = w[_T + 2] - w[pos0 + 3 * i + 2]
        a0, a1, a2 = w[ax0 + 3 * i], w[ax0 + 3 * i + 1], w[ax0 + 3 * i + 2]
        w[col0 + 3 * i] = a1 * dz - a2 * dy
        w[col0 + 3 * i + 1] = a2 * dx - a0 * dz
        w[col0 + 3 * i + 2] = a0 * dy - a1 * dx
    D = finger.basis.shape[0]
    for a in range(D):
        acc = 0.0
        for r in range(3):
            acc += finger.basis[a, r] * w[_T + r]
        tip[a] = acc
        for j in range(nj):
            i = finger.free[j]
            v = 0.0
            for r in range(3):
                v += finger.basis[a, r] * w[col0 + 3 * i + r]
            if coupled and i == finger.pair[0]:
                for r in range(3):
                    v += finger.couple * finger.basis[a, r] * w[col0 + 3 * finger.pair[1] + r]
            jac[a, j] = v


@_jit_inline
def _tip(
    z: np.ndarray,
    k: int,
    B: int,
    nj: int,
    finger: FingerArgs,
    jac: np.ndarray,
    tip: np.ndarray,
    work: np.ndarray,
) -> None:
    """The fingertip at knot ``k`` in the equality's coordinates ``tip`` (D,) and its
    Jacobian ``jac`` (D, nj): the planar closed form (:func:`_fk`) or the 3D chain
    (:func:`_chain_tip`); ``work`` is scratch (:func:`tip_work`)."""
    if finger.axes.size == 0:
        x, y = _fk(
            z, k, B, nj, finger.free, finger.fixed_q, finger.couple, finger.lengths, jac, work
        )
        tip[0] = x
        tip[1] = y
        return
    _chain_tip(z, k, B, nj, finger, jac, tip, work)
