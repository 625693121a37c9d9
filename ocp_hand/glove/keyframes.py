"""Glove samples to joint time series and to key frames.

A sample's time is its sequence number over the glove's sample rate (the status
message's, else the layout's), counted from the first sample: bus timestamps jitter,
the glove's own clock does not. With no sequence signal, bus timestamps are used,
rounded to the sample grid of the layout's rate.

Key frames are taken every ``period_s`` from the first sample: a sample at the key
time (within a microsecond) is used as it is; otherwise each joint is interpolated
linearly between the samples on either side, when they are at most ``max_gap``
sample periods apart. A key frame a finger cannot have (its joints missing, stale
data) is left out for that finger and noted; key frames of different fingers need
not share times.

For the planar hand a key frame carries MCP, PIP and DIP flexion (the cmc angle given).
For the 3D hand (``three_d``) it carries each finger's 3D joints
(:func:`~ocp_hand.keyframes.joints_3d`) from the glove's signals by
:data:`GLOVE_TO_3D`: the glove's abduction becomes the MCP's (a long finger) or the CMC's
palmar abduction (the thumb), the thumb's DIP signal its IP; the joints the glove does
not measure (each ``cmc``: a long finger's metacarpal, the thumb's CMC flexion) are left
empty, and the solve gives them their rest values (:attr:`~ocp_hand.model.Finger.rest_deg`:
fixed, else 0 clipped into the bounds).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from ..anthropometry import FINGERS
from ..errors import InputError
from ..keyframes import FingerKeyFrames, KeyFrames, joints_3d
from ..model import DEFAULT_CMC_DEG, Finger
from .decode import DecodeCounts, Decoder, Sample

KEY_TIME_TOL_S = 1e-6
"""A sample this close to a key time is that key frame."""
MAX_GAP_SAMPLES = 3.0
"""Largest gap [sample periods] a key frame is interpolated across."""
KEYFRAME_JOINTS: tuple[str, ...] = ("mcp", "pip", "dip")
"""Joints a key frame needs (abduction is outside the planar model)."""

GLOVE_TO_3D: dict[str, dict[str, str]] = {
    "thumb": {"cmc_abd": "abd", "mcp": "mcp", "ip": "dip"},
    **{f: {"mcp_abd": "abd", "mcp": "mcp", "pip": "pip", "dip": "dip"} for f in FINGERS[1:]},
}
"""``finger -> 3D joint -> glove joint`` of the 3D hand's key frames (a joint not listed
is not measured: NaN, its rest value in the solve, :attr:`~ocp_hand.model.Finger.rest_deg`)."""


def glove_sources(finger: Finger) -> tuple[str | None, ...]:
    """For each joint of ``finger`` (:attr:`~ocp_hand.model.Finger.joints`), the glove joint
    that measures it, or None: the planar finger's MCP, PIP and DIP (its cmc is given), the
    3D hand's by :data:`GLOVE_TO_3D`."""
    if finger.dim == 3:
        to = GLOVE_TO_3D[finger.name]
        return tuple(to.get(j) for j in finger.joints)
    return tuple(j if j in KEYFRAME_JOINTS else None for j in finger.joints)


Series = dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]
"""``(finger, joint) -> (t_s, angle_deg)``, sorted by time."""


@dataclass
class Decoded:
    """Everything decoded from one stream of frames."""

    samples: list[Sample]
    counts: DecodeCounts
    sample_rate_hz: float
    serial: int | None
    notes: list[str] = field(default_factory=list)


def decode_all(messages: Iterable[object], decoder: Decoder) -> Decoded:
    """Feed every message through ``decoder`` and flush it at the end."""
    samples: list[Sample] = []
    feed = decoder.feed
    for msg in messages:
        samples.extend(feed(msg))  # type: ignore[arg-type]
    samples.extend(decoder.flush())
    rate = decoder.status.sample_rate or decoder.layout.sample_rate_hz
    if decoder.calibration is not None:
        decoder.calibration.check_serial(decoder.status.serial)
    return Decoded(samples, decoder.counts, float(rate), decoder.status.serial)


