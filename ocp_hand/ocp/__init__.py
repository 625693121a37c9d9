"""The whole grasp as one trajectory optimisation: a reusable solver object.

::

    from ocp_hand import load_problem, read_keyframes
    from ocp_hand.ocp import build
    solver = build(load_problem("problems/paper_single_finger.toml"))   # its [ocp] options
    sol = solver.solve(read_keyframes("a.csv"))                         # cold
    sol = solver.solve(read_keyframes("b.csv"), warm_start=sol)         # warm
    sol.result                # the common record (SolverResult)
    sol.sample("index", t_s)  # (len(t_s), 4) angles [deg]: cmc, mcp, pip, dip

Each free joint is a quintic C2 spline with knots at the key frames
(:mod:`~ocp_hand.ocp.spline`); the problem of each finger is declared once
(:mod:`~ocp_hand.ocp.formulation`) after its key frames are conditioned
(:mod:`~ocp_hand.ocp.conditioning`), and solved by the structure-exploiting solver
(Gauss-Newton SQP, a dual active set over bound points: compiled by numba in
:mod:`~ocp_hand.ocp.kernel`, in the multiplier space for windows and grasps and stagewise
for long clips; banded KKT systems in numpy in :mod:`~ocp_hand.ocp.fast`; the ``kernel``
option) or by IPOPT on the same formulation
(:mod:`~ocp_hand.ocp.ipopt`), which also takes over when the fast solver fails (counted).
With ``exact_touches``, a solver's rows left near, not on, the touches of the bounds are
settled by Newton's method on the local reduction (:mod:`~ocp_hand.ocp.touches`).
The solution (:mod:`~ocp_hand.ocp.solution`) is exact anywhere in time. Fingers are
independent problems.

A sliding window (:meth:`OcpSolver.window`) takes one key frame in and the oldest out,
warm, for a live loop. Nothing is shared between solver objects: a solver keeps its
options and what each key-frame shape builds for the compiled kernel (the Hessian's
factor); the warm start is the solution you pass back.
"""

from __future__ import annotations

import sys
import time
import warnings
import weakref
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import casadi as ca
import numpy as np

from .. import interpolate, progress
from ..errors import InputError, OcpHandWarning, SolverError
from ..keyframes import FingerKeyFrames, KeyFrames, targets_at
from ..model import JOINTS, Finger
from ..options import OcpOptions
from ..problem import Problem
from ..result import CONVERGED, OPTIMISED, SolverResult
from ..timegrid import TIME_TOL_S
from ..trajectory import FingerTrajectory, MethodRun
from . import compiled, fast, ipopt, touches, windows
from .conditioning import condition
from .formulation import SIGN_ROW, FingerFormulation, FingerStatic, Rows, knot_spacing
from .solution import FingerSolution, OcpSolution, PendingFinger
from .tolerances import (
    ACTIVE_TOL,
    KEYFRAME_TOL_MM,
    SEAM_TOL,
    SETTLE_TIE,
    UNSETTLED_TIE,
    VIOLATION_TOL,
)

KERNEL_FIRST_KEYFRAMES = 256
"""With the ``kernel`` option ``auto``, a clip with a finger of more key frames than this
runs the compiled kernel from a solver object's first solve (numba's import, about 0.35 s,
is then less than the kernel saves: measured, a 30 s five-finger power-grasp stream, 372
key frames a finger, 3.9 s by the numpy path against 0.24 s by the kernel; an 11 s
CyberGlove repetition, 150, 34 against 9 ms)."""
_Solved = FingerSolution | compiled.KernelRun


@lru_cache(maxsize=1)
def available_solvers() -> tuple[str, ...]:
    """The solvers of the ``solver`` option this installation can run."""
    return ("auto", "fast", "ipopt") if ca.has_nlpsol("ipopt") else ("fast",)


