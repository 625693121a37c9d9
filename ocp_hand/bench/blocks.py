"""The benchmark blocks (registered in :mod:`ocp_hand.bench`, imported when one runs)."""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from .. import ik
from ..errors import InputError
from ..keyframes import KeyFrames
from ..methods import PAPER_PIPELINES, solve
from ..ocp import OcpCache, prepare, solve_ocp
from ..options import OcpOptions
from ..problem import Problem, load_problem
from ..scoring import score_repetition, summarise
from ..sources.cyberglove import X_FILE, load_repetitions
from ..synth import glove_noise
from ..timegrid import problem_grid
from ..trajectory import Trajectory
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


def _ocp_timings(
    problem: Problem,
    kf: KeyFrames,
    options: OcpOptions,
    grid: np.ndarray,
    repeats: int,
    seed: int = 0,
) -> dict[str, Any]:
    """Build, cold and warm solve times of the OCP on noisy re-solves of one grasp."""
    cache = OcpCache()
    t0 = time.perf_counter()
    ocp = cache.build(problem, prepare(problem, kf, options, grid), options)
    build_s = time.perf_counter() - t0
    sol, _, _ = solve_ocp(problem, kf, options, grid, cache=cache)  # first solve (cold)
    rng = np.random.default_rng(seed)
    cold, warm, it_c, it_w, kf_err, viol, agree, fallbacks = [], [], [], [], [], [], [], 0
    n = max(5, 5 * repeats)
    for _ in range(n):
        noisy = glove_noise(kf, problem.hand, rng)
        s_w, _, o = solve_ocp(problem, noisy, options, grid, warm=True, cache=cache)
        warm.append(s_w.stats["solve_time_s"])
        it_w.append(s_w.stats["iterations"])
        o.forget_warm_start()  # the next call is a cold solve of the same key frames
        s_c, _, _ = solve_ocp(problem, noisy, options, grid, warm=False, cache=cache)
        cold.append(s_c.stats["solve_time_s"])
        it_c.append(s_c.stats["iterations"])
        fallbacks += int(bool(s_w.stats["fallback"])) + int(bool(s_c.stats["fallback"]))
        for sv in (s_w, s_c):
            kf_err.append(sv.stats["max_keyframe_error_mm"])
            viol.append(sv.stats["max_bound_violation_deg_nodes"])
        agree.append(max(float(np.degrees(np.abs(s_w.q[f] - s_c.q[f])).max()) for f in s_w.q))
    return {
        "solver": sol.stats["solver"],
        "variables": sol.stats["variables"],
        "nodes": sol.stats["nodes"],
        "build_s": build_s,
        "build_s_reported": ocp.build_time_s,
        "cold_solve_median_s": float(np.median(cold)),
        "warm_solve_median_s": float(np.median(warm)),
        "cold_iterations_median": float(np.median(it_c)),
        "warm_iterations_median": float(np.median(it_w)),
        "resolves": n,
        "fallbacks_to_ipopt": fallbacks,
        "max_keyframe_error_mm": float(max(kf_err)),
        "max_bound_violation_deg_nodes": float(max(viol)),
        "max_warm_vs_cold_difference_deg": float(max(agree)),
    }


