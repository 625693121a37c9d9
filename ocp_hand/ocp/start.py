"""The numpy path's warm start: the previous solution's splines and working set moved
onto this solve's key frames (the compiled kernel does the same in
:func:`ocp_hand.ocp.kernel.warm_start`, and the tests hold the two equal)."""

from __future__ import annotations

import numpy as np

from ..timegrid import TIME_TOL_S
from .formulation import SIGN_ROW, FingerFormulation, Rows
from .solution import FingerSolution


def start_point(form: FingerFormulation, prev: FingerSolution | None) -> tuple[np.ndarray, Rows]:
    """Start point and working set: the previous solution's knots where their times are this
    solve's (shifted by how much the glove's angles moved), the cold start elsewhere."""
    cold = form.cold_start()
    if prev is None or prev.form.nj != form.nj:
        return cold, Rows.empty()
    old_t, new_t = prev.form.keys.time_s, form.keys.time_s
    same = old_t.size == new_t.size and np.array_equal(old_t, new_t)  # a re-solve
    if not same:
        j = np.clip(np.searchsorted(old_t, new_t), 0, old_t.size - 1)
        match = np.abs(old_t[j] - new_t) <= TIME_TOL_S
        if not match.any():
            return cold, Rows.empty()
    B = form.B
    q_cols = np.arange(B) % 3 == 0
    old = prev.z.reshape(prev.form.K, B)
    old_cold = prev.form.cold_start().reshape(prev.form.K, B)
    # the values move with the glove's angles; the rates and accelerations stay the old ones
    # (the PCHIP's rates of noisy angles jump, the optimum's do not)
    if same:
        z = old.copy()
        z[:, q_cols] += cold.reshape(form.K, B)[:, q_cols] - old_cold[:, q_cols]
        return z.ravel(), carried_rows(form, prev.working, 0)
    z = cold.reshape(form.K, B).copy()
    shifted = old[j[match]].copy()
    shifted[:, q_cols] += z[match][:, q_cols] - old_cold[j[match]][:, q_cols]
    z[match] = shifted
    # working rows: segments shift with the knots (a window drops its oldest key frames)
    shift = int(j[match][0] - np.flatnonzero(match)[0])
    return z.ravel(), carried_rows(form, prev.working, shift)


def carried_rows(form: FingerFormulation, rows: Rows, shift: int) -> Rows:
    """A previous working set on this solve's segments (``shift`` segments dropped at the
    start): rows off the knots are left out, and so is a sign row whose knot is no longer
    pinned on its bound (it holds only while the knot is)."""
    if not len(rows):
        return rows
    key = rows.key
    sign = key[:, 2] >= SIGN_ROW
    if shift == 0 and not sign.any() and key[:, 0].max() < form.K - 1:
        return rows
    key = key.copy()
    key[:, 0] -= shift
    ok = (key[:, 0] >= 0) & (key[:, 0] < form.K - 1)
    if sign.any():
        k = np.clip(np.where(rows.tau <= 0.0, key[:, 0], key[:, 0] + 1), 0, form.K - 1)
        j = np.clip(key[:, 1], 0, form.nj - 1)
        side = np.where(rows.tau <= 0.0, key[:, 3], -key[:, 3])
        lim = np.where(side > 0, form.hi[j], form.lo[j])
        on = form.pinned[k] & (
            np.abs(np.clip(form.q_glove[k, j], form.lo[j], form.hi[j]) - lim) <= 1e-12
        )
        ok &= ~sign | on
    return Rows(rows.idx[ok], rows.coef[ok], rows.rhs[ok], rows.stage[ok], key[ok], rows.tau[ok])


__all__ = ["carried_rows", "start_point"]