class OcpSolver:
    """The trajectory optimisation of one problem, solved many times.

    Parameters
    ----------
    problem : Problem
        Hand, bounds and the ``[ocp]`` options.
    options : OcpOptions, optional
        Options instead of the problem's.
    """

    def __init__(self, problem: Problem, options: OcpOptions | None = None):
        self.problem = problem
        self.options = options if options is not None else problem.ocp
        if self.options.solver not in available_solvers():
            raise InputError(
                f"OCP solver {self.options.solver!r} is not available here; "
                f"available: {', '.join(available_solvers())}"
            )
        self._shapes = compiled.ShapeCache()
        self._static = {
            fg.name: FingerStatic.of(fg, self.options) for fg in self.problem.hand.fingers
        }
        self._solves = 0
        fingers = self.problem.hand.fingers
        n_groups = max(1, min(int(self.options.threads), len(fingers)))
        self._groups = [fingers[i::n_groups] for i in range(n_groups)]
        """The fingers each thread solves, every n-th: the calling thread the first group
        (the largest: the pool's thread starts later, woken; measured on the window bench,
        0.75-0.77 ms a key frame against 0.80-0.82 with the groups the other way round)."""
        self._pool: ThreadPoolExecutor | None = None
        self._compiled_checks = False
        """Whether this solve's touches are settled with the kernel's searches."""

    def _use_kernel(self, keyframes: KeyFrames) -> bool:
        """Whether this solve runs the compiled kernel (see the ``kernel`` option): with
        ``auto``, from a solver object's second solve on, or from its first when this
        process has loaded numba already or a finger has more than
        :data:`KERNEL_FIRST_KEYFRAMES` key frames (a one-shot command of a short clip never
        loads it: its import costs more than the kernel saves there)."""
        k = self.options.kernel
        if k == "auto":
            long = max(len(keyframes[f]) for f in self.problem.hand.names) > KERNEL_FIRST_KEYFRAMES
            first = self._solves > 0 or "numba" in sys.modules or long
            return first
        return k == "numba"

    # ------------------------------------------------------------------ solving
    def solve(
        self,
        keyframes: KeyFrames,
        warm_start: OcpSolution | None = None,
        *,
        track_times: np.ndarray | None = None,
    ) -> OcpSolution:
        """Solve for ``keyframes``; from ``warm_start`` (a previous solution) when given.

        Parameters
        ----------
        keyframes : KeyFrames
            Key frames of every finger of the problem.
        warm_start : OcpSolution, optional
            A previous solution: knots at the same times (or shifted, as in a sliding
            window) start from its splines and its working set.
        track_times : ndarray, optional
            Times [s] at which the fingertip tracks the paper's in-between path when
            ``w_track > 0`` (the output grid).

        Raises
        ------
        SolverError
            When neither solver reaches the key frames within the bounds.
        """
        t0 = time.perf_counter()
        use_kernel = self._use_kernel(keyframes)
        self._compiled_checks = use_kernel
        self._solves += 1

        def solve_group(group: Sequence[Finger]) -> list[tuple[str, _Solved, float]]:
            spacings: dict[int, tuple[np.ndarray, np.ndarray, bytes]] = {}
            """Knot spacing per key-frame time array (fingers often share one)."""
            out = []
            for fg in group:
                prev = warm_start.part(fg.name) if warm_start is not None else None
                try:
                    sol, built_s = self._solve_one(
                        fg, keyframes, prev, track_times, use_kernel, spacings
                    )
                except Exception as exc:
                    exc.add_note(f"finger {fg.name}")
                    raise
                out.append((fg.name, sol, built_s))
            return out

        done = self._solve_groups(solve_group)
        fingers = {name: done[name][0] for name in self.problem.hand.names}
        build_s = sum(b for _, b in done.values())
        fallbacks = sum(
            isinstance(sol, FingerSolution) and sol.fallback is not None for sol in fingers.values()
        )
        wall_s = time.perf_counter() - t0

        def record(done: dict[str, FingerSolution]) -> SolverResult:
            names = {f.solver for f in done.values()}
            msg = "; ".join(
                f"{n}: {f.solver}{f' ({f.kernel})' if f.kernel else ''}, {f.iterations} "
                "iterations"
                + (f" in {f.windows} windows" if f.windows > 1 else "")
                + (f" (fast solver failed: {f.fallback})" if f.fallback else "")
                for n, f in done.items()
            )
            return SolverResult(
                method="ocp/" + "+".join(sorted(names)),
                status=CONVERGED,
                message=msg,
                iterations=int(sum(f.iterations for f in done.values())),
                wall_time_s=wall_s,
                residual_mm=max(f.keyframe_error_mm for f in done.values()),
                extra={
                    "fallbacks_to_ipopt": fallbacks,
                    "qp_solves": int(sum(f.qp_solves for f in done.values())),
                    "compiled_kernel": sum(f.kernel == "numba" for f in done.values()),
                },
            )

        # the compiled kernel's answers stay raw until their records are asked for
        return OcpSolution(fingers, record, build_s, fallbacks)

    def _solve_groups(
        self, solve_group: Callable[[Sequence[Finger]], list[tuple[str, _Solved, float]]]
    ) -> dict[str, tuple[_Solved, float]]:
        """Each group of fingers by ``solve_group``, the first in this thread and the others
        on the solver's threads (the ``threads`` option) at once. Every group finishes
        before a failure is raised, and the failure raised is the one of the first finger
        that fails in the hand's order, as on one thread."""
        if len(self._groups) == 1:
            return {name: (sol, b) for name, sol, b in solve_group(self._groups[0])}
        if self._pool is None:
            self._pool = ThreadPoolExecutor(len(self._groups) - 1, thread_name_prefix="ocp-fingers")
            weakref.finalize(self, self._pool.shutdown, wait=False)
        others = [self._pool.submit(solve_group, g) for g in self._groups[1:]]
        parts, failures = [], []
        try:
            parts.append(solve_group(self._groups[0]))
        except Exception as exc:
            failures.append(exc)
        for f in others:
            try:
                parts.append(f.result())
            except Exception as exc:
                failures.append(exc)
        if failures:
            order = {name: i for i, name in enumerate(self.problem.hand.names)}
            raise min(failures, key=lambda e: order[_failed_finger(e)])
        return {name: (sol, b) for part in parts for name, sol, b in part}

    def _solve_one(
        self,
        fg: Finger,
        keyframes: KeyFrames,
        prev: FingerSolution | PendingFinger | None,
        track_times: np.ndarray | None,
        use_kernel: bool,
        spacings: dict[int, tuple[np.ndarray, np.ndarray, bytes]],
        whole: bool = False,
    ) -> tuple[FingerSolution | compiled.KernelRun, float]:
        """One finger: by the compiled kernel when this solve uses it and it takes the
        problem (its raw answer, :class:`~ocp_hand.ocp.compiled.KernelRun`, when it
        converges); else (or when it fails) the numpy path, then IPOPT; a long clip in
        windows (:meth:`_solve_windowed`) unless ``whole``. Returns the solution and the
        time spent building formulations and shapes [s]."""
        o = self.options
        static = self._static[fg.name]
        n_keys = len(keyframes[fg.name])
        if (
            not whole
            and 0 < o.long_clip_keyframes < n_keys
            and o.solver != "ipopt"
            and o.w_track <= 0
        ):
            return self._solve_windowed(fg, keyframes, use_kernel)
        form, spent, build_s = None, 0.0, 0.0
        if use_kernel and o.solver != "ipopt" and o.w_track <= 0:
            kf = keyframes[fg.name]
            tb = time.perf_counter()
            spacing = spacings.get(id(kf.time_s)) or knot_spacing(kf.time_s)
            spacings[id(kf.time_s)] = spacing
            shape = self._shapes.get(len(static.free), static.terms, spacing[2])
            build_s = time.perf_counter() - tb
            if shape is not None:
                # glove angles of an uncoupled finger are conditioned in the kernel
                plain = static.couple is None and kf.angles_deg is not None and kf.tip_mm is None
                keys = None if plain else condition(fg, keyframes, static.couple, static.free)
                warm = prev if isinstance(prev, (FingerSolution, compiled.KernelRun)) else None
                args = (fg, static, o, kf, shape, spacing, warm, keys)
                run = compiled.run_kernel(*args)
                if run.converged and run.keyframe_error_mm <= KEYFRAME_TOL_MM:
                    if run.settled:
                        return run, build_s
                    # rows near, not on, their touches: settled by Newton's method
                    near = run.finish()
                    st = near.stats
                    settled = self._settle(
                        near.form, near.z, near.working, "fast", st.sqp_iterations, run.wall_s
                    )
                    if settled is not None:
                        settled.kernel = "numba"
                        settled.qp_solves += st.qp_solves
                        return settled, build_s
                    return _unsettled(run, compiled.run_kernel(*args, exact=False)), build_s
                r = run.finish()
                form, spent = r.form, r.stats.wall_s  # the numpy path next, on its formulation
        tb = time.perf_counter()
        if form is None:
            keys = condition(fg, keyframes, static.couple, static.free)
            form = FingerFormulation(fg, keys, o, static)
        build_s += time.perf_counter() - tb
        done = prev if prev is None or isinstance(prev, FingerSolution) else prev.solution()
        z0, working = _start(form, done)
        return self._solve_finger(form, z0, working, keyframes, track_times, spent), build_s

    def _solve_windowed(
        self, fg: Finger, keyframes: KeyFrames, use_kernel: bool
    ) -> tuple[FingerSolution, float]:
        """A long clip of one finger in overlapping windows (:mod:`~ocp_hand.ocp.windows`),
        each warm from the one before, stitched and checked as a whole: where the stitched
        clip misses a key frame or breaks a bound (a window's answer that its margin did not
        make the clip's), the finger is solved whole, from it."""
        static = self._static[fg.name]
        raw = keyframes[fg.name]
        tb = time.perf_counter()
        keys = condition(fg, keyframes, static.couple, static.free)
        form = FingerFormulation(fg, keys, self.options, static)
        build_s = time.perf_counter() - tb
        plain = static.couple is None and raw.angles_deg is not None and raw.tip_mm is None
        parts: list[tuple[windows.Window, FingerSolution]] = []
        spacings: dict[int, tuple[np.ndarray, np.ndarray, bytes]] = {}
        prev: _Solved | None = None
        spans = windows.windows(form.K)
        for i, w in enumerate(spans):
            progress.report(f"OCP, {fg.name}, windows of a long clip", i, len(spans))
            part = windows.window_keyframes(fg.name, raw, None if plain else keys, w)
            sub = KeyFrames({fg.name: part}, keyframes.source)
            sol, built_s = self._solve_one(fg, sub, prev, None, use_kernel, spacings, whole=True)
            build_s += built_s
            parts.append((w, sol if isinstance(sol, FingerSolution) else sol.solution()))
            prev = sol
        z, rows, seam = windows.stitch(form, parts)
        done = [s for _, s in parts]
        err = float(form.keyframe_errors_mm(z).max())
        value_rad, viol = form.max_violations(z)
        if seam > SEAM_TOL or err > KEYFRAME_TOL_MM or viol > VIOLATION_TOL:
            warnings.warn(
                f"OCP, {fg.name}: the {len(parts)} windows of its long clip do not make one "
                f"(unknowns {seam:.3g} apart where they meet, key-frame error {err:.3g} mm, "
                f"bounds broken by {viol:.3g}); solved whole instead (slower)",
                OcpHandWarning,
                stacklevel=2,
            )
            return self._solve_finger(form, z, rows, keyframes, None), build_s
        fallbacks = [s.fallback for s in done if s.fallback]
        out = FingerSolution(
            form,
            z,
            rows,
            "ipopt" if any(s.solver == "ipopt" for s in done) else "fast",
            int(sum(s.iterations for s in done)),
            form.objective(z),
            err,
            float(np.degrees(value_rad)),
            fallback=fallbacks[0] if fallbacks else None,
            solve_s=float(sum(s.solve_s for s in done)),
            qp_solves=int(sum(s.qp_solves for s in done)),
            kernel=done[0].kernel if all(s.kernel == done[0].kernel for s in done) else "",
            touches_settled=all(s.touches_settled for s in done),
            windows=len(parts),
        )
        return out, build_s

    def _solve_finger(
        self,
        form: FingerFormulation,
        z0: np.ndarray,
        working: Rows,
        keyframes: KeyFrames,
        track_times: np.ndarray | None,
        spent_s: float = 0.0,
    ) -> FingerSolution:
        """The numpy path of the fast solver (``spent_s``: time the kernel spent first),
        then IPOPT when it fails or when the options ask for IPOPT."""
        o = self.options
        name = form.finger.name
        use_ipopt = o.solver == "ipopt" or o.w_track > 0
        fallback = None
        if not use_ipopt:
            z, w, st = fast.solve_finger(form, z0, working, o.max_iter)
            solve_s = spent_s + st.wall_s
            settled = None
            if st.converged and not st.touches_settled:
                settled = self._settle(form, z, w, "fast", st.sqp_iterations, solve_s)
            sol = settled or self._finish(form, z, w, "fast", st.sqp_iterations, solve_s)
            sol.kernel = "numpy"
            sol.qp_solves += st.qp_solves
            sol.touches_settled = st.touches_settled or settled is not None
            if st.converged and sol.keyframe_error_mm <= KEYFRAME_TOL_MM:
                return sol
            fallback = st.message or f"key-frame error {sol.keyframe_error_mm:.3g} mm"
            if o.solver == "fast":
                raise SolverError(f"OCP fast solver, {name}: {fallback}; no trajectory written")
        track = None
        if o.w_track > 0 and track_times is not None:
            kf = keyframes[name]
            t = np.asarray(track_times, dtype=float)
            t = t[(t > kf.time_s[0]) & (t < kf.time_s[-1])]
            path, _ = interpolate.paper_inbetween(kf.time_s, form.keys.tip_mm, t, o.interpolation)
            track = (t, path)
        # IPOPT alone starts where the warm start says; as the fast solver's fallback it
        # starts cold, at rest on the key frames (a point inside the bounds)
        start = z0 if (o.solver == "ipopt" and len(working)) else form.cold_start(rates=False)
        if fallback is not None:  # start clean: the failed attempt's rows can be degenerate
            working = Rows.empty()
        z, pts, sti = ipopt.solve_finger(form, start, working, track)
        if len(pts):  # the rows active at IPOPT's solution are the next warm working set
            pts = pts.take(np.abs(pts.apply(z) - pts.rhs) <= ACTIVE_TOL)
        # the exchange leaves each touch as a cluster of rows, each point's violation under
        # 1e-12 rad, and the answer up to 3e-6 deg from the touches' (tests' random grasps);
        # not with fingertip-path tracking, whose term the settling's objective lacks
        settled = None
        if sti.converged and o.exact_touches and track is None:
            settled = self._settle(form, z, pts, "ipopt", sti.iterations, sti.solve_s)
        broken = 0.0  # a settled answer's bounds, every order, were checked by the settling
        if settled is not None:
            sol, z = settled, settled.z
        elif sti.converged and np.all(np.isfinite(z)):
            # the last check: every bound order, by the search that gives the record's figure
            value_rad, broken = form.max_violations(z)
            sol = self._finish(form, z, pts, "ipopt", sti.iterations, sti.solve_s, value_rad)
        else:
            sol = self._finish(form, z, pts, "ipopt", sti.iterations, sti.solve_s)
        sol.fallback = fallback
        if broken > VIOLATION_TOL:
            sti.converged = False  # the last check: no answer breaks a bound unsaid
            sti.message = f"bounds violated by {broken:.3g} at the end"
        if not sti.converged or sol.keyframe_error_mm > KEYFRAME_TOL_MM:
            worst = float(form.keys.time_s[int(np.argmax(form.keyframe_errors_mm(z)))])
            raise SolverError(
                f"OCP solve failed ({sti.message}): largest key-frame fingertip error "
                f"{sol.keyframe_error_mm:.3g} mm ({name} at t={worst:g} s)"
                + self._rate_hint(form)
                + "; no trajectory written"
            )
        return sol

    def _finish(
        self,
        form: FingerFormulation,
        z: np.ndarray,
        working: Rows,
        solver: str,
        it: int,
        solve_s: float,
        violation_rad: float | None = None,
    ) -> FingerSolution:
        """The solution record (``violation_rad``: the value bounds' largest violation when
        the caller has searched for it already)."""
        if not np.all(np.isfinite(z)):
            return FingerSolution(
                form, z, working, solver, it, np.inf, np.inf, np.inf, solve_s=solve_s
            )
        err = form.keyframe_errors_mm(z)
        return FingerSolution(
            form,
            z,
            working,
            solver,
            it,
            form.objective(z),
            float(err.max()),
            float(
                np.degrees(form.max_violation_rad(z) if violation_rad is None else violation_rad)
            ),
            solve_s=solve_s,
        )

    def _settle(
        self,
        form: FingerFormulation,
        z: np.ndarray,
        working: Rows,
        solver: str,
        it: int,
        solve_s: float,
    ) -> FingerSolution | None:
        """A converged answer whose rows are near, not on, their touches, settled by Newton's
        method (:func:`~ocp_hand.ocp.touches.settle`); None when that fails or costs more
        than :data:`SETTLE_TIE` relative (the caller's answer then stands)."""
        t0 = time.perf_counter()
        if self._compiled_checks:
            done = touches.settle(form, z, working, compiled.touch_peaks, compiled.violations)
        else:
            done = touches.settle(form, z, working)
        if done is None:
            return None
        before = form.objective(z)
        if form.objective(done.z) > before + SETTLE_TIE * max(abs(before), 1e-12):
            return None
        solve_s += time.perf_counter() - t0
        sol = self._finish(form, done.z, done.working, solver, it, solve_s, done.violation_rad)
        sol.qp_solves = done.steps
        return sol

    def _rate_hint(self, form: FingerFormulation) -> str:
        """Which rate bound cannot be met between key frames, if one cannot."""
        o = self.options
        if o.max_velocity_deg_s is None:
            return ""
        dq = np.degrees(np.abs(np.diff(form.q_glove, axis=0)))
        dt = np.diff(form.keys.time_s)[:, None]
        need = dq / dt
        k, j = np.unravel_index(int(np.argmax(need)), need.shape)
        if need[k, j] <= o.max_velocity_deg_s:
            return ""
        joint = JOINTS[form.free[j]]
        t = form.keys.time_s
        return (
            f"; max_velocity_deg_s = {o.max_velocity_deg_s:g} cannot be met: {form.finger.name} "
            f"{joint} moves {dq[k, j]:.3g} deg between the key frames at {t[k]:g} s and "
            f"{t[k + 1]:g} s (at least {need[k, j]:.4g} deg/s)"
        )

    # ------------------------------------------------------------------ sliding window
    def window(self, size: int) -> SlidingWindow:
        """A sliding window over the last ``size`` key frames (see :class:`SlidingWindow`)."""
        return SlidingWindow(self, size)


