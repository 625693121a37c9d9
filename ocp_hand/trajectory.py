"""Trajectory: times, joint angles, joint positions, residuals and solver records.

Every method returns a :class:`Trajectory`; the writers here serve them all.
CSV columns (one row per output frame per finger, sorted by finger then time)::

    time_s,finger,cmc_deg,mcp_deg,pip_deg,dip_deg,tip_x_mm,tip_y_mm,
    dip_x_mm,dip_y_mm,pip_x_mm,pip_y_mm,mcp_x_mm,mcp_y_mm

JSON holds the same frames plus metadata: problem, method, versions, per-frame
residuals and solver records.
"""

from __future__ import annotations

import csv
import io
import json
import os
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._io import atomic_write_text
from .errors import InputError
from .model import JOINTS, POINTS, Finger

CSV_COLUMNS: tuple[str, ...] = (
    "time_s",
    "finger",
    *(f"{j}_deg" for j in JOINTS),
    *(f"{p}_{a}_mm" for p in POINTS for a in ("x", "y")),
)
"""Trajectory CSV columns, in order."""


def output_times(start_s: float, end_s: float, fps: float, include_end: bool = False) -> np.ndarray:
    """The output grid ``start_s + k / fps`` for every ``k`` with the time ``<= end_s``.

    Parameters
    ----------
    start_s, end_s : float
        Span [s].
    fps : float
        Frame rate [1/s].
    include_end : bool
        Append ``end_s`` itself when it is not on the grid.

    Returns
    -------
    ndarray
        Frame times [s].
    """
    if not fps > 0:
        raise InputError(f"fps must be > 0, got {fps}")
    if not end_s >= start_s:
        raise InputError(f"output span end {end_s} s is before its start {start_s} s")
    n = int(np.floor((end_s - start_s) * fps + 1e-9)) + 1
    t = start_s + np.arange(n) / fps
    if include_end and end_s - t[-1] > 1e-9:
        t = np.append(t, end_s)
    return t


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
    frames : list of dict, optional
        Per-frame solver records (method, status, iterations, evaluations,
        wall time, residual).
    info : dict
        Method notes for this finger (e.g. which in-between scheme was used).
    """

    finger: Finger
    time_s: np.ndarray
    q_rad: np.ndarray
    target_mm: np.ndarray | None = None
    frames: list[dict[str, Any]] | None = None
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def points_mm(self) -> np.ndarray:
        """Positions of tip, dip, pip, mcp [mm], shape (n, 4, 2)."""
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


@dataclass
class Trajectory:
    """The result of any method on any problem.

    Attributes
    ----------
    fingers : dict
        ``name -> FingerTrajectory`` in hand order.
    method : str
        Registered method name.
    problem : str
        Problem name.
    stats : dict
        Method-level record: wall time [s], solver status, iterations, ...
    """

    fingers: dict[str, FingerTrajectory]
    method: str
    problem: str = ""
    stats: dict[str, Any] = field(default_factory=dict)

    def max_bound_violation_deg(self) -> float:
        """Largest bound violation over all fingers and frames [deg]."""
        return max(ft.bound_violation_deg() for ft in self.fingers.values())


def trajectory_to_csv(traj: Trajectory) -> str:
    """Render a trajectory as CSV text."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for name, ft in traj.fingers.items():
        deg = np.degrees(ft.q_rad)
        pts = ft.points_mm.reshape(len(ft.time_s), 8)
        for i, t in enumerate(ft.time_s):
            w.writerow(
                [f"{t:.9f}", name] + [f"{v:.12g}" for v in deg[i]] + [f"{v:.12g}" for v in pts[i]]
            )
    return buf.getvalue()


def package_versions() -> dict[str, str]:
    """Versions of Python, ocp-hand and its numerical dependencies."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in ("ocp-hand", "casadi", "numpy", "scipy", "nlopt"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _clean(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not np.isfinite(v):
        return None
    return v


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
        if ft.target_mm is not None:
            entry["target_x_mm"] = ft.target_mm[:, 0]
            entry["target_y_mm"] = ft.target_mm[:, 1]
        if ft.frames is not None:
            entry["frames"] = ft.frames
        if ft.info:
            entry["info"] = ft.info
        fingers[name] = entry
    doc = {
        "format": "ocp_hand.trajectory",
        "version": 1,
        "problem": traj.problem,
        "method": traj.method,
        "versions": package_versions(),
        "stats": traj.stats,
        **(extra or {}),
        "fingers": fingers,
    }
    return _clean(doc)


def write_trajectory(
    traj: Trajectory, path: str | os.PathLike[str], extra: dict[str, Any] | None = None
) -> None:
    """Write a trajectory atomically, CSV or JSON by the file suffix."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".json":
        atomic_write_text(p, json.dumps(trajectory_to_dict(traj, extra), indent=1) + "\n")
    elif suffix == ".csv":
        atomic_write_text(p, trajectory_to_csv(traj))
    else:
        raise InputError(f"{p}: unknown output format {p.suffix!r}; use .csv or .json")
