"""The fast solver through its compiled kernel (:mod:`ocp_hand.ocp.kernel`, numba).

What a key-frame shape fixes (the Hessian's banded Cholesky factor) is computed once per
shape and kept in a :class:`ShapeCache` that belongs to one solver object; what a solve
changes (glove angles, fingertip targets, the start, the working set) goes to the
kernel as arrays. numba is imported only when this path first runs.
"""

from __future__ import annotations

import importlib.util
import time
from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache
from types import ModuleType

import numpy as np
from scipy.linalg import LinAlgError, cholesky_banded

from .fast import FastStats
from .formulation import FingerFormulation, Rows
from .spline import _unit_coefficients

MAX_CONDITION = 1e8
"""Largest squared ratio of the Hessian's Cholesky pivots (a lower bound on its condition
number) this path takes: it works in the metric of ``H^-1``. Beyond it the numpy solver
runs (measured: about 1e4 with the default weights)."""

SHAPES_KEPT = 32
"""Key-frame shapes a solver object keeps the factor and value columns of."""


def numba_installed() -> bool:
    """Whether numba can be imported (without importing it)."""
    return importlib.util.find_spec("numba") is not None


@lru_cache(maxsize=1)
def _kernel() -> ModuleType:
    from . import kernel

    return kernel


@dataclass(frozen=True)
class ShapeData:
    """What one key-frame shape fixes: the Cholesky factor of the Hessian, banded (LAPACK's
    lower band storage, ``(bandwidth + 1, n)``), and the columns of ``H^-1`` of the knots'
    values (the fingertip and pinned rows are made of them)."""

    factor: np.ndarray
    value_columns: np.ndarray


class ShapeCache:
    """Per-shape data of one solver object, the most recent :data:`SHAPES_KEPT` shapes."""

    def __init__(self) -> None:
        self._data: OrderedDict[tuple[object, ...], ShapeData | None] = OrderedDict()

    def get(self, form: FingerFormulation) -> ShapeData | None:
        """The shape data of ``form``, or None when this path does not take it."""
        if form.K > _kernel().MAX_KNOTS:
            return None
        if form.options.weights[2] <= 0:
            # modes "tip" and "joint": no angle target, so H is nearly singular (measured:
            # the dual method then fails on one in four random grasps in mode "joint"),
            # and in mode "tip" the fingertip rows' curvature changes it every iteration
            return None
        key = (form.nj, form.options.weights, form.shape_key)
        if key in self._data:
            self._data.move_to_end(key)
            return self._data[key]
        low = form.H_rows >= form.H_cols
        r, c = form.H_rows[low], form.H_cols[low]
        band = np.zeros((int((r - c).max()) + 1, form.n))
        band[r - c, c] = form.H_vals[low]
        data: ShapeData | None
        try:
            factor = cholesky_banded(band, lower=True, check_finite=False)
            pivots = factor[0]
            data = None
            if (pivots.max() / pivots.min()) ** 2 <= MAX_CONDITION:
                data = ShapeData(factor, _kernel().value_columns(factor, form.K, form.nj))
        except LinAlgError:
            data = None
        self._data[key] = data
        if len(self._data) > SHAPES_KEPT:
            self._data.popitem(last=False)
        return data


@lru_cache(maxsize=1)
def _constants() -> tuple[np.ndarray, np.ndarray]:
    return _unit_coefficients().copy(), _kernel().bernstein_tables()


MESSAGES = {
    1: "stopped at the cap of {max_iter} SQP iterations",
    2: "fast solver failed: singular KKT matrix (dependent rows)",
    3: "fast solver failed: working set did not settle",
    4: "fast solver failed: the iterate is not finite",
    5: "bounds violated by {viol:.3g} rad at the end",
}


@dataclass
class CompiledResult:
    """A compiled solve: the unknowns, the working set, statistics and diagnostics."""

    z: np.ndarray
    working: Rows
    stats: FastStats
    objective: float
    keyframe_error_mm: float
    violation_rad: float


def solve_finger(
    form: FingerFormulation,
    shape: ShapeData,
    z0: np.ndarray,
    working: Rows,
    max_iter: int,
) -> CompiledResult:
    """One finger by the compiled kernel, from ``z0`` and the working set ``working``."""
    t0 = time.perf_counter()
    k = _kernel()
    unit, bern = _constants()
    z, w_int, w_f, info_i, info_f = k.solve_finger(
        np.ascontiguousarray(z0, dtype=float),
        shape.factor,
        shape.value_columns,
        form.g,
        form.pin_index,
        form.pin_value,
        form.tip_keys.astype(np.int64),
        np.ascontiguousarray(form.keys.tip_mm[form.tip_keys], dtype=float),
        np.ascontiguousarray(form.keys.tip_mm, dtype=float),
        np.asarray(form.finger.lengths_mm, dtype=float),
        form.fixed_q.astype(float),
        np.asarray(form.free, dtype=np.int64),
        np.nan if form.couple is None else float(form.couple),
        form.h,
        form.pinned,
        form.limit_table,
        form.orders_mask,
        unit,
        bern,
        np.ascontiguousarray(working.key[:, :4], dtype=np.int64),
        working.tau.astype(float),
        int(max_iter),
    )
    status = int(info_i[0])
    stats = FastStats(
        sqp_iterations=int(info_i[1]),
        qp_solves=int(info_i[2]),
        working_rows=int(w_int.shape[0]),
        converged=status == 0,
        tip_error_mm=float(info_f[0]),
        violation_rad=float(info_f[1]),
    )
    stats.message = (
        f"converged in {stats.sqp_iterations} SQP iterations, {stats.qp_solves} QP solves"
        if status == 0
        else MESSAGES[status].format(max_iter=max_iter, viol=info_f[1])
    )
    seg = w_int[:, k.SEG]
    rows = Rows(
        w_int[:, :6],
        w_f[:, :6],
        w_f[:, k.RHS],
        seg + 1,
        np.column_stack([w_int[:, k.SEG : k.SIDE + 1], np.zeros_like(seg)]),
        w_f[:, k.TAU],
    )
    objective = form.objective(z)
    stats.wall_s = time.perf_counter() - t0
    return CompiledResult(z, rows, stats, objective, float(info_f[2]), float(info_f[1]))
