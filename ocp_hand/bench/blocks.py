"""The benchmark blocks (registered in :mod:`ocp_hand.bench`, imported when one runs)."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import replace
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from .. import ik
from ..errors import InputError
from ..keyframes import KeyFrames
from ..live.solver import live_options
from ..methods import PAPER_PIPELINES, solve
from ..ocp import build
from ..ocp.solution import OcpSolution
from ..options import OcpOptions
from ..problem import Problem, load_problem
from ..scoring import score_repetition, summarise
from ..sources import load_keyframes
from ..sources.cyberglove import X_FILE, load_repetitions
from ..synth import glove_noise, grasp_stream
from ..trajectory import (
    FORMATS,
    Trajectory,
    export_motion,
    format_names,
    read_trajectory,
    write_trajectory,
)
from . import BenchContext


def median_time(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    """Median wall time [s] of ``repeats`` calls, and the last result."""
    times = []
    out = None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def quiet_solve(*args: Any, **kwargs: Any) -> Trajectory:
    """:func:`ocp_hand.methods.solve` with its warnings left in the result only."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return solve(*args, **kwargs)


def bench_ik_paper(ctx: BenchContext) -> dict[str, Any]:
    """Every IK method in the ``linear+<ik>`` pipeline on the paper problem."""
    problem, kf, source = ctx.problem("paper_single_finger")
    rows: dict[str, Any] = {}
    for start in ("warm", "zero"):
        for name in ik.names():
            method = f"linear+{name}"
            reps = 1 if name in ("sd",) else ctx.repeats

            def run(method: str = method, start: str = start) -> Trajectory:
                return quiet_solve(problem, kf, method, options={"start": start})

            t, traj = median_time(run, reps)
            res = traj.result
            solved = [fr.solver for fr in res.fingers["index"].frames if fr.solver is not None]
            rows[f"{method}@{start}"] = {
                "method": method,
                "start": start,
                "status": res.status,
                "grasp_time_s": t,
                "time_per_frame_s": t / max(len(solved), 1),
                "frames": len(solved),
                "iterations_median": float(np.median([r.iterations for r in solved])),
                "iterations_max": int(max(r.iterations for r in solved)),
                "nfev_total": int(sum(r.nfev for r in solved)),
                "residual_mm_max": float(max(r.residual_mm for r in solved)),
                "residual_mm_median": float(np.median([r.residual_mm for r in solved])),
                "statuses": res.statuses,
                "roughness_deg": res.roughness_deg,
                "non_descent_steps": int(sum(r.extra.get("non_descent_steps", 0) for r in solved)),
            }
    base = rows["linear+sd@warm"]["grasp_time_s"]
    for r in rows.values():
        r["speedup_vs_linear_sd_warm"] = base / r["grasp_time_s"]
    return {
        "problem": problem.name,
        "problem_source": source,
        "frames_per_grasp": 24,
        "notes": (
            "roughness_deg: largest second difference of any joint angle between consecutive "
            "24 fps frames; residual: fingertip error to the interpolated target [mm]; "
            "status 'degraded': some frames did not converge (see statuses)"
        ),
        "results": rows,
    }


def dense_violation_deg(problem: Problem, sol: OcpSolution, keyframes: KeyFrames) -> float:
    """Largest bound violation on a dense resampling of the splines (50 points an interval)."""
    worst = 0.0
    for name in problem.hand.names:
        t = keyframes[name].time_s
        ts = np.unique(np.concatenate([np.linspace(a, b, 51) for a, b in pairwise(t)]))
        q = sol.fingers[name].form.full_angles(
            sol.fingers[name].form.sample(sol.fingers[name].z, ts)
        )
        fg = problem.hand[name]
        v = np.maximum(fg.lower_rad - q, 0) + np.maximum(q - fg.upper_rad, 0)
        worst = max(worst, float(np.degrees(v.max())))
    return worst


