"""Method-comparison reports: one problem, several methods, a Markdown table and a figure.

``ocp-hand report PROBLEM [-o DIR]`` runs the problem's ``[methods] compare`` list
(or ``--methods``) and writes ``DIR/report.md`` and ``DIR/figure.png`` (matplotlib,
Agg), the whole directory swapped into place at the end so an interrupted report
leaves the old one. Per method: status and frame statuses, wall time, the largest
key-frame fingertip error, the largest fingertip error to the in-between targets
(the pipelines), roughness and bound violation, all read from the method's
:class:`~ocp_hand.result.TrajectoryResult`. A method that fails is listed as
failed, with its one-line reason, and drawn nowhere.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._io import AtomicDirectory
from .errors import OcpHandError
from .keyframes import KeyFrames
from .methods import solve
from .model import JOINTS
from .problem import Problem
from .trajectory import Trajectory

FIGURE = "figure.png"
REPORT = "report.md"


@dataclass(frozen=True)
class MethodOutcome:
    """One method's run in a comparison: its trajectory, or why it failed."""

    method: str
    trajectory: Trajectory | None
    error: str = ""

    @property
    def failed(self) -> bool:
        """True when the method raised instead of making a trajectory."""
        return self.trajectory is None


def compare(problem: Problem, keyframes: KeyFrames, methods: Sequence[str]) -> list[MethodOutcome]:
    """Run ``methods`` on ``problem``; a method that fails is recorded, not raised."""
    out = []
    for m in methods:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the result carries them
                out.append(MethodOutcome(m, solve(problem, keyframes, m)))
        except OcpHandError as exc:
            out.append(MethodOutcome(m, None, str(exc)))
    return out


def _figure(
    problem: Problem, keyframes: KeyFrames, outcomes: list[MethodOutcome], path: Path
) -> None:
    import matplotlib  # plotting only when a report is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = problem.hand.names
    fig, axes = plt.subplots(len(names), 4, figsize=(16, 3.2 * len(names)), squeeze=False)
    for row, finger in zip(axes, names, strict=True):
        kf = keyframes[finger]
        fg = problem.hand[finger]
        qk = np.degrees(kf.angles_rad(fg.fixed_deg)) if kf.angles_deg is not None else None
        for o in outcomes:
            if o.trajectory is None:
                continue
            ft = o.trajectory.fingers[finger]
            q = np.degrees(ft.q_rad)
            for j, ax in enumerate(row[:3]):
                ax.plot(ft.time_s, q[:, j + 1], label=o.method, lw=1.2)
            tip = ft.points_mm[:, 0, :]
            row[3].plot(tip[:, 0], tip[:, 1], lw=1.2, label=o.method)
        for j, ax in enumerate(row[:3]):
            if qk is not None:
                ax.plot(kf.time_s, qk[:, j + 1], "k.", ms=6, label="key frames")
            ax.set_title(f"{finger} {JOINTS[j + 1]} [deg]")
            ax.set_xlabel("time [s]")
        tips = kf.tips(fg)
        row[3].plot(tips[:, 0], tips[:, 1], "k.", ms=6)
        row[3].set_title(f"{finger} fingertip path [mm]")
        row[3].set_aspect("equal", adjustable="datalim")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _fmt(v: float, spec: str) -> str:
    return "-" if not math.isfinite(v) else format(v, spec)


def markdown(problem: Problem, outcomes: list[MethodOutcome], command: str) -> str:
    """The report's Markdown: a table of every method, then the figure and notes."""
    lines = [
        f"# Method comparison: {problem.name}",
        "",
        problem.description,
        "",
        f"Regenerate: `{command}`",
        "",
        "| method | status | frames | wall time [ms] | key-frame tip error [mm] "
        "| in-between tip error [mm] | roughness [deg] | bound violation [deg] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        if o.trajectory is None:
            lines.append(f"| {o.method} | **failed**: {o.error} | - | - | - | - | - | - |")
            continue
        r = o.trajectory.result
        lines.append(
            f"| {o.method} | {r.status} | {r.status_summary()} | {r.timings.wall_s * 1e3:.1f} | "
            f"{_fmt(r.keyframe_error_mm, '.1e')} | {_fmt(r.inbetween_error_mm, '.1e')} | "
            f"{_fmt(r.roughness_deg, '.2f')} | {_fmt(r.bound_violation_deg, '.1e')} |"
        )
    lines += [
        "",
        f"![joint angles and fingertip path of every finger]({FIGURE})",
        "",
        "Roughness is the largest second difference of any joint angle between consecutive "
        "output frames: the frame-to-frame fluctuation the paper saw with Newton and DFP. The "
        "IK is redundant (three angles, two fingertip coordinates), so a method can meet every "
        "fingertip target and still jump along the family of solutions; the trajectory "
        "optimisation resolves that redundancy on purpose (smoothness and the glove's angles). "
        "`degraded` means some frames did not converge or targets left the workspace; "
        "`failed` methods made no trajectory and are left out of the figure.",
        "",
    ]
    return "\n".join(lines)


def write_report(
    problem: Problem,
    keyframes: KeyFrames,
    methods: Sequence[str],
    out_dir: Path,
    command: str = "",
) -> list[MethodOutcome]:
    """Run the comparison and write ``out_dir/report.md`` and ``out_dir/figure.png``.

    The directory is written beside itself and swapped in at the end: an existing
    report is replaced whole or not at all.
    """
    outcomes = compare(problem, keyframes, methods)
    command = command or f"ocp-hand report {problem.source} -o {out_dir}"
    with AtomicDirectory(out_dir) as tmp:
        _figure(problem, keyframes, outcomes, tmp / FIGURE)
        (tmp / REPORT).write_text(markdown(problem, outcomes, command), encoding="utf-8")
    return outcomes
