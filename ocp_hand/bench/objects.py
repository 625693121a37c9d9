"""Bench block ``ocp_object``: the trajectory optimisation grasping an object (the shipped
handrail and ball problems), against the same key frames without the object in the same
run."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import InputError
from ..objects.measure import contact_errors, penetration
from ..problem import load_problem
from ..sources import load_keyframes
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
    }


def bench_ocp_object(ctx: BenchContext) -> dict[str, Any]:
    """The OCP (``ocp``) on the handrail power grasp (five fingers around a 33 mm
    cylinder) and on the ball pinch, 1 s at 120 fps: the solve with the objects against the
    same key frames without them (same run), the deepest penetration on a dense resampling
    (with the object rows, and the object-free answer's), the contacts at their key frames,
    the bounds, how far the objects moved the answer; the sliding window does not take
    objects yet (said so)."""
    if ctx.problems_dir is None:
        raise InputError("bench: ocp_object needs --problems DIR (the shipped object problems)")
    cases = {n: _case(n, ctx, "ocp") for n in ("handrail_power_grasp_3d", "sphere_pinch_3d")}
    rail = cases["handrail_power_grasp_3d"]
    return {
        "cases": cases,
        "window": "not measured: the sliding window (the live loop) does not take objects yet",
        "targets": {
            "warm_le_3x_without": rail["ratio"] <= 3.0,
            "penetration_dense_le_1e-6mm": all(
                c["penetration_dense_mm"] <= 1e-6 for c in cases.values()
            ),
            "contact_le_1e-6mm": all(
                (c["contact_error_mm"] or 0.0) <= 1e-6 for c in cases.values()
            ),
            "bounds_le_1e-9deg": all(c["bound_violation_deg"] <= 1e-9 for c in cases.values()),
        },
    }


__all__ = ["DENSE_SAMPLES", "bench_ocp_object"]