def _failed_finger(exc: BaseException) -> str:
    """The finger a solve failed on (the note :meth:`OcpSolver.solve` adds)."""
    notes = [n for n in getattr(exc, "__notes__", ()) if n.startswith("finger ")]
    return notes[-1].removeprefix("finger ")


def _start(form: FingerFormulation, prev: FingerSolution | None) -> tuple[np.ndarray, Rows]:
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
        return z.ravel(), _carried_rows(form, prev.working, 0)
    z = cold.reshape(form.K, B).copy()
    shifted = old[j[match]].copy()
    shifted[:, q_cols] += z[match][:, q_cols] - old_cold[j[match]][:, q_cols]
    z[match] = shifted
    # working rows: segments shift with the knots (a window drops its oldest key frames)
    shift = int(j[match][0] - np.flatnonzero(match)[0])
    return z.ravel(), _carried_rows(form, prev.working, shift)


def _carried_rows(form: FingerFormulation, rows: Rows, shift: int) -> Rows:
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


class SlidingWindow:
    """The last ``size`` key frames, re-solved warm as each new one arrives.

    ``push`` appends one key frame (every finger's angles at one time), drops the oldest
    beyond ``size``, and solves warm from the previous window's solution: its knots
    keep their splines and the working set moves with them.

    Parameters
    ----------
    solver : OcpSolver
        The problem and options.
    size : int
        Key frames in the window (>= 2).
    """

    def __init__(self, solver: OcpSolver, size: int):
        if size < 2:
            raise InputError(f"a sliding window needs at least 2 key frames, got {size}")
        self.solver = solver
        self.size = int(size)
        self._times: list[float] = []
        self._angles: dict[str, list[Sequence[float]]] = {f: [] for f in solver.problem.hand.names}
        self.solution: OcpSolution | None = None
        self._keyframes: KeyFrames | None = None
        """The window's key frames, made once per push (a solve and its table read them)."""

    def push(
        self, time_s: float, angles_deg: Mapping[str, Sequence[float]], solve: bool = True
    ) -> OcpSolution | None:
        """Add a key frame: ``angles_deg[finger] = (cmc, mcp, pip, dip)`` [deg] at ``time_s``.

        Returns the window's solution once it holds two key frames (None before). With
        ``solve=False`` the key frame is only added (to catch up on several at once, then
        solve with the last); the returned solution is then the previous one.
        """
        if self._times and not time_s > self._times[-1]:
            raise InputError(f"key frame at {time_s:g} s is not after {self._times[-1]:g} s")
        self._keyframes = None
        self._times.append(float(time_s))
        for f in self._angles:
            self._angles[f].append(tuple(float(v) for v in angles_deg[f]))
        if len(self._times) > self.size:
            self._times.pop(0)
            for f in self._angles:
                self._angles[f].pop(0)
        if len(self._times) < 2:
            return None
        if not solve:
            return self.solution
        self.solution = self.solver.solve(self.keyframes, warm_start=self.solution)
        return self.solution

    @property
    def keyframes(self) -> KeyFrames:
        """The window's key frames."""
        if self._keyframes is None:
            t = np.array(self._times)
            self._keyframes = KeyFrames(
                {
                    f: FingerKeyFrames(f, t, np.array(a, dtype=float))
                    for f, a in self._angles.items()
                },
                "sliding window",
            )
        return self._keyframes


