"""Key frames: validated times and per-finger joint angles and/or fingertip targets.

CSV layout (one row per finger per key frame; ``#`` lines are comments)::

    time_s,finger,mcp_deg,pip_deg,dip_deg[,cmc_deg]
    time_s,finger,tip_x_mm,tip_y_mm

Both kinds of column may be present at once. Key frames for the 3D hand
(:func:`ocp_hand.model.make_finger_3d`) carry each finger's own joints and a third
fingertip coordinate in the palm frame::

    time_s,finger,cmc_deg,cmc_abd_deg,mcp_abd_deg,mcp_deg,pip_deg,dip_deg,ip_deg
    time_s,finger,tip_x_mm,tip_y_mm,tip_z_mm

A file is 3D when it has any of :data:`COLUMNS_3D`. In a 3D file each row fills its
finger's joints (the thumb ``cmc, cmc_abd, mcp, ip``; the others ``cmc, mcp_abd, mcp,
pip, dip``, their ``cmc`` optional where the problem fixes it) and leaves the other joint
cells empty. JSON layout::

    {"format": "ocp_hand.keyframes", "version": 1,
     "fingers": {"index": {"time_s": [...], "mcp_deg": [...], ...}}}

Parsing (:func:`parse_keyframes_csv`, :func:`parse_keyframes_json`) works on
text and is separate from file I/O (:func:`read_keyframes`). Every bad input
raises :class:`~ocp_hand.errors.InputError` with one line naming the source,
the row and column or key, and what is wrong.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ._io import atomic_write_text, json_text, read_text
from .anthropometry import FINGERS
from .errors import InputError, InputWarning
from .model import FINGER_JOINTS_3D, JOINTS, REACH_TOLERANCE, THUMB_JOINTS_3D, Finger, Hand

ANGLE_COLUMNS: tuple[str, ...] = ("mcp_deg", "pip_deg", "dip_deg")
"""Required joint-angle columns; ``cmc_deg`` is optional."""
TIP_COLUMNS: tuple[str, ...] = ("tip_x_mm", "tip_y_mm")
"""Fingertip-target columns."""
TIP_COLUMNS_3D: tuple[str, ...] = (*TIP_COLUMNS, "tip_z_mm")
"""Fingertip-target columns in 3D (the palm frame)."""
COLUMNS_3D: tuple[str, ...] = ("cmc_abd_deg", "mcp_abd_deg", "ip_deg", "tip_z_mm")
"""Columns only a 3D key-frame file has."""
ANGLE_COLUMNS_3D: tuple[str, ...] = (
    "cmc_deg",
    "cmc_abd_deg",
    "mcp_abd_deg",
    "mcp_deg",
    "pip_deg",
    "dip_deg",
    "ip_deg",
)
"""Every joint-angle column of a 3D file."""
REPAIRED_COLUMN = "repaired"
"""The column that marks a key frame filled in by a repair (1) or measured (0 or empty)."""
KNOWN_COLUMNS: tuple[str, ...] = tuple(
    dict.fromkeys(("time_s", "finger", *ANGLE_COLUMNS_3D, *TIP_COLUMNS_3D, REPAIRED_COLUMN))
)


def joints_3d(finger: str) -> tuple[str, ...]:
    """The joints of ``finger`` in 3D, proximal to distal."""
    return THUMB_JOINTS_3D if finger == "thumb" else FINGER_JOINTS_3D


@dataclass(frozen=True)
class FingerKeyFrames:
    """Key frames of one finger.

    Attributes
    ----------
    finger : str
        Finger name.
    time_s : ndarray, shape (n,)
        Strictly increasing key-frame times [s].
    angles_deg : ndarray, shape (n, len(joints)), or None
        Joint angles [deg] of :attr:`joints`; the cmc column is NaN where the source did
        not give it (the finger's fixed value is used then).
    tip_mm : ndarray, shape (n, 2) or (n, 3), or None
        Fingertip targets (x, y[, z]) [mm].
    rows : tuple of int
        Source row (CSV line number, or JSON index) of each key frame, for messages.
    joints : tuple of str
        The joints of the angle columns: (cmc, mcp, pip, dip) for the planar finger, the
        finger's 3D joints (:func:`joints_3d`) for the 3D hand.
    three_d : bool
        Whether the key frames are for the 3D hand.
    repaired : ndarray of bool, shape (n,), or None
        Which key frames were filled in from the other fingers or the finger's own key
        frames (:mod:`ocp_hand.synergy.repair`), not measured; None: all measured. A
        repaired key frame's row is -1.
    """

    finger: str
    time_s: np.ndarray
    angles_deg: np.ndarray | None = None
    tip_mm: np.ndarray | None = None
    rows: tuple[int, ...] = ()
    joints: tuple[str, ...] = JOINTS
    three_d: bool = False
    repaired: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.time_s.size)

    def tips(self, finger: Finger) -> np.ndarray:
        """Key-frame fingertip positions [mm], shape (n, dim): the file's targets, else FK of
        its angles on ``finger``."""
        if self.tip_mm is not None:
            return self.tip_mm
        return finger.tip(self.angles_rad(finger.fixed_deg, finger.rest_deg))

    def where(self, k: int, row_label: str = "row") -> str:
        """``"line 12: "`` (or ``"index 3: "``) for key frame ``k``, for messages."""
        if not self.rows:
            return ""
        if self.rows[k] < 0:
            return f"repaired key frame at {self.time_s[k]:g} s: "
        return f"{row_label} {self.rows[k]}: "

    def angles_rad(
        self,
        fixed_deg: Mapping[str, float] | None = None,
        rest_deg: Mapping[str, float] | None = None,
    ) -> np.ndarray:
        """Joint angles [rad], shape (n, len(joints)), with fixed joints and missing values
        filled.

        Parameters
        ----------
        fixed_deg : dict, optional
            Fixed joint values [deg]; they override the key frames' values.
        rest_deg : dict, optional
            Values [deg] for the cells the key frames leave empty (NaN: a joint the glove
            does not measure), :attr:`~ocp_hand.model.Finger.rest_deg`.
        """
        if self.angles_deg is None:
            raise InputError(
                f"{self.finger}: key frames have no joint angles (fingertip targets only)"
            )
        a = self.angles_deg.copy()
        for j, v in (fixed_deg or {}).items():
            a[:, self.joints.index(j)] = v
        if np.isnan(a).any():  # (the usual key frames have none: one test, on every solve)
            for j, v in (rest_deg or {}).items():
                col = a[:, self.joints.index(j)]
                col[np.isnan(col)] = v
            gaps = np.isnan(a).any(axis=0)
            if gaps.any():
                j = self.joints[int(np.flatnonzero(gaps)[0])]
                raise InputError(
                    f"{self.finger}: key frames give no {j}_deg and the {j} joint is not fixed"
                )
        return np.radians(a)


@dataclass(frozen=True)
class KeyFrames:
    """Key frames of one grasp, per finger.

    Attributes
    ----------
    fingers : dict
        ``finger name -> FingerKeyFrames``, in :data:`~ocp_hand.anthropometry.FINGERS` order.
    source : str
        Where they came from (a path, or a description).
    """

    fingers: dict[str, FingerKeyFrames]
    source: str = "<memory>"
    notes: tuple[str, ...] = field(default=())
    row_label: str = "row"
    """What ``FingerKeyFrames.rows`` counts, for messages: ``line`` (CSV), ``index`` (JSON)."""

    def __getitem__(self, finger: str) -> FingerKeyFrames:
        try:
            return self.fingers[finger]
        except KeyError:
            raise InputError(
                f"{self.source}: no key frames for finger {finger!r} "
                f"(the file has {', '.join(self.fingers) or 'none'})"
            ) from None

    @property
    def names(self) -> tuple[str, ...]:
        """Finger names present."""
        return tuple(self.fingers)

    @property
    def span_s(self) -> tuple[float, float]:
        """Earliest and latest key-frame time over all fingers [s]."""
        t0 = min(float(k.time_s[0]) for k in self.fingers.values())
        t1 = max(float(k.time_s[-1]) for k in self.fingers.values())
        return t0, t1

    @property
    def has_angles(self) -> bool:
        """True when every finger has joint angles."""
        return all(k.angles_deg is not None for k in self.fingers.values())

    @property
    def has_tips(self) -> bool:
        """True when every finger has fingertip targets."""
        return all(k.tip_mm is not None for k in self.fingers.values())

    @property
    def three_d(self) -> bool:
        """True for key frames of the 3D hand."""
        return any(k.three_d for k in self.fingers.values())


def _number(text: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{where}: {text.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: value {text.strip()!r} is not finite")
    return v


Rows = dict[str, list[tuple[int, float, list[float] | None, list[float] | None, bool]]]


def _assemble(source: str, per_finger: Rows, where_row: str, three_d: bool = False) -> KeyFrames:
    fingers: dict[str, FingerKeyFrames] = {}
    for name in [f for f in FINGERS if f in per_finger]:
        items = per_finger[name]
        if len(items) < 2:
            raise InputError(
                f"{source}: finger {name!r} has {len(items)} key frame; at least 2 are needed"
            )
        times = np.array([it[1] for it in items])
        for k in range(1, len(items)):
            if not times[k] > times[k - 1]:
                kind = "repeats" if times[k] == times[k - 1] else "goes back from"
                raise InputError(
                    f"{source}: {where_row} {items[k][0]}: time_s {times[k]:g} {kind} "
                    f"{times[k - 1]:g} for finger {name!r}; times must strictly increase"
                )
        angles = None if items[0][2] is None else np.array([it[2] for it in items], dtype=float)
        tips = None if items[0][3] is None else np.array([it[3] for it in items], dtype=float)
        joints = joints_3d(name) if three_d else JOINTS
        rows = tuple(it[0] for it in items)
        flags = np.array([it[4] for it in items], dtype=bool)
        repaired = flags if flags.any() else None
        fingers[name] = FingerKeyFrames(name, times, angles, tips, rows, joints, three_d, repaired)
    if not fingers:
        raise InputError(f"{source}: no key frames")
    return KeyFrames(fingers, source, row_label=where_row)


def parse_keyframes_csv(text: str, source: str = "<text>") -> KeyFrames:
    """Parse key-frame CSV text.

    Parameters
    ----------
    text : str
        CSV content; lines starting with ``#`` are comments.
    source : str
        Name used in messages (usually the file path).

    Returns
    -------
    KeyFrames
    """
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())]
    body = [(n, ln) for n, ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise InputError(f"{source}: no header and no rows")
    header_line, header_text = body[0]
    header = [h.strip() for h in next(csv.reader([header_text]))]
    for h in header:
        if h not in KNOWN_COLUMNS:
            raise InputError(
                f"{source}: line {header_line}: unknown column {h!r}; "
                f"known: {', '.join(KNOWN_COLUMNS)}"
            )
    if len(set(header)) != len(header):
        raise InputError(f"{source}: line {header_line}: a column is repeated")
    for req in ("time_s", "finger"):
        if req not in header:
            raise InputError(f"{source}: line {header_line}: missing column {req!r}")
    three_d = any(c in header for c in COLUMNS_3D)
    angle_cols = ANGLE_COLUMNS_3D if three_d else ANGLE_COLUMNS
    tip_cols = TIP_COLUMNS_3D if three_d else TIP_COLUMNS
    has_angles = any(c in header for c in angle_cols if c != "cmc_deg")
    has_tips = any(c in header for c in tip_cols)
    if not has_angles and not has_tips:
        raise InputError(
            f"{source}: line {header_line}: needs joint-angle columns "
            f"({', '.join(ANGLE_COLUMNS)}) or fingertip columns ({', '.join(TIP_COLUMNS)})"
        )
    groups = ((() if three_d else ANGLE_COLUMNS, has_angles), (tip_cols, has_tips))
    for group, present in groups:
        if present:
            for c in group:
                if c not in header:
                    raise InputError(f"{source}: line {header_line}: missing column {c!r}")
    if len(body) < 2:
        raise InputError(f"{source}: header only, no key-frame rows")
    col = {h: i for i, h in enumerate(header)}
    per_finger: Rows = {}
    for n, ln in body[1:]:
        cells = next(csv.reader([ln]))
        if len(cells) != len(header):
            raise InputError(
                f"{source}: line {n}: {len(cells)} fields, the header has {len(header)}"
            )

        def val(c: str, n: int = n, cells: list[str] = cells) -> float:
            return _number(cells[col[c]], f"{source}: line {n}, column {c}")

        finger = cells[col["finger"]].strip()
        if finger not in FINGERS:
            raise InputError(
                f"{source}: line {n}, column finger: unknown finger {finger!r}; "
                f"known: {', '.join(FINGERS)}"
            )
        t = val("time_s")
        angles = None
        if three_d:
            given = {c: cells[col[c]] for c in ANGLE_COLUMNS_3D if c in col}
            if has_angles:
                angles = _angles_3d(finger, given, f"{source}: line {n}")
        elif has_angles:
            cmc = val("cmc_deg") if "cmc_deg" in col else math.nan
            angles = [cmc, val("mcp_deg"), val("pip_deg"), val("dip_deg")]
        tips = [val(c) for c in tip_cols] if has_tips else None
        flag = cells[col[REPAIRED_COLUMN]].strip() if REPAIRED_COLUMN in col else ""
        if flag not in ("", "0", "1"):
            raise InputError(
                f"{source}: line {n}, column {REPAIRED_COLUMN}: {flag!r} is not 0, 1 or empty"
            )
        per_finger.setdefault(finger, []).append((n, t, angles, tips, flag == "1"))
    return _assemble(source, per_finger, "line", three_d)


def _angles_3d(finger: str, given: Mapping[str, str], where: str) -> list[float]:
    """One 3D row's angles [deg] in ``finger``'s joint order, from its cells by column
    (text; empty where the row has no value): its own joints filled (``cmc`` may be
    empty, NaN then, except the thumb's), the other joints' cells empty."""
    own = joints_3d(finger)
    for c, text in given.items():
        if text.strip() and c.removesuffix("_deg") not in own:
            raise InputError(
                f"{where}, column {c}: a {finger} row gives {c}, which the {finger} does not "
                f"have in 3D (its joints: {', '.join(own)}); leave the cell empty"
            )
    out = []
    for j in own:
        c = f"{j}_deg"
        text = given.get(c, "")
        if not text.strip():
            if j == "cmc" and finger != "thumb":
                out.append(math.nan)
                continue
            raise InputError(f"{where}, column {c}: the {finger}'s {j} angle is missing")
        out.append(_number(text, f"{where}, column {c}"))
    return out


def parse_keyframes_json(text: str, source: str = "<text>") -> KeyFrames:
    """Parse key-frame JSON text (see the module docstring for the layout)."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{source}: not valid JSON: {exc.msg} at line {exc.lineno}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("fingers"), dict):
        raise InputError(f"{source}: key 'fingers' missing or not an object")
    for k in doc:
        if k not in ("format", "version", "fingers", "source", "notes"):
            raise InputError(f"{source}: unknown key {k!r}")
    per_finger: Rows = {}
    three_d = any(
        isinstance(cols, dict) and any(c in cols for c in COLUMNS_3D)
        for cols in doc["fingers"].values()
    )
    angle_cols = ANGLE_COLUMNS_3D if three_d else ANGLE_COLUMNS
    tip_cols = TIP_COLUMNS_3D if three_d else TIP_COLUMNS
    for finger, cols in doc["fingers"].items():
        if finger not in FINGERS:
            raise InputError(
                f"{source}: key fingers.{finger}: unknown finger; known: {', '.join(FINGERS)}"
            )
        if not isinstance(cols, dict):
            raise InputError(f"{source}: key fingers.{finger}: must be an object of columns")
        for c in cols:
            if c not in KNOWN_COLUMNS or c == "finger":
                raise InputError(f"{source}: key fingers.{finger}.{c}: unknown column")
        if "time_s" not in cols:
            raise InputError(f"{source}: key fingers.{finger}.time_s: missing")
        n = len(cols["time_s"]) if isinstance(cols["time_s"], list) else -1
        values: dict[str, list[float]] = {}
        flags = cols.get(REPAIRED_COLUMN, [False] * max(n, 0))
        if not (
            isinstance(flags, list) and len(flags) == n and all(isinstance(x, bool) for x in flags)
        ):
            raise InputError(
                f"{source}: key fingers.{finger}.{REPAIRED_COLUMN}: must be a list of "
                "true/false as long as time_s"
            )
        for c, v in cols.items():
            if c == REPAIRED_COLUMN:
                continue
            if not isinstance(v, list) or len(v) != n:
                raise InputError(
                    f"{source}: key fingers.{finger}.{c}: must be a list as long as time_s"
                )
            out = []
            for i, x in enumerate(v):
                where = f"{source}: key fingers.{finger}.{c}[{i}]"
                if isinstance(x, bool) or not isinstance(x, int | float):
                    raise InputError(f"{where}: {x!r} is not a number")
                if not math.isfinite(x):
                    raise InputError(f"{where}: value is not finite")
                out.append(float(x))
            values[c] = out
        has_angles = any(c in values for c in angle_cols if c != "cmc_deg")
        has_tips = any(c in values for c in tip_cols)
        groups = ((() if three_d else ANGLE_COLUMNS, has_angles), (tip_cols, has_tips))
        for group, present in groups:
            for c in group:
                if present and c not in values:
                    raise InputError(f"{source}: key fingers.{finger}.{c}: missing")
        if not has_angles and not has_tips:
            raise InputError(f"{source}: key fingers.{finger}: no angle or fingertip columns")
        items = per_finger.setdefault(finger, [])
        for i in range(n):
            angles = None
            if three_d and has_angles:
                given = {c: repr(values[c][i]) for c in ANGLE_COLUMNS_3D if c in values}
                angles = _angles_3d(finger, given, f"{source}: key fingers.{finger}[{i}]")
            elif has_angles:
                cmc = values["cmc_deg"][i] if "cmc_deg" in values else math.nan
                angles = [cmc, values["mcp_deg"][i], values["pip_deg"][i], values["dip_deg"][i]]
            tips = [values[c][i] for c in tip_cols] if has_tips else None
            items.append((i, values["time_s"][i], angles, tips, bool(flags[i])))
    return _assemble(source, per_finger, "index", three_d)


def read_keyframes(path: str | os.PathLike[str]) -> KeyFrames:
    """Read key frames from a ``.csv`` or ``.json`` file."""
    p = Path(path)
    text = read_text(p, "key-frame file")
    if p.suffix.lower() == ".json":
        return parse_keyframes_json(text, str(p))
    if p.suffix.lower() in (".csv", ".txt", ""):
        return parse_keyframes_csv(text, str(p))
    raise InputError(f"{p}: unknown key-frame format {p.suffix!r}; use .csv or .json")


def check_bounds(keyframes: KeyFrames, hand: Hand, clip: bool = False) -> KeyFrames:
    """Check key-frame joint angles against the hand's bounds.

    Parameters
    ----------
    keyframes : KeyFrames
        Key frames to check.
    hand : Hand
        Hand whose fingers give the bounds [deg].
    clip : bool
        If False (default), the first value outside its bound raises an
        :class:`InputError` naming finger, time, joint, value and bound. If
        True, values are clipped to the bounds and a :class:`UserWarning`
        lists every clipped value.

    Returns
    -------
    KeyFrames
        The key frames, clipped where asked.
    """
    clipped: list[str] = []
    fingers = dict(keyframes.fingers)
    for name in keyframes.names:
        kf = fingers[name]
        finger = hand[name]
        if kf.angles_deg is None:
            continue
        a = kf.angles_deg.copy()
        for ji, joint in enumerate(kf.joints):
            if joint in finger.fixed_deg:
                continue
            lo, hi = finger.bounds_deg[joint]
            col = a[:, ji]
            outside = (col < lo - 1e-9) | (col > hi + 1e-9)  # NaN (a gap) is neither
            for k in map(int, np.flatnonzero(outside)):
                v = a[k, ji]
                bound = f"[{lo:g}, {hi:g}]"
                msg = f"{name} at t={kf.time_s[k]:g} s: {joint}_deg = {v:g} outside bounds {bound}"
                if not clip:
                    row = kf.where(k, keyframes.row_label)
                    raise InputError(f"{keyframes.source}: {row}{msg} (use --clip to clip)")
                a[k, ji] = min(max(v, lo), hi)
                clipped.append(f"{msg} -> {a[k, ji]:g}")
        fingers[name] = replace(kf, angles_deg=a)
    if clipped:
        warnings.warn(
            f"{keyframes.source}: clipped {len(clipped)} value(s): " + "; ".join(clipped),
            InputWarning,
            stacklevel=2,
        )
    return replace(keyframes, fingers=fingers, notes=(*keyframes.notes, *clipped))


def targets_at(t_key: np.ndarray, tips: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Fingertip targets at times ``t``: the key-frame tip where ``t`` is a key time, else NaN.

    Parameters
    ----------
    t_key : ndarray, shape (n,)
        Key-frame times [s].
    tips : ndarray, shape (n, 2)
        Key-frame fingertips [mm].
    t : ndarray, shape (m,)
        Times [s].
    """
    t = np.asarray(t, dtype=float)
    tips = np.asarray(tips, dtype=float)
    out = np.full((t.size, *tips.shape[1:]), np.nan)
    if t_key.size == 0:
        return out
    hi = np.clip(np.searchsorted(t_key, t), 0, t_key.size - 1)
    lo = np.clip(hi - 1, 0, t_key.size - 1)
    near = np.where(np.abs(t_key[lo] - t) <= np.abs(t_key[hi] - t), lo, hi)
    on = np.abs(t_key[near] - t) <= 1e-9
    out[on] = tips[near[on]]
    return out


def check_reach(keyframes: KeyFrames, hand: Hand) -> KeyFrames:
    """Check fingertip targets against each finger's reach.

    A target up to :data:`~ocp_hand.model.REACH_TOLERANCE` of the finger's length
    past its reach (a stretched finger written with 3 or 6 decimals) is moved
    onto the reach, noted; one farther out is an :class:`InputError` that says by
    how much.
    """
    fingers = dict(keyframes.fingers)
    notes: list[str] = []
    for name in keyframes.names:
        kf = fingers[name]
        fg = hand[name]
        if kf.tip_mm is None or fg.dim == 3:  # 3D: ocp_hand.ik.reach
            continue
        cmc = np.radians(
            kf.angles_deg[:, 0]
            if kf.angles_deg is not None and "cmc" not in fg.fixed_deg
            else np.full(len(kf), fg.cmc_deg)
        )
        cmc = np.where(np.isnan(cmc), np.radians(fg.cmc_deg), cmc)
        tips = kf.tip_mm.copy()
        tol = REACH_TOLERANCE * fg.reach_mm
        for k in range(len(kf)):
            past = float(fg.beyond_reach_mm(tips[k], float(cmc[k])))
            if past <= 0:
                continue
            if past > tol:
                raise InputError(
                    f"{keyframes.source}: {kf.where(k, keyframes.row_label)}{name} at "
                    f"t={kf.time_s[k]:g} s: fingertip target ({tips[k, 0]:.6g}, "
                    f"{tips[k, 1]:.6g}) mm is {past:.3g} mm beyond the finger's reach "
                    f"({fg.distal_reach_mm():.6g} mm from the mcp joint; rounding up to "
                    f"{tol:.2g} mm is accepted)"
                )
            d = fg.mcp_position_mm(float(cmc[k]))
            r = tips[k] - d
            tips[k] = d + r * (fg.distal_reach_mm() / np.linalg.norm(r))
            notes.append(f"{name} at t={kf.time_s[k]:g} s: target {past:.2g} mm past reach, moved")
        fingers[name] = replace(kf, tip_mm=tips)
    return replace(keyframes, fingers=fingers, notes=(*keyframes.notes, *notes))


def check_dimension(keyframes: KeyFrames, hand: Hand, where: str) -> None:
    """Refuse key frames made for the other model: 3D key frames (:data:`COLUMNS_3D`) for a
    planar hand, or planar key frames for the 3D hand.

    Parameters
    ----------
    where : str
        The problem's name for the message (its file).
    """
    if keyframes.three_d == (hand.dim == 3):
        return
    if keyframes.three_d:
        raise InputError(
            f"{keyframes.source}: the key frames are for the 3D hand (they have 3D columns: "
            f"{', '.join(COLUMNS_3D)}), but {where} has the planar hand; set "
            f'[hand] model = "3d" or give planar key frames'
        )
    raise InputError(
        f"{keyframes.source}: the key frames are planar (no {', '.join(COLUMNS_3D)}), but "
        f"{where} has the 3D hand; give each finger's 3D joints or tip_x_mm, tip_y_mm, "
        "tip_z_mm"
    )


def check_cmc(keyframes: KeyFrames, hand: Hand) -> list[str]:
    """Warnings for key-frame ``cmc_deg`` values that a fixed cmc overrides (one per finger)."""
    out = []
    for name in keyframes.names:
        kf = keyframes[name]
        fg = hand[name]
        if kf.angles_deg is None or "cmc" not in fg.fixed_deg:
            continue
        given = kf.angles_deg[:, 0]
        if kf.three_d:
            given = given[~np.isnan(given)]
        differ = np.flatnonzero(np.abs(given - fg.fixed_deg["cmc"]) > 1e-9)
        if differ.size:
            k = int(differ[0])
            out.append(
                f"{keyframes.source}: {kf.where(k, keyframes.row_label)}{name}: the key frames' "
                f"cmc_deg ({given[k]:g} at t={kf.time_s[k]:g} s, {differ.size} value(s) in all) "
                f"is overridden by the problem's fixed cmc = {fg.fixed_deg['cmc']:g} deg"
            )
    return out


def _columns(kf: FingerKeyFrames) -> dict[str, np.ndarray]:
    """A finger's key frames as columns (angles [deg] and/or tips [mm]); a cmc column that
    is not given (NaN: anywhere in a planar file, throughout in a 3D one) is left out."""
    cols: dict[str, np.ndarray] = {}
    if kf.angles_deg is not None:
        for i, j in enumerate(kf.joints):
            gap = np.isnan(kf.angles_deg[:, i])
            if j == "cmc" and (gap.all() if kf.three_d else gap.any()):
                continue
            cols[f"{j}_deg"] = kf.angles_deg[:, i]
    if kf.tip_mm is not None:
        for i, c in enumerate(TIP_COLUMNS_3D[: kf.tip_mm.shape[1]]):
            cols[c] = kf.tip_mm[:, i]
    if kf.repaired is not None:
        cols[REPAIRED_COLUMN] = kf.repaired.astype(float)
    return cols


def keyframes_to_csv(keyframes: KeyFrames, header_comment: str = "") -> str:
    """Render key frames as CSV text (angles and/or tips, whatever they carry); a 3D
    file's cells of joints a finger does not have are empty."""
    buf = io.StringIO()
    for line in header_comment.splitlines():
        buf.write(f"# {line}\n" if line else "#\n")
    per_finger = {name: _columns(kf) for name, kf in keyframes.fingers.items()}
    if not keyframes.three_d:  # every finger the same columns: cmc only where all give it
        common = set.intersection(*(set(c) for c in per_finger.values())) | {REPAIRED_COLUMN}
        per_finger = {
            n: {c: v for c, v in cs.items() if c in common} for n, cs in per_finger.items()
        }
    names = dict.fromkeys(c for cs in per_finger.values() for c in cs)
    cols = ["time_s", "finger", *(c for c in KNOWN_COLUMNS if c in names)]
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for kf in keyframes.fingers.values():
        own = per_finger[kf.finger]
        for k in range(len(kf)):
            row: list[str] = [f"{kf.time_s[k]:.6f}", kf.finger]
            for c in cols[2:]:
                v = own.get(c)
                if c == REPAIRED_COLUMN:
                    row.append("1" if v is not None and v[k] else "0")
                elif v is None or np.isnan(v[k]):
                    row.append("")
                else:
                    row.append(f"{v[k]:.9f}" if c.endswith("_mm") else f"{v[k]:.6f}")
            w.writerow(row)
    return buf.getvalue()


def keyframes_to_json(keyframes: KeyFrames) -> str:
    """Render key frames as JSON text."""
    fingers: dict[str, dict[str, list[float]]] = {}
    for kf in keyframes.fingers.values():
        cols = {"time_s": kf.time_s.tolist()}
        for c, v in _columns(kf).items():
            if c == REPAIRED_COLUMN:
                cols[c] = [bool(x) for x in v]
            elif not np.isnan(v).any():  # a cmc the source does not give throughout
                cols[c] = v.tolist()
        fingers[kf.finger] = cols
    doc = {"format": "ocp_hand.keyframes", "version": 1, "fingers": fingers}
    return json_text(doc)


def write_keyframes(keyframes: KeyFrames, path: str | os.PathLike[str], comment: str = "") -> None:
    """Write key frames atomically as CSV or JSON, chosen by the file suffix."""
    p = Path(path)
    if p.suffix.lower() == ".json":
        atomic_write_text(p, keyframes_to_json(keyframes))
    else:
        atomic_write_text(p, keyframes_to_csv(keyframes, comment))
