"""Trajectory: times, joint angles, joint positions, residuals and solver records.

Every method returns a :class:`Trajectory`; the writers here serve them all.
CSV columns (one row per output frame per finger, sorted by finger then time)::

    time_s,finger,cmc_deg,mcp_deg,pip_deg,dip_deg,tip_x_mm,tip_y_mm,
    dip_x_mm,dip_y_mm,pip_x_mm,pip_y_mm,mcp_x_mm,mcp_y_mm

JSON holds the same frames plus metadata: problem, method, versions, per-frame
residuals and solver records.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ._io import atomic_write_text, json_ready, json_text, output_target
from ._versions import package_versions
from .errors import InputError
from .model import JOINTS, POINTS, Finger
from .registry import RECOMMENDED, Registry
from .result import FrameResult, SolverResult, TrajectoryResult

CSV_COLUMNS: tuple[str, ...] = (
    "time_s",
    "finger",
    *(f"{j}_deg" for j in JOINTS),
    *(f"{p}_{a}_mm" for p in POINTS for a in ("x", "y")),
)
"""Trajectory CSV columns, in order."""


@dataclass
class FingerTrajectory:
    """One finger's trajectory.

    Attributes
    ----------
    finger : Finger
        The finger (link lengths, bounds).
    time_s : ndarray, shape (n,)
        Frame times [s].
    q_rad : ndarray, shape (n, 4)
        Joint angles (cmc, mcp, pip, dip) [rad].
    target_mm : ndarray, shape (n, 2), optional
        Fingertip target of each frame [mm] (NaN where a frame has none).
    frames : tuple of FrameResult, optional
        Per-frame status and solver record, one per time.
    """

    finger: Finger
    time_s: np.ndarray
    q_rad: np.ndarray
    target_mm: np.ndarray | None = None
    frames: tuple[FrameResult, ...] | None = None

    def subset(self, index: np.ndarray) -> FingerTrajectory:
        """The frames at positions ``index``."""
        index = np.asarray(index, dtype=int)
        return replace(
            self,
            time_s=self.time_s[index],
            q_rad=self.q_rad[index],
            target_mm=None if self.target_mm is None else self.target_mm[index],
            frames=None if self.frames is None else tuple(self.frames[i] for i in index),
        )

    @cached_property
    def points_mm(self) -> np.ndarray:
        """Positions of tip, dip, pip, mcp [mm], shape (n, 4, 2) (computed once: the
        angles of a trajectory are not changed after it is made)."""
        return self.finger.points(self.q_rad)

    @property
    def residual_mm(self) -> np.ndarray:
        """Fingertip distance to the frame's target [mm] (NaN where no target)."""
        if self.target_mm is None:
            return np.full(self.time_s.shape, np.nan)
        return np.linalg.norm(self.points_mm[:, 0, :] - self.target_mm, axis=1)

    def bound_violation_deg(self) -> float:
        """Largest amount by which any angle leaves its bounds [deg] (0 if none)."""
        lo, hi = self.finger.lower_rad, self.finger.upper_rad
        v = np.maximum(lo - self.q_rad, 0) + np.maximum(self.q_rad - hi, 0)
        return float(np.degrees(v.max())) if v.size else 0.0

    def roughness_deg(self) -> float:
        """Largest second difference of any joint angle between consecutive frames [deg]."""
        if self.time_s.size < 3:
            return 0.0
        return float(np.abs(np.diff(np.degrees(self.q_rad), 2, axis=0)).max())


@dataclass
class Trajectory:
    """The result of any method on any problem.

    Attributes
    ----------
    fingers : dict
        ``name -> FingerTrajectory`` in hand order.
    method : str
        Registered method name.
    result : TrajectoryResult
        What the solve achieved (statuses, errors, timings, warnings).
    problem : str
        Problem name.
    """

    fingers: dict[str, FingerTrajectory]
    method: str
    result: TrajectoryResult
    problem: str = ""

    @property
    def rows(self) -> int:
        """Output rows: frames over every finger."""
        return sum(len(ft.time_s) for ft in self.fingers.values())

    def max_bound_violation_deg(self) -> float:
        """Largest bound violation over all fingers and frames [deg]."""
        return max(ft.bound_violation_deg() for ft in self.fingers.values())


