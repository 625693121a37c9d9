"""A solved grasp: the splines of every finger, their diagnostics and the common record."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from ..model import Finger
from ..result import SolverResult
from .formulation import FingerFormulation, Rows
from .spline import _unit_coefficients
from .tolerances import ROUNDOFF_RAD

if TYPE_CHECKING:  # the object rows' module imports the solvers
    from ..objects.correct import MovedKeyFrames
    from .objects import ObjectRows, ObjectStats


class SplineArgs(NamedTuple):
    """A solution's splines as the compiled sampler takes them: unknowns, knots (scaled
    time) and segment lengths, the free joints, fixed joints' angles [rad], the coupling
    and the finger (its bounds)."""

    z: np.ndarray
    ts: np.ndarray
    h: np.ndarray
    free_index: np.ndarray
    fixed_q: np.ndarray
    couple: float | None
    finger: Finger


def sample_compiled(spline: SplineArgs, t_s: np.ndarray) -> np.ndarray:
    """Joint angles [deg] at times ``t_s`` [s], shape (n, n_joints), of ``spline`` by the
    compiled sampler (numba imported on first use: for solutions of the kernel, which has
    loaded it); round-off past a bound (up to :data:`ROUNDOFF_RAD`) put on it."""
    from . import kernel  # not at import: a one-shot command never loads numba

    z, ts, h, free_index, fixed_q, couple, finger = spline
    t = np.ascontiguousarray(np.atleast_1d(t_s), dtype=float)
    out = np.empty((t.size, finger.n_joints))
    pip, dip = finger.pip_dip or (2, 3)
    kernel.sample_degrees(
        np.ascontiguousarray(z, dtype=float),
        ts,
        h,
        t,
        free_index,
        np.asarray(fixed_q, dtype=float),
        np.nan if couple is None else float(couple),
        finger.lower_rad,
        finger.upper_rad,
        ROUNDOFF_RAD,
        _unit_coefficients(),
        out,
        pip,
        dip,
    )
    return out


@dataclass
class FingerSolution:
    """One finger's solved splines.

    Attributes
    ----------
    form : FingerFormulation
        The problem it solves (knots, bounds, the objective).
    z : ndarray
        The unknowns: value, rate and acceleration of every free joint at every knot.
    working : Rows
        The bound rows active at the solution (the next warm start's working set).
    solver : str
        ``fast`` or ``ipopt``.
    iterations : int
        SQP (fast) or IPOPT iterations.
    objective : float
        The formulation's objective at ``z``.
    keyframe_error_mm : float
        Largest fingertip distance to a key-frame target [mm].
    bound_violation_deg : float
        Largest violation of a joint bound anywhere on the splines [deg].
    fallback : str or None
        Why IPOPT took over from the fast solver, if it did.
    solve_s : float
        Solver time [s].
    qp_solves : int
        KKT factorisations of the fast solver.
    kernel : str
        How the fast solver ran: ``numba`` (the compiled kernel) or ``numpy``; empty
        when IPOPT answered.
    touches_settled : bool
        With the ``exact_touches`` option: whether the fast solver's bound rows settled on
        their touches (False when neither :data:`~ocp_hand.ocp.tolerances.MAX_MOVES` moves nor
        Newton's method, :func:`~ocp_hand.ocp.touches.settle`, put them there; the answer
        still meets the key frames and the bounds everywhere).
    windows : int
        Overlapping windows a long clip was solved in (:mod:`~ocp_hand.ocp.windows`; 1:
        the clip in one solve).
    object_rows : ObjectRows or None
        With objects in the problem: the object rows of the answer (none where the
        object-free answer kept out of every object; :mod:`~ocp_hand.ocp.objects`), for
        a comparison on the same rows (IPOPT's, :func:`~ocp_hand.ocp.objects.ipopt_once`);
        None without objects.
    object_stats : ObjectStats or None
        What the solve with the object rows did (``rounds == 0``: none was needed).
    """

    form: FingerFormulation
    z: np.ndarray
    working: Rows
    solver: str
    iterations: int
    objective: float
    keyframe_error_mm: float
    bound_violation_deg: float
    fallback: str | None = None
    solve_s: float = 0.0
    qp_solves: int = 0
    kernel: str = ""
    touches_settled: bool = True
    windows: int = 1
    object_rows: ObjectRows | None = None
    object_stats: ObjectStats | None = None

    def degrees(
        self, t_s: np.ndarray, basis: tuple[np.ndarray, np.ndarray] | None = None
    ) -> np.ndarray:
        """Joint angles [deg] at times ``t_s`` [s], shape (n, 4): the kernel's solutions by
        its compiled sampler (equal to 1e-11 deg), the others by :meth:`q_rad` (``basis``
        as there)."""
        if self.kernel == "numba":
            return self.degrees_compiled(np.atleast_1d(np.asarray(t_s, dtype=float)))
        return np.degrees(self.q_rad(t_s, basis))

    def spline_args(self) -> SplineArgs:
        """What the compiled sampler takes of this solution (:func:`sample_compiled`)."""
        f = self.form
        return SplineArgs(
            np.ascontiguousarray(self.z, dtype=float),
            f.ts,
            f.h,
            f.free_index,
            np.asarray(f.fixed_q, dtype=float),
            f.couple,
            f.finger,
        )

    def degrees_compiled(self, t_s: np.ndarray) -> np.ndarray:
        """``np.degrees(q_rad(t_s))`` by the compiled kernel (numba imported on first use:
        for solutions of the kernel, which has loaded it)."""
        return sample_compiled(self.spline_args(), t_s)

    def q_rad(
        self, t_s: np.ndarray, basis: tuple[np.ndarray, np.ndarray] | None = None
    ) -> np.ndarray:
        """Joint angles (cmc, mcp, pip, dip) [rad] at times ``t_s`` [s], shape (n, 4).

        ``basis`` is ``form.sample_basis(t_s)`` when the caller has it (fingers on the same
        knots share it). Values past a bound by round-off (up to :data:`ROUNDOFF_RAD`) are
        put on it; anything larger is left for the diagnostics to report.
        """
        s, r = self.form.sample_basis(t_s) if basis is None else basis
        q = self.form.full_angles(self.form.sample_on(self.z, s, r))
        lo, hi = self.form.finger.lower_rad, self.form.finger.upper_rad
        near = (q >= lo - ROUNDOFF_RAD) & (q <= hi + ROUNDOFF_RAD)
        return np.where(near, np.clip(q, lo, hi), q)


class PendingFinger(Protocol):
    """A finger's answer whose records are made only when asked for (the compiled
    kernel's :class:`~ocp_hand.ocp.compiled.KernelRun`): it samples, and warm-starts the
    next solve, as it is."""

    kernel: str

    def degrees(self, t_s: np.ndarray) -> np.ndarray: ...
    def solution(self) -> FingerSolution: ...
    def spline_args(self) -> SplineArgs: ...


class OcpSolution:
    """A solved grasp.

    Parameters
    ----------
    fingers : dict
        ``finger -> FingerSolution``, or a :class:`PendingFinger` whose records are made
        on first use of :attr:`fingers`.
    record : callable
        Makes the common record from the finished fingers (on first use of :attr:`result`).
    build_s : float
        Time spent building formulations for new key-frame shapes in this solve [s].
    fallbacks : int
        Fingers IPOPT answered after the fast solver failed.
    """

    def __init__(
        self,
        fingers: Mapping[str, FingerSolution | PendingFinger],
        record: Callable[[dict[str, FingerSolution]], SolverResult],
        build_s: float = 0.0,
        fallbacks: int = 0,
    ):
        self._parts = dict(fingers)
        self._finished: dict[str, FingerSolution] | None = None
        self._record = record
        self._result: SolverResult | None = None
        self.build_s = build_s
        self.fallbacks = fallbacks
        self.moved: MovedKeyFrames | None = None
        """With objects: the key frames as given and as moved out of them (set by the
        solver; what the next warm solve's correction reuses)."""

    @property
    def fingers(self) -> dict[str, FingerSolution]:
        """``finger -> FingerSolution`` (the pending ones finished on first use)."""
        if self._finished is None:
            self._finished = {
                n: p if isinstance(p, FingerSolution) else p.solution()
                for n, p in self._parts.items()
            }
            self._parts = dict(self._finished)
        return self._finished

    @property
    def result(self) -> SolverResult:
        """The common record: method, status, message, iterations, wall time, the largest
        key-frame fingertip error as the residual."""
        if self._result is None:
            self._result = self._record(self.fingers)
        return self._result

    def part(self, finger: str) -> FingerSolution | PendingFinger | None:
        """``finger``'s answer as it stands (finished or not): what a warm start takes."""
        return self._parts.get(finger)

    def sample(self, finger: str, t_s: np.ndarray) -> np.ndarray:
        """Joint angles [deg] of ``finger`` at times ``t_s`` [s], shape (len(t), 4):
        cmc, mcp, pip, dip; held at the end values outside the key frames. The kernel's
        solutions are sampled by its compiled sampler (equal to 1e-11 deg)."""
        return self._parts[finger].degrees(t_s)

    def sample_hand(self, t_s: np.ndarray) -> dict[str, np.ndarray]:
        """Every finger's joint angles [deg] at times ``t_s`` [s]: ``finger -> (len(t), 4)``
        as :meth:`sample` gives them, with where the times fall on the knots found once for
        the fingers that share their knots (a sliding window's do)."""
        t = np.asarray(t_s, dtype=float)
        out: dict[str, np.ndarray] = {}
        knots: np.ndarray | None = None
        basis: tuple[np.ndarray, np.ndarray] | None = None
        for name, f in self._parts.items():
            if not isinstance(f, FingerSolution):  # pending: the compiled sampler
                out[name] = f.degrees(t)
                continue
            if f.kernel != "numba" and (
                basis is None or knots is None or not np.array_equal(f.form.ts, knots)
            ):
                knots, basis = f.form.ts, f.form.sample_basis(t)
            out[name] = f.degrees(t, basis)  # the kernel's by its compiled sampler
        return out

    def point_sampler(
        self, columns: Sequence[Sequence[int]] | None = None
    ) -> Callable[[float], np.ndarray]:
        """``tau -> (n,)``: the fingers' angles [deg] at one time ``tau`` [s], one vector:
        per finger (in order) its ``columns`` (indices into its joints, the columns of
        :meth:`sample`; None: every joint), each call a fresh array: for a loop that samples
        the hand once a cycle. The kernel's solutions go straight to its compiled sampler
        (about 1.5 us a finger here); others through :meth:`sample`."""
        parts = list(self._parts.values())
        args = [p.spline_args() for p in parts]
        if columns is None:
            cols = [list(range(a.finger.n_joints)) for a in args]
        else:
            cols = [[int(j) for j in c] for c in columns]
            if len(cols) != len(args):
                raise ValueError(f"{len(cols)} column lists for {len(args)} fingers")
        if not all(p.kernel == "numba" for p in parts):
            names = list(self._parts)

            def generic(tau: float) -> np.ndarray:
                t = np.array([tau])
                return np.concatenate(
                    [self.sample(n, t)[0, c] for n, c in zip(names, cols, strict=True)]
                )

            return generic
        from . import kernel  # the kernel has loaded numba

        unit = _unit_coefficients()
        calls = []
        start = 0
        for a, c in zip(args, cols, strict=True):
            fg = a.finger
            couple = np.nan if a.couple is None else float(a.couple)
            pip, dip = fg.pip_dip or (2, 3)
            buf = np.empty((1, fg.n_joints))
            lo, hi = fg.lower_rad, fg.upper_rad
            # consecutive columns (the usual case) as a slice: a view, not a gather (and
            # checked in Python: numpy's calls cost more than this on a few columns)
            run = bool(c) and c == list(range(c[0], c[0] + len(c)))
            pick: slice | list[int] = slice(c[0], c[0] + len(c)) if run else c
            into = slice(start, start + len(c))
            start += len(c)
            spline = (a.z, a.ts, a.h, a.free_index, a.fixed_q, couple, lo, hi)
            calls.append((*spline, buf, pip, dip, pick, into))
        sample = kernel.sample_degrees
        t = np.empty(1)
        width = start

        def compiled(tau: float) -> np.ndarray:
            t[0] = tau
            out = np.empty(width)
            for z, ts, h, free, fixed, couple, lo, hi, buf, pip, dip, pick, into in calls:
                sample(z, ts, h, t, free, fixed, couple, lo, hi, ROUNDOFF_RAD, unit, buf, pip, dip)
                out[into] = buf[0, pick]
            return out

        return compiled

    def q_rad(self, finger: str, t_s: np.ndarray) -> np.ndarray:
        """Joint angles [rad] of ``finger`` at times ``t_s`` [s], shape (len(t), 4)."""
        return self.fingers[finger].q_rad(t_s)

    @property
    def objective(self) -> float:
        """Sum of the fingers' objectives."""
        return float(sum(f.objective for f in self.fingers.values()))

    @property
    def keyframe_error_mm(self) -> float:
        """Largest key-frame fingertip error over the fingers [mm]."""
        return float(max(f.keyframe_error_mm for f in self.fingers.values()))

    @property
    def bound_violation_deg(self) -> float:
        """Largest bound violation anywhere on any finger's splines [deg]."""
        return float(max(f.bound_violation_deg for f in self.fingers.values()))
