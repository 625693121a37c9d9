"""The fast solver through its compiled kernel (:mod:`ocp_hand.ocp.kernel`, numba).

What a key-frame shape fixes (the Hessian's banded Cholesky factor, its value columns,
the quadrature of the objective's linear term) is computed once per shape and kept in a
:class:`ShapeCache` that belongs to one solver object. What a solve changes (the glove's
angles, the previous solution) goes to the kernel as arrays, and the kernel does the
rest in one call (:func:`ocp_hand.ocp.kernel.solve_glove`): conditioning, the objective's linear
term, the warm start, the SQP, the objective at the answer. numba is imported only when
this path first runs. numba is a required dependency: the fast solver's speed is the
kernel's (a one-shot solve of a short clip runs the numpy path, which does not import it).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property, lru_cache
from types import ModuleType
from typing import Any

import numpy as np
from numpy.linalg import LinAlgError

from ..keyframes import FingerKeyFrames
from ..model import Finger
from ..objects.scene import fingertips
from ..options import OcpOptions
from . import banded
from .conditioning import FingerKeys
from .fast import BOUNDS_LEFT_MESSAGE, MAX_ITER_MESSAGE, FastStats
from .formulation import FingerFormulation, FingerStatic, LinearTerm, Rows
from .objective import Weights, angle_weight, objective_shape
from .solution import FingerSolution, SplineArgs, sample_compiled
from .spline import _unit_coefficients
from .tolerances import (
    MAX_CONDITION,
    ON_BOUND_RAD,
    SINGULAR_RATIO,
    TOUCH_NEWTON,
    TOUCH_REACH,
    TOUCH_TAU_TOL,
)

SHAPES_KEPT = 32
"""Key-frame shapes a solver object keeps the factor and value columns of."""


@lru_cache(maxsize=1)
def _kernel() -> ModuleType:
    from . import kernel

    return kernel


def kernel_module() -> ModuleType:
    """The compiled kernel's module (numba imported on the first call)."""
    return _kernel()


@dataclass(frozen=True)
class ShapeData:
    """What one key-frame shape fixes: the Cholesky factor of the Hessian, banded (LAPACK's
    lower band storage, ``(bandwidth + 1, n)``), the columns of ``H^-1`` of the knots'
    values (the fingertip and pinned rows are made of them), and the quadrature matrices
    of the objective's linear term and constant, by bands (``cross_band``, ``gram_band``)."""

    factor: np.ndarray
    value_columns: np.ndarray
    cross_band: np.ndarray
    gram_band: np.ndarray
    diagonal_blocks: np.ndarray
    """For the kernel's stagewise view (clips longer than :data:`~ocp_hand.ocp.kernel.
    MAX_KNOTS`): the Hessian's blocks of each knot (K, B, B); empty otherwise."""
    lower_blocks: np.ndarray
    """The blocks of each knot against the one before (K - 1, B, B); empty otherwise."""

    @cached_property
    def kernel_args(self) -> Any:
        """All of it as the kernel takes it (the fields of :class:`~ocp_hand.ocp.kernel.args.
        ShapeArgs`, a plain tuple: see :func:`~ocp_hand.ocp.kernel.glove.solve_glove_flat`),
        made once."""
        return tuple(
            _kernel().ShapeArgs(
                self.factor,
                self.value_columns,
                self.diagonal_blocks,
                self.lower_blocks,
                self.cross_band,
                self.gram_band,
            )
        )


