"""The kernel's whole solve of one finger from glove angles (:func:`solve_glove`,
:func:`solve_glove_flat`): the key frames conditioned (degenerate ones pinned:
:func:`condition_keys`, :func:`condition_keys_3d`), the reference's PCHIP slopes, the
objective's linear term, the warm start mapped onto the new knots, then the SQP."""

from __future__ import annotations

from math import comb, sqrt

import numpy as np

from ...timegrid import TIME_TOL_S
from ..formulation import SIGN_ROW
from ..spline import TIME_SCALE_S
from ..tolerances import HELD_TOL, ON_BOUND_RAD
from ._jit import _jit
from .args import BoundArgs, FingerArgs, KeyRows, PreviousArgs, ShapeArgs, SplineTables
from .kinematics import chain_tip_at, tip_work
from .linalg import _band_quadratic, sym_extremes
from .sqp import solve_finger


def bernstein_tables() -> np.ndarray:
    """``bern[deg, k, i]``: Bernstein coefficient k on [0, 1] of a degree-``deg`` polynomial
    from its monomial coefficient i (degrees 0 to 5)."""
    out = np.zeros((6, 6, 6))
    for deg in range(6):
        for k in range(deg + 1):
            for i in range(k + 1):
                out[deg, k, i] = comb(k, i) / comb(deg, i)
    return out


@_jit
def condition_keys(
    q_key: np.ndarray,
    lengths: np.ndarray,
    free: np.ndarray,
    ratio: float,
    lo: np.ndarray,
    hi: np.ndarray,
    tips: np.ndarray,
    pinned: np.ndarray,
) -> None:
    """Fingertips ``tips`` (K, 2) [mm] of the key-frame angles ``q_key`` (K, 4) [rad], and
    ``pinned`` (K,): key frames whose fingertip Jacobian in the ``free`` joints has a
    singular-value ratio below ``ratio`` (as :func:`ocp_hand.ocp.conditioning._degenerate`),
    or whose angles the fingertip and the bounds ``lo``, ``hi`` (nj,) [rad] they sit on hold
    in place (as :func:`ocp_hand.ocp.conditioning.held_keyframes`, uncoupled)."""
    K = q_key.shape[0]
    nj = free.size
    sx = np.zeros(4)
    sy = np.zeros(4)
    jx = np.zeros(4)
    jy = np.zeros(4)
    nx = np.zeros(3)
    for k in range(K):
        a = 0.0
        for i in range(4):
            a += q_key[k, i]
            sx[i] = lengths[i] * np.sin(a)
            sy[i] = lengths[i] * np.cos(a)
        tips[k, 0] = sx[0] + sx[1] + sx[2] + sx[3]
        tips[k, 1] = sy[0] + sy[1] + sy[2] + sy[3]
        if nj < 2:
            pinned[k] = True
            continue
        accx, accy = 0.0, 0.0
        for i in range(3, -1, -1):  # joint i turns the links from i outward
            accx += sy[i]
            accy -= sx[i]
            jx[i] = accx
            jy[i] = accy
        aa, bb, cc = 0.0, 0.0, 0.0
        for j in range(nj):
            aa += jx[free[j]] * jx[free[j]]
            bb += jx[free[j]] * jy[free[j]]
            cc += jy[free[j]] * jy[free[j]]
        mid = 0.5 * (aa + cc)
        rad = sqrt(0.25 * (aa - cc) ** 2 + bb * bb)
        pinned[k] = sqrt(max(mid - rad, 0.0)) < ratio * sqrt(mid + rad)
        if pinned[k] or nj > 3:
            continue
        # held in place: two free joints, one on a bound; three, two on bounds that forbid
        # both ways along the direction nx the fingertip equality leaves
        if nj == 3:
            a0, a1, a2 = free[0], free[1], free[2]
            nx[0] = jx[a1] * jy[a2] - jx[a2] * jy[a1]
            nx[1] = jx[a2] * jy[a0] - jx[a0] * jy[a2]
            nx[2] = jx[a0] * jy[a1] - jx[a1] * jy[a0]
            norm = sqrt(nx[0] ** 2 + nx[1] ** 2 + nx[2] ** 2)
            if not norm > HELD_TOL * sqrt(aa * cc):  # |J0| |J1|: a singular Jacobian
                continue
            nx /= norm
        pos, neg = False, False
        for j in range(nj):
            q = q_key[k, free[j]]
            side = 1.0 if abs(q - hi[j]) <= ON_BOUND_RAD else 0.0
            if side == 0.0 and abs(q - lo[j]) <= ON_BOUND_RAD:
                side = -1.0
            if nj == 2:  # the fingertip equality alone holds the pose
                pos = pos or side != 0.0
                neg = pos
            else:
                pos = pos or side * nx[j] > HELD_TOL
                neg = neg or side * nx[j] < -HELD_TOL
        pinned[k] = pos and neg


