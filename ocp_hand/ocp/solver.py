"""The solver object: the trajectory optimisation of one problem, solved many times, each
finger down its fallback chain (:mod:`~ocp_hand.ocp.chain`)."""

from __future__ import annotations

import sys
import time
import warnings
import weakref
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from .. import interpolate, progress
from ..errors import InputError, OcpHandWarning, SolverError
from ..keyframes import KeyFrames
from ..model import JOINTS, Finger
from ..objects.correct import MovedKeyFrames, correct_keyframes
from ..options import OcpOptions
from ..problem import Problem
from ..result import CONVERGED, SolverResult
from . import compiled, fast, ipopt, touches, windows
from .chain import SOLVERS, available_solvers, fallback_chain
from .conditioning import condition
from .formulation import FingerFormulation, FingerStatic, Rows, knot_spacing
from .objects import KernelInputs, solve_with_objects
from .sliding import SlidingWindow
from .solution import FingerSolution, OcpSolution, PendingFinger
from .start import start_point
from .tolerances import (
    ACTIVE_TOL,
    KEYFRAME_TOL_MM,
    SEAM_TOL,
    SETTLE_KNOT_MOVE,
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
        self._steps: dict[str, Callable[[_Attempt], _Solved | None]] = {
            "kernel": self._by_kernel,
            "numpy": self._by_numpy,
            "ipopt": self._by_ipopt,
        }
        """The solvers of the chain, by name (:data:`~ocp_hand.ocp.chain.SOLVERS`)."""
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
        keyframes_moved: bool = False,
    ) -> OcpSolution:
        """Solve for ``keyframes``; from ``warm_start`` (a previous solution) when given.

        With objects in the problem, the key frames are first moved out of them and onto
        the contacts (:func:`~ocp_hand.objects.correct.correct_keyframes`; a key frame the
        warm start moved, at the same time with the same angles, as it moved it), and a
        finger whose answer goes into an object or misses a contact is solved again with
        the object rows (:func:`~ocp_hand.ocp.objects.solve_with_objects`).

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
        keyframes_moved : bool
            The key frames are moved out of the objects already (the method runner's,
            which moves them for every method): not checked again.

        Raises
        ------
        SolverError
            When neither solver reaches the key frames within the bounds, or no trajectory
            stays out of the objects.
        InputError
            A key frame that no pose within the bounds takes out of the objects.
        """
        t0 = time.perf_counter()
        moved = None
        if self.problem.objects and not keyframes_moved:
            moved = self._moved(keyframes, warm_start)
            keyframes = moved.moved
        use_kernel = self._use_kernel(keyframes)
        self._compiled_checks = use_kernel
        self._solves += 1
        chain = fallback_chain(self.options, use_kernel, self.problem.hand.dim)

        def solve_group(group: Sequence[Finger]) -> list[tuple[str, _Solved, float]]:
            spacings: dict[bytes, tuple[np.ndarray, np.ndarray, bytes]] = {}
            """Knot spacing per key-frame times (fingers often share them)."""
            out = []
            for fg in group:
                prev = warm_start.part(fg.name) if warm_start is not None else None
                try:
                    sol, built_s = self._solve_one(
                        fg, keyframes, prev, track_times, chain, spacings
                    )
                    if self.problem.objects:
                        sol = self._keep_out(fg, sol)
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
                    "fallback_chain": list(chain),
                    "fallbacks_to_ipopt": fallbacks,
                    "qp_solves": int(sum(f.qp_solves for f in done.values())),
                    "compiled_kernel": sum(f.kernel == "numba" for f in done.values()),
                },
            )

        # the compiled kernel's answers stay raw until their records are asked for
        out = OcpSolution(fingers, record, build_s, fallbacks)
        out.moved = moved
        return out

    def _moved(self, keyframes: KeyFrames, warm_start: OcpSolution | None) -> MovedKeyFrames:
        """The key frames moved out of the objects and onto the contacts, the warm start's
        moves reused."""
        p = self.problem
        known = warm_start.moved if warm_start is not None else None
        t0 = time.perf_counter()
        moved, report = correct_keyframes(p.hand, keyframes, p.objects, p.contacts,
                                          p.phalanx_radius_mm, known=known)  # fmt: skip
        return MovedKeyFrames(keyframes, moved, report, time.perf_counter() - t0)

    def _keep_out(self, fg: Finger, sol: _Solved) -> FingerSolution:
        """``sol`` solved again with the object rows where it goes into an object or
        misses a contact (:func:`~ocp_hand.ocp.objects.solve_with_objects`, from the
        object-free answer, which a warm solve starts from the warm start's answer); as it
        is, with no rows, where it does neither. The warm start's rows are not reused: the
        touches move with the key frames, and the answer would depend on where the old rows
        were, not only on the key frames (a window is a cold solve of its key frames to
        1e-6 deg, tested)."""
        done = sol if isinstance(sol, FingerSolution) else sol.solution()
        p = self.problem
        z, w, rows, st = solve_with_objects(done.form, done.z, done.working, p.objects,
                                            p.contacts, p.phalanx_radius_mm,
                                            kernel=self.kernel_inputs(done.form))  # fmt: skip
        if st.rounds and not st.converged:
            raise SolverError(f"OCP with objects, {fg.name}: {st.message}; no trajectory written")
        if not st.rounds:
            return replace(done, object_rows=rows, object_stats=st)
        again = self._finish(done.form, z, w, st.solver, done.iterations + st.iterations,
                             done.solve_s + st.wall_s, st.violation_rad,
                             st.keyframe_error_mm)  # fmt: skip
        return replace(again, kernel=done.kernel, qp_solves=done.qp_solves,
                       fallback=done.fallback, object_rows=rows, object_stats=st)  # fmt: skip

    def kernel_inputs(self, form: FingerFormulation) -> KernelInputs | None:
        """What the compiled kernel's object exchange takes of ``form``'s finger (its
        key-frame shape's factor and value columns, its kinematics and bounds), kept by
        this solver object; None where it takes no such shape, or with the ``kernel``
        option ``numpy``. The object rows' exchange runs there
        (:func:`~ocp_hand.ocp.objects.solve_with_objects`) whatever the option ``auto``
        says of the first solve: their distances load numba already."""
        if self.options.kernel == "numpy":
            return None
        static = self._static[form.finger.name]
        shape = self._shapes.get(len(static.free), static.terms, form.shape_key)
        if shape is None:
            return None
        finger, bounds = compiled._finger_args(static)
        return KernelInputs(shape, finger, bounds, compiled._spline_tables())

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
        chain: tuple[str, ...],
        spacings: dict[bytes, tuple[np.ndarray, np.ndarray, bytes]],
        whole: bool = False,
    ) -> tuple[FingerSolution | compiled.KernelRun, float]:
        """One finger down the fallback ``chain`` (:func:`~ocp_hand.ocp.chain.
        fallback_chain`); a long clip in windows (:meth:`_solve_windowed`) unless ``whole``
        or the chain's first solver takes it whole. Returns the solution (the compiled
        kernel's raw answer, :class:`~ocp_hand.ocp.compiled.KernelRun`, when it answers) and
        the time spent building formulations and shapes [s]."""
        n_keys = len(keyframes[fg.name])
        long_clip = 0 < self.options.long_clip_keyframes < n_keys
        if not whole and long_clip and SOLVERS[chain[0]].windows:
            return self._solve_windowed(fg, keyframes, chain)
        attempt = _Attempt(fg, keyframes, prev, track_times, spacings)
        return self._walk(attempt, chain), attempt.build_s

    def _walk(self, attempt: _Attempt, chain: tuple[str, ...]) -> _Solved:
        """The steps of ``chain`` in order until one answers; the last failure raised."""
        for name in chain:
            sol = self._steps[name](attempt)
            if sol is not None:
                return sol
        raise SolverError(
            f"OCP fast solver, {attempt.fg.name}: {attempt.fallback}; no trajectory written"
        )

    def _by_kernel(self, a: _Attempt) -> _Solved | None:
        """The compiled kernel: its raw answer when it converges (rows near, not on, their
        touches settled by Newton's method); None when it does not take this key-frame
        shape or fails (its formulation then handed on)."""
        fg, o = a.fg, self.options
        static = self._static[fg.name]
        kf = a.keyframes[fg.name]
        tb = time.perf_counter()
        key = kf.time_s.tobytes()  # fingers with the same key-frame times share one
        spacing = a.spacings.get(key) or knot_spacing(kf.time_s)
        a.spacings[key] = spacing
        shape = self._shapes.get(len(static.free), static.terms, spacing[2])
        a.build_s += time.perf_counter() - tb
        if shape is None:
            return None
        # glove angles of an uncoupled finger are conditioned in the kernel
        plain = (
            static.couple is None
            and kf.angles_deg is not None
            and kf.tip_mm is None
            and compiled.conditioned_in_kernel(fg, kf, static)
        )
        keys = None if plain else condition(fg, a.keyframes, static.couple, static.free)
        warm = a.prev if isinstance(a.prev, (FingerSolution, compiled.KernelRun)) else None
        args = (fg, static, o, kf, shape, spacing, warm, keys)
        run = compiled.run_kernel(*args)
        if run.converged and run.keyframe_error_mm <= KEYFRAME_TOL_MM:
            if run.settled:
                return run
            # rows near, not on, their touches: settled by Newton's method
            near = run.finish()
            st = near.stats
            settled = self._settle(
                near.form, near.z, near.working, "fast", st.sqp_iterations, run.wall_s
            )
            if settled is not None:
                settled.kernel = "numba"
                settled.qp_solves += st.qp_solves
                return settled
            return _unsettled(run, compiled.run_kernel(*args, exact=False))
        r = run.finish()
        a.form, a.spent_s = r.form, r.stats.wall_s  # the next step, on its formulation
        return None

    def _form(self, a: _Attempt) -> FingerFormulation:
        """The attempt's formulation (built on the first step that needs it)."""
        if a.form is None:
            tb = time.perf_counter()
            static = self._static[a.fg.name]
            keys = condition(a.fg, a.keyframes, static.couple, static.free)
            a.form = FingerFormulation(a.fg, keys, self.options, static)
            a.build_s += time.perf_counter() - tb
        return a.form

    def _start(self, a: _Attempt) -> tuple[np.ndarray, Rows]:
        """The attempt's start point and working set: given, or from the previous
        solution (:func:`~ocp_hand.ocp.start.start_point`)."""
        if a.start is None:
            prev = a.prev
            done = prev if prev is None or isinstance(prev, FingerSolution) else prev.solution()
            a.start = start_point(self._form(a), done)
        return a.start

    def _by_numpy(self, a: _Attempt) -> FingerSolution | None:
        """The numpy path of the fast solver (after the kernel's time, ``a.spent_s``); None
        when it fails, the reason in ``a.fallback``."""
        form = self._form(a)
        z0, working = self._start(a)
        z, w, st = fast.solve_finger(form, z0, working, self.options.max_iter)
        solve_s = a.spent_s + st.wall_s
        settled = None
        if st.converged and not st.touches_settled:
            settled = self._settle(form, z, w, "fast", st.sqp_iterations, solve_s)
        sol = settled or self._finish(form, z, w, "fast", st.sqp_iterations, solve_s)
        sol.kernel = "numpy"
        sol.qp_solves += st.qp_solves
        sol.touches_settled = st.touches_settled or settled is not None
        if st.converged and sol.keyframe_error_mm <= KEYFRAME_TOL_MM:
            return sol
        a.fallback = st.message or f"key-frame error {sol.keyframe_error_mm:.3g} mm"
        return None

    def _by_ipopt(self, a: _Attempt) -> FingerSolution:
        """IPOPT: alone, from the warm start; after the fast solver, cold (at rest on the
        key frames, a point inside the bounds) with no rows. Raises SolverError when it
        fails."""
        o = self.options
        form = self._form(a)
        z0, working = self._start(a)
        name = form.finger.name
        track = None
        if o.w_track > 0 and a.track_times is not None:
            kf = a.keyframes[name]
            t = np.asarray(a.track_times, dtype=float)
            t = t[(t > kf.time_s[0]) & (t < kf.time_s[-1])]
            path, _ = interpolate.paper_inbetween(kf.time_s, form.keys.tip_mm, t, o.interpolation)
            track = (t, path)
        start = z0 if (o.solver == "ipopt" and len(working)) else form.cold_start(rates=False)
        if a.fallback is not None:  # start clean: the failed attempt's rows can be degenerate
            working = Rows.empty()
        z, pts, sti = ipopt.solve_finger(form, start, working, track)
        if len(pts):  # the rows active at IPOPT's solution are the next warm working set
            pts = pts.take(np.abs(pts.apply(z) - pts.rhs) <= ACTIVE_TOL)
        # the exchange leaves each touch as a cluster of rows, each point's violation under
        # 1e-12 rad, and the answer up to 3e-6 deg from the touches' (tests' random grasps);
        # not with fingertip-path tracking, whose term the settling's objective lacks
        # (also where the exchange ran out of rounds next to the answer: the settling then
        # finishes it, and checks it as any)
        settled = None
        if (sti.converged or sti.near) and o.exact_touches and track is None:
            settled = self._settle(form, z, pts, "ipopt", sti.iterations, sti.solve_s)
            if settled is not None and not sti.converged:
                sti.converged = True
                sti.message += ", then its touches settled"
        broken = 0.0  # a settled answer's bounds, every order, were checked by the settling
        if settled is not None:
            sol, z = settled, settled.z
        elif sti.converged and np.all(np.isfinite(z)):
            # the last check: every bound order, by the search that gives the record's figure
            value_rad, broken = form.max_violations(z)
            sol = self._finish(form, z, pts, "ipopt", sti.iterations, sti.solve_s, value_rad)
        else:
            sol = self._finish(form, z, pts, "ipopt", sti.iterations, sti.solve_s)
        sol.fallback = a.fallback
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

    def _solve_windowed(
        self, fg: Finger, keyframes: KeyFrames, chain: tuple[str, ...]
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
        spacings: dict[bytes, tuple[np.ndarray, np.ndarray, bytes]] = {}
        prev: _Solved | None = None
        spans = windows.windows(form.K)
        for i, w in enumerate(spans):
            progress.report(f"OCP, {fg.name}, windows of a long clip", i, len(spans))
            part = windows.window_keyframes(fg.name, raw, None if plain else keys, w)
            sub = KeyFrames({fg.name: part}, keyframes.source)
            sol, built_s = self._solve_one(fg, sub, prev, None, chain, spacings, whole=True)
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
            walk = _Attempt(fg, keyframes, None, None, spacings, form=form, start=(z, rows))
            whole = self._walk(walk, tuple(n for n in chain if n != "kernel"))
            assert isinstance(whole, FingerSolution)  # not the kernel's raw answer
            return whole, build_s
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

    def _finish(
        self,
        form: FingerFormulation,
        z: np.ndarray,
        working: Rows,
        solver: str,
        it: int,
        solve_s: float,
        violation_rad: float | None = None,
        keyframe_error_mm: float | None = None,
    ) -> FingerSolution:
        """The solution record (``violation_rad``: the value bounds' largest violation [rad],
        ``keyframe_error_mm``: the largest fingertip error at the key frames [mm], when the
        caller has worked them out already: the compiled kernel's)."""
        if not np.all(np.isfinite(z)):
            return FingerSolution(
                form, z, working, solver, it, np.inf, np.inf, np.inf, solve_s=solve_s
            )
        if keyframe_error_mm is None:
            keyframe_error_mm = float(form.keyframe_errors_mm(z).max())
        return FingerSolution(
            form,
            z,
            working,
            solver,
            it,
            form.objective(z),
            keyframe_error_mm,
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
        if form.objective(done.z) > before + SETTLE_TIE * max(abs(before), 1e-12) and not (
            done.held_knots and float(np.abs(done.z - z).max()) <= SETTLE_KNOT_MOVE
        ):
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


@dataclass
class _Attempt:
    """One finger's walk down the fallback chain: what its steps hand on."""

    fg: Finger
    keyframes: KeyFrames
    prev: FingerSolution | PendingFinger | None
    track_times: np.ndarray | None
    spacings: dict[bytes, tuple[np.ndarray, np.ndarray, bytes]]
    form: FingerFormulation | None = None
    """The formulation, once a step has built it."""
    start: tuple[np.ndarray, Rows] | None = None
    """The start point and working set, once made (or given)."""
    spent_s: float = 0.0
    """Solver time [s] the steps before spent."""
    build_s: float = 0.0
    """Time [s] spent building formulations and shapes."""
    fallback: str | None = None
    """Why the fast solver handed over to IPOPT."""


def _failed_finger(exc: BaseException) -> str:
    """The finger a solve failed on (the note :meth:`OcpSolver.solve` adds)."""
    notes = [n for n in getattr(exc, "__notes__", ()) if n.startswith("finger ")]
    return notes[-1].removeprefix("finger ")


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


__all__ = ["KERNEL_FIRST_KEYFRAMES", "OcpSolver", "build"]