def _stats(values: list[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {
        "median": float(np.median(v)),
        "p90": float(np.percentile(v, 90)),
        "p99": float(np.percentile(v, 99)),
        "n": int(v.size),
    }


def _ocp_timings(
    problem: Problem,
    kf: KeyFrames,
    options: OcpOptions,
    resolves: int,
    seed: int = 0,
) -> dict[str, Any]:
    """Cold and warm solve times of one solver on noisy re-solves of one grasp.

    Cold: a new solver object and no warm start, so everything a new shape builds (the
    formulation, the kernel's per-shape factor and columns) is in the time; numba is loaded
    by then, so ``kernel = "auto"`` runs the kernel on that first solve (a one-shot CLI
    process, which never loads numba, runs the numpy path: ``cli_startup`` times it).
    Warm: the same key-frame times, new glove noise, from the previous solution; the warm
    solves run one after the other (the cold ones before them), as a live loop or a study
    re-solves. ``warm_after_a_cold_solve_s`` times each warm solve right after a cold one
    (other work in between: the caches are cold).
    """
    rng = np.random.default_rng(seed)
    sets = [glove_noise(kf, problem.hand, rng) for _ in range(resolves)]
    cold, warm, it_w, kf_err, viol, objective, fallbacks = [], [], [], [], [], [], 0
    builds: list[float] = []
    solver = build(problem, options)
    prev = solver.solve(kf)
    # the second solve loads the compiled kernel (option kernel "auto"): not timed; from
    # then on a new solver object's first solve runs it too (numba is loaded)
    prev = solver.solve(kf, warm_start=prev)
    colds = []
    for noisy in sets:
        t0 = time.perf_counter()
        s_c = build(problem, options).solve(noisy)
        cold.append(time.perf_counter() - t0)
        builds.append(s_c.build_s)
        colds.append(s_c)
    # a shape never seen in this process: the key-frame times stretched a little, so that
    # the objective's constant part (memoised per shape) is built too
    cold_new = []
    for i, noisy in enumerate(sets[:10]):
        stretched = KeyFrames(
            {
                n: replace(f, time_s=f.time_s * (1.0 + 1e-6 * (i + 1)))
                for n, f in noisy.fingers.items()
            },
            noisy.source,
        )
        t0 = time.perf_counter()
        build(problem, options).solve(stretched)
        cold_new.append(time.perf_counter() - t0)
    warms = []
    for noisy in sets:  # one after the other, as a live loop or a study re-solves
        t0 = time.perf_counter()
        s_w = solver.solve(noisy, warm_start=prev)
        warm.append(time.perf_counter() - t0)
        warms.append(s_w)
        prev = s_w
    interleaved = []  # each warm solve right after a cold one of another solver object
    for noisy in sets:
        build(problem, options).solve(noisy)
        t0 = time.perf_counter()
        prev = solver.solve(noisy, warm_start=prev)
        interleaved.append(time.perf_counter() - t0)
    for noisy, s_w, s_c in zip(sets, warms, colds, strict=True):
        it_w.append(s_w.result.iterations)
        fallbacks += s_w.fallbacks + s_c.fallbacks
        kf_err.append(max(s_w.keyframe_error_mm, s_c.keyframe_error_mm))
        viol.append(max(dense_violation_deg(problem, s_w, noisy), s_w.bound_violation_deg))
        objective.append(s_w.objective)
    return {
        "solver": options.solver,
        "variables": int(sum(f.form.n for f in prev.fingers.values())),
        "cold_s": _stats(cold),
        "cold_new_shape_s": _stats(cold_new),
        "build_for_new_shape_s": _stats(builds),
        "warm_s": _stats(warm),
        "warm_after_a_cold_solve_s": _stats(interleaved),
        "warm_iterations_median": float(np.median(it_w)),
        "fallbacks_to_ipopt": fallbacks,
        "max_keyframe_error_mm": float(max(kf_err)),
        "max_bound_violation_deg_dense": float(max(viol)),
        "objectives": objective,
        "sets": sets,
    }


def _compare(fast_rows: dict[str, Any], ipopt_rows: dict[str, Any]) -> dict[str, float]:
    n = min(len(ipopt_rows["objectives"]), len(fast_rows["objectives"]))
    rel = [
        (f - o) / abs(o)
        for f, o in zip(fast_rows["objectives"][:n], ipopt_rows["objectives"][:n], strict=True)
    ]
    return {
        "objective_fast_minus_ipopt_relative_max": float(max(rel)),
        "speedup_warm_vs_ipopt": ipopt_rows["warm_s"]["median"] / fast_rows["warm_s"]["median"],
    }


def _clean(rows: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in rows.items() if k not in ("objectives", "sets")}


def _fast_and_ipopt(
    problem: Problem, kf: KeyFrames, resolves: int, ipopt_resolves: int
) -> tuple[dict[str, Any], dict[str, Any], dict[str, float]]:
    fast_rows = _ocp_timings(problem, kf, replace(problem.ocp, solver="auto"), resolves)
    ipopt_rows = _ocp_timings(problem, kf, replace(problem.ocp, solver="ipopt"), ipopt_resolves)
    return fast_rows, ipopt_rows, _compare(fast_rows, ipopt_rows)


def bench_ocp_paper(ctx: BenchContext) -> dict[str, Any]:
    """OCP on the paper problem: fast and IPOPT on the same formulation, and the baselines."""
    problem, kf, source = ctx.problem("paper_single_finger")
    fast_rows, ipopt_rows, cmp = _fast_and_ipopt(problem, kf, 20 * ctx.repeats, 5)
    base: dict[str, dict[str, Any]] = {}
    for method in ("linear+sd", "linear+nlopt-slsqp"):

        def run(method: str = method) -> Trajectory:
            return quiet_solve(problem, kf, method)

        t, traj = median_time(run, 1 if method == "linear+sd" else ctx.repeats)
        base[method] = {
            "grasp_time_s": t,
            "status": traj.result.status,
            "statuses": traj.result.statuses,
        }
    warm, cold = fast_rows["warm_s"]["median"], fast_rows["cold_s"]["median"]
    cold_new = fast_rows["cold_new_shape_s"]["median"]
    return {
        "problem": problem.name,
        "problem_source": source,
        "warm_definition": "re-solve after 0.5 deg Gaussian glove noise on every key-frame angle "
        "(same times), from the previous solution, the warm solves one after the other; cold: "
        "a new solver object, no warm start; cold, new shape: also key-frame times never "
        "seen in the process (everything a shape builds)",
        "figures": {
            "warm_median_ms": 1e3 * warm,
            "cold_median_ms": 1e3 * cold,
            "cold_new_shape_median_ms": 1e3 * cold_new,
            "max_keyframe_error_mm": fast_rows["max_keyframe_error_mm"],
            "max_bound_violation_deg_dense": fast_rows["max_bound_violation_deg_dense"],
            **cmp,
            "speedup_warm_vs_linear_sd": base["linear+sd"]["grasp_time_s"] / warm,
        },
        "targets": {
            "warm_median_le_0.25ms": warm <= 0.25e-3,
            "cold_median_le_20ms": max(cold, cold_new) <= 20e-3,
            "keyframe_error_le_1e-6mm": fast_rows["max_keyframe_error_mm"] <= 1e-6,
            "bound_violation_le_1e-9deg": fast_rows["max_bound_violation_deg_dense"] <= 1e-9,
            "objective_le_ipopt_plus_1e-8_relative": cmp["objective_fast_minus_ipopt_relative_max"]
            <= 1e-8,
        },
        "fast": _clean(fast_rows),
        "ipopt": _clean(ipopt_rows),
        "baselines": base,
    }


def bench_ocp_full_hand(ctx: BenchContext) -> dict[str, Any]:
    """OCP on all five fingers, 1 s, sampled at 120 fps: fast against IPOPT, same run."""
    problem, kf, source = ctx.problem("full_hand_power_grasp")
    problem = replace(problem, fps=120.0)
    fast_rows, ipopt_rows, cmp = _fast_and_ipopt(problem, kf, 10 * ctx.repeats, 3)
    warm = fast_rows["warm_s"]["median"]
    t0 = time.perf_counter()
    sol = build(problem).solve(kf)
    sol.sample("index", np.arange(0, 0.96, 1 / 120.0))
    return {
        "problem": problem.name,
        "problem_source": source,
        "fps": 120.0,
        "note": "the output rate only sets where the splines are sampled; sampling one finger "
        f"at 120 fps took {1e3 * (time.perf_counter() - t0):.2f} ms with its solve",
        "figures": {"warm_median_ms": 1e3 * warm, **cmp},
        "targets": {
            "warm_median_le_2.5ms": warm <= 2.5e-3,
            "speedup_ge_50x_vs_ipopt": cmp["speedup_warm_vs_ipopt"] >= 50,
            "objective_le_ipopt_plus_1e-8_relative": cmp["objective_fast_minus_ipopt_relative_max"]
            <= 1e-8,
        },
        "fast": _clean(fast_rows),
        "ipopt": _clean(ipopt_rows),
    }


def bench_ocp_long(ctx: BenchContext) -> dict[str, Any]:
    """Four fingers of an 11 s CyberGlove repetition, out at 24 and at 1000 fps; and the
    five-finger power grasp streamed back and forth for 1 and 5 minutes (its joints on
    their bounds every pass), solved in windows (the default past 256 key frames a
    finger) and, for 1 minute, whole."""
    problem = _cyberglove_problem(ctx)
    if problem is None:
        return {"skipped": f"{ctx.data_dir} not present (--data DIR)"}
    rep = max(load_repetitions(ctx.data_dir), key=lambda r: r.time_s[-1] - r.time_s[0])
    kf = rep.keyframes(0.08, problem.hand.names, cmc_deg=problem.hand.fingers[0].cmc_deg)
    rows: dict[str, Any] = {}
    # the compiled kernel (what `auto` runs in a process that has loaded numba: a library
    # user's, the batch, the live loop), and the numpy path that a one-shot `ocp-hand solve`
    # runs (it does not load numba); explicit, so that the order of the blocks cannot matter
    for label, fps, kernel in (
        ("24 fps", 24.0, "numba"),
        ("1000 fps", 1000.0, "numba"),
        ("24 fps, numpy path (one-shot CLI)", 24.0, "numpy"),
    ):
        prob = replace(problem, fps=fps, ocp=replace(problem.ocp, kernel=kernel))
        rows[label] = _long_row(prob, kf, max(3, ctx.repeats))
    grasp, grasp_kf, _ = ctx.problem("full_hand_power_grasp")
    streams: dict[str, Any] = {}
    per_min: dict[str, float] = {}
    for label, seconds, whole, repeats in (
        ("1 min, in windows", 60.0, False, 3),
        ("5 min, in windows", 300.0, False, 3),
        ("1 min, whole", 60.0, True, 1),
    ):
        stream = grasp_stream(grasp_kf, grasp.hand, np.random.default_rng(5), seconds)
        ocp = replace(grasp.ocp, kernel="numba", long_clip_keyframes=0 if whole else 256)
        streams[label] = _long_row(replace(grasp, ocp=ocp), stream, repeats)
        per_min[label] = streams[label]["wall_s"]["median"] / (seconds / 60.0)
    return {
        "repetition": rep.label,
        "duration_s": float(rep.time_s[-1] - rep.time_s[0]),
        "keyframes_per_finger": len(kf["index"]),
        "results": rows,
        "streams": streams,
        "stream_seconds_per_minute": per_min,
        "targets": {
            "le_10ms_at_24fps": rows["24 fps"]["wall_s"]["median"] <= 10e-3,
            "le_50ms_at_1000fps": rows["1000 fps"]["wall_s"]["median"] <= 50e-3,
        },
    }


def _long_row(problem: Problem, kf: KeyFrames, repeats: int) -> dict[str, Any]:
    """``repeats`` whole ``ocp`` solves of ``kf`` (a new solver object each): wall and
    solver time, iterations, key-frame error, bound violation, fallbacks, windows."""
    times, solve_s, iters = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        traj = quiet_solve(problem, kf, "ocp")
        times.append(time.perf_counter() - t0)
        solve_s.append(traj.result.timings.solve_s)
        iters.append(traj.result.iterations)
    message = traj.result.solver.message if traj.result.solver else ""
    return {
        "frames_per_finger": int(traj.fingers["index"].time_s.size),
        "keyframes_per_finger": len(kf["index"]),
        "wall_s": _stats(times),
        "solve_s": _stats(solve_s),
        "iterations_median": float(np.median(iters)),
        "keyframe_error_mm": traj.result.keyframe_error_mm,
        "bound_violation_deg": traj.result.details["max_bound_violation_deg"],
        "fallbacks": traj.result.details["fallbacks_to_ipopt"],
        "in_windows": "windows" in message,
    }


def bench_ocp_window(ctx: BenchContext) -> dict[str, Any]:
    """A 1 s sliding window, five fingers, a key frame every 80 ms, sampled at 120 fps, with
    the live loop's OCP options (:func:`~ocp_hand.live.solver.live_options`:
    ``exact_touches`` off, unless the context sets it, and the fingers on
    :data:`~ocp_hand.live.solver.LIVE_THREADS` threads): the targets are the live
    loop's. Also on one thread (``one_thread``), and with the problem's own options
    (``with_problem_options``), when they differ."""
    problem, kf, source = ctx.problem("full_hand_power_grasp")
    ocp = live_options(problem.ocp)
    if ctx.exact_touches is not None:
        ocp = replace(ocp, exact_touches=ctx.exact_touches)
    live = replace(problem, ocp=ocp)
    per, fall, n, times = _window_run(live, kf)
    st = _stats(per)
    out: dict[str, Any] = {
        "problem": problem.name,
        "problem_source": source,
        "stream": f"{times.size} key frames over {times[-1]:.2f} s ({n} a cycle)",
        "exact_touches": live.ocp.exact_touches,
        "threads": live.ocp.threads,
        "per_keyframe_s": st,
        "fallbacks_to_ipopt": fall,
        "targets": {"median_le_1ms": st["median"] <= 1e-3, "p99_le_2ms": st["p99"] <= 2e-3},
    }
    if live.ocp.threads > 1:
        per1, fall1, _, _ = _window_run(replace(live, ocp=replace(live.ocp, threads=1)), kf)
        out["one_thread"] = {"per_keyframe_s": _stats(per1), "fallbacks_to_ipopt": fall1}
    if live.ocp != problem.ocp:
        per2, fall2, _, _ = _window_run(problem, kf)
        out["with_problem_options"] = {
            "exact_touches": problem.ocp.exact_touches,
            "threads": problem.ocp.threads,
            "per_keyframe_s": _stats(per2),
            "fallbacks_to_ipopt": fall2,
        }
    return out


def bench_ocp_3d(ctx: BenchContext) -> dict[str, Any]:
    """OCP on the whole hand in 3D (five fingers, every joint but a wrist), 1 s at 120 fps:
    the fast solver against IPOPT on the same formulation in the same run, with the
    problem's options (the fingers on one thread) and the fast solver with the fingers on
    two threads (``two_threads``, as the live loop runs them on two cores; against the same
    IPOPT rows, which take one finger at a time in any case); and a
    sliding window of 7 key frames with the live loop's options
    (:func:`~ocp_hand.live.solver.live_options`, as ``ocp_window`` runs the planar hand's),
    and with the problem's own (``window_with_problem_options``). The planar blocks'
    figures stay in their own blocks."""
    problem, kf, source = ctx.problem("full_hand_3d_power_grasp")
    fast_rows, ipopt_rows, cmp = _fast_and_ipopt(problem, kf, 10 * ctx.repeats, 3)
    warm = fast_rows["warm_s"]["median"]
    cold = max(fast_rows["cold_s"]["median"], fast_rows["cold_new_shape_s"]["median"])
    # the fast solver's fingers on two threads; IPOPT cannot run two at once in a process
    # (ocp_hand._casadi.IPOPT_LOCK), so its one-thread rows above are the comparison
    two = replace(problem.ocp, solver="auto", threads=2)
    fast2 = _ocp_timings(replace(problem, ocp=two), kf, two, 10 * ctx.repeats)
    cmp2 = _compare(fast2, ipopt_rows)
    live = replace(problem, ocp=live_options(problem.ocp))
    per, fall, _, _ = _window_run(live, kf, size=7)
    st = _stats(per)
    per_own, fall_own, _, _ = _window_run(problem, kf, size=7)
    return {
        "problem": problem.name,
        "problem_source": source,
        "fps": problem.fps,
        "unknowns_per_knot": {
            f: 3 * len(problem.hand[f].free_joints()) for f in problem.hand.names
        },
        "solver_path": "the compiled kernel (numba) on the 3D chain, as kernel = auto runs it",
        "figures": {
            "warm_median_ms": 1e3 * warm,
            "cold_median_ms": 1e3 * fast_rows["cold_s"]["median"],
            "cold_new_shape_median_ms": 1e3 * fast_rows["cold_new_shape_s"]["median"],
            "max_keyframe_error_mm": fast_rows["max_keyframe_error_mm"],
            "max_bound_violation_deg_dense": fast_rows["max_bound_violation_deg_dense"],
            "window_7_median_ms": 1e3 * st["median"],
            "window_7_p99_ms": 1e3 * st["p99"],
            **cmp,
        },
        "targets": {
            "warm_median_le_2ms": warm <= 2e-3,
            "cold_incl_new_shape_le_20ms": cold <= 20e-3,
            "speedup_ge_500x_vs_ipopt": cmp["speedup_warm_vs_ipopt"] >= 500,
            "keyframe_error_le_1e-6mm": fast_rows["max_keyframe_error_mm"] <= 1e-6,
            "bound_violation_le_1e-9deg": fast_rows["max_bound_violation_deg_dense"] <= 1e-9,
            "window_median_le_1ms": st["median"] <= 1e-3,
            "window_p99_le_2ms": st["p99"] <= 2e-3,
        },
        "two_threads": {
            "warm_median_ms": 1e3 * fast2["warm_s"]["median"],
            "speedup_warm_vs_ipopt": cmp2["speedup_warm_vs_ipopt"],
            "targets": {
                "warm_median_le_2ms": fast2["warm_s"]["median"] <= 2e-3,
                "speedup_ge_500x_vs_ipopt": cmp2["speedup_warm_vs_ipopt"] >= 500,
            },
        },
        "window": {
            "options": "the live loop's (exact_touches off, the fingers on "
            f"{live.ocp.threads} threads)",
            "per_keyframe_s": st,
            "fallbacks_to_ipopt": fall,
        },
        "window_with_problem_options": {
            "exact_touches": problem.ocp.exact_touches,
            "threads": problem.ocp.threads,
            "per_keyframe_s": _stats(per_own),
            "fallbacks_to_ipopt": fall_own,
        },
        "fast": _clean(fast_rows),
        "ipopt": _clean(ipopt_rows),
    }


def _window_run(
    problem: Problem, kf: KeyFrames, size: int = 13
) -> tuple[list[float], int, int, np.ndarray]:
    """The window block's stream through ``problem``'s solver: the time of each push after
    the window of ``size`` key frames is full [s], the fallbacks, key frames a cycle, the
    key-frame times."""
    rng = np.random.default_rng(5)
    # a 6 s stream: the power grasp closing and opening again, with glove noise
    cycles: list[tuple[int, str, np.ndarray]] = []
    for c in range(3):
        noisy = glove_noise(kf, problem.hand, rng)
        for name in problem.hand.names:
            a = (
                noisy[name].angles_rad(problem.hand[name].fixed_deg, problem.hand[name].rest_deg)
                * 180.0
                / np.pi
            )
            cycles.append((c, name, a if c % 2 == 0 else a[::-1]))
    n = len(kf["index"])
    stream = {
        name: np.vstack([a for c, f, a in cycles if f == name]) for name in problem.hand.names
    }
    times = np.arange(stream["index"].shape[0]) * 0.08
    window = build(problem).window(size)
    per, fall = [], 0
    for k, t in enumerate(times):
        t0 = time.perf_counter()
        sol = window.push(float(t), {f: stream[f][k] for f in problem.hand.names})
        if sol is not None:
            sol.sample("index", np.arange(max(0.0, t - 1.0), t, 1 / 120.0))
            if k >= size:
                per.append(time.perf_counter() - t0)
                fall += sol.fallbacks
    return per, fall, n, times


REAL_METHODS = (
    "ocp",
    "ocp-joint",
    "ocp-tip",
    "joint-linear",
    "joint-spline",
    "joint-pchip",
    "joint-akima",
)
PAPER_ON_REAL = (*PAPER_PIPELINES, "linear+nlopt-slsqp", "local-cubic+sd")


def _cyberglove_problem(ctx: BenchContext) -> Problem | None:
    if not (ctx.data_dir / X_FILE).exists():
        return None
    if ctx.problems_dir is None:
        raise InputError("bench: the real-data blocks need --problems DIR (the CyberGlove problem)")
    return ctx.tuned(load_problem(ctx.problems_dir / "cyberglove_reach_to_grasp.toml"))


def bench_ocp_touches_off(ctx: BenchContext) -> dict[str, Any]:
    """The OCP blocks (paper, five fingers, long clip, window) again with the OCP option
    ``exact_touches`` off: their figures and targets, to show what the default's exact
    touches cost. The fast solver and IPOPT both run without it."""
    exact = replace(ctx, exact_touches=False)
    out: dict[str, Any] = {"option": "exact_touches = false"}
    targets: dict[str, bool] = {}
    for name, block in (
        ("ocp_paper", bench_ocp_paper),
        ("ocp_full_hand", bench_ocp_full_hand),
        ("ocp_long", bench_ocp_long),
        ("ocp_window", bench_ocp_window),
    ):
        r = block(exact)
        if "skipped" in r:
            out[name] = r
            continue
        out[name] = {k: r[k] for k in ("figures", "results", "per_keyframe_s", "targets") if k in r}
        targets |= {f"{name}: {k}": bool(v) for k, v in r["targets"].items()}
    out["targets"] = targets
    return out


def bench_export(ctx: BenchContext) -> dict[str, Any]:
    """The CyberGlove full-hand trajectory in 3D at 120 fps written in every motion format
    (:data:`~ocp_hand.trajectory.FORMATS`): the time of each write from the solve (median of
    the repeats, atomic, not synced to disk), its size, and the time ``ocp-hand export``
    takes to write it from the trajectory's JSON (read, then write); a format that refuses
    the 3D hand says why."""
    if not (ctx.data_dir / X_FILE).exists():
        return {"skipped": f"{ctx.data_dir} not present (--data DIR)"}
    if ctx.problems_dir is None:
        raise InputError("bench: export needs --problems DIR (the CyberGlove 3D problem)")
    problem = replace(load_problem(ctx.problems_dir / "cyberglove_full_hand_3d.toml"), fps=120.0)
    traj = quiet_solve(problem, load_keyframes(problem), "ocp")
    times = next(iter(traj.fingers.values())).time_s
    rows: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix="ocp-hand-export-") as tmp:
        for name in FORMATS.names():
            path = Path(tmp) / f"out{FORMATS.get(name).suffix}"

            def write(path: Path = path) -> bytes:
                return write_trajectory(traj, path, durable=False)

            try:
                seconds, data = median_time(write, ctx.repeats)
            except InputError as exc:
                rows[name] = {"refused": str(exc).splitlines()[0]}
                continue
            rows[name] = {"seconds": seconds, "bytes": len(data)}
        # `ocp-hand export`: the trajectory's JSON read back, then written in the format
        source = Path(tmp) / "out.json"
        for name in format_names(from_file=True):
            path = Path(tmp) / f"exported{FORMATS.get(name).suffix}"

            def export(path: Path = path, name: str = name) -> None:
                export_motion(read_trajectory(source), path, name, problem.name)

            if "seconds" in rows.get(name, {}):
                rows[name]["export_from_json_s"] = median_time(export, ctx.repeats)[0]
    return {
        "problem": problem.name,
        "frames_per_finger": int(times.size),
        "duration_s": float(times[-1] - times[0]),
        "formats": rows,
        "targets": {
            f"{n}_le_1s": max(r["seconds"], r.get("export_from_json_s", 0.0)) <= 1.0
            for n, r in rows.items()
            if "seconds" in r
        },
    }


def bench_real_data_3d(ctx: BenchContext) -> dict[str, Any]:
    """Every CyberGlove repetition on the whole hand in 3D (every joint the glove gives),
    key frames every 80 ms: each joint channel's RMS error at the recorded samples between
    them, the OCP's against joint-pchip's, and the 3D fingertip RMS beside it."""
    if not (ctx.data_dir / X_FILE).exists():
        return {"skipped": f"{ctx.data_dir} not present (--data DIR)"}
    if ctx.problems_dir is None:
        raise InputError("bench: real_data_3d needs --problems DIR (the CyberGlove 3D problem)")
    problem = ctx.tuned(load_problem(ctx.problems_dir / "cyberglove_full_hand_3d.toml"))
    reps = load_repetitions(ctx.data_dir)
    methods = ("ocp", "joint-pchip")
    squares: dict[str, dict[str, list[float]]] = {m: {} for m in methods}
    tips: dict[str, list[float]] = {m: [] for m in methods}
    times: dict[str, list[float]] = {m: [] for m in methods}
    failures: dict[str, list[str]] = {m: [] for m in methods}
    t_start = time.perf_counter()
    for i, rep in enumerate(reps):
        res = score_repetition(problem, rep, methods)
        for m, r in res.items():
            if "error" in r:
                failures[m].append(f"{rep.label}: {r['error']}")
                continue
            for j, v in r["joint_rms_by_joint_deg"].items():
                squares[m].setdefault(j, []).append(v)
            tips[m].append(r["tip_rms_mm"])
            times[m].append(r["time_s"])
        print(
            f"real_data_3d {i + 1}/{len(reps)} {rep.label} "
            f"({time.perf_counter() - t_start:.0f} s in all)",
            file=sys.stderr,
            flush=True,
        )
    median = {m: {j: float(np.median(v)) for j, v in squares[m].items()} for m in methods}
    ratio = {j: median["ocp"][j] / max(median["joint-pchip"][j], 1e-12) for j in median["ocp"]}
    worst = max(ratio, key=lambda j: ratio[j])
    return {
        "problem": problem.name,
        "repetitions": len(reps),
        "definition": "per repetition and joint channel, the RMS [deg] over the recorded "
        "samples strictly between the first and last key frame that are not key frames; "
        "below, the median over the repetitions",
        "joint_rms_median_deg": median,
        "ocp_over_pchip_by_joint": ratio,
        "tip_rms_3d_median_mm": {m: float(np.median(v)) for m, v in tips.items() if v},
        "time_s_median": {m: float(np.median(v)) for m, v in times.items() if v},
        "failures": failures,
        "figures": {
            "worst_joint": worst,
            "worst_ocp_over_pchip": ratio[worst],
            "ocp_tip_rms_3d_median_mm": float(np.median(tips["ocp"])) if tips["ocp"] else None,
        },
        "targets": {
            "ocp_joint_rms_le_1.05x_pchip_on_every_channel": all(v <= 1.05 for v in ratio.values()),
            "every_repetition_solved": not any(failures.values()),
        },
    }


def bench_real_data(ctx: BenchContext, paper_every: int = 7) -> dict[str, Any]:
    """CyberGlove repetitions: joint and fingertip RMS errors between 80 ms key frames."""
    problem = _cyberglove_problem(ctx)
    if problem is None:
        return {"skipped": f"{ctx.data_dir} not present (--data DIR)"}
    reps = load_repetitions(ctx.data_dir)
    per: dict[str, dict[str, list[float]]] = {}

    def add(scope: str, res: dict[str, dict[str, Any]]) -> None:
        for m, r in res.items():
            e = per.setdefault(
                f"{scope}:{m}",
                {
                    "joint_rms_deg": [],
                    "tip_rms_mm": [],
                    "keyframe_tip_error_mm": [],
                    "time_s": [],
                    "failures": [],
                    "degraded": [],
                },
            )
            if "error" in r:
                e["failures"].append(1.0)
                continue
            if r["status"] != "converged":  # marked, not averaged in
                e["degraded"].append(1.0)
                continue
            for k in ("joint_rms_deg", "tip_rms_mm", "keyframe_tip_error_mm", "time_s"):
                e[k].append(r[k])

    t_start = time.perf_counter()
    for i, rep in enumerate(reps):
        t_rep = time.perf_counter()
        methods = list(REAL_METHODS) + (list(PAPER_ON_REAL) if i % paper_every == 0 else [])
        add("index", score_repetition(problem, rep, methods, fingers=["index"]))
        add("four", score_repetition(problem, rep, ["ocp", "joint-spline", "joint-linear"]))
        print(
            f"real_data {i + 1}/{len(reps)} {rep.label}: {time.perf_counter() - t_rep:.1f} s "
            f"({time.perf_counter() - t_start:.0f} s in all)",
            file=sys.stderr,
            flush=True,
        )
    summary: dict[str, dict[str, Any]] = {}
    for key, e in per.items():
        summary[key] = {k: summarise(v) for k, v in e.items() if k not in ("failures", "degraded")}
        summary[key]["keyframe_tip_error_mm"]["max"] = float(
            max(e["keyframe_tip_error_mm"], default=float("nan"))
        )
        summary[key]["failures"] = len(e["failures"])
        summary[key]["degraded"] = len(e["degraded"])
    splines = [f"index:{m}" for m in ("joint-linear", "joint-spline", "joint-pchip", "joint-akima")]
    best = min(splines, key=lambda k: summary[k]["joint_rms_deg"]["median"])
    ocp_med = summary["index:ocp"]["joint_rms_deg"]["median"]
    best_med = summary[best]["joint_rms_deg"]["median"]
    return {
        "data": "CyberGlove reach-to-grasp, West and Hogan, Zenodo 10.5281/zenodo.14532969",
        "repetitions": len(reps),
        "paper_pipelines_on": f"every {paper_every}th repetition "
        f"({len(range(0, len(reps), paper_every))} of {len(reps)})",
        "scoring": "recorded samples strictly between 80 ms key frames; joint RMS over MCP, "
        "PIP, DIP [deg]; fingertip RMS [mm] with the problem's finger model; "
        "median and 90th percentile over repetitions whose result converged; failed and "
        "degraded runs are counted apart, not averaged in",
        "best_joint_spline": best,
        "ocp_vs_best_spline_ratio": ocp_med / best_med,
        "ocp_vs_joint_pchip_ratio": ocp_med
        / summary["index:joint-pchip"]["joint_rms_deg"]["median"],
        "targets": {
            "ocp_within_10pct_of_best_spline": ocp_med <= 1.1 * best_med,
            "ocp_le_1.05x_joint_pchip": ocp_med
            <= 1.05 * summary["index:joint-pchip"]["joint_rms_deg"]["median"],
            "ocp_keyframe_error_le_1e-6mm": summary["index:ocp"]["keyframe_tip_error_mm"]["max"]
            <= 1e-6,
        },
        "summary": summary,
    }


CLI_COMMANDS: dict[str, list[str]] = {
    "ocp-hand --help": ["--help"],
    "ocp-hand methods": ["methods"],
    "ocp-hand --version": ["--version"],
}
"""Whole-process commands the ``cli_startup`` block times against ``python -c pass``."""


def user_environment() -> dict[str, str]:
    """This process's environment as a user's shell has it: with Python's bytecode cache on
    (``PYTHONDONTWRITEBYTECODE`` unset), as after ``pip install``, which writes it."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def process_time(argv: list[str], cwd: Path | None = None) -> float:
    """One whole process's wall time [s] (a failure raises, with its last line of stderr)."""
    t0 = time.perf_counter()
    done = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, env=user_environment())
    spent = time.perf_counter() - t0
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["?"])[-1]
        raise RuntimeError(f"{' '.join(argv[3:])}: exit {done.returncode}: {last}")
    return spent