def _unsettled(run: compiled.KernelRun, plain: compiled.KernelRun) -> compiled.KernelRun:
    """With ``exact_touches``, a kernel answer whose rows did not settle on their touches in
    the moves allowed (:data:`~ocp_hand.ocp.tolerances.MAX_MOVES`, :data:`~ocp_hand.ocp.fast.
    STALL_AFTER`; ``run``) against the kernel's answer without the moves (``plain``):
    ``plain`` where its objective is lower by more than :data:`UNSETTLED_TIE` relative, else
    ``run``, said unsettled either way. The rows held
    near but not on their touches can cost more than the cluster of points the exchange
    leaves (measured, two of the tests' 200 random grasps: 2e-6 and 9e-9 relative more);
    where the two tie, the moved rows are the nearer to the touches (on two grasps, the
    objectives 5e-12 apart, ``plain`` 2e-6 deg from IPOPT's answer, ``run`` within 1e-6)."""
    ok = plain.converged and plain.keyframe_error_mm <= KEYFRAME_TOL_MM
    lower = plain.objective < run.objective - UNSETTLED_TIE * abs(run.objective)
    best = plain if ok and lower else run
    best.info_i[5] = 0  # what the answer says of its touches
    best.wall_s = run.wall_s + plain.wall_s
    return best


