"""A written trajectory read back for motion out: per finger, the times, the joint angles
(cmc, mcp, pip, dip) [deg] and the link lengths measured from the first frame's joint
positions (:func:`read_trajectory`: what ``ocp-hand solve`` wrote, CSV or JSON), or made
from a :class:`~ocp_hand.trajectory.core.Trajectory` in memory (:func:`motion_of`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass

import numpy as np

from .._io import read_text
from ..errors import InputError
from ..kinematics import Chain, chain_from_dict
from .core import Trajectory

JOINT_NAMES = ("cmc", "mcp", "pip", "dip")
ANGLE_COLUMNS = ("cmc_deg", "mcp_deg", "pip_deg", "dip_deg")
POINT_COLUMNS = (
    "mcp_x_mm",
    "mcp_y_mm",
    "pip_x_mm",
    "pip_y_mm",
    "dip_x_mm",
    "dip_y_mm",
    "tip_x_mm",
    "tip_y_mm",
)


@dataclass(frozen=True)
class FingerMotion:
    """One finger of a written trajectory."""

    finger: str
    time_s: np.ndarray
    angles_deg: np.ndarray
    """(n, 4): cmc, mcp, pip, dip."""
    lengths_mm: tuple[float, ...]
    """Metacarpal, proximal, middle, distal, measured from the first frame's points."""
    points_mm: np.ndarray | None = None
    """The 3D hand's joint positions (n, P, 3) [mm] in the palm frame, base to tip (None for
    the planar finger, whose points follow from the angles)."""
    chain: Chain | None = None
    """The 3D finger's kinematic chain (its angles are in the chain's joint order); None for
    the planar finger, and for a 3D finger read from a file that does not carry it (CSV)."""
    rest_deg: np.ndarray | None = None
    """The 3D finger's rest pose [deg], one value a joint (with :attr:`chain`)."""
    keyframe_s: np.ndarray | None = None
    """The times of the key frames it was solved from [s] (None where the file has none)."""


def _lengths(points: np.ndarray) -> tuple[float, float, float, float]:
    """Link lengths from one frame's (mcp, pip, dip, tip) points, the base at the origin."""
    chain = np.vstack([[0.0, 0.0], points.reshape(4, 2)])
    d = np.linalg.norm(np.diff(chain, axis=0), axis=1)
    return (float(d[0]), float(d[1]), float(d[2]), float(d[3]))


def read_trajectory(path: str | os.PathLike[str]) -> dict[str, FingerMotion]:
    """Read a trajectory CSV or JSON that ``ocp-hand solve`` wrote.

    Raises
    ------
    InputError
        A file that is not such a trajectory (naming the row or key).
    """
    text = read_text(path, "trajectory file")
    if str(path).lower().endswith(".json"):
        return _read_json(text, str(path))
    rows = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    reader = csv.DictReader(io.StringIO("\n".join(rows)))
    if "tip_z_mm" in (reader.fieldnames or []):
        return _read_csv_3d(reader, str(path))
    need = ("time_s", "finger", *ANGLE_COLUMNS, *POINT_COLUMNS)
    missing = [c for c in need if c not in (reader.fieldnames or [])]
    if missing:
        raise InputError(
            f"{path}: not a trajectory CSV from `ocp-hand solve` (no column {missing[0]!r})"
        )
    acc: dict[str, list[list[float]]] = {}
    for n, row in enumerate(reader, start=2):
        try:
            vals = [float(row[c]) for c in need[2:]] + [float(row["time_s"])]
        except (TypeError, ValueError):
            raise InputError(f"{path}: row {n}: a value is not a number") from None
        bad = [c for c, v in zip((*need[2:], "time_s"), vals, strict=True) if not math.isfinite(v)]
        if bad:
            raise InputError(f"{path}: row {n}: {bad[0]} is not a finite number")
        acc.setdefault(row["finger"], []).append(vals)
    if not acc:
        raise InputError(f"{path}: no trajectory rows")
    out = {}
    for f, rows_of in acc.items():
        a = np.array(rows_of)
        out[f] = FingerMotion(f, a[:, -1], a[:, 0:4], _lengths(a[0, 4:12]))
    return out


