"""The kernel's dual active-set QP (Goldfarb and Idnani 1983) in the space of the active
rows' multipliers: the Gram matrix's Cholesky factor, the primal point and the multipliers
of a working set, and the dual-feasible start from a warm one."""

from __future__ import annotations

from math import sqrt

import numpy as np

from ..tolerances import MULTIPLIER_TOL
from ._jit import _jit
from .linalg import _chol_solve, _delete
from .rows import CONVERGED, RHS, SINGULAR, XI, _gram, _gram_wide, _row_dot, _row_dot_wide


@_jit
def _factor(
    act: np.ndarray, na: int, ri: np.ndarray, rf: np.ndarray, cols: np.ndarray, L: np.ndarray
) -> bool:
    """Cholesky factor ``L`` (lower, in place) of the Gram matrix of the active rows;
    False when a row is dependent on the ones before it to working precision (its pivot
    below 1e-12 of its own diagonal: within about 1e-6 rad of their span)."""
    wide = ri.shape[1] > XI
    for i in range(na):
        for j in range(i + 1):
            if wide:
                L[i, j] = _gram_wide(ri, rf, act[i], act[j], cols)
            else:
                L[i, j] = _gram(ri, rf, act[i], act[j], cols)
    for j in range(na):
        own = L[j, j]
        d = own
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 1e-12 * own:
            return False
        d = sqrt(d)
        L[j, j] = d
        for i in range(j + 1, na):
            s = L[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    return True


@_jit
def _primal(
    act: np.ndarray,
    na: int,
    lam: np.ndarray,
    cols: np.ndarray,
    zu: np.ndarray,
    z: np.ndarray,
) -> None:
    """``z = zu - H^-1 A' lam`` over the active rows."""
    z[:] = zu
    for i in range(na):
        c = lam[i]
        if c != 0.0:
            row = act[i]
            for q in range(z.size):
                z[q] -= c * cols[row, q]


@_jit
def _multipliers(
    act: np.ndarray,
    na: int,
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    zu: np.ndarray,
    L: np.ndarray,
    lam: np.ndarray,
    z: np.ndarray,
    work: np.ndarray,
    work2: np.ndarray,
    passes: int = 2,
    fresh: bool = True,
) -> None:
    """The multipliers of the active rows as equalities, and ``z``: from ``lam = 0``
    (``fresh``) or the current ``lam``, ``passes`` times the residual of the active rows at
    ``z``, ``lam += M^-1`` residual, ``z = zu - H^-1 A' lam``. Two passes (one step of
    iterative refinement) make the rows hold to round-off."""
    if fresh:
        for i in range(na):
            lam[i] = 0.0
        z[:] = zu
    wide = ri.shape[1] > XI
    for _ in range(passes):
        for i in range(na):
            if wide:
                work[i] = _row_dot_wide(ri, rf, act[i], z) - rf[act[i], RHS]
            else:
                work[i] = _row_dot(ri, rf, act[i], z) - rf[act[i], RHS]
        _chol_solve(L, na, work, work2)
        for i in range(na):
            lam[i] += work2[i]
        _primal(act, na, lam, cols, zu, z)


@_jit
def _dual_start(
    act: np.ndarray,
    na: int,
    ne: int,
    ri: np.ndarray,
    rf: np.ndarray,
    cols: np.ndarray,
    zu: np.ndarray,
    L: np.ndarray,
    lam: np.ndarray,
    z: np.ndarray,
    work: np.ndarray,
    work2: np.ndarray,
    info_int: np.ndarray,
) -> tuple[int, int]:
    """A dual-feasible start: the active rows as equalities, the most negative inequality
    multiplier dropped until none is (all inequality rows dropped if they are dependent).
    Returns the active count and CONVERGED or SINGULAR."""
    info_int[2] += 1
    if not _factor(act, na, ri, rf, cols, L):
        if na == ne:
            return na, SINGULAR
        na = ne
        info_int[2] += 1
        if not _factor(act, na, ri, rf, cols, L):
            return na, SINGULAR
    while True:
        _multipliers(act, na, ri, rf, cols, zu, L, lam, z, work, work2)
        worst, where = -MULTIPLIER_TOL, -1
        for i in range(ne, na):
            if lam[i] < worst:
                worst, where = lam[i], i
        if where < 0:
            break
        info_int[2] += 1
        _delete(L, na, where)
        for i in range(where, na - 1):
            act[i] = act[i + 1]
        na -= 1
    for i in range(ne, na):
        lam[i] = max(lam[i], 0.0)
    return na, CONVERGED