def bench_ocp_paper(ctx: BenchContext) -> dict[str, Any]:
    """OCP on the paper problem: build, cold and warm solve, against linear+sd and SLSQP."""
    repeats = ctx.repeats
    problem, kf, source = ctx.problem("paper_single_finger")
    grid = problem_grid(problem, kf)
    variants = {
        "ocp (auto: sqpmethod+qrqp)": OcpOptions(),
        "ocp-ipopt": OcpOptions(solver="ipopt"),
        "ocp-joint": OcpOptions(keyframe_mode="joint"),
    }
    rows = {name: _ocp_timings(problem, kf, o, grid, repeats) for name, o in variants.items()}
    base: dict[str, dict[str, Any]] = {}
    for method in ("linear+sd", "linear+nlopt-slsqp"):
        reps = 1 if method == "linear+sd" else repeats

        def run(method: str = method) -> Trajectory:
            return quiet_solve(problem, kf, method)

        t, traj = median_time(run, reps)
        base[method] = {
            "grasp_time_s": t,
            "status": traj.result.status,
            "max_residual_mm": traj.result.inbetween_error_mm,
            "statuses": traj.result.statuses,
        }
    for r in rows.values():
        r["speedup_warm_vs_linear_sd"] = (
            base["linear+sd"]["grasp_time_s"] / r["warm_solve_median_s"]
        )
        r["speedup_cold_vs_linear_sd"] = (
            base["linear+sd"]["grasp_time_s"] / r["cold_solve_median_s"]
        )
        r["speedup_warm_vs_slsqp"] = (
            base["linear+nlopt-slsqp"]["grasp_time_s"] / r["warm_solve_median_s"]
        )
    main = rows["ocp (auto: sqpmethod+qrqp)"]
    return {
        "problem": problem.name,
        "problem_source": source,
        "warm_definition": "re-solve after 0.5 deg Gaussian glove noise on every key-frame "
        "angle, started from the previous solution (shifted by the change "
        "of the joint-space guess); cold: from the joint-space interpolation",
        "targets": {
            "warm_median_le_1ms": main["warm_solve_median_s"] <= 1e-3,
            "cold_median_le_10ms": main["cold_solve_median_s"] <= 1e-2,
            "speedup_ge_20x_vs_linear_sd": main["speedup_warm_vs_linear_sd"] >= 20,
            "keyframe_error_le_1e-6mm": main["max_keyframe_error_mm"] <= 1e-6,
            "zero_bound_violations": main["max_bound_violation_deg_nodes"] == 0.0,
        },
        "ocp": rows,
        "baselines": base,
    }


def bench_ocp_full_hand(ctx: BenchContext) -> dict[str, Any]:
    """OCP on all five fingers, 1 s at 120 fps: median warm solve."""
    repeats = ctx.repeats
    problem, kf, source = ctx.problem("full_hand_power_grasp")
    problem = replace(problem, fps=120.0)
    grid = problem_grid(problem, kf)
    variants = {
        "ocp (auto), nodes at 120 fps": OcpOptions(),
        "ocp (auto), nodes at 24 fps + 120 fps check points": OcpOptions(node_fps=24.0),
    }
    rows = {
        name: _ocp_timings(problem, kf, o, grid, max(1, repeats // 2))
        for name, o in variants.items()
    }
    main = rows["ocp (auto), nodes at 120 fps"]
    return {
        "problem": problem.name,
        "problem_source": source,
        "fps": 120.0,
        "targets": {"warm_median_le_10ms": main["warm_solve_median_s"] <= 1e-2},
        "ocp": rows,
    }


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
    return load_problem(ctx.problems_dir / "cyberglove_reach_to_grasp.toml")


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
        "targets": {
            "ocp_within_10pct_of_best_spline": ocp_med <= 1.1 * best_med,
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


def _process_time(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t0


def bench_cli_startup(ctx: BenchContext, runs: int = 9) -> dict[str, Any]:
    """Whole-process start-up of the CLI against ``python -c pass``, in the same run."""
    entry = "import sys; from ocp_hand.cli import main; sys.exit(main(sys.argv[1:]))"
    commands = {"python -c pass": [sys.executable, "-c", "pass"]} | {
        k: [sys.executable, "-c", entry, *v] for k, v in CLI_COMMANDS.items()
    }
    for argv in commands.values():  # warm the file cache once
        _process_time(argv)
    times: dict[str, list[float]] = {k: [] for k in commands}
    for _ in range(max(runs, ctx.repeats)):
        for k, argv in commands.items():  # interleaved, so drift hits all alike
            times[k].append(_process_time(argv))
    base = statistics.median(times["python -c pass"])
    rows = {
        k: {
            "median_s": statistics.median(v),
            "p90_s": float(np.percentile(v, 90)),
            "over_python_s": statistics.median(v) - base,
        }
        for k, v in times.items()
    }
    return {
        "runs": len(times["python -c pass"]),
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
