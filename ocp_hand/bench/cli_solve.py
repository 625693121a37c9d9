"""Bench block ``cli_solve``: the main job as whole processes, start-up included.

What a user meets: ``ocp-hand solve`` on the paper problem, on the five-finger problem and
on the CyberGlove problem at 1000 fps (median of 9 runs each, interleaved with
``python -c pass``, reported over it); ``ocp-hand report`` on the paper problem with its
default methods, and ``ocp-hand batch`` of 1,000 five-finger grasps on 2 workers (median
of 3, whole commands: wall time and grasps a second with the start-up in). Python's
bytecode cache is on, as after ``pip install`` (:func:`~ocp_hand.bench.blocks.user_environment`).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..keyframes import write_keyframes
from ..synth import builtin_problem, glove_noise
from .blocks import process_time, time_processes

ENTRY = "from ocp_hand.cli import run; run()"
"""How each command runs: the CLI's entry in a fresh interpreter (as the console script)."""
TARGETS_S = {
    "solve paper": 0.4,
    "solve five fingers": 0.5,
    "solve cyberglove 1000 fps": 1.0,
}
"""Each solve's largest time over ``python -c pass`` [s]."""
REPORT_TARGET_S = 5.0
"""``ocp-hand report`` on the paper problem, whole [s]."""
BATCH_GRASPS = 1000
BATCH_TARGET_PER_S = 300.0
"""``ocp-hand batch`` of :data:`BATCH_GRASPS` five-finger grasps on 2 workers, whole
command [grasps/s]."""


def _problems(d: Path, ctx: Any) -> dict[str, Path]:
    """The shipped problem files (``--problems``), the CyberGlove one with its data at
    ``--data``."""
    where = Path(ctx.problems_dir).resolve()
    out = {n: where / f"{n}.toml" for n in ("paper_single_finger", "full_hand_power_grasp")}
    cg = (where / "cyberglove_reach_to_grasp.toml").read_text()
    data = Path(ctx.data_dir).resolve()
    lines = [
        f'cyberglove = "{data}"' if ln.startswith("cyberglove = ") else ln for ln in cg.splitlines()
    ]
    (d / "cyberglove.toml").write_text("\n".join(lines) + "\n")
    out["cyberglove"] = d / "cyberglove.toml"
    return out


def bench_cli_solve(ctx: Any, runs: int = 9, long_runs: int = 3) -> dict[str, Any]:
    """Whole-process times of the main job (see the module docstring)."""
    if not (Path(ctx.data_dir) / "X_R2G_SUBJECTbyOBJECT_raw.mat").exists():
        return {"skipped": f"{ctx.data_dir} not present (--data DIR): the CyberGlove solve"}
    if ctx.problems_dir is None:
        return {"skipped": "needs --problems DIR (the CyberGlove problem file)"}
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        probs = _problems(d, ctx)
        commands = {
            "python -c pass": [py, "-c", "pass"],
            "solve paper": [
                py, "-c", ENTRY, "solve", str(probs["paper_single_finger"]), "-o", "a.csv",
            ],
            "solve five fingers": [
                py, "-c", ENTRY, "solve", str(probs["full_hand_power_grasp"]), "-o", "b.csv",
            ],
            "solve cyberglove 1000 fps": [
                py, "-c", ENTRY, "solve", str(probs["cyberglove"]), "--fps", "1000", "-o", "c.csv",
            ],
        }  # fmt: skip
        rows = time_processes(commands, max(runs, ctx.repeats), d)
        # report and batch: whole commands, a few runs each
        report = [
            process_time(
                [py, "-c", ENTRY, "report", str(probs["paper_single_finger"]), "-o", f"r{i}"],
                d,
            )
            for i in range(long_runs)
        ]
        problem, kf = builtin_problem("full_hand_power_grasp")
        rng = np.random.default_rng(0)
        (d / "in").mkdir()
        for i in range(BATCH_GRASPS):
            write_keyframes(glove_noise(kf, problem.hand, rng), d / "in" / f"g{i:04d}.csv")
        batch = []
        for i in range(long_runs):
            argv = [py, "-c", ENTRY, "batch", str(probs["full_hand_power_grasp"]), "in"]
            batch.append(process_time([*argv, "-o", f"out{i}", "--workers", "2", "--quiet"], d))
    report_s = statistics.median(report)
    batch_s = statistics.median(batch)
    rate = BATCH_GRASPS / batch_s
    targets = {
        f"{k.replace(' ', '_')}_le_{t:g}s_over_python": rows[k]["over_python_s"] <= t
        for k, t in TARGETS_S.items()
    }
    targets[f"report_paper_le_{REPORT_TARGET_S:g}s"] = report_s <= REPORT_TARGET_S
    targets[f"batch_{BATCH_GRASPS}_ge_{BATCH_TARGET_PER_S:g}_per_s"] = rate >= BATCH_TARGET_PER_S
    return {
        "runs": runs,
        "baseline": "python -c pass",
        "results": rows,
        "report_paper": {"runs": long_runs, "median_s": report_s, "all_s": report},
        "batch": {
            "grasps": BATCH_GRASPS,
            "workers": 2,
            "runs": long_runs,
            "median_s": batch_s,
            "grasps_per_s": rate,
            "all_s": batch,
        },
        "targets": targets,
    }


__all__ = ["bench_cli_solve"]