def _number_cells(row: dict[str, str], cols: list[str], where: str) -> list[float] | None:
    """The row's numbers in ``cols``, or None when they are all empty (a joint or point the
    finger does not have); a partly empty or bad group is an error."""
    cells = [(row.get(c) or "").strip() for c in cols]
    if not any(cells):
        return None
    try:
        vals = [float(c) for c in cells]
    except ValueError:
        raise InputError(f"{where}: a value of {cols[0]} is not a number") from None
    if not all(math.isfinite(v) for v in vals):
        raise InputError(f"{where}: {cols[0]} is not a finite number")
    return vals


def _read_csv_3d(reader: csv.DictReader[str], source: str) -> dict[str, FingerMotion]:
    """A 3D trajectory CSV (:mod:`.text`): per finger its angles and its points, base to tip
    (the columns it leaves empty are the joints and points it does not have)."""
    header = list(reader.fieldnames or [])
    joints = [c.removesuffix("_deg") for c in header if c.endswith("_deg")]
    points = [c.removesuffix("_x_mm") for c in header if c.endswith("_x_mm")]
    acc: dict[str, tuple[list[float], list[list[float]], list[list[float]]]] = {}
    for n, row in enumerate(reader, start=2):
        where = f"{source}: row {n}"
        t = _number_cells(row, ["time_s"], where)
        if t is None:
            raise InputError(f"{where}: time_s is empty")
        q = [_number_cells(row, [f"{j}_deg"], where) for j in joints]
        p = [_number_cells(row, [f"{k}_{a}_mm" for a in "xyz"], where) for k in points]
        times, angles, pts = acc.setdefault(row["finger"], ([], [], []))
        times.append(t[0])
        angles.append([v[0] for v in q if v is not None])
        pts.append([c for v in reversed(p) if v is not None for c in v])  # base to tip
    if not acc:
        raise InputError(f"{source}: no trajectory rows")
    out = {}
    for f, (times, angles, pts) in acc.items():
        if len({len(a) for a in angles}) != 1 or len({len(p) for p in pts}) != 1:
            raise InputError(f"{source}: finger {f}: its rows fill different columns")
        xyz = np.array(pts).reshape(len(times), -1, 3)
        lengths = tuple(float(v) for v in np.linalg.norm(np.diff(xyz[0], axis=0), axis=1))
        out[f] = FingerMotion(f, np.array(times), np.array(angles), lengths, xyz)
    return out