@_jit
def _det3(a: np.ndarray, c0: int, c1: int, c2: int) -> float:
    """The determinant of the columns ``c0, c1, c2`` of ``a`` (3, n)."""
    return (
        a[0, c0] * (a[1, c1] * a[2, c2] - a[1, c2] * a[2, c1])
        - a[0, c1] * (a[1, c0] * a[2, c2] - a[1, c2] * a[2, c0])
        + a[0, c2] * (a[1, c0] * a[2, c1] - a[1, c1] * a[2, c0])
    )


@_jit
def condition_keys_3d(
    q_key: np.ndarray,
    finger: FingerArgs,
    ratio: float,
    lo: np.ndarray,
    hi: np.ndarray,
    tips: np.ndarray,
    pinned: np.ndarray,
) -> None:
    """:func:`condition_keys` for a finger of the 3D hand (uncoupled): fingertips ``tips``
    (K, D) in its equality's coordinates and ``pinned`` (K,) as
    :func:`ocp_hand.ocp.conditioning.condition` makes them (degenerate by the singular
    values of the Jacobian, from ``J J'``; held in place with ``nj`` = D or D + 1 free
    joints). A finger with more free joints whose key frames sit on enough bounds for the
    LP of :func:`~ocp_hand.ocp.conditioning._held_in_a_wider_null_space` is conditioned in
    Python, never here."""
    K = q_key.shape[0]
    nj = finger.free.size
    D = tips.shape[1]
    jac = np.zeros((D, nj))
    tip = np.zeros(D)
    nx = np.zeros(nj)
    G = np.zeros((D, D))
    work = tip_work(finger)
    for k in range(K):
        chain_tip_at(q_key[k], nj, finger, jac, tip, work)
        for a in range(D):
            tips[k, a] = tip[a]
        if nj < D:
            pinned[k] = True
            continue
        for a in range(D):
            for b in range(D):
                acc = 0.0
                for j in range(nj):
                    acc += jac[a, j] * jac[b, j]
                G[a, b] = acc
        w_min, w_max = sym_extremes(G, D)
        pinned[k] = sqrt(max(w_min, 0.0)) < ratio * sqrt(max(w_max, 0.0))
        if pinned[k] or nj > D + 1:
            continue
        if nj == D + 1:  # the direction the fingertip rows leave: signed minors
            prod = 1.0
            for a in range(D):
                r = 0.0
                for j in range(nj):
                    r += jac[a, j] ** 2
                prod *= sqrt(r)
            for c in range(nj):  # the minor without column c: columns c0 < c1 (< c2)
                c0 = 1 if c == 0 else 0
                c1 = c0 + 1 if c0 + 1 != c else c0 + 2
                c2 = c1 + 1 if c1 + 1 != c else c1 + 2
                if D == 2:
                    m = jac[0, c0] * jac[1, c1] - jac[0, c1] * jac[1, c0]
                else:
                    m = _det3(jac, c0, c1, c2)
                nx[c] = m if c % 2 == 0 else -m
            norm = 0.0
            for c in range(nj):
                norm += nx[c] ** 2
            norm = sqrt(norm)
            if not norm > HELD_TOL * prod:  # a singular Jacobian
                continue
            for c in range(nj):
                nx[c] /= norm
        pos, neg = False, False
        for j in range(nj):
            q = q_key[k, finger.free[j]]
            side = 1.0 if abs(q - hi[j]) <= ON_BOUND_RAD else 0.0
            if side == 0.0 and abs(q - lo[j]) <= ON_BOUND_RAD:
                side = -1.0
            if nj == D:  # the fingertip equality alone holds the pose
                pos = pos or side != 0.0
                neg = pos
            else:
                pos = pos or side * nx[j] > HELD_TOL
                neg = neg or side * nx[j] < -HELD_TOL
        pinned[k] = pos and neg


