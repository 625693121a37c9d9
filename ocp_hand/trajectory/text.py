"""The trajectory as text: CSV (one row per output frame per finger, sorted by finger
then time) and JSON (the same frames plus metadata: problem, method, versions, per-frame
residuals and solver records). CSV columns::

    time_s,finger,cmc_deg,mcp_deg,pip_deg,dip_deg,tip_x_mm,tip_y_mm,
    dip_x_mm,dip_y_mm,pip_x_mm,pip_y_mm,mcp_x_mm,mcp_y_mm

For the 3D hand (:data:`CSV_ANGLES_3D`, :data:`CSV_POINTS_3D`): every joint any finger has,
then every point's x, y, z [mm] in the palm frame; a finger's cells for joints and points
it does not have (the thumb's pip, a long finger's ip) are empty::

    time_s,finger,cmc_deg,cmc_abd_deg,mcp_abd_deg,mcp_deg,pip_deg,dip_deg,ip_deg,
    tip_x_mm,tip_y_mm,tip_z_mm,dip_x_mm,...,cmc_z_mm
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._io import json_ready
from .._versions import package_versions
from ..kinematics import chain_as_dict
from .core import CSV_COLUMNS, Trajectory

CSV_ANGLES_3D: tuple[str, ...] = ("cmc", "cmc_abd", "mcp_abd", "mcp", "pip", "dip", "ip")
"""The 3D trajectory CSV's joints, in column order."""
CSV_POINTS_3D: tuple[str, ...] = ("tip", "dip", "pip", "ip", "mcp", "cmc")
"""The 3D trajectory CSV's points, in column order."""


def _csv_3d(traj: Trajectory) -> str:
    fingers = [ft.finger for ft in traj.fingers.values()]
    joints = [j for j in CSV_ANGLES_3D if any(j in f.joints for f in fingers)]
    points = [p for p in CSV_POINTS_3D if any(p in f.point_names for f in fingers)]
    header = [
        "time_s",
        "finger",
        *(f"{j}_deg" for j in joints),
        *(f"{p}_{a}_mm" for p in points for a in "xyz"),
    ]
    lines = [",".join(header)]
    for name, ft in traj.fingers.items():
        fg = ft.finger
        n = len(ft.time_s)
        cells: list[str] = ["%.9f", name]
        columns = [ft.time_s]
        for j in joints:
            if j in fg.joints:
                cells.append("%.12g")
                columns.append(np.degrees(ft.q_rad[:, fg.joints.index(j)]))
            else:
                cells.append("")
        for p in points:
            if p in fg.point_names:
                cells += ["%.12g"] * 3
                columns += list(ft.points_mm[:, fg.point_names.index(p), :].T)
            else:
                cells += [""] * 3
        fmt = ",".join(cells)
        table = np.column_stack(columns) if n else np.zeros((0, len(columns)))
        lines.extend(fmt % tuple(row) for row in table.tolist())
    lines.append("")
    return "\n".join(lines)


def trajectory_to_csv(traj: Trajectory) -> str:
    """Render a trajectory as CSV text (times to 1 ns, the rest to 12 significant digits)."""
    if any(ft.finger.dim == 3 for ft in traj.fingers.values()):
        return _csv_3d(traj)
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
        fg = ft.finger
        entry: dict[str, Any] = {
            "lengths_mm": list(fg.lengths_mm),
            "time_s": ft.time_s,
            **{f"{j}_deg": np.degrees(ft.q_rad[:, i]) for i, j in enumerate(fg.joints)},
            **{
                f"{p}_{a}_mm": pts[:, k, c]
                for k, p in enumerate(fg.point_names)
                for c, a in enumerate("xyz"[: fg.dim])
            },
            "residual_mm": ft.residual_mm,
            **({"keyframe_time_s": traj.keyframe_s[name]} if name in traj.keyframe_s else {}),
            "max_bound_violation_deg": ft.bound_violation_deg(),
        }
        if fg.chain is not None:  # the skeleton: what BVH, glTF and OpenXR's joints need
            entry["skeleton"] = {
                "chain": chain_as_dict(fg.chain),
                "rest_deg": list(fg.rest_deg.values()),
            }
        if ft.frames is not None:
            entry["frames"] = [fr.as_dict() for fr in ft.frames]
        if ft.target_mm is not None:
            for c, a in enumerate("xyz"[: ft.target_mm.shape[1]]):
                entry[f"target_{a}_mm"] = ft.target_mm[:, c]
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
