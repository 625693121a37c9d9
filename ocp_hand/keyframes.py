"""Key frames: validated times and per-finger joint angles and/or fingertip targets.

CSV layout (one row per finger per key frame; ``#`` lines are comments)::

    time_s,finger,mcp_deg,pip_deg,dip_deg[,cmc_deg]
    time_s,finger,tip_x_mm,tip_y_mm

Both kinds of column may be present at once. JSON layout::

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
from .model import JOINTS, REACH_TOLERANCE, Finger, Hand

ANGLE_COLUMNS: tuple[str, ...] = ("mcp_deg", "pip_deg", "dip_deg")
"""Required joint-angle columns; ``cmc_deg`` is optional."""
TIP_COLUMNS: tuple[str, ...] = ("tip_x_mm", "tip_y_mm")
"""Fingertip-target columns."""
KNOWN_COLUMNS: tuple[str, ...] = ("time_s", "finger", "cmc_deg", *ANGLE_COLUMNS, *TIP_COLUMNS)


@dataclass(frozen=True)
class FingerKeyFrames:
    """Key frames of one finger.

    Attributes
    ----------
    finger : str
        Finger name.
    time_s : ndarray, shape (n,)
        Strictly increasing key-frame times [s].
    angles_deg : ndarray, shape (n, 4), or None
        Joint angles (cmc, mcp, pip, dip) [deg]; the cmc column is NaN where
        the source did not give it (the finger's fixed value is used then).
    tip_mm : ndarray, shape (n, 2), or None
        Fingertip targets (x, y) [mm].
    rows : tuple of int
        Source row (CSV line number, or JSON index) of each key frame, for messages.
    """

    finger: str
    time_s: np.ndarray
    angles_deg: np.ndarray | None = None
    tip_mm: np.ndarray | None = None
    rows: tuple[int, ...] = ()

    def __len__(self) -> int:
        return int(self.time_s.size)

    def tips(self, finger: Finger) -> np.ndarray:
        """Key-frame fingertip positions [mm], shape (n, 2): the file's targets, else FK of
        its angles on ``finger``."""
        if self.tip_mm is not None:
            return self.tip_mm
        return finger.tip(self.angles_rad(finger.fixed_deg))

    def where(self, k: int, row_label: str = "row") -> str:
        """``"line 12: "`` (or ``"index 3: "``) for key frame ``k``, for messages."""
        return f"{row_label} {self.rows[k]}: " if self.rows else ""

    def angles_rad(self, fixed_deg: Mapping[str, float] | None = None) -> np.ndarray:
        """Joint angles [rad], shape (n, 4), with missing cmc (and fixed joints) filled.

        Parameters
        ----------
        fixed_deg : dict, optional
            Fixed joint values [deg]; they override the key frames' values.
        """
        if self.angles_deg is None:
            raise InputError(
                f"{self.finger}: key frames have no joint angles (fingertip targets only)"
            )
        a = self.angles_deg.copy()
        for j, v in (fixed_deg or {}).items():
            a[:, JOINTS.index(j)] = v
        if np.isnan(a).any():
            raise InputError(
                f"{self.finger}: key frames give no cmc_deg and the cmc joint is not fixed"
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


def _number(text: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{where}: {text.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: value {text.strip()!r} is not finite")
    return v


def _assemble(
    source: str,
    per_finger: dict[str, list[tuple[int, float, list[float] | None, list[float] | None]]],
    where_row: str,
) -> KeyFrames:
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
        fingers[name] = FingerKeyFrames(name, times, angles, tips, tuple(it[0] for it in items))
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
    has_angles = any(c in header for c in ANGLE_COLUMNS)
    has_tips = any(c in header for c in TIP_COLUMNS)
    if not has_angles and not has_tips:
        raise InputError(
            f"{source}: line {header_line}: needs joint-angle columns "
            f"({', '.join(ANGLE_COLUMNS)}) or fingertip columns ({', '.join(TIP_COLUMNS)})"
        )
    for group, present in ((ANGLE_COLUMNS, has_angles), (TIP_COLUMNS, has_tips)):
        if present:
            for c in group:
                if c not in header:
                    raise InputError(f"{source}: line {header_line}: missing column {c!r}")
    if len(body) < 2:
        raise InputError(f"{source}: header only, no key-frame rows")
    col = {h: i for i, h in enumerate(header)}
    per_finger: dict[str, list[tuple[int, float, list[float] | None, list[float] | None]]] = {}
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
        if has_angles:
            cmc = val("cmc_deg") if "cmc_deg" in col else math.nan
            angles = [cmc, val("mcp_deg"), val("pip_deg"), val("dip_deg")]
        tips = [val("tip_x_mm"), val("tip_y_mm")] if has_tips else None
        per_finger.setdefault(finger, []).append((n, t, angles, tips))
    return _assemble(source, per_finger, "line")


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
    per_finger: dict[str, list[tuple[int, float, list[float] | None, list[float] | None]]] = {}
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
        for c, v in cols.items():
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
        has_angles = any(c in values for c in ANGLE_COLUMNS)
        has_tips = any(c in values for c in TIP_COLUMNS)
        for group, present in ((ANGLE_COLUMNS, has_angles), (TIP_COLUMNS, has_tips)):
            for c in group:
                if present and c not in values:
                    raise InputError(f"{source}: key fingers.{finger}.{c}: missing")
        if not has_angles and not has_tips:
            raise InputError(f"{source}: key fingers.{finger}: no angle or fingertip columns")
        items = per_finger.setdefault(finger, [])
        for i in range(n):
            angles = None
            if has_angles:
                cmc = values["cmc_deg"][i] if "cmc_deg" in values else math.nan
                angles = [cmc, values["mcp_deg"][i], values["pip_deg"][i], values["dip_deg"][i]]
            tips = [values["tip_x_mm"][i], values["tip_y_mm"][i]] if has_tips else None
            items.append((i, values["time_s"][i], angles, tips))
    return _assemble(source, per_finger, "index")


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
        for ji, joint in enumerate(JOINTS):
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
        if kf.tip_mm is None:
            continue
        fg = hand[name]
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


def check_cmc(keyframes: KeyFrames, hand: Hand) -> list[str]:
    """Warnings for key-frame ``cmc_deg`` values that a fixed cmc overrides (one per finger)."""
    out = []
    for name in keyframes.names:
        kf = keyframes[name]
        fg = hand[name]
        if kf.angles_deg is None or "cmc" not in fg.fixed_deg:
            continue
        given = kf.angles_deg[:, 0]
        differ = np.flatnonzero(np.abs(given - fg.fixed_deg["cmc"]) > 1e-9)
        if differ.size:
            k = int(differ[0])
            out.append(
                f"{keyframes.source}: {kf.where(k, keyframes.row_label)}{name}: the key frames' "
                f"cmc_deg ({given[k]:g} at t={kf.time_s[k]:g} s, {differ.size} value(s) in all) "
                f"is overridden by the problem's fixed cmc = {fg.fixed_deg['cmc']:g} deg"
            )
    return out


def keyframes_to_csv(keyframes: KeyFrames, header_comment: str = "") -> str:
    """Render key frames as CSV text (angles and/or tips, whatever they carry)."""
    buf = io.StringIO()
    for line in header_comment.splitlines():
        buf.write(f"# {line}\n" if line else "#\n")
    cols = ["time_s", "finger"]
    with_angles, with_tips = keyframes.has_angles, keyframes.has_tips
    with_cmc = with_angles and all(
        not np.isnan(k.angles_deg[:, 0]).any()  # type: ignore[index]
        for k in keyframes.fingers.values()
    )
    if with_cmc:
        cols.append("cmc_deg")
    if with_angles:
        cols += list(ANGLE_COLUMNS)
    if with_tips:
        cols += list(TIP_COLUMNS)
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for kf in keyframes.fingers.values():
        for k in range(len(kf)):
            row: list[str] = [f"{kf.time_s[k]:.6f}", kf.finger]
            if with_angles:
                a = kf.angles_deg[k]  # type: ignore[index]
                row += [f"{v:.6f}" for v in (a if with_cmc else a[1:])]
            if with_tips:
                row += [f"{v:.9f}" for v in kf.tip_mm[k]]  # type: ignore[index]
            w.writerow(row)
    return buf.getvalue()


def keyframes_to_json(keyframes: KeyFrames) -> str:
    """Render key frames as JSON text."""
    fingers: dict[str, dict[str, list[float]]] = {}
    for kf in keyframes.fingers.values():
        cols: dict[str, list[float]] = {"time_s": kf.time_s.tolist()}
        if kf.angles_deg is not None:
            if not np.isnan(kf.angles_deg[:, 0]).any():
                cols["cmc_deg"] = kf.angles_deg[:, 0].tolist()
            for i, c in enumerate(ANGLE_COLUMNS):
                cols[c] = kf.angles_deg[:, i + 1].tolist()
        if kf.tip_mm is not None:
            cols["tip_x_mm"] = kf.tip_mm[:, 0].tolist()
            cols["tip_y_mm"] = kf.tip_mm[:, 1].tolist()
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
