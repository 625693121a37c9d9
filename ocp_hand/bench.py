"""Benchmark harness: ``ocp-hand bench`` writes JSON under reports/bench/.

Every timing block measures its methods in the same process, one after the
other, and reports ratios against a baseline measured in that same run, since
absolute times on shared machines are noisy. No test asserts a time.

Blocks:

``ik_paper``      every IK method in the paper pipeline (linear interpolation of the
                  fingertip) on the paper problem: time per frame and per grasp,
                  iterations, residuals, statuses, ratio to ``linear+sd``.
``ocp_paper``     (from ``ocp_hand.ocp``) OCP warm/cold solve times vs ``linear+sd`` and
                  ``linear+nlopt-slsqp`` on the paper grasp.
``ocp_full_hand`` five fingers at 120 fps, OCP median warm solve.
``real_data``     CyberGlove repetitions: joint and fingertip RMS errors per method.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import ik
from ._io import atomic_write_text, os_error
from .errors import InputError, OcpHandError
from .keyframes import KeyFrames
from .methods import PAPER_PIPELINES, solve
from .ocp import OcpCache, prepare, solve_ocp
from .options import OcpOptions
from .problem import Problem, load_problem
from .registry import RECOMMENDED, Registry
from .scoring import score_repetition, summarise
from .sources import load_keyframes
from .sources.cyberglove import X_FILE, load_repetitions
from .synth import BUILTIN_PROBLEMS, builtin_problem, glove_noise
from .timegrid import problem_grid
from .trajectory import Trajectory, package_versions

Block = Callable[["BenchContext"], dict[str, Any]]

BLOCKS: Registry[Block] = Registry("bench block", hint="see `ocp-hand bench --list`")
"""Benchmark blocks by name."""

DEFAULT_OUT = Path("reports/bench")
"""Where results go by default, relative to the working directory."""
DEFAULT_PROBLEMS = Path("problems")
"""Where problems are looked for by default, relative to the working directory."""
DEFAULT_DATA = Path("../shared/data/cyberglove-reach-to-grasp")
"""Where the CyberGlove data is looked for by default, relative to the working directory."""


@dataclass(frozen=True)
class BenchContext:
    """What every block gets: where problems and data are, and how often to repeat.

    Attributes
    ----------
    problems_dir : Path or None
        Directory of problem files; None: the built-in synthetic problems
        (:data:`ocp_hand.synth.BUILTIN_PROBLEMS`), the same as the shipped files.
    data_dir : Path
        The CyberGlove data directory (blocks that need it say ``skipped`` without it).
    repeats : int
        Timed repeats per measurement.
    """

    problems_dir: Path | None
    data_dir: Path
    repeats: int = 3

    def problem(self, name: str) -> tuple[Problem, KeyFrames, str]:
        """A problem, its key frames, and where they came from."""
        if self.problems_dir is not None:
            path = self.problems_dir / f"{name}.toml"
            problem = load_problem(path)
            return problem, load_keyframes(problem), str(path)
        if name not in BUILTIN_PROBLEMS:
            raise InputError(f"bench: problem {name!r} needs --problems DIR (it is not built in)")
        problem, kf = builtin_problem(name)
        return problem, kf, f"built-in {name} (ocp_hand.synth)"


def resolve_problems_dir(given: str | os.PathLike[str] | None) -> Path | None:
    """``--problems`` if given (it must exist), else ./problems if present, else None."""
    if given is not None:
        p = Path(given)
        if not p.is_dir():
            raise InputError(f"{p}: --problems directory does not exist")
        return p
    return DEFAULT_PROBLEMS if (DEFAULT_PROBLEMS / "paper_single_finger.toml").exists() else None


def block(name: str, description: str, tag: str = RECOMMENDED) -> Callable[[Block], Block]:
    """Register a benchmark block under ``name``."""

    def deco(fn: Block) -> Block:
        BLOCKS.add(name, description, tag, fn)
        return fn

    return deco


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "versions": package_versions(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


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


@block("ik_paper", "every IK method in the linear+<ik> pipeline on the paper problem")
def bench_ik_paper(ctx: BenchContext) -> dict[str, Any]:
    """Every IK method in the ``linear+<ik>`` pipeline on the paper problem."""
    problem, kf, source = ctx.problem("paper_single_finger")
    rows: dict[str, Any] = {}
    for start in ("warm", "zero"):
        for name in ik.names():
            method = f"linear+{name}"
            reps = 1 if name in ("sd",) else ctx.repeats
            t, traj = median_time(
                lambda method=method, start=start: quiet_solve(
                    problem, kf, method, options={"start": start}
                ),
                reps,
            )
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


def run_bench(
    blocks: list[str] | None,
    out_dir: Path,
    ctx: BenchContext,
) -> dict[str, Path]:
    """Run benchmark blocks and write one JSON file each into ``out_dir``; returns the paths.

    A block that fails is written as ``{"failed": reason}`` and the others still run.
    """
    names = blocks or list(BLOCKS.names())
    for n in names:
        BLOCKS.entry(n)  # unknown names first, before any work
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise os_error(out_dir, "cannot create", exc) from None
    written = {}
    for n in names:
        t0 = time.perf_counter()
        try:
            result = BLOCKS.get(n)(ctx)
        except OcpHandError as exc:
            result = {"failed": str(exc)}
        doc = {"block": n, "machine": machine(), "elapsed_s": time.perf_counter() - t0, **result}
        path = out_dir / f"{n}.json"
        atomic_write_text(path, json.dumps(doc, indent=1, default=float) + "\n")
        written[n] = path
    return written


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


@block("ocp_paper", "OCP on the paper problem: build, cold, warm, against linear+sd and SLSQP")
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
    base = {}
    for method in ("linear+sd", "linear+nlopt-slsqp"):
        reps = 1 if method == "linear+sd" else repeats
        t, traj = median_time(lambda method=method: quiet_solve(problem, kf, method), reps)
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


@block("ocp_full_hand", "OCP on all five fingers, 1 s at 120 fps: median warm solve")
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


@block("real_data", "CyberGlove repetitions: joint and fingertip RMS between 80 ms key frames")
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
    summary = {}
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


@block("cli_startup", "whole-process time of ocp-hand --help and methods vs python -c pass")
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


def summary_markdown(out_dir: Path) -> str:
    """Markdown tables of the benchmark JSON files in ``out_dir`` (for the README)."""
    lines: list[str] = []

    def load(name: str) -> dict[str, Any] | None:
        p = out_dir / f"{name}.json"
        return json.loads(p.read_text()) if p.exists() else None

    ik_doc = load("ik_paper")
    if ik_doc:
        lines += [
            "**IK pipelines on the paper problem** (`ik_paper`: `linear+<ik>`, 23 solved "
            "frames per grasp; roughness = largest second difference of a joint angle "
            "between 24 fps frames)",
            "",
            "| pipeline | start | per grasp [ms] | per frame [ms] | median iterations | "
            "max tip error [mm] | roughness [deg] | frame statuses |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in ik_doc["results"].values():
            st = ", ".join(f"{a} {b}" for a, b in r["statuses"].items())
            lines.append(
                f"| {r['method']} | {r['start']} | {r['grasp_time_s'] * 1e3:.1f} | "
                f"{r['time_per_frame_s'] * 1e3:.2f} | {r['iterations_median']:.0f} | "
                f"{r['residual_mm_max']:.1e} | {r['roughness_deg']:.1f} | {st} |"
            )
        lines.append("")
    for name, title in (
        ("ocp_paper", "OCP on the paper problem (`ocp_paper`)"),
        ("ocp_full_hand", "OCP, five fingers, 1 s at 120 fps (`ocp_full_hand`)"),
    ):
        doc = load(name)
        if not doc:
            continue
        lines += [
            f"**{title}**; targets: "
            + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in doc["targets"].items()),
            "",
            "| variant | solver | variables | build [ms] | cold median [ms] | "
            "warm median [ms] | iterations cold/warm | max key-frame error [mm] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for v, r in doc["ocp"].items():
            lines.append(
                f"| {v} | {r['solver']} | {r['variables']} | {r['build_s'] * 1e3:.0f} | "
                f"{r['cold_solve_median_s'] * 1e3:.2f} | "
                f"{r['warm_solve_median_s'] * 1e3:.2f} | "
                f"{r['cold_iterations_median']:.0f}/{r['warm_iterations_median']:.0f} | "
                f"{r['max_keyframe_error_mm']:.1e} |"
            )
        if "baselines" in doc:
            b = doc["baselines"]
            main = next(iter(doc["ocp"].values()))
            lines += [
                "",
                f"Same grasp, same run: `linear+sd` {b['linear+sd']['grasp_time_s']:.2f} s "
                f"per grasp ({main['speedup_warm_vs_linear_sd']:.0f}x the OCP's warm solve), "
                f"`linear+nlopt-slsqp` {b['linear+nlopt-slsqp']['grasp_time_s'] * 1e3:.1f} ms "
                f"({main['speedup_warm_vs_slsqp']:.1f}x).",
            ]
        lines.append("")
    real = load("real_data")
    if real and "summary" in real:
        lines += [
            f"**Real data** (`real_data`: {real['repetitions']} CyberGlove repetitions, "
            f"key frames every 80 ms, scored at the recorded samples in between; paper "
            f"pipelines on {real['paper_pipelines_on']}); targets: "
            + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in real["targets"].items())
            + f"; OCP / best spline = {real['ocp_vs_best_spline_ratio']:.3f}",
            "",
            "| fingers:method | n | joint RMS median [deg] | p90 | fingertip RMS median [mm] "
            "| p90 | max key-frame tip error [mm] | time median [s] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for k, s in real["summary"].items():
            j, t = s["joint_rms_deg"], s["tip_rms_mm"]
            if not j.get("n"):
                continue
            lines.append(
                f"| {k} | {j['n']} | {j['median']:.3f} | {j['p90']:.3f} | "
                f"{t['median']:.3f} | {t['p90']:.3f} | "
                f"{s['keyframe_tip_error_mm']['max']:.1e} | "
                f"{s['time_s']['median']:.3f} |"
            )
        lines.append("")
    cli = load("cli_startup")
    if cli and "results" in cli:
        lines += [
            f"**CLI start-up** (`cli_startup`: whole processes, median of {cli['runs']}, "
            "interleaved with `python -c pass`); targets: "
            + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in cli["targets"].items()),
            "",
            "| command | median [s] | p90 [s] | over `python -c pass` [s] |",
            "|---|---|---|---|",
        ]
        for k, r in cli["results"].items():
            lines.append(
                f"| `{k}` | {r['median_s']:.3f} | {r['p90_s']:.3f} | {r['over_python_s']:.3f} |"
            )
        lines.append("")
    sweep = load("real_sweep")
    if sweep and "configs" in sweep:
        b = sweep["baseline_joint_linear_joint_rms_deg"]
        lines += [
            f"**OCP defaults on real data** (`real_sweep`: index finger, "
            f"{sweep['repetitions']} repetitions; `joint-linear` on the same: "
            f"{b['median']:.3f} deg median joint RMS)",
            "",
            "| OCP configuration | joint RMS median [deg] | p90 | fingertip RMS median [mm] "
            "| max key-frame tip error [mm] |",
            "|---|---|---|---|---|",
        ]
        for k, c in sweep["configs"].items():
            j, t = c["joint_rms_deg"], c["tip_rms_mm"]
            if j.get("n"):
                lines.append(
                    f"| {k} | {j['median']:.3f} | {j['p90']:.3f} | {t['median']:.3f} | "
                    f"{c['max_keyframe_tip_error_mm']:.1e} |"
                )
        lines.append("")
    return "\n".join(lines)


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


@block("real_sweep", "OCP weights and key-frame modes on every 10th CyberGlove repetition")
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
