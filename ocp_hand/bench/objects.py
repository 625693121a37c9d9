"""Bench block ``ocp_object``: the trajectory optimisation grasping an object (the shipped
handrail and ball problems), against the same key frames without the object in the same
run."""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import InputError
from ..keyframes import KeyFrames
from ..objects.measure import contact_errors, penetration
from ..objects.scene import bone_radii, object_distances
from ..ocp import OcpSolution, build
from ..problem import Problem, load_problem
from ..sources import load_keyframes
from ..synth import glove_noise
from .blocks import BenchContext, median_time, quiet_solve

DENSE_SAMPLES = 4001
"""Times over the clip at which the answer's penetration and bounds are checked."""


def _case(name: str, ctx: BenchContext, method: str) -> dict[str, Any]:
    assert ctx.problems_dir is not None
    problem = load_problem(ctx.problems_dir / f"{name}.toml")
    kf = load_keyframes(problem)
    free = replace(problem, objects=(), contacts=())
    repeats = max(1, min(ctx.repeats, 2))  # a solve with objects takes seconds
    with_s, traj = median_time(lambda: quiet_solve(problem, kf, method), repeats)
    without_s, plain = median_time(lambda: quiet_solve(free, kf, method), 10 * ctx.repeats)
    span = kf.span_s
    times = {f: np.linspace(span[0], span[1], DENSE_SAMPLES) for f in problem.hand.names}
    dense = quiet_solve(problem, kf, method, times=times)
    dense_free = quiet_solve(free, kf, method, times=times)
    at_keys = quiet_solve(problem, kf, method, sample_at="keyframes")
    pen = penetration(dense, problem.objects)
    pen_free = penetration(dense_free, problem.objects)
    con = contact_errors(at_keys, problem.objects, problem.contacts)
    change = max(
        float(np.degrees(np.abs(dense.fingers[f].q_rad - dense_free.fingers[f].q_rad)).max())
        for f in problem.hand.names
    )
    moved = traj.result.details["objects"]
    warm = _warm(problem, free, kf, repeats=3 * max(1, min(ctx.repeats, 2)))
    return {
        "problem": name,
        "method": method,
        "objects": [o.shape.describe() for o in problem.objects],
        "wall_with_objects_s": with_s,
        "wall_without_objects_s": without_s,
        "ratio": with_s / without_s,
        "keyframes_inside": moved["inside"],
        "keyframes_deepest_mm": moved["deepest_mm"],
        "keyframes_on_contact": moved["on_contact"],
        "penetration_dense_mm": pen["max_depth_mm"],
        "penetration_dense_without_rows_mm": pen_free["max_depth_mm"],
        "contact_error_mm": con["max_error_mm"],
        "bound_violation_deg": dense.max_bound_violation_deg(),
        "change_from_object_free_deg": change,
        "object_solves": traj.result.details.get("object_solves", {}),
        "plain_rows": plain.rows,
        "warm": warm,
        "window": _window(problem, kf),
    }


WARM_PARTS = ("moves", "object_free", "exchange_kernel", "exchange_python", "rest")
"""The parts of a warm re-solve with objects that :func:`_warm` times."""


def _parts(sol: OcpSolution, total_s: float) -> dict[str, float]:
    """Where a re-solve with objects spent its ``total_s`` [s]: the key frames' moves out of
    the objects, the object-free solves (every finger's, with their formulations), the
    compiled exchange's own calls, the Python around them (the exchange's inputs: contact
    knots' pins and rate rows, held values; its answer's rows), and the rest (the checks
    whether an answer goes into an object, the answers' records)."""
    moves = sol.moved.wall_s if sol.moved is not None else 0.0
    free = exchange = kernel = 0.0
    for part in sol.fingers.values():
        stats = getattr(part, "object_stats", None)
        spent = float(getattr(part, "solve_s", 0.0))
        if stats is not None:
            exchange += stats.wall_s
            kernel += stats.kernel_s
            spent -= stats.wall_s
        free += spent
    out = {"moves": moves, "object_free": free, "exchange_kernel": kernel,
           "exchange_python": exchange - kernel}  # fmt: skip
    out["rest"] = total_s - sum(out.values())
    return out


def _warm(problem: Problem, free: Problem, kf: KeyFrames, repeats: int) -> dict[str, Any]:
    """Warm re-solves by the solver object (the key frames with new glove noise each time,
    from the previous solution) with the objects and without them, in this run: medians
    [s] and their ratio, the parts of the re-solve with objects (:func:`_parts`, medians
    [s]); and how far a warm solve of the same key frames is from the cold one [deg]."""
    rng = np.random.default_rng(3)
    sets = [glove_noise(kf, problem.hand, rng) for _ in range(repeats)]
    out: dict[str, Any] = {}
    parts: dict[str, list[float]] = {k: [] for k in WARM_PARTS}
    for label, p, n in (("with", problem, repeats), ("without", free, 10 * repeats)):
        solver = build(p)
        prev = solver.solve(kf)
        times = []
        for i in range(n):
            t0 = time.perf_counter()
            prev = solver.solve(sets[i % repeats], warm_start=prev)
            times.append(time.perf_counter() - t0)
            if label == "with":
                for k, v in _parts(prev, times[-1]).items():
                    parts[k].append(v)
        out[f"{label}_objects_median_s"] = float(np.median(times))
    out["ratio"] = out["with_objects_median_s"] / out["without_objects_median_s"]
    out["with_objects_parts_median_s"] = {k: float(np.median(v)) for k, v in parts.items()}
    solver = build(problem)
    cold = solver.solve(kf)
    again = solver.solve(kf, warm_start=cold)
    t = np.linspace(kf.span_s[0], kf.span_s[1], DENSE_SAMPLES)
    out["warm_minus_cold_same_keyframes_deg"] = max(
        float(np.abs(again.sample(f, t) - cold.sample(f, t)).max()) for f in problem.hand.names
    )
    return out


