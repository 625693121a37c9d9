"""Method-comparison reports: one problem, several methods, a Markdown table and a figure.

``ocp-hand report PROBLEM -o reports/NAME.md`` runs the problem's ``[methods] compare``
list (or ``--methods``), and writes ``NAME.md`` and ``NAME.png`` (matplotlib, Agg).
Per method: wall time, the largest key-frame fingertip error, the largest fingertip
error to the in-between targets (IK pipelines), the joint-angle roughness (largest
second difference between consecutive output frames), the largest bound violation
and, for IK pipelines, the per-frame solver statuses.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._io import atomic_write_text
from .methods import keyframe_tips, solve
from .model import JOINTS
from .problem import Problem, load_keyframes


def compare(problem: Problem, methods: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Run ``methods`` on ``problem`` and collect the comparison metrics."""
    keyframes = load_keyframes(problem)
    out: dict[str, dict[str, Any]] = {}
    for m in methods:
        t0 = time.perf_counter()
        grid = solve(problem, keyframes, m)
        wall = time.perf_counter() - t0
        at_keys = solve(problem, keyframes, m, sample_at="keyframes")
        rough = max(
            float(np.abs(np.diff(np.degrees(ft.q_rad), 2, axis=0)).max(initial=0.0))
            for ft in grid.fingers.values()
        )
        out[m] = {
            "wall_time_s": wall,
            "keyframe_tip_error_mm": float(
                max(np.nanmax(ft.residual_mm) for ft in at_keys.fingers.values())
            ),
            "inbetween_tip_error_mm": grid.stats.get("max_residual_mm"),
            "roughness_deg": rough,
            "bound_violation_deg": grid.max_bound_violation_deg(),
            "statuses": grid.stats.get("statuses"),
            "trajectory": grid,
        }
    return out


def _figure(problem: Problem, results: dict[str, dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keyframes = load_keyframes(problem)
    finger = problem.hand.names[0]
    fig, axes = plt.subplots(1, 4, figsize=(16, 4))
    kf = keyframes[finger]
    fg = problem.hand[finger]
    qk = np.degrees(kf.angles_rad(fg.fixed_deg)) if kf.angles_deg is not None else None
    for m, r in results.items():
        ft = r["trajectory"].fingers[finger]
        q = np.degrees(ft.q_rad)
        for j, ax in enumerate(axes[:3]):
            ax.plot(ft.time_s, q[:, j + 1], label=m, lw=1.2)
        tip = ft.points_mm[:, 0, :]
        axes[3].plot(tip[:, 0], tip[:, 1], lw=1.2, label=m)
    for j, ax in enumerate(axes[:3]):
        if qk is not None:
            ax.plot(kf.time_s, qk[:, j + 1], "k.", ms=6, label="key frames")
        ax.set_title(f"{finger} {JOINTS[j + 1]} [deg]")
        ax.set_xlabel("time [s]")
    tips = keyframe_tips(problem, keyframes, finger)
    axes[3].plot(tips[:, 0], tips[:, 1], "k.", ms=6)
    axes[3].set_title("fingertip path [mm]")
    axes[3].set_aspect("equal", adjustable="datalim")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def write_report(problem: Problem, methods: Sequence[str], out: Path) -> Path:
    """Run the comparison and write ``out`` (Markdown) and its figure beside it."""
    results = compare(problem, methods)
    png = out.with_suffix(".png")
    _figure(problem, results, png)
    lines = [
        f"# Method comparison: {problem.name}",
        "",
        problem.description,
        "",
        f"Regenerate: `ocp-hand report {problem.source} -o {out}`",
        "",
        "| method | wall time [ms] | key-frame tip error [mm] | in-between tip error [mm] "
        "| roughness [deg] | bound violation [deg] | IK statuses |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, r in results.items():
        ib = r["inbetween_tip_error_mm"]
        st = ", ".join(f"{k} {v}" for k, v in (r["statuses"] or {}).items()) or "-"
        lines.append(
            f"| {m} | {r['wall_time_s'] * 1e3:.1f} | {r['keyframe_tip_error_mm']:.1e} | "
            f"{'-' if ib is None else f'{ib:.1e}'} | {r['roughness_deg']:.2f} | "
            f"{r['bound_violation_deg']:.1e} | {st} |"
        )
    lines += [
        "",
        f"![joint angles and fingertip path]({png.name})",
        "",
        "Roughness is the largest second difference of any joint angle between consecutive "
        "output frames: the frame-to-frame fluctuation the paper saw with Newton and DFP. The "
        "IK is redundant (three angles, two fingertip coordinates), so a method can meet every "
        "fingertip target and still jump along the family of solutions; the trajectory "
        "optimisation resolves that redundancy on purpose (smoothness and the glove's angles).",
        "",
    ]
    atomic_write_text(out, "\n".join(lines))
    return out