def joint_series(decoded: Decoded) -> Series:
    """Per-joint time series of the samples [s from the first sample, deg]."""
    samples = decoded.samples
    if not samples:
        return {}
    by_seq = all(s.sequence >= 0 for s in samples)
    if by_seq:
        s0 = min(s.sequence for s in samples)
        times = [(s.sequence - s0) / decoded.sample_rate_hz for s in samples]
    else:
        t0 = min(s.t_s for s in samples)
        rate = decoded.sample_rate_hz
        times = [round((s.t_s - t0) * rate) / rate for s in samples]
    acc: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for t, s in zip(times, samples, strict=True):
        for key, v in s.angles_deg.items():
            acc.setdefault(key, []).append((t, v))
    out: Series = {}
    for key, pairs in acc.items():
        arr = np.array(sorted(pairs))
        out[key] = (arr[:, 0], arr[:, 1])
    return out


def _value_at(t: np.ndarray, v: np.ndarray, tk: np.ndarray, max_gap_s: float) -> np.ndarray:
    """Values at times ``tk``: exact samples, else linear between close neighbours, else NaN."""
    i = np.searchsorted(t, tk)
    out = np.full(tk.size, np.nan)
    hi = np.clip(i, 0, t.size - 1)
    lo = np.clip(i - 1, 0, t.size - 1)
    exact_hi = np.abs(t[hi] - tk) <= KEY_TIME_TOL_S
    exact_lo = np.abs(t[lo] - tk) <= KEY_TIME_TOL_S
    out[exact_lo] = v[lo][exact_lo]
    out[exact_hi] = v[hi][exact_hi]
    inner = ~(exact_lo | exact_hi) & (i > 0) & (i < t.size)
    gap = t[hi] - t[lo]
    ok = inner & (gap <= max_gap_s + KEY_TIME_TOL_S) & (gap > 0)
    w = np.where(ok, (tk - t[lo]) / np.where(gap > 0, gap, 1.0), 0.0)
    out[ok] = ((1 - w) * v[lo] + w * v[hi])[ok]
    return out


def series_to_keyframes(
    series: Series,
    period_s: float,
    sample_rate_hz: float,
    source: str,
    cmc_deg: float = DEFAULT_CMC_DEG,
    max_gap_samples: float = MAX_GAP_SAMPLES,
    three_d: bool = False,
) -> KeyFrames:
    """Key frames every ``period_s`` from joint series (see the module docstring): the
    planar hand's, or with ``three_d`` the 3D hand's (``cmc_deg`` then unused).

    Raises
    ------
    InputError
        A period that is not positive, or no finger with two or more key frames.
    """
    if not period_s > 0:
        raise InputError(f"key-frame period must be > 0 s, got {period_s:g}")
    if not series:
        raise InputError(f"{source}: no glove samples decoded")
    t_end = max(float(t[-1]) for t, _ in series.values())
    tk = np.arange(0.0, t_end + KEY_TIME_TOL_S, period_s)
    max_gap_s = max_gap_samples / sample_rate_hz
    fingers = {}
    notes = []
    for f in FINGERS:
        need = tuple(GLOVE_TO_3D[f].values()) if three_d else KEYFRAME_JOINTS
        if not all((f, j) in series for j in need):
            continue
        cols = [_value_at(*series[(f, j)], tk, max_gap_s) for j in need]
        a = np.column_stack(cols)
        ok = np.all(np.isfinite(a), axis=1)
        if (~ok).any():
            notes.append(f"{f}: {int((~ok).sum())} of {tk.size} key frames missing (no data)")
        if ok.sum() < 2:
            notes.append(f"{f}: fewer than 2 key frames, left out")
            continue
        idx = np.flatnonzero(ok)
        rows = tuple(int(k) for k in idx)
        if three_d:
            joints = joints_3d(f)
            angles = np.full((int(ok.sum()), len(joints)), np.nan)
            for c, j in enumerate(GLOVE_TO_3D[f]):
                angles[:, joints.index(j)] = a[ok, c]
            fingers[f] = FingerKeyFrames(f, tk[ok], angles, None, rows, joints, True)
            continue
        angles = np.column_stack([np.full(int(ok.sum()), cmc_deg), a[ok]])
        fingers[f] = FingerKeyFrames(f, tk[ok], angles, None, rows)
    if not fingers:
        what = "its 3D joints" if three_d else "MCP, PIP and DIP"
        raise InputError(f"{source}: no finger has two key frames with {what}")
    return KeyFrames(fingers, source, tuple(notes), row_label="key frame")


__all__ = [
    "GLOVE_TO_3D",
    "Decoded",
    "decode_all",
    "glove_sources",
    "joint_series",
    "series_to_keyframes",
]