@dataclass
class MethodRun:
    """What a method's runner returns to :func:`ocp_hand.methods.solve`.

    ``solve`` turns it into a :class:`Trajectory` with a typed
    :class:`~ocp_hand.result.TrajectoryResult`.

    Attributes
    ----------
    fingers : dict
        ``finger -> FingerTrajectory`` at the times asked for, with ``frames`` set.
    solver : SolverResult or None
        The whole-grasp solver record, if the method has one.
    inbetween_mode : dict
        ``finger -> "y-of-x" | "time"`` for the paper's pipelines.
    clipped_frames : dict
        ``finger -> frames clipped to the bounds``.
    solve_time_s, build_time_s : float
        Solver time and build time [s] (NaN: not measured apart from the wall time).
    fallback : str or None
        Why a fallback solver took over.
    details : dict
        Method-specific record for the JSON file.
    """

    fingers: dict[str, FingerTrajectory]
    solver: SolverResult | None = None
    inbetween_mode: dict[str, str] = field(default_factory=dict)
    clipped_frames: dict[str, int] = field(default_factory=dict)
    solve_time_s: float = float("nan")
    build_time_s: float = 0.0
    fallback: str | None = None
    details: dict[str, Any] = field(default_factory=dict)
    frame_status: str = "converged"
    """The status of every frame of a finger whose trajectory has no per-frame records."""


def trajectory_to_csv(traj: Trajectory) -> str:
    """Render a trajectory as CSV text (times to 1 ns, the rest to 12 significant digits)."""
    lines = [",".join(CSV_COLUMNS)]
    for name, ft in traj.fingers.items():
        # one %-format a row (the finger names are plain identifiers: no CSV quoting)
        fmt = "%.9f," + name + "," + ",".join(["%.12g"] * 12)
        table = np.column_stack(
            [ft.time_s, np.degrees(ft.q_rad), ft.points_mm.reshape(len(ft.time_s), 8)]
        )
        lines.extend(fmt % tuple(row) for row in table.tolist())
    lines.append("")
    return "\n".join(lines)


def trajectory_to_dict(traj: Trajectory, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON document of a trajectory (frames, residuals, solver records, metadata)."""
    fingers: dict[str, Any] = {}
    for name, ft in traj.fingers.items():
        pts = ft.points_mm
        entry: dict[str, Any] = {
            "lengths_mm": list(ft.finger.lengths_mm),
            "time_s": ft.time_s,
            **{f"{j}_deg": np.degrees(ft.q_rad[:, i]) for i, j in enumerate(JOINTS)},
            **{
                f"{p}_{a}_mm": pts[:, k, c]
                for k, p in enumerate(POINTS)
                for c, a in enumerate(("x", "y"))
            },
            "residual_mm": ft.residual_mm,
            "max_bound_violation_deg": ft.bound_violation_deg(),
        }
        if ft.frames is not None:
            entry["frames"] = [fr.as_dict() for fr in ft.frames]
        if ft.target_mm is not None:
            entry["target_x_mm"] = ft.target_mm[:, 0]
            entry["target_y_mm"] = ft.target_mm[:, 1]
        fingers[name] = entry
    doc = {
        "format": "ocp_hand.trajectory",
        "version": 1,
        "problem": traj.problem,
        "method": traj.method,
        "versions": package_versions(),
        "result": traj.result.as_dict(frames=False),
        **(extra or {}),
        "fingers": fingers,
    }
    return json_ready(doc)


Writer = Callable[[Trajectory, dict[str, Any]], str]

WRITERS: Registry[Writer] = Registry("trajectory format")
"""Trajectory writers by file suffix (``.csv``, ``.json``)."""
WRITERS.add(
    ".csv",
    "one row per frame per finger (see CSV_COLUMNS)",
    RECOMMENDED,
    lambda traj, extra: trajectory_to_csv(traj),
)
WRITERS.add(
    ".json",
    "frames, residuals, the typed result and metadata",
    RECOMMENDED,
    lambda traj, extra: json_text(trajectory_to_dict(traj, extra)),
)


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """The output path, checked before any work: nothing there or a regular file (a symlink
    is written through; see :func:`~ocp_hand._io.output_target`), and a known suffix (see
    :data:`WRITERS`)."""
    p = Path(path)
    output_target(p)
    suffix = p.suffix.lower()
    if suffix not in WRITERS:
        known = ", ".join(WRITERS.names())
        raise InputError(f"{p}: unknown output format {p.suffix or '(none)'!r}; use {known}")
    return p


def write_trajectory(
    traj: Trajectory,
    path: str | os.PathLike[str],
    extra: dict[str, Any] | None = None,
    durable: bool = True,
) -> str:
    """Write a trajectory atomically, in the format of the file suffix (:data:`WRITERS`);
    ``durable`` as in :func:`~ocp_hand._io.atomic_write_text`. Returns the text written."""
    p = check_output_path(path)
    text = WRITERS.get(p.suffix.lower())(traj, extra or {})
    atomic_write_text(p, text, durable=durable)
    return text
