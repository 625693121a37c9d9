"""The trajectory every method returns: times, joint angles, joint positions, residuals
and solver records (:class:`Trajectory`, one :class:`FingerTrajectory` a finger)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from ..model import JOINTS, POINTS, Finger
from ..result import FrameResult, SolverResult, TrajectoryResult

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
    keyframe_s : dict
        ``finger -> key-frame times [s]`` of the key frames it was solved from (empty when
        not known).
    """

    fingers: dict[str, FingerTrajectory]
    method: str
    result: TrajectoryResult
    problem: str = ""
    keyframe_s: dict[str, np.ndarray] = field(default_factory=dict)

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
