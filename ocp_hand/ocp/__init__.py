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

With objects in the problem (:mod:`~ocp_hand.ocp.objects`), a solve first moves the key
frames out of them and onto the contacts (:mod:`ocp_hand.objects.correct`), then solves each
finger again with the object rows where its answer goes into an object or misses a contact;
a warm solve (the window's too) reuses the warm start's moves of key frames at the same
times with the same angles, and finds the object rows again.

A sliding window (:meth:`OcpSolver.window`) takes one key frame in and the oldest out,
warm, for a live loop. Nothing is shared between solver objects: a solver keeps its
options and what each key-frame shape builds for the compiled kernel (the Hessian's
factor); the warm start is the solution you pass back.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..keyframes import KeyFrames, targets_at
from ..options import OcpOptions
from ..problem import Problem
from ..result import OPTIMISED
from ..trajectory import FingerTrajectory, MethodRun
from .chain import available_solvers
from .sliding import SlidingWindow
from .solution import OcpSolution
from .solver import OcpSolver, build
from .tolerances import KEYFRAME_TOL_MM


def run_ocp(
    problem: Problem,
    keyframes: KeyFrames,
    times: Mapping[str, np.ndarray],
    options: OcpOptions,
    grid: np.ndarray,
) -> MethodRun:
    """Method runner for the registry (``ocp``, ``ocp-joint``, ``ocp-tip``, ...)."""
    sol = OcpSolver(problem, options).solve(keyframes, track_times=grid, keyframes_moved=True)
    fingers = {}
    object_solves: dict[str, dict[str, Any]] = {}
    for fname in problem.hand.names:
        fg = problem.hand[fname]
        t = np.asarray(times[fname], dtype=float)
        fs = sol.fingers[fname]
        # the kernel's solutions by its compiled sampler (0.2 ms a finger less on a long clip)
        q = np.radians(fs.degrees(t)) if fs.kernel == "numba" else fs.q_rad(t)
        st = fs.object_stats
        if st is not None and st.rounds:  # solved again with the object rows
            object_solves[fname] = {
                "solver": st.solver, "rows": st.rows, "pinned_contacts": st.pinned_contacts,
                "rounds": st.rounds,
                "iterations": st.iterations, "seconds": st.wall_s, "message": st.message,
            }  # fmt: skip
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
        **({"object_solves": object_solves} if problem.objects else {}),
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
