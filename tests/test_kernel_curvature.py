"""The QP's low-rank curvature by the Woodbury identity (:mod:`ocp_hand.ocp.kernel.curvature`)
against numpy's dense solves."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")


def _banded(rng: np.random.Generator, n: int, bw: int) -> tuple[np.ndarray, np.ndarray]:
    """A random banded SPD matrix (n, n) of half-bandwidth ``bw`` and its Cholesky factor
    in LAPACK's lower band storage."""
    a = rng.normal(size=(n, n))
    h = a @ a.T
    h[np.abs(np.subtract.outer(np.arange(n), np.arange(n))) > bw] = 0.0
    h += (np.abs(h).sum(axis=1).max() + 1.0) * np.eye(n)  # diagonally dominant: SPD
    low = np.linalg.cholesky(h)
    lb = np.zeros((bw + 1, n))
    for d in range(bw + 1):
        lb[d, : n - d] = np.diagonal(low, -d)
    return h, lb


@pytest.mark.parametrize(("n", "bw", "m", "seed"), [(12, 2, 1, 0), (40, 5, 3, 1), (90, 11, 7, 2)])
def test_the_curved_columns_and_minimum_are_numpys(n, bw, m, seed):
    """``curve_columns`` gives ``(H + V'V)^-1 a`` from ``H^-1 a``, ``uncurve_columns``
    takes it back, and ``curved_minimum`` is the minimum of the objective with the term
    centred on the iterate, each as numpy's dense solves to 100 units of round-off times
    the condition number of ``H + V'V`` (``V`` large next to ``H``, as the tracked rows'
    terms are: here 1e3-2e4)."""
    from ocp_hand.ocp.kernel.curvature import (
        curve_columns,
        curved_minimum,
        no_curvature,
        uncurve_columns,
        woodbury,
    )

    rng = np.random.default_rng(seed)
    h, lb = _banded(rng, n, bw)
    v = rng.normal(size=(m, n)) * 10.0 * np.sqrt(np.diag(h).max())
    curv = woodbury(v.copy(), m, lb)
    a = rng.normal(size=(5, n))
    cols = np.linalg.solve(h, a.T).T.copy()
    base = cols.copy()
    curved = np.linalg.solve(h + v.T @ v, a.T).T
    curve_columns(cols, 1, 5, curv)
    tol = 100 * np.finfo(float).eps * np.linalg.cond(h + v.T @ v)
    scale = np.abs(base).max()
    np.testing.assert_allclose(cols[0], base[0], rtol=0, atol=0)  # outside lo .. hi: as it was
    np.testing.assert_allclose(cols[1:], curved[1:], rtol=0, atol=tol * scale)
    uncurve_columns(cols, 1, 5, curv)
    np.testing.assert_allclose(cols, base, rtol=0, atol=tol * scale)
    g, z = rng.normal(size=n), rng.normal(size=n)
    out = np.zeros(n)
    curved_minimum(-np.linalg.solve(h, g), z, curv, out)
    want = np.linalg.solve(h + v.T @ v, -g + v.T @ (v @ z))
    np.testing.assert_allclose(out, want, rtol=0, atol=tol * np.abs(want).max())
    flat = no_curvature(n)
    again = base.copy()
    curve_columns(again, 0, 5, flat)
    uncurve_columns(again, 0, 5, flat)
    np.testing.assert_array_equal(again, base)
