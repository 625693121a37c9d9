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
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import ik
from ._io import atomic_write_text
from .keyframes import read_keyframes
from .methods import solve
from .problem import load_problem

BLOCKS: dict[str, Callable[..., dict[str, Any]]] = {}


def block(name: str) -> Callable[[Callable[..., dict[str, Any]]], Callable[..., dict[str, Any]]]:
    """Register a benchmark block under ``name``."""

    def deco(fn: Callable[..., dict[str, Any]]) -> Callable[..., dict[str, Any]]:
        BLOCKS[name] = fn
        return fn

    return deco


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    import os

    from .trajectory import _versions

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "versions": _versions(),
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


def _problem_dir() -> Path:
    return Path(__file__).resolve().parents[1] / "problems"


@block("ik_paper")
def bench_ik_paper(repeats: int = 3, problems_dir: Path | None = None) -> dict[str, Any]:
    """Every IK method in the ``linear+<ik>`` pipeline on the paper problem."""
    pdir = problems_dir or _problem_dir()
    problem = load_problem(pdir / "paper_single_finger.toml")
    kf = read_keyframes(problem.keyframes_path)
    rows: dict[str, Any] = {}
    for start in ("warm", "zero"):
        for name in ik.names():
            method = f"linear+{name}"
            reps = 1 if name in ("sd",) else repeats
            t, traj = median_time(
                lambda method=method, start=start: solve(
                    problem, kf, method, options={"start": start}
                ),
                reps,
            )
            ft = traj.fingers["index"]
            frames = [f for f in ft.frames if f["method"] != "keyframe"]
            q = np.degrees(ft.q_rad)
            rows[f"{method}@{start}"] = {
                "method": method,
                "start": start,
                "grasp_time_s": t,
                "time_per_frame_s": t / max(len(frames), 1),
                "frames": len(frames),
                "iterations_median": float(np.median([f["iterations"] for f in frames])),
                "iterations_max": int(max(f["iterations"] for f in frames)),
                "nfev_total": int(sum(f["nfev"] for f in frames)),
                "residual_mm_max": float(max(f["residual_mm"] for f in frames)),
                "residual_mm_median": float(np.median([f["residual_mm"] for f in frames])),
                "statuses": traj.stats["statuses"],
                "roughness_deg": float(np.abs(np.diff(q, 2, axis=0)).max()),
                "non_descent_steps": int(
                    sum(f["extra"].get("non_descent_steps", 0) for f in frames)
                ),
            }
    base = rows["linear+sd@warm"]["grasp_time_s"]
    for r in rows.values():
        r["speedup_vs_linear_sd_warm"] = base / r["grasp_time_s"]
    return {
        "problem": problem.name,
        "frames_per_grasp": 24,
        "notes": (
            "roughness_deg: largest second difference of any joint angle between consecutive "
            "24 fps frames; residual: fingertip error to the interpolated target [mm]"
        ),
        "results": rows,
    }


def run_bench(
    blocks: list[str] | None = None, out_dir: Path | None = None, repeats: int = 3
) -> dict[str, Path]:
    """Run benchmark blocks and write one JSON file each; returns the paths written."""
    from .errors import unknown_name

    names = blocks or list(BLOCKS)
    for n in names:
        if n not in BLOCKS:
            raise unknown_name("bench block", n, tuple(BLOCKS))
    out = out_dir or Path("reports/bench")
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for n in names:
        t0 = time.perf_counter()
        result = BLOCKS[n](repeats=repeats)
        doc = {"block": n, "machine": machine(), "elapsed_s": time.perf_counter() - t0, **result}
        path = out / f"{n}.json"
        atomic_write_text(path, json.dumps(doc, indent=1, default=float) + "\n")
        written[n] = path
    return written