class ShapeCache:
    """Per-shape data of one solver object, the most recent :data:`SHAPES_KEPT` shapes."""

    def __init__(self) -> None:
        self._data: OrderedDict[tuple[object, ...], ShapeData | None] = OrderedDict()
        self._lock = threading.Lock()
        """One thread at a time (a solver's fingers may be solved on several)."""

    def get(self, nj: int, terms: Weights, shape_key: bytes) -> ShapeData | None:
        """The shape data of ``nj`` free joints, the objective's ``terms`` (:func:`~ocp_hand.
        ocp.objective.active_terms`) and knots spaced
        ``shape_key`` (:func:`~ocp_hand.ocp.formulation.knot_spacing`), or None when this
        path does not take it."""
        with self._lock:
            return self._get(nj, terms, shape_key)

    def _get(self, nj: int, terms: Weights, shape_key: bytes) -> ShapeData | None:
        key = (nj, terms, shape_key)
        if key in self._data:
            self._data.move_to_end(key)
            return self._data[key]
        K = len(shape_key) // 8 + 1
        if angle_weight(terms) <= 0:
            # modes "tip" and "joint": no angle target, so H is nearly singular (measured:
            # the dual method then fails on one in four random grasps in mode "joint"),
            # and in mode "tip" the fingertip rows' curvature changes it every iteration
            self._data[key] = None
            if len(self._data) > SHAPES_KEPT:
                self._data.popitem(last=False)
            return None
        shape = objective_shape(shape_key, nj, terms)
        low = shape.rows >= shape.cols
        r, c = shape.rows[low], shape.cols[low]
        n = K * 3 * nj
        band = np.zeros((int((r - c).max()) + 1, n))
        band[r - c, c] = shape.vals[low]
        data: ShapeData | None
        try:
            factor = banded.cholesky_lower(band)
            pivots = factor[0]
            data = None
            if (pivots.max() / pivots.min()) ** 2 <= MAX_CONDITION:
                B = 3 * nj
                if K > _kernel().MAX_KNOTS:  # the stagewise view: H by blocks
                    diag = np.zeros((K, B, B))
                    lower = np.zeros((K - 1, B, B))
                    kr, kc = shape.rows // B, shape.cols // B
                    same = kr == kc
                    diag[kr[same], shape.rows[same] % B, shape.cols[same] % B] = shape.vals[same]
                    below = kr == kc + 1
                    lower[kc[below], shape.rows[below] % B, shape.cols[below] % B] = shape.vals[
                        below
                    ]
                    columns = np.zeros((0, n))
                else:
                    diag = lower = np.zeros((0, B, B))
                    columns = _kernel().value_columns(factor, K, nj)
                data = ShapeData(
                    factor,
                    columns,
                    shape.cross_band,
                    shape.gram_band,
                    diag,
                    lower,
                )
        except LinAlgError:
            data = None
        self._data[key] = data
        if len(self._data) > SHAPES_KEPT:
            self._data.popitem(last=False)
        return data


@lru_cache(maxsize=1)
def _constants() -> tuple[np.ndarray, np.ndarray]:
    return _unit_coefficients().copy(), _kernel().bernstein_tables()


@lru_cache(maxsize=1)
def _spline_tables() -> Any:
    """The spline's constants as the kernel takes them, made once."""
    return tuple(_kernel().SplineTables(*_constants()))


_FINGER_ARGS: OrderedDict[int, tuple[FingerStatic, Any, Any]] = OrderedDict()
"""The kernel's finger and bound arguments of the latest finger statics, by identity."""
_FINGER_ARGS_KEPT = 256
_FINGER_ARGS_LOCK = threading.Lock()


def _finger_args(static: FingerStatic) -> tuple[Any, Any]:
    """``static`` as the kernel takes it (the fields of :class:`~ocp_hand.ocp.kernel.args.
    FingerArgs` and :class:`~ocp_hand.ocp.kernel.args.BoundArgs`, plain tuples), made once a
    finger static (a solver object makes one a finger)."""
    hit = _FINGER_ARGS.get(id(static))  # (a dict's get is atomic)
    if hit is not None and hit[0] is static:
        return hit[1], hit[2]
    with _FINGER_ARGS_LOCK:
        k = _kernel()
        finger = tuple(k.FingerArgs(*static.kernel_fields()))
        bounds = tuple(k.BoundArgs(static.limit_table, static.orders_mask))
        _FINGER_ARGS[id(static)] = (static, finger, bounds)
        if len(_FINGER_ARGS) > _FINGER_ARGS_KEPT:
            _FINGER_ARGS.popitem(last=False)
        return finger, bounds