WINDOW_SIZE = 7
"""Key frames in the sliding window with the objects."""


def _window(problem: Problem, kf: KeyFrames, runs: int = 3) -> dict[str, Any]:
    """The problem's clip with glove noise pushed key frame by key frame through a sliding
    window of :data:`WINDOW_SIZE` (a new window each run): each push's time once the window
    is full [s] (median, p99) and its parts (:func:`_parts`, medians [s]), the deepest any
    window's answer goes into an object on its dense resampling [mm], and how far a
    window's answer is from a cold solve of its key frames [deg]."""
    rng = np.random.default_rng(11)
    per: list[float] = []
    parts: dict[str, list[float]] = {k: [] for k in WARM_PARTS}
    deepest, apart = 0.0, 0.0
    names = problem.hand.names
    for _ in range(runs):
        noisy = glove_noise(kf, problem.hand, rng)
        window = build(problem).window(WINDOW_SIZE)
        times = noisy[names[0]].time_s
        deg = {
            f: np.degrees(noisy[f].angles_rad(problem.hand[f].fixed_deg, problem.hand[f].rest_deg))
            for f in names
        }
        for k, t in enumerate(times):
            t0 = time.perf_counter()
            sol = window.push(float(t), {f: deg[f][k] for f in names})
            if sol is None or k < WINDOW_SIZE:
                continue
            per.append(time.perf_counter() - t0)
            for part, v in _parts(sol, per[-1]).items():
                parts[part].append(v)
            span = window.keyframes.span_s
            tt = np.linspace(span[0], span[1], 801)
            cold = build(problem).solve(window.keyframes)
            for f in names:
                fg = problem.hand[f]
                q = sol.sample(f, tt)
                d, _ = object_distances(fg, np.radians(q), problem.objects,
                                        bone_radii(fg, problem.phalanx_radius_mm), tt)  # fmt: skip
                deepest = max(deepest, float(-d.min()))
                apart = max(apart, float(np.abs(q - cold.sample(f, tt)).max()))
    st = {"median": float(np.median(per)), "p99": float(np.percentile(per, 99)), "n": len(per)}
    return {"size": WINDOW_SIZE, "push_s": st,
            "push_parts_median_s": {k: float(np.median(v)) for k, v in parts.items()},
            "deepest_mm": max(deepest, 0.0), "window_minus_cold_deg": apart}  # fmt: skip


def bench_ocp_object(ctx: BenchContext) -> dict[str, Any]:
    """The OCP (``ocp``) on the handrail power grasp (five fingers around a 33 mm
    cylinder), on the ball pinch and on the ball handed into it (a moving object), 1 s at
    120 fps: the solve with the objects against the same key frames without them (same
    run), the deepest penetration on a dense resampling (with the object rows, and the
    object-free answer's), the contacts at their key frames, the bounds, how far the
    objects moved the answer; warm re-solves with and without the objects
    (:func:`_warm`), and the sliding window with them (:func:`_window`). The targets are
    the handrail's."""
    if ctx.problems_dir is None:
        raise InputError("bench: ocp_object needs --problems DIR (the shipped object problems)")
    names = ("handrail_power_grasp_3d", "sphere_pinch_3d", "ball_handed_into_pinch_3d")
    cases = {n: _case(n, ctx, "ocp") for n in names}
    rail = cases["handrail_power_grasp_3d"]
    return {
        "cases": cases,
        "warm_definition": "the solver object re-solving the clip with new 0.5 deg glove "
        "noise from its previous solution, with the objects against the same without them "
        "(same run); the whole `solve` call, cold, beside it",
        "targets": {
            "warm_le_3x_without": rail["warm"]["ratio"] <= 3.0,
            "window_median_le_2ms": rail["window"]["push_s"]["median"] <= 2e-3,
            "penetration_dense_le_1e-6mm": all(
                c["penetration_dense_mm"] <= 1e-6 for c in cases.values()
            ),
            "contact_le_1e-6mm": all(
                (c["contact_error_mm"] or 0.0) <= 1e-6 for c in cases.values()
            ),
            "bounds_le_1e-9deg": all(c["bound_violation_deg"] <= 1e-9 for c in cases.values()),
        },
    }


__all__ = ["DENSE_SAMPLES", "WINDOW_SIZE", "bench_ocp_object"]