@_jit
def _sign(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@_jit
def _end_slope(h0: float, h1: float, s0: float, s1: float) -> float:
    """scipy's three-point end slope of a PCHIP, limited (see :func:`pchip_slopes`)."""
    e = ((2.0 * h0 + h1) * s0 - h0 * s1) / (h0 + h1)
    if _sign(e) != _sign(s0):
        return 0.0
    if _sign(s0) != _sign(s1) and abs(e) > 3.0 * abs(s0):
        return 3.0 * s0
    return e


@_jit
def pchip_slopes(x: np.ndarray, y: np.ndarray, d: np.ndarray) -> None:
    """PCHIP slopes ``d`` (K, m) at the knots ``x`` of ``y`` (K, m): the loops of
    :func:`ocp_hand.ocp.formulation.pchip_slopes` (Fritsch and Carlson, scipy's ends)."""
    K, m = y.shape
    for c in range(m):
        if K == 2:
            s = (y[1, c] - y[0, c]) / (x[1] - x[0])
            d[0, c] = s
            d[1, c] = s
            continue
        for k in range(1, K - 1):
            h0, h1 = x[k] - x[k - 1], x[k + 1] - x[k]
            m0, m1 = (y[k, c] - y[k - 1, c]) / h0, (y[k + 1, c] - y[k, c]) / h1
            if m0 * m1 > 0.0:
                w1, w2 = 2.0 * h1 + h0, h1 + 2.0 * h0
                d[k, c] = (w1 + w2) * m0 * m1 / (w1 * m1 + w2 * m0)
            else:
                d[k, c] = 0.0
        h0, h1 = x[1] - x[0], x[2] - x[1]
        d[0, c] = _end_slope(h0, h1, (y[1, c] - y[0, c]) / h0, (y[2, c] - y[1, c]) / h1)
        h0, h1 = x[K - 1] - x[K - 2], x[K - 2] - x[K - 3]
        d[K - 1, c] = _end_slope(
            h0, h1, (y[K - 1, c] - y[K - 2, c]) / h0, (y[K - 2, c] - y[K - 3, c]) / h1
        )


@_jit
def linear_term(
    q_glove: np.ndarray,
    slopes: np.ndarray,
    cross_band: np.ndarray,
    gram_band: np.ndarray,
    g: np.ndarray,
) -> float:
    """The objective's linear term ``g`` (n,) and its constant (returned) for the glove's
    angles ``q_glove`` (K, nj) [rad] and the reference's slopes, from the weighted reference
    bands ``cross_band`` (K, 3, 3, 2) and ``gram_band`` (K, 2, 3, 2) of every term (as
    :func:`ocp_hand.ocp.objective.linear_term`): linear in the clip."""
    K, nj = q_glove.shape
    B = 3 * nj
    g[:] = 0.0
    quad = 0.0
    for k in range(K):
        for t in range(3):
            kk = k + t - 1
            if kk < 0 or kk >= K:
                continue
            for j in range(nj):
                v0, v1 = q_glove[kk, j], slopes[kk, j]
                for d in range(3):
                    c0, c1 = cross_band[k, d, t, 0], cross_band[k, d, t, 1]
                    g[k * B + 3 * j + d] -= 2.0 * (c0 * v0 + c1 * v1)
                u0, u1 = q_glove[k, j], slopes[k, j]
                quad += u0 * (gram_band[k, 0, t, 0] * v0 + gram_band[k, 0, t, 1] * v1)
                quad += u1 * (gram_band[k, 1, t, 0] * v0 + gram_band[k, 1, t, 1] * v1)
    return quad


@_jit
def warm_start(
    z: np.ndarray,
    time_s: np.ndarray,
    q_clip: np.ndarray,
    pinned: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    prev_time_s: np.ndarray,
    prev_z: np.ndarray,
    prev_clip: np.ndarray,
    prev_int: np.ndarray,
    prev_tau: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The start ``z`` (the cold start on entry) moved onto the previous solution, and the
    previous working set carried over (as :func:`ocp_hand.ocp.start.start_point` and
    :func:`ocp_hand.ocp.start.carried_rows`).

    Knots whose time matches one of the previous solve's take its values, rates and
    accelerations, the values shifted by how much the glove's (clipped) angles moved
    (``q_clip``, ``prev_clip``: (K, nj) [rad]). Working rows shift with the knots; rows
    off the segments, and sign rows whose knot is no longer pinned on its bound, are left
    out. Returns the carried rows' (segment, joint, order, side) and tau.
    """
    K, nj = q_clip.shape
    B = 3 * nj
    Kp = prev_time_s.size
    shift = -1
    for k in range(K):
        j = np.searchsorted(prev_time_s, time_s[k])
        j = min(max(j, 0), Kp - 1)
        if abs(prev_time_s[j] - time_s[k]) > TIME_TOL_S:
            continue
        if shift < 0:
            shift = j - k
        for i in range(B):
            z[k * B + i] = prev_z[j * B + i]
        for c in range(nj):
            z[k * B + 3 * c] += q_clip[k, c] - prev_clip[j, c]
    m = prev_int.shape[0]
    keep = np.zeros(m, dtype=np.bool_)
    if shift < 0:
        return prev_int[:0].copy(), prev_tau[:0].copy()
    for r in range(m):
        seg = prev_int[r, 0] - shift
        if seg < 0 or seg >= K - 1:
            continue
        if prev_int[r, 2] >= SIGN_ROW:
            k = seg if prev_tau[r] <= 0.0 else seg + 1
            j = min(max(prev_int[r, 1], 0), nj - 1)
            side = prev_int[r, 3] if prev_tau[r] <= 0.0 else -prev_int[r, 3]
            lim = hi[j] if side > 0 else lo[j]
            if not (pinned[k] and abs(q_clip[k, j] - lim) <= 1e-12):
                continue
        keep[r] = True
    out_i = prev_int[keep].copy()
    out_i[:, 0] -= shift
    return out_i, prev_tau[keep].copy()


@_jit
def _glove_angles(
    q_key: np.ndarray, free: np.ndarray, lim: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The free joints' glove angles (K, nj) [rad], as given and clipped to the value
    bounds."""
    K = q_key.shape[0]
    nj = free.size
    q_glove = np.empty((K, nj))
    q_clip = np.empty((K, nj))
    for k in range(K):
        for j in range(nj):
            q_glove[k, j] = q_key[k, free[j]]
            q_clip[k, j] = min(max(q_glove[k, j], lim[0, 0, j]), lim[0, 1, j])
    return q_glove, q_clip


@_jit
def _key_rows(pinned: np.ndarray, q_clip: np.ndarray, tips: np.ndarray) -> KeyRows:
    """The key frames' equality rows: a pinned knot's value unknowns fixed at its clipped
    angles, every other knot's fingertip on its target."""
    K, nj = q_clip.shape
    B = 3 * nj
    n_pin = 0
    for k in range(K):
        n_pin += pinned[k]
    pin_index = np.empty(n_pin * nj, dtype=np.int64)
    pin_value = np.empty(n_pin * nj)
    tip_keys = np.empty(K - n_pin, dtype=np.int64)
    p, t = 0, 0
    for k in range(K):
        if pinned[k]:
            for j in range(nj):
                pin_index[p] = k * B + 3 * j
                pin_value[p] = q_clip[k, j]
                p += 1
        else:
            tip_keys[t] = k
            t += 1
    tip_target = np.empty((tip_keys.size, tips.shape[1]))
    for i in range(tip_keys.size):
        tip_target[i] = tips[tip_keys[i]]
    return KeyRows(pin_index, pin_value, tip_keys, tip_target, tips)


@_jit
def _start(
    time_s: np.ndarray,
    q_clip: np.ndarray,
    slopes: np.ndarray,
    pinned: np.ndarray,
    lim: np.ndarray,
    previous: PreviousArgs,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The SQP's start: cold, the clipped glove angles with the PCHIP's rates; warm (a
    previous solution of as many free joints), moved onto it with its working set
    (:func:`warm_start`). Returns the start and the warm rows and their places."""
    K, nj = q_clip.shape
    B = 3 * nj
    z0 = np.zeros(K * B)
    for k in range(K):
        for j in range(nj):
            z0[k * B + 3 * j] = q_clip[k, j]
            z0[k * B + 3 * j + 1] = slopes[k, j]
    warm_int = previous.rows[:0].copy()
    warm_tau = previous.tau[:0].copy()
    if previous.time_s.size > 0 and previous.glove.shape[1] == nj:
        prev_clip = np.empty_like(previous.glove)
        for k in range(previous.glove.shape[0]):
            for j in range(nj):
                prev_clip[k, j] = min(max(previous.glove[k, j], lim[0, 0, j]), lim[0, 1, j])
        warm_int, warm_tau = warm_start(
            z0,
            time_s,
            q_clip,
            pinned,
            lim[0, 0],
            lim[0, 1],
            previous.time_s,
            previous.z,
            prev_clip,
            previous.rows,
            previous.tau,
        )
    return z0, warm_int, warm_tau


@_jit
def solve_glove(
    time_s: np.ndarray,
    q_key: np.ndarray,
    given: bool,
    tips: np.ndarray,
    pinned: np.ndarray,
    finger: FingerArgs,
    bounds: BoundArgs,
    shape: ShapeArgs,
    previous: PreviousArgs,
    tables: SplineTables,
    ratio: float,
    max_iter: int,
    exact: bool,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float
]:
    """One finger from its key frames to its solution, warm from the previous one.

    Parameters
    ----------
    time_s, q_key : ndarray
        Key-frame times (K,) [s] and angles (K, n_joints) [rad].
    given : bool
        Whether ``tips`` (K, D) [mm] (the equality's coordinates) and ``pinned`` (K,) are
        given (conditioned in Python: coupled fingers, fingertip targets, the 3D hand); else
        they are filled here (the planar finger: D = 2).
    finger : FingerArgs
        The finger's kinematics.
    bounds : BoundArgs
        The joint bounds; their value bounds also clip the glove's angles.
    shape : ShapeArgs
        What the key-frame shape fixes: the Hessian's factor, value columns or blocks, and
        the quadrature bands of the objective's linear term and constant.
    previous : PreviousArgs
        The previous solution (empty times for a cold solve).
    tables : SplineTables
        The spline basis's constants.
    ratio : float
        Singular-value ratio below which a key frame is degenerate (pinned).
    max_iter : int
        SQP iteration cap.
    exact : bool
        The ``exact_touches`` option (see :func:`~.sqp.solve_finger`).

    Returns
    -------
    z, working_int, working_float, info_int, info_f
        As :func:`~.sqp.solve_finger`.
    slopes : ndarray, shape (K, nj)
        The reference's slopes (scaled time).
    g : ndarray, shape (n,)
        The objective's linear term.
    const : float
        The objective's constant.
    objective : float
        The objective at ``z``.
    """
    K = time_s.size
    nj = finger.free.size
    n = K * 3 * nj
    lim = bounds.table
    if not given and finger.axes.size > 0:
        condition_keys_3d(q_key, finger, ratio, lim[0, 0], lim[0, 1], tips, pinned)
    elif not given:
        condition_keys(
            q_key, finger.lengths, finger.free, ratio, lim[0, 0], lim[0, 1], tips, pinned
        )
    ts = time_s / TIME_SCALE_S
    h = ts[1:] - ts[:-1]
    q_glove, q_clip = _glove_angles(q_key, finger.free, lim)
    slopes = np.empty((K, nj))
    pchip_slopes(ts, q_glove, slopes)
    g = np.empty(n)
    const = linear_term(q_glove, slopes, shape.cross_band, shape.gram_band, g)
    keys = _key_rows(pinned, q_clip, tips)
    z0, warm_int, warm_tau = _start(time_s, q_clip, slopes, pinned, lim, previous)
    z, w_int, w_f, info_i, info_f = solve_finger(
        z0,
        g,
        shape.factor,
        shape.value_columns,
        shape.diagonal_blocks,
        shape.lower_blocks,
        keys,
        finger,
        h,
        pinned,
        bounds,
        tables,
        warm_int,
        warm_tau,
        max_iter,
        exact,
    )
    quad = _band_quadratic(shape.factor, z, np.zeros(n))  # z'Hz
    lin = 0.0
    for i in range(n):
        lin += g[i] * z[i]
    return z, w_int, w_f, info_i, info_f, slopes, g, const, 0.5 * quad + lin + const


@_jit
def solve_glove_flat(
    time_s: np.ndarray,
    q_key: np.ndarray,
    given: bool,
    tips: np.ndarray,
    pinned: np.ndarray,
    finger: tuple[
        np.ndarray,
        np.ndarray,
        np.ndarray,
        float,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
    ],
    bounds: tuple[np.ndarray, np.ndarray],
    shape: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    previous: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    tables: tuple[np.ndarray, np.ndarray],
    ratio: float,
    max_iter: int,
    exact: bool,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float
]:
    """:func:`solve_glove` called with plain tuples, the named ones made inside: numba's
    dispatcher types a named tuple's fields in Python and a plain tuple's in C (measured
    with ``min`` over 2,000 calls of the five-finger problem's warm solve: 7 against 3 us a
    call). What :func:`ocp_hand.ocp.compiled.run_kernel` calls."""
    return solve_glove(
        time_s,
        q_key,
        given,
        tips,
        pinned,
        FingerArgs(
            finger[0],
            finger[1],
            finger[2],
            finger[3],
            finger[4],
            finger[5],
            finger[6],
            finger[7],
            finger[8],
            finger[9],
            finger[10],
        ),
        BoundArgs(bounds[0], bounds[1]),
        ShapeArgs(shape[0], shape[1], shape[2], shape[3], shape[4], shape[5]),
        PreviousArgs(previous[0], previous[1], previous[2], previous[3], previous[4]),
        SplineTables(tables[0], tables[1]),
        ratio,
        max_iter,
        exact,
    )