def _read_json(text: str, source: str) -> dict[str, FingerMotion]:
    try:
        doc = json.loads(text)
        fingers = doc["fingers"]
        out = {}
        for f, d in fingers.items():
            if "tip_z_mm" in d:  # the 3D hand: its own joints and points
                out[f] = _finger_json_3d(f, d, source)
                continue
            t = np.asarray(d["time_s"], dtype=float)
            q = np.column_stack([np.asarray(d[c], dtype=float) for c in ANGLE_COLUMNS])
            pts = np.array([d[c][0] for c in POINT_COLUMNS], dtype=float)
            for key, arr in (("time_s", t), ("angles", q), ("points", pts)):
                if not np.all(np.isfinite(arr)):
                    raise InputError(
                        f"{source}: fingers.{f}: {key} hold a value that is not a finite number"
                    )
            out[f] = FingerMotion(f, t, q, _lengths(pts), keyframe_s=_keyframes(d))
    except (ValueError, KeyError, TypeError, IndexError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{source}: not a trajectory JSON from `ocp-hand solve` ({exc})") from None
    if not out:
        raise InputError(f"{source}: no fingers")
    return out


def _finger_json_3d(f: str, d: dict[str, object], source: str) -> FingerMotion:
    """One finger of a 3D trajectory JSON (:func:`~.text.trajectory_to_dict`)."""
    t = np.asarray(d["time_s"], dtype=float)
    joints = [k for k in d if k.endswith("_deg") and isinstance(d[k], list)]
    names = [k.removesuffix("_x_mm") for k in d if k.endswith("_x_mm") and k != "target_x_mm"]
    q = np.column_stack([np.asarray(d[k], dtype=float) for k in joints])
    xyz = np.stack(
        [np.column_stack([np.asarray(d[f"{p}_{a}_mm"], dtype=float) for a in "xyz"])
         for p in reversed(names)],
        axis=1,
    )  # fmt: skip
    for key, arr in (("time_s", t), ("angles", q), ("points", xyz)):
        if not np.all(np.isfinite(arr)):
            raise InputError(
                f"{source}: fingers.{f}: {key} hold a value that is not a finite number"
            )
    lengths = tuple(float(v) for v in np.linalg.norm(np.diff(xyz[0], axis=0), axis=1))
    skeleton = d.get("skeleton")
    if not isinstance(skeleton, dict):  # an older file: no skeleton
        return FingerMotion(f, t, q, lengths, xyz, keyframe_s=_keyframes(d))
    chain = chain_from_dict(skeleton["chain"])
    rest = np.asarray(skeleton["rest_deg"], dtype=float)
    if chain.joint_names != tuple(k.removesuffix("_deg") for k in joints) or rest.shape != (
        len(joints),
    ):
        raise InputError(f"{source}: fingers.{f}.skeleton: its joints are not the finger's")
    return FingerMotion(f, t, q, lengths, xyz, chain, rest, _keyframes(d))


def _keyframes(d: dict[str, object]) -> np.ndarray | None:
    """A finger's key-frame times in a trajectory JSON, if it has them."""
    if "keyframe_time_s" not in d:
        return None
    times = np.asarray(d["keyframe_time_s"], dtype=float).ravel()
    if not np.all(np.isfinite(times)):
        raise ValueError("keyframe_time_s holds a value that is not a finite number")
    return times


def motion_of(traj: Trajectory) -> dict[str, FingerMotion]:
    """The motion of a trajectory in memory (every finger's times, angles and lengths)."""
    return {
        f: FingerMotion(
            f,
            ft.time_s,
            np.degrees(ft.q_rad),
            tuple(ft.finger.lengths_mm),
            None if ft.finger.dim == 2 else ft.points_mm[:, ::-1],
            ft.finger.chain,
            None if ft.finger.chain is None else np.array(list(ft.finger.rest_deg.values())),
            traj.keyframe_s.get(f),
        )
        for f, ft in traj.fingers.items()
    }


PALM_VIEW = (2, 1)
"""The palm-frame axes (z across the palm, y distal) the 2D drawings of a 3D hand show."""


def chains(motion: dict[str, FingerMotion]) -> dict[str, np.ndarray]:
    """``finger -> (n, 5, 2)`` base, mcp, pip, dip, tip positions [mm] from the angles; for
    the 3D hand ``(n, P, 2)``, its points base to tip seen on the palm (:data:`PALM_VIEW`)."""
    out = {}
    for f, m in motion.items():
        if m.points_mm is not None:
            out[f] = m.points_mm[:, :, list(PALM_VIEW)]
            continue
        acc = np.radians(np.cumsum(m.angles_deg, axis=1))
        seg = np.stack([np.sin(acc), np.cos(acc)], axis=2) * np.asarray(m.lengths_mm)[None, :, None]
        pts = np.concatenate([np.zeros((acc.shape[0], 1, 2)), np.cumsum(seg, axis=1)], axis=1)
        out[f] = pts
    return out


__all__ = [
    "ANGLE_COLUMNS",
    "JOINT_NAMES",
    "POINT_COLUMNS",
    "FingerMotion",
    "chains",
    "motion_of",
    "read_trajectory",
]
