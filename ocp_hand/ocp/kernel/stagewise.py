"""The stagewise view (long clips): the equality rows (fingertips linearised, pinned
knots) eliminated knot by knot by an orthonormal basis ``N`` of the directions each
knot's rows leave free; the reduced Hessian ``N'HN`` is block tridiagonal and factored
block by block, so a solve costs linear time in the clip."""

from __future__ import annotations

from math import sqrt
from typing import NamedTuple

import numpy as np

from ._jit import _jit
from .args import FingerArgs, KeyRows
from .kinematics import _tip, tip_work
from .rows import _scatter_row


class StageWork(NamedTuple):
    """The stagewise view's work space (every array empty in the multiplier view)."""

    Nb: np.ndarray
    """Each knot's basis of the directions its equality rows leave free (K, B, B)."""
    dims: np.ndarray
    """How many columns of each knot's basis are used (K,)."""
    xp: np.ndarray
    """A point on the equality rows (n,)."""
    Ld: np.ndarray
    """Diagonal blocks of the reduced Hessian's block Cholesky factor (K, B, B)."""
    Lo: np.ndarray
    """Its off-diagonal blocks (K - 1, B, B)."""
    wst: np.ndarray
    """Scratch (K, B)."""
    sbuf: np.ndarray
    """Scratch (n,)."""
    pin_val: np.ndarray
    """The pinned knots' values (K, nj) [rad]."""
    tip_of: np.ndarray
    """Each fingertip knot's index among the fingertip rows (K,)."""