def time_processes(
    commands: dict[str, list[str]], runs: int, cwd: Path | None = None
) -> dict[str, dict[str, float]]:
    """Whole-process times of ``commands``, the first of them the baseline (``python -c
    pass``): each run once to warm the file cache, then ``runs`` rounds, interleaved so
    that drift hits all alike. Per command: median and p90 [s], and the median over the
    baseline's."""
    for argv in commands.values():
        process_time(argv, cwd)
    times: dict[str, list[float]] = {k: [] for k in commands}
    for _ in range(runs):
        for k, argv in commands.items():
            times[k].append(process_time(argv, cwd))
    base = statistics.median(times[next(iter(commands))])
    return {
        k: {
            "median_s": statistics.median(v),
            "p90_s": float(np.percentile(v, 90)),
            "over_python_s": statistics.median(v) - base,
        }
        for k, v in times.items()
    }


def bench_cli_startup(ctx: BenchContext, runs: int = 9) -> dict[str, Any]:
    """Whole-process start-up of the CLI against ``python -c pass``, in the same run."""
    entry = "from ocp_hand.cli import run; run()"  # the console script's own entry
    commands = {"python -c pass": [sys.executable, "-c", "pass"]} | {
        k: [sys.executable, "-c", entry, *v] for k, v in CLI_COMMANDS.items()
    }
    rows = time_processes(commands, max(runs, ctx.repeats))
    return {
        "runs": max(runs, ctx.repeats),
        "baseline": "python -c pass",
        "targets": {
            "help_within_0.3s_of_python": rows["ocp-hand --help"]["over_python_s"] <= 0.3,
            "methods_within_0.3s_of_python": rows["ocp-hand methods"]["over_python_s"] <= 0.3,
        },
        "results": rows,
    }