def touch_peaks(
    form: FingerFormulation,
    z: np.ndarray,
    seg0: np.ndarray,
    joint: np.ndarray,
    order: np.ndarray,
    side: np.ndarray,
    tau0: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`~ocp_hand.ocp.formulation.FingerFormulation.touch_peaks` of ``form`` by the
    compiled kernel (:func:`~ocp_hand.ocp.kernel.touch_peaks`): the same peaks."""
    ints = (np.ascontiguousarray(a, dtype=np.int64) for a in (seg0, joint, order, side))
    return _kernel().touch_peaks(
        np.ascontiguousarray(z, dtype=float),
        form.ts,
        form.h,
        form.nj,
        *ints,
        np.ascontiguousarray(tau0, dtype=float),
        _constants()[0],
        TOUCH_NEWTON,
        1e-3 * TOUCH_TAU_TOL,
        TOUCH_REACH,
    )


def violations(form: FingerFormulation, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`~ocp_hand.ocp.formulation.FingerFormulation.violations` of ``form`` by the
    compiled kernel (:func:`~ocp_hand.ocp.kernel.violations`): the same points."""
    unit, bern = _constants()
    out = np.empty(((form.K - 1) * form.nj * 6, 6))
    n = _kernel().violations(
        np.ascontiguousarray(z, dtype=float),
        form.K,
        form.nj,
        form.h,
        np.ascontiguousarray(form.pinned, dtype=np.bool_),
        form.limit_table,
        form.orders_mask,
        unit,
        bern,
        out,
        False,
    )
    return out[:n, :4].astype(np.int64), out[:n, 4:6].copy()


MESSAGES = {
    1: MAX_ITER_MESSAGE,
    2: "fast solver failed: singular KKT matrix (dependent rows)",
    3: "fast solver failed: working set did not settle",
    4: "fast solver failed: the iterate is not finite",
    5: BOUNDS_LEFT_MESSAGE,
}

_NO_PREVIOUS = (np.zeros(0), np.zeros(0), np.zeros((0, 0)), np.zeros((0, 4), np.int64), np.zeros(0))


@dataclass
class CompiledResult:
    """A compiled solve: its formulation, the unknowns, the working set, statistics and
    diagnostics."""

    form: FingerFormulation
    z: np.ndarray
    working: Rows
    stats: FastStats
    objective: float
    keyframe_error_mm: float

    def solution(self) -> FingerSolution:
        """As the solver object's answer for the finger."""
        return FingerSolution(
            self.form,
            self.z,
            self.working,
            "fast",
            self.stats.sqp_iterations,
            self.objective,
            self.keyframe_error_mm,
            float(np.degrees(self.stats.violation_rad)),
            solve_s=self.stats.wall_s,
            qp_solves=self.stats.qp_solves,
            kernel="numba",
            touches_settled=self.stats.touches_settled,
        )


@dataclass
class KernelRun:
    """The compiled kernel's raw answer for one finger, before its records are made
    (:meth:`finish`): what a warm start (:meth:`warm_arrays`) and the sampler
    (:meth:`degrees`) need, at once. A live loop's window samples these and never makes
    the records (measured: 20-25 us a finger of Python, a third of a warm
    five-finger window solve)."""

    finger: Finger
    static: FingerStatic
    options: OcpOptions
    spacing: tuple[np.ndarray, np.ndarray, bytes]
    keys: FingerKeys | None
    """The key frames conditioned in Python (None: in the kernel)."""
    time_s: np.ndarray
    q_key: np.ndarray
    tips: np.ndarray
    pinned: np.ndarray
    z: np.ndarray
    w_int: np.ndarray
    w_f: np.ndarray
    info_i: np.ndarray
    info_f: np.ndarray
    slopes: np.ndarray
    g: np.ndarray
    const: float
    objective: float
    wall_s: float
    kernel: str = "numba"

    @property
    def converged(self) -> bool:
        """Whether the SQP converged."""
        return int(self.info_i[0]) == 0

    @property
    def keyframe_error_mm(self) -> float:
        """Largest fingertip distance to a key-frame target [mm]."""
        return float(self.info_f[2])

    @property
    def settled(self) -> bool:
        """Whether the working rows sit on their touches (always, without the
        ``exact_touches`` option)."""
        return int(self.info_i[5]) == 1

    def warm_arrays(self) -> tuple[np.ndarray, ...]:
        """What the kernel's next warm start takes (see :func:`previous_arrays`)."""
        k = _kernel()
        return (
            self.time_s,
            self.z,
            np.ascontiguousarray(self.q_key[:, self.static.free_index]),
            np.ascontiguousarray(self.w_int[:, k.SEG : k.SIDE + 1], dtype=np.int64),
            np.ascontiguousarray(self.w_f[:, k.TAU], dtype=float),
        )

    def spline_args(self) -> SplineArgs:
        """What the compiled sampler takes of this answer (:func:`sample_compiled`)."""
        st = self.static
        return SplineArgs(
            self.z,
            self.spacing[0],
            self.spacing[1],
            st.free_index,
            np.asarray(st.fixed_q, dtype=float),
            st.couple,
            self.finger,
        )

    def degrees(self, t_s: np.ndarray) -> np.ndarray:
        """Joint angles [deg] at times ``t_s`` [s], shape (n, 4), by the compiled sampler
        (what :meth:`FingerSolution.degrees` gives for the finished solution)."""
        return sample_compiled(self.spline_args(), t_s)

    def finish(self) -> CompiledResult:
        """The records: the formulation, the working set, the statistics."""
        k = _kernel()
        form = FingerFormulation(
            self.finger,
            self.keys
            if self.keys is not None
            else FingerKeys(
                self.time_s,
                self.q_key,
                self.tips if self.finger.dim == 2 else fingertips(self.finger, self.q_key),
                self.pinned,
            ),
            self.options,
            self.static,
            LinearTerm(self.slopes, self.g, self.const),
            self.spacing,
        )
        info_i, info_f, w_int, w_f = self.info_i, self.info_f, self.w_int, self.w_f
        status = int(info_i[0])
        stats = FastStats(
            sqp_iterations=int(info_i[1]),
            qp_solves=int(info_i[2]),
            working_rows=int(w_int.shape[0]),
            converged=status == 0,
            tip_error_mm=float(info_f[0]),
            violation_rad=float(info_f[1]),
            touches_settled=bool(info_i[5]),
        )
        stats.message = (
            f"converged in {stats.sqp_iterations} SQP iterations, {stats.qp_solves} QP solves"
            if status == 0
            else MESSAGES[status].format(max_iter=self.options.max_iter, viol=info_f[1])
        )
        key = np.zeros((w_int.shape[0], 5), dtype=np.int64)
        key[:, :4] = w_int[:, k.SEG : k.SIDE + 1]
        rows = Rows(
            w_int[:, :6], w_f[:, :6], w_f[:, k.RHS], w_int[:, k.SEG] + 1, key, w_f[:, k.TAU]
        )
        stats.wall_s = self.wall_s
        # the record's objective by the formulation's formula, as every other solver's: the
        # kernel's own (by the Hessian's factor) differs from it by rounding in the constant
        objective = form.objective(self.z)
        return CompiledResult(form, self.z, rows, stats, objective, float(info_f[2]))

    def solution(self) -> FingerSolution:
        """The finished :class:`~ocp_hand.ocp.solution.FingerSolution` (of a converged
        run)."""
        return self.finish().solution()


def previous_arrays(prev: FingerSolution | KernelRun) -> tuple[np.ndarray, ...]:
    """The previous solution as the kernel's warm start takes it: key-frame times [s],
    unknowns, the free joints' glove angles [rad], the working set's (segment, joint,
    order, side) and where in its segment each row sits."""
    if isinstance(prev, KernelRun):
        return prev.warm_arrays()
    w = prev.working
    return (
        prev.form.keys.time_s,
        prev.z,
        np.ascontiguousarray(prev.form.q_glove),
        np.ascontiguousarray(w.key[:, :4], dtype=np.int64),
        np.ascontiguousarray(w.tau, dtype=float),
    )


def conditioned_in_kernel(finger: Finger, kf: FingerKeyFrames, static: FingerStatic) -> bool:
    """Whether the kernel conditions this finger's glove angles itself (its
    ``condition_keys``): the planar finger, and a 3D finger unless it has more free joints
    than fingertip rows plus one and a key frame with enough angles on bounds for the held
    test's LP (:func:`~ocp_hand.ocp.conditioning._held_in_a_wider_null_space`, in Python)."""
    if finger.dim == 2:
        return True
    m = len(static.free) - finger.task_dim
    if m <= 1:
        return True
    q = kf.angles_rad(finger.fixed_deg, finger.rest_deg)[:, static.free_index]
    on = (np.abs(q - static.hi) <= ON_BOUND_RAD) | (np.abs(q - static.lo) <= ON_BOUND_RAD)
    return not bool((on.sum(axis=1) >= m + 1).any())


def run_kernel(
    finger: Finger,
    static: FingerStatic,
    options: OcpOptions,
    kf: FingerKeyFrames,
    shape: ShapeData,
    spacing: tuple[np.ndarray, np.ndarray, bytes],
    prev: FingerSolution | KernelRun | None,
    keys: FingerKeys | None = None,
    exact: bool | None = None,
) -> KernelRun:
    """One finger by the compiled kernel, from its key frames ``kf`` (knots ``spacing``:
    :func:`~ocp_hand.ocp.formulation.knot_spacing`) to its raw answer, warm from ``prev`` (a
    previous solution of this finger) when given.

    ``keys`` are the key frames conditioned in Python (:func:`~ocp_hand.ocp.conditioning.
    condition`), needed for coupled fingers and fingertip targets; glove angles of an
    uncoupled finger are conditioned in the kernel. ``exact`` overrides the
    ``exact_touches`` option.
    """
    t0 = time.perf_counter()
    k = _kernel()
    time_s = kf.time_s if keys is None else keys.time_s
    q_key = kf.angles_rad(finger.fixed_deg, finger.rest_deg) if keys is None else keys.q_rad
    K = time_s.size
    tips = (
        np.empty((K, finger.task_dim))
        if keys is None
        else np.ascontiguousarray(finger.task_targets(keys.tip_mm), dtype=float)
    )
    pinned = np.empty(K, dtype=bool) if keys is None else keys.pinned.copy()
    previous = _NO_PREVIOUS if prev is None else previous_arrays(prev)
    finger_args, bound_args = _finger_args(static)
    z, w_int, w_f, info_i, info_f, slopes, g, const, objective = k.solve_glove_flat(
        time_s,
        q_key,
        keys is not None,
        tips,
        pinned,
        finger_args,
        bound_args,
        shape.kernel_args,
        previous,
        _spline_tables(),
        SINGULAR_RATIO,
        int(options.max_iter),
        bool(options.exact_touches if exact is None else exact),
    )
    return KernelRun(
        finger,
        static,
        options,
        spacing,
        keys,
        time_s,
        q_key,
        tips,
        pinned,
        z,
        w_int,
        w_f,
        info_i,
        info_f,
        slopes,
        g,
        float(const),
        float(objective),
        time.perf_counter() - t0,
    )