@_jit
def stage_work(stagewise: bool, K: int, nj: int, keys: KeyRows) -> StageWork:
    """The work space of the stagewise view for ``K`` knots of ``nj`` free joints (empty
    when not ``stagewise``), the pinned values and fingertip rows filed by knot."""
    B = 3 * nj
    n = K * B
    Ks = K if stagewise else 0
    work = StageWork(
        np.zeros((Ks, B, B)),
        np.zeros(Ks, dtype=np.int64),
        np.zeros(n if stagewise else 0),
        np.zeros((Ks, B, B)),
        np.zeros((max(Ks - 1, 0), B, B)),
        np.zeros((Ks, B)),
        np.zeros(n if stagewise else 0),
        np.zeros((Ks, nj)),
        np.zeros(Ks, dtype=np.int64),
    )
    if stagewise:
        for i in range(keys.pin_index.size):
            u = keys.pin_index[i]
            work.pin_val[u // B, (u % B) // 3] = keys.pin_value[i]
        for t in range(keys.tip_keys.size):
            work.tip_of[keys.tip_keys[t]] = t
    return work


@_jit
def _stage_setup(
    z: np.ndarray,
    K: int,
    nj: int,
    pinned: np.ndarray,
    pin_val: np.ndarray,
    tip_of: np.ndarray,
    tip_target: np.ndarray,
    finger: FingerArgs,
    jac: np.ndarray,
    Nb: np.ndarray,
    dims: np.ndarray,
    xp: np.ndarray,
) -> None:
    """The stagewise view of a knot's equality rows (linearised at ``z``): an orthonormal
    basis ``Nb[k]`` (B, d_k) of the directions they leave free, ``dims[k] = d_k``, and a
    point ``xp`` on them (the fingertip rows' least-norm solution in the values, rates and
    accelerations zero; a pinned knot's values). The D fingertip rows (the equality's
    coordinates) are made orthonormal by Gram-Schmidt, ``J' = U R``."""
    B = 3 * nj
    D = tip_target.shape[1]
    xp[:] = 0.0
    Nb[:] = 0.0
    basis = np.zeros((nj, nj))
    Rm = np.zeros((D, D))
    b = np.zeros(D)
    w = np.zeros(D)
    tip = np.zeros(D)
    work = tip_work(finger)
    v = np.zeros(nj)
    for k in range(K):
        col = 0
        if pinned[k]:
            for j in range(nj):
                xp[k * B + 3 * j] = pin_val[k, j]
        else:
            t = tip_of[k]
            _tip(z, k, B, nj, finger, jac, tip, work)
            for a in range(D):
                b[a] = tip_target[t, a] - tip[a]
                for j in range(nj):
                    b[a] += jac[a, j] * z[k * B + 3 * j]
            for a in range(D):  # J' = U R (Gram-Schmidt on the rows)
                for j in range(nj):
                    v[j] = jac[a, j]
                for i in range(a):
                    d = 0.0
                    for j in range(nj):
                        d += basis[i, j] * jac[a, j]
                    Rm[i, a] = d
                    for j in range(nj):
                        v[j] -= d * basis[i, j]
                nv = 0.0
                for j in range(nj):
                    nv += v[j] ** 2
                nv = sqrt(nv)
                Rm[a, a] = nv
                for j in range(nj):
                    basis[a, j] = v[j] / nv
            for a in range(D):  # R' w = b, forward
                acc = b[a]
                for i in range(a):
                    acc -= Rm[i, a] * w[i]
                w[a] = acc / Rm[a, a]
            for j in range(nj):
                acc = 0.0
                for a in range(D):
                    acc += w[a] * basis[a, j]
                xp[k * B + 3 * j] = acc
            m = D
            for e in range(nj):
                if m == nj:
                    break
                for j in range(nj):
                    v[j] = 0.0
                v[e] = 1.0
                for _ in range(2):  # twice: orthogonal to round-off
                    for i in range(m):
                        d = 0.0
                        for j in range(nj):
                            d += basis[i, j] * v[j]
                        for j in range(nj):
                            v[j] -= d * basis[i, j]
                nv = 0.0
                for j in range(nj):
                    nv += v[j] ** 2
                if nv < 0.1:
                    continue
                nv = sqrt(nv)
                for j in range(nj):
                    basis[m, j] = v[j] / nv
                for j in range(nj):
                    Nb[k, 3 * j, col] = basis[m, j]
                col += 1
                m += 1
        for j in range(nj):
            Nb[k, 3 * j + 1, col] = 1.0
            Nb[k, 3 * j + 2, col + 1] = 1.0
            col += 2
        dims[k] = col


@_jit
def _block_times_basis(Hb: np.ndarray, Nk: np.ndarray, d: int, out: np.ndarray) -> None:
    """``out[:, :d] = Hb @ Nk[:, :d]``: a Hessian block times a knot's basis."""
    B = Hb.shape[0]
    for a in range(B):
        for c in range(d):
            acc = 0.0
            for b in range(B):
                acc += Hb[a, b] * Nk[b, c]
            out[a, c] = acc


@_jit
def _stage_factor(
    Hd: np.ndarray, Ho: np.ndarray, Nb: np.ndarray, dims: np.ndarray, Ld: np.ndarray, Lo: np.ndarray
) -> bool:
    """Block Cholesky factor of the reduced Hessian ``N'HN`` (block tridiagonal: ``H``
    couples a knot with its neighbours only): ``Ld[k]`` lower, ``Lo[k]`` the block of knot
    ``k + 1`` against knot ``k``. False when it is not positive definite."""
    K, B = Hd.shape[0], Hd.shape[1]
    T = np.zeros((B, Nb.shape[2]))
    for k in range(K):
        d = dims[k]
        _block_times_basis(Hd[k], Nb[k], d, T)
        for i in range(d):
            for c in range(i + 1):
                acc = 0.0
                for a in range(B):
                    acc += Nb[k, a, i] * T[a, c]
                if k > 0:
                    for q in range(dims[k - 1]):
                        acc -= Lo[k - 1, i, q] * Lo[k - 1, c, q]
                Ld[k, i, c] = acc
        for c in range(d):  # Cholesky of the block, in place
            v = Ld[k, c, c]
            for q in range(c):
                v -= Ld[k, c, q] ** 2
            if not v > 0.0:
                return False
            v = sqrt(v)
            Ld[k, c, c] = v
            for i in range(c + 1, d):
                acc = Ld[k, i, c]
                for q in range(c):
                    acc -= Ld[k, i, q] * Ld[k, c, q]
                Ld[k, i, c] = acc / v
        if k + 1 < K:
            d1 = dims[k + 1]
            _block_times_basis(Ho[k], Nb[k], d, T)
            for i in range(d1):
                for c in range(d):
                    acc = 0.0
                    for a in range(B):
                        acc += Nb[k + 1, a, i] * T[a, c]
                    Lo[k, i, c] = acc
                # Lo[k] = R_{k+1,k} Ld[k]^-T: forward substitution along the row
                for c in range(d):
                    acc = Lo[k, i, c]
                    for q in range(c):
                        acc -= Lo[k, i, q] * Ld[k, c, q]
                    Lo[k, i, c] = acc / Ld[k, c, c]
    return True


@_jit
def _stage_solve(
    Ld: np.ndarray,
    Lo: np.ndarray,
    Nb: np.ndarray,
    dims: np.ndarray,
    s: np.ndarray,
    out: np.ndarray,
    first: int,
    w: np.ndarray,
) -> None:
    """``out = N (N'HN)^-1 N' s`` (the step of the equality-constrained QP along ``s``);
    ``s`` is zero before knot ``first``. ``w`` (K, d) is work space."""
    K, B = Nb.shape[0], Nb.shape[1]
    for k in range(first):
        for c in range(dims[k]):
            w[k, c] = 0.0
    for k in range(first, K):
        d = dims[k]
        for c in range(d):
            acc = 0.0
            for a in range(B):
                acc += Nb[k, a, c] * s[k * B + a]
            if k > 0:
                for q in range(dims[k - 1]):
                    acc -= Lo[k - 1, c, q] * w[k - 1, q]
            for q in range(c):
                acc -= Ld[k, c, q] * w[k, q]
            w[k, c] = acc / Ld[k, c, c]
    for k in range(K - 1, -1, -1):
        d = dims[k]
        for c in range(d - 1, -1, -1):
            acc = w[k, c]
            if k + 1 < K:
                for q in range(dims[k + 1]):
                    acc -= Lo[k, q, c] * w[k + 1, q]
            for q in range(c + 1, d):
                acc -= Ld[k, q, c] * w[k, q]
            w[k, c] = acc / Ld[k, c, c]
        for a in range(B):
            acc = 0.0
            for c in range(d):
                acc += Nb[k, a, c] * w[k, c]
            out[k * B + a] = acc


@_jit
def _stage_hx(Hd: np.ndarray, Ho: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """``out = H x`` from the Hessian's blocks."""
    K, B = Hd.shape[0], Hd.shape[1]
    for k in range(K):
        for a in range(B):
            acc = 0.0
            for b in range(B):
                acc += Hd[k, a, b] * x[k * B + b]
            if k > 0:
                for b in range(B):
                    acc += Ho[k - 1, a, b] * x[(k - 1) * B + b]
            if k + 1 < K:
                for b in range(B):
                    acc += Ho[k, b, a] * x[(k + 1) * B + b]
            out[k * B + a] = acc


@_jit
def _stage_columns(
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    lo: int,
    hi: int,
    Ld: np.ndarray,
    Lo: np.ndarray,
    Nb: np.ndarray,
    dims: np.ndarray,
    w: np.ndarray,
    s: np.ndarray,
) -> None:
    """As :func:`_fill_columns` in the stagewise view: ``cols[r] = N (N'HN)^-1 N' a_r``."""
    B = Nb.shape[1]
    for r in range(lo, hi):
        first = _scatter_row(ri, rf, r, s)
        _stage_solve(Ld, Lo, Nb, dims, s, cols[r], first // B if first < s.size else 0, w)


@_jit
def stage_equalities(
    z: np.ndarray,
    g: np.ndarray,
    Hd: np.ndarray,
    Ho: np.ndarray,
    pinned: np.ndarray,
    keys: KeyRows,
    finger: FingerArgs,
    jac: np.ndarray,
    stage: StageWork,
    zu: np.ndarray,
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    n_rows: int,
) -> bool:
    """The equality rows linearised at ``z`` and eliminated: the QP's minimum on them
    (``zu``) and each candidate row's step on them (its column). False when the reduced
    Hessian is singular."""
    K = pinned.size
    nj = finger.free.size
    n = z.size
    st = stage
    _stage_setup(
        z,
        K,
        nj,
        pinned,
        st.pin_val,
        st.tip_of,
        keys.tip_target,
        finger,
        jac,
        st.Nb,
        st.dims,
        st.xp,
    )
    if not _stage_factor(Hd, Ho, st.Nb, st.dims, st.Ld, st.Lo):
        return False
    _stage_hx(Hd, Ho, st.xp, st.sbuf)
    for i in range(n):
        st.sbuf[i] = -(st.sbuf[i] + g[i])
    _stage_solve(st.Ld, st.Lo, st.Nb, st.dims, st.sbuf, zu, 0, st.wst)
    for i in range(n):
        zu[i] += st.xp[i]
    _stage_columns(ri, rf, cols, 0, n_rows, st.Ld, st.Lo, st.Nb, st.dims, st.wst, st.sbuf)
    return True
