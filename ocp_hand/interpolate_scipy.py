"""The scipy interpolants of the registry (imported on first use: scipy is slow to import)."""

from __future__ import annotations

import numpy as np
from scipy import interpolate as si

from .interpolate import check_nodes


def _fit(kind: str, xk: np.ndarray, yk: np.ndarray, x: np.ndarray) -> np.ndarray:
    xs, ys = check_nodes(xk, yk)
    x = np.asarray(x, dtype=float)
    if xs.size < 3:
        return np.interp(x, xs, ys)
    f: si.CubicSpline | si.PchipInterpolator | si.Akima1DInterpolator
    if kind == "cubic-spline":
        f = si.CubicSpline(xs, ys)
    elif kind == "pchip":
        f = si.PchipInterpolator(xs, ys)
    else:
        f = si.Akima1DInterpolator(xs, ys)
    return np.asarray(f(x), dtype=float)


def cubic_spline(xk: np.ndarray, yk: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Cubic spline, not-a-knot (scipy ``CubicSpline``); linear for fewer than 3 nodes."""
    return _fit("cubic-spline", xk, yk, x)


def pchip(xk: np.ndarray, yk: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Monotone cubic Hermite (scipy ``PchipInterpolator``); linear for fewer than 3 nodes."""
    return _fit("pchip", xk, yk, x)


def akima(xk: np.ndarray, yk: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Akima spline (scipy ``Akima1DInterpolator``); linear for fewer than 3 nodes."""
    return _fit("akima", xk, yk, x)
