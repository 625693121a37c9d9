"""LAPACK's banded LU (``dgbtrf``, ``dgbtrs``) for the fast solver's KKT systems.

Where numpy ships its own OpenBLAS (the wheels on PyPI: ``numpy.libs/libscipy_openblas*``),
the routines are called there through LAPACKE (``ctypes``); elsewhere through
``scipy.linalg.lapack``, the same routines (and ``dpbtrf``, the banded Cholesky factor of
the compiled kernel's Hessian). The reason is start-up: ``import scipy.linalg``
costs a one-shot ``ocp-hand solve`` about 0.19 s on this project's machines (its array-API
layer imports ``numpy.testing``, ``numpy.f2py`` and more), half of the whole command on the
paper problem; the KKT factorisations themselves take microseconds. Measure with
``python -X importtime -c "import scipy.linalg"``; ``tests/test_ocp_banded.py`` holds the
two paths equal.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

COL_MAJOR = 102
"""LAPACKE's code for column-major (Fortran) storage."""


@dataclass(frozen=True)
class BandedLapack:
    """The three routines, from one library."""

    gbtrf: Callable[[np.ndarray, int, int], tuple[np.ndarray, np.ndarray, int]]
    gbtrs: Callable[[np.ndarray, int, int, np.ndarray, np.ndarray], np.ndarray]
    pbtrf: Callable[[np.ndarray], tuple[np.ndarray, int]]
    where: str
    """``"numpy's OpenBLAS"`` or ``"scipy"``."""


def _numpy_lapacke() -> BandedLapack | None:
    """The routines through LAPACKE in numpy's bundled OpenBLAS; None where numpy has none
    (another build: Accelerate, MKL, a distribution's own)."""
    libs = os.path.join(os.path.dirname(os.path.dirname(np.__file__)), "numpy.libs")
    for path in sorted(glob.glob(os.path.join(libs, "libscipy_openblas*"))):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for suffix, itype in (("64_", ctypes.c_int64), ("", ctypes.c_int32)):
            try:
                trf = getattr(lib, f"scipy_LAPACKE_dgbtrf{suffix}")
                trs = getattr(lib, f"scipy_LAPACKE_dgbtrs{suffix}")
                pbf = getattr(lib, f"scipy_LAPACKE_dpbtrf{suffix}")
            except AttributeError:
                continue
            return _bind(trf, trs, pbf, itype)
    return None


def _bind(trf: Any, trs: Any, pbf: Any, itype: Any) -> BandedLapack:
    dp = ctypes.POINTER(ctypes.c_double)
    ip = ctypes.POINTER(itype)
    trf.argtypes = [ctypes.c_int, itype, itype, itype, itype, dp, itype, ip]
    trs.argtypes = [
        ctypes.c_int, ctypes.c_char, itype, itype, itype, itype, dp, itype, ip, dp, itype
    ]  # fmt: skip
    pbf.argtypes = [ctypes.c_int, ctypes.c_char, itype, itype, dp, itype]
    trf.restype = trs.restype = pbf.restype = itype
    np_int = np.int64 if itype is ctypes.c_int64 else np.int32

    def gbtrf(ab: np.ndarray, kl: int, ku: int) -> tuple[np.ndarray, np.ndarray, int]:
        lu = np.array(ab, dtype=float, order="F", copy=True)
        ldab, n = lu.shape
        piv = np.zeros(n, dtype=np_int)
        info = trf(COL_MAJOR, n, n, kl, ku, lu.ctypes.data_as(dp), ldab, piv.ctypes.data_as(ip))
        return lu, piv, int(info)

    def gbtrs(lu: np.ndarray, kl: int, ku: int, b: np.ndarray, piv: np.ndarray) -> np.ndarray:
        x = np.array(b, dtype=float, order="F", copy=True)
        ldab, n = lu.shape
        info = trs(
            COL_MAJOR, b"N", n, kl, ku, 1, lu.ctypes.data_as(dp), ldab,
            piv.ctypes.data_as(ip), x.ctypes.data_as(dp), n,
        )  # fmt: skip
        if info != 0:
            raise ValueError(f"dgbtrs: argument {-int(info)} is invalid")
        return x

    def pbtrf(band: np.ndarray) -> tuple[np.ndarray, int]:
        c = np.array(band, dtype=float, order="F", copy=True)
        ldab, n = c.shape
        info = pbf(COL_MAJOR, b"L", n, ldab - 1, c.ctypes.data_as(dp), ldab)
        return c, int(info)

    return BandedLapack(gbtrf, gbtrs, pbtrf, "numpy's OpenBLAS")


def _scipy_lapack() -> BandedLapack:
    from scipy.linalg import lapack  # another numpy build: scipy's LAPACK

    def gbtrf(ab: np.ndarray, kl: int, ku: int) -> tuple[np.ndarray, np.ndarray, int]:
        lu, piv, info = lapack.dgbtrf(ab, kl, ku)
        return lu, piv, int(info)

    def gbtrs(lu: np.ndarray, kl: int, ku: int, b: np.ndarray, piv: np.ndarray) -> np.ndarray:
        x, _ = lapack.dgbtrs(lu, kl, ku, b, piv)
        return np.asarray(x)

    def pbtrf(band: np.ndarray) -> tuple[np.ndarray, int]:
        c, info = lapack.dpbtrf(band, lower=1)
        return c, int(info)

    return BandedLapack(gbtrf, gbtrs, pbtrf, "scipy")


@lru_cache(maxsize=1)
def routines() -> BandedLapack:
    """The banded routines from numpy's OpenBLAS where it has them, else from scipy."""
    return _numpy_lapacke() or _scipy_lapack()


def dgbtrf(ab: np.ndarray, kl: int, ku: int) -> tuple[np.ndarray, np.ndarray, int]:
    """LU of a band matrix in LAPACK's band storage ``ab`` (``2 kl + ku + 1`` rows, the
    factor's extra ``kl`` rows on top): ``(lu, pivots, info)``, ``info > 0`` where a pivot is
    exactly zero (as ``scipy.linalg.lapack.dgbtrf``)."""
    return routines().gbtrf(ab, kl, ku)


def dgbtrs(lu: np.ndarray, kl: int, ku: int, b: np.ndarray, piv: np.ndarray) -> np.ndarray:
    """The solution of ``A x = b`` from :func:`dgbtrf`'s factor (a new array)."""
    return routines().gbtrs(lu, kl, ku, b, piv)


def cholesky_lower(band: np.ndarray) -> np.ndarray:
    """The banded Cholesky factor of a symmetric positive definite matrix given by its lower
    band (``band[i - j, j] = A[i, j]``), in the same storage (as
    ``scipy.linalg.cholesky_banded(band, lower=True)``).

    Raises
    ------
    numpy.linalg.LinAlgError
        The matrix is not positive definite.
    """
    c, info = routines().pbtrf(band)
    if info != 0:
        raise np.linalg.LinAlgError(f"not positive definite (leading minor {info})")
    return c


__all__ = ["BandedLapack", "cholesky_lower", "dgbtrf", "dgbtrs", "routines"]
