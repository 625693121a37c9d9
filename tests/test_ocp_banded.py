"""The banded LAPACK routines the fast solver calls (:mod:`ocp_hand.ocp.banded`) against
scipy's wrappers of the same routines, and the start-up helpers that stand in for numpy's
(Gauss-Legendre nodes, the median) against numpy's own."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import cholesky_banded, lapack

from ocp_hand.ocp import banded
from ocp_hand.ocp.spline import gauss_legendre
from ocp_hand.timegrid import median


def _band(rng: np.random.Generator, n: int, kl: int, ku: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.zeros((n, n))
    for i in range(n):
        lo, hi = max(0, i - kl), min(n, i + ku + 1)
        a[i, lo:hi] = rng.normal(size=hi - lo)
    ab = np.zeros((2 * kl + ku + 1, n))
    for j in range(n):
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            ab[kl + ku + i - j, j] = a[i, j]
    return a, ab


@pytest.mark.parametrize(("n", "kl", "ku"), [(1, 0, 0), (7, 2, 3), (60, 5, 7), (300, 20, 11)])
def test_banded_lu_equals_scipys(n, kl, ku):
    rng = np.random.default_rng(n)
    a, ab = _band(rng, n, kl, ku)
    lu, piv, info = banded.dgbtrf(ab, kl, ku)
    lu_s, piv_s, info_s = lapack.dgbtrf(ab, kl, ku)
    assert info == info_s == 0
    np.testing.assert_allclose(lu, lu_s, rtol=1e-13, atol=1e-13)
    b = rng.normal(size=n)
    x = banded.dgbtrs(lu, kl, ku, b, piv)
    np.testing.assert_allclose(a @ x, b, atol=1e-10 * max(1.0, float(np.abs(b).max())))
    np.testing.assert_allclose(x, lapack.dgbtrs(lu_s, kl, ku, b, piv_s)[0], rtol=1e-12)


def test_a_singular_band_matrix_says_so():
    _, ab = _band(np.random.default_rng(3), 9, 1, 1)
    ab[:, 4] = 0.0  # a zero column
    assert banded.dgbtrf(ab, 1, 1)[2] > 0


def test_banded_cholesky_equals_scipys_and_refuses_an_indefinite_matrix():
    rng = np.random.default_rng(5)
    n, kd = 40, 4
    m = rng.normal(size=(n, n))
    s = m @ m.T + n * np.eye(n)
    band = np.zeros((kd + 1, n))
    for j in range(n):
        for i in range(j, min(n, j + kd + 1)):
            band[i - j, j] = s[i, j]
    np.testing.assert_allclose(
        banded.cholesky_lower(band), cholesky_banded(band, lower=True), rtol=1e-13, atol=1e-13
    )
    band[0, 10] = -1.0
    with pytest.raises(np.linalg.LinAlgError):
        banded.cholesky_lower(band)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 16])
def test_gauss_legendre_is_numpys(n):
    x, w = gauss_legendre(n)
    x_np, w_np = np.polynomial.legendre.leggauss(n)
    np.testing.assert_allclose(x, x_np, atol=1e-14)
    np.testing.assert_allclose(w, w_np, atol=1e-14)


@pytest.mark.parametrize("n", [1, 2, 5, 6, 101])
def test_median_is_numpys(n):
    v = np.random.default_rng(n).normal(size=n)
    assert median(v) == float(np.median(v))