def build(problem: Problem, options: OcpOptions | None = None) -> OcpSolver:
    """The solver of a problem (options from its ``[ocp]`` table unless given)."""
    return OcpSolver(problem, options)


def run_ocp(
    problem: Problem,
    keyframes: KeyFrames,
    times: Mapping[str, np.ndarray],
    options: OcpOptions,
    grid: np.ndarray,
) -> MethodRun:
    """Method runner for the registry (``ocp``, ``ocp-joint``, ``ocp-tip``, ...)."""
    sol = OcpSolver(problem, options).solve(keyframes, track_times=grid)
    fingers = {}
    for fname in problem.hand.names:
        fg = problem.hand[fname]
        t = np.asarray(times[fname], dtype=float)
        fs = sol.fingers[fname]
        # the kernel's solutions by its compiled sampler (0.2 ms a finger less on a long clip)
        q = np.radians(fs.degrees(t)) if fs.kernel == "numba" else fs.q_rad(t)
        tips = fs.form.keys.tip_mm
        fingers[fname] = FingerTrajectory(fg, t, q, targets_at(keyframes[fname].time_s, tips, t))
    details = {
        "solvers": {n: f.solver for n, f in sol.fingers.items()},
        "iterations": {n: f.iterations for n, f in sol.fingers.items()},
        "objective": sol.objective,
        "max_bound_violation_deg": sol.bound_violation_deg,
        "pinned_keyframes": {n: int(f.form.pinned.sum()) for n, f in sol.fingers.items()},
        "keyframe_mode": options.keyframe_mode,
        "variables": int(sum(f.form.n for f in sol.fingers.values())),
        "fallbacks_to_ipopt": sol.fallbacks,
    }
    fallback = "; ".join(f"{n}: {f.fallback}" for n, f in sol.fingers.items() if f.fallback) or None
    return MethodRun(
        fingers,
        solver=sol.result,
        solve_time_s=float(sum(f.solve_s for f in sol.fingers.values())),
        build_time_s=sol.build_s,
        fallback=fallback,
        details=details,
        frame_status=OPTIMISED,
    )


__all__ = [
    "KEYFRAME_TOL_MM",
    "OcpSolution",
    "OcpSolver",
    "SlidingWindow",
    "available_solvers",
    "build",
    "run_ocp",
]
