"""The trajectory as text: CSV (one row per output frame per finger, sorted by finger
then time) and JSON (the same frames plus metadata: problem, method, versions, per-frame
residuals and solver records). CSV columns::

    time_s,finger,cmc_deg,mcp_deg,pip_deg,dip_deg,tip_x_mm,tip_y_mm,
    dip_x_mm,dip_y_mm,pip_x_mm,pip_y_mm,mcp_x_mm,mcp_y_mm
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._io import json_ready
from .._versions import package_versions
from ..model import JOINTS, POINTS
from .core import CSV_COLUMNS, Trajectory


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


__all__ = ["trajectory_to_csv", "trajectory_to_dict"]