SWEEP: dict[str, dict[str, Any]] = {
    "default (both, w_angles 1e4, w_reg 1e-4)": {},
    "both, w_angles 1e2": {"w_angles": 1e2},
    "both, w_angles 1e6": {"w_angles": 1e6},
    "both, w_reg 0": {"w_reg": 0.0},
    "both, w_reg 1e-2": {"w_reg": 1e-2},
    "both, w_track 1": {"w_track": 1.0},
    "tip": {"keyframe_mode": "tip"},
    "tip, w_reg 0": {"keyframe_mode": "tip", "w_reg": 0.0},
    "joint": {"keyframe_mode": "joint"},
}
"""OCP configurations compared on real data by the ``real_sweep`` block."""


def bench_real_sweep(ctx: BenchContext, every: int = 10) -> dict[str, Any]:
    """OCP weights and key-frame modes on a subset of the CyberGlove repetitions."""
    problem = _cyberglove_problem(ctx)
    if problem is None:
        return {"skipped": f"{ctx.data_dir} not present (--data DIR)"}
    reps = load_repetitions(ctx.data_dir)[::every]
    rows: dict[str, dict[str, list[float]]] = {
        k: {"joint_rms_deg": [], "tip_rms_mm": [], "keyframe_tip_error_mm": []} for k in SWEEP
    }
    base: list[float] = []
    for rep in reps:
        base.append(
            score_repetition(problem, rep, ["joint-linear"], fingers=["index"])["joint-linear"][
                "joint_rms_deg"
            ]
        )
        for name, opts in SWEEP.items():
            r = score_repetition(problem, rep, ["ocp"], fingers=["index"], options={"ocp": opts})[
                "ocp"
            ]
            if "error" in r or r["status"] != "converged":
                continue
            for k in rows[name]:
                rows[name][k].append(r[k])
    return {
        "repetitions": len(reps),
        "baseline_joint_linear_joint_rms_deg": summarise(base),
        "configs": {
            k: {m: summarise(v) for m, v in r.items()}
            | {"max_keyframe_tip_error_mm": float(max(r["keyframe_tip_error_mm"], default=np.nan))}
            for k, r in rows.items()
        },
    }
