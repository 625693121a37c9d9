"""Lost-finger gaps on real recordings: where they are, what each repair gives, how far off.

A **clip** is one CyberGlove repetition's key frames every ``period`` (the samples nearest
those times, :meth:`~ocp_hand.sources.cyberglove.Repetition.keyframe_indices`) on the
model's channels. A **gap** of ``m`` key frames of one finger starts at key frame ``s``
(``1 <= s``, ``s + m <= n - 1``: a key frame on either side), gaps of one length tile a
clip without overlap, and a gap counts when the finger moves in it: the range of one of
its joints over the gap and the key frames either side is at least :data:`MOTION_DEG`.
The other fingers' key frames are all present. A gap's **error** is the RMS over the lost
finger's channels and the gap's key frames [deg].

Methods (:data:`METHODS`): ``hold`` (the last key frame before the gap), ``live`` (the
conditional mean plus the residual before the gap, :mod:`ocp_hand.synergy.repair`), ``pchip``
(the finger's own key frames), ``synergy`` (the conditional mean plus the residual bridged
between the gap's ends) and ``offline`` (the model's rule: ``w * synergy + (1 - w) * pchip``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..keyframes import joints_3d
from ..sources.cyberglove import Repetition
from .model import CHANNELS, SynergyModel, finger_channels
from .repair import pchip_across, residual_bridge

MOTION_DEG = 10.0
"""A gap counts when one of the lost finger's joints moves this far across it [deg]."""
METHODS: tuple[str, ...] = ("hold", "live", "pchip", "synergy", "offline")
"""What a gap is filled with (see the module docstring)."""
GAP_MS: tuple[int, ...] = (240, 480, 720, 1000)
"""Gap lengths the bench scores [ms]."""
FIT_MAX_FRAMES = 16
"""The offline rule is fitted for gaps of 1 to this many key frames (longer use the last)."""


@dataclass(frozen=True)
class Clip:
    """One repetition's key frames on the model's channels."""

    subject: int
    label: str
    time_s: np.ndarray
    values_deg: np.ndarray
    """(n, len(CHANNELS)) [deg]."""


def channel_values(rep: Repetition, channels: tuple[str, ...] = CHANNELS) -> np.ndarray:
    """``rep``'s samples on ``channels``, ``(n, c)`` [deg]."""
    cols = []
    by_finger: dict[str, tuple[tuple[str, ...], np.ndarray]] = {}
    for ch in channels:
        finger, joint = ch.split(".")
        if finger not in by_finger:
            by_finger[finger] = (joints_3d(finger), rep.angles_3d(finger))
        joints, a = by_finger[finger]
        cols.append(a[:, joints.index(joint)])
    return np.column_stack(cols)


def resampled(rep: Repetition, step_s: float, channels: tuple[str, ...] = CHANNELS) -> np.ndarray:
    """``rep`` linearly resampled every ``step_s`` on ``channels``, ``(k, c)`` [deg]."""
    x = channel_values(rep, channels)
    t = np.arange(rep.time_s[0], rep.time_s[-1] + 1e-9, step_s)
    return np.column_stack([np.interp(t, rep.time_s, x[:, i]) for i in range(x.shape[1])])


def clip_of(rep: Repetition, period_s: float, channels: tuple[str, ...] = CHANNELS) -> Clip:
    """``rep``'s key frames every ``period_s``."""
    idx = rep.keyframe_indices(period_s)
    return Clip(rep.subject, rep.label, rep.time_s[idx], channel_values(rep, channels)[idx])


def frames_of(gap_ms: float, period_s: float) -> int:
    """Key frames lost in a gap of ``gap_ms`` starting on a key frame: those at
    ``0, period, ...`` before its end."""
    return int(np.ceil(gap_ms / 1000.0 / period_s - 1e-9))


def gap_starts(clip: Clip, finger: str, m: int, channels: tuple[str, ...] = CHANNELS) -> np.ndarray:
    """Start key frames of the counted gaps of ``m`` key frames of ``finger`` in ``clip``."""
    n = clip.time_s.size
    cols = list(finger_channels(finger, channels))
    x = clip.values_deg[:, cols]
    out = []
    for s in range(1, n - m, m):
        seg = x[s - 1 : s + m + 1]
        if np.max(seg.max(axis=0) - seg.min(axis=0)) >= MOTION_DEG:
            out.append(s)
    return np.asarray(out, dtype=int)


@dataclass(frozen=True)
class GapErrors:
    """Per-gap errors [deg] of one finger and gap length over some clips."""

    finger: str
    m: int
    errors: dict[str, np.ndarray]
    """``method -> (gaps,)``."""


def _rms(est: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean((est - truth) ** 2)))


def gap_estimates(
    model: SynergyModel, clip: Clip, finger: str, m: int, starts: np.ndarray
) -> dict[str, list[np.ndarray]]:
    """Each method's estimate of every gap (``(m, j)`` each) and the truth (``"truth"``);
    ``offline`` by the model's rule."""
    lost = finger_channels(finger, model.channels)
    seen = tuple(i for i in range(len(model.channels)) if i not in lost)
    x = clip.values_deg
    t = clip.time_s
    cond = model.conditional_mean(seen, x[:, list(seen)], lost)
    own = x[:, list(lost)]
    resid = own - cond
    w = model.weight(finger, m)
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("truth", *METHODS)}
    for s in starts:
        g = slice(s, s + m)
        tg = t[g]
        t0, t1 = t[s - 1], t[s + m]
        out["truth"].append(own[g])
        out["hold"].append(np.broadcast_to(own[s - 1], (m, len(lost))))
        out["live"].append(cond[g] + residual_bridge(tg, t0, resid[s - 1], None, None))
        knots = [k for k in (s - 2, s - 1, s + m, s + m + 1) if 0 <= k < t.size]
        pch = pchip_across(t[knots], own[knots], tg)
        out["pchip"].append(pch)
        syn = cond[g] + residual_bridge(tg, t0, resid[s - 1], t1, resid[s + m])
        out["synergy"].append(syn)
        out["offline"].append(w * syn + (1 - w) * pch)
    return out


def gap_errors(
    model: SynergyModel, clips: list[Clip], finger: str, m: int
) -> tuple[GapErrors, dict[str, list[np.ndarray]]]:
    """Errors of every method on every counted gap of ``finger`` of ``m`` key frames in
    ``clips``, and the estimates themselves (for fitting the rules)."""
    errs: dict[str, list[float]] = {k: [] for k in METHODS}
    every: dict[str, list[np.ndarray]] = {k: [] for k in ("truth", *METHODS)}
    for clip in clips:
        starts = gap_starts(clip, finger, m, model.channels)
        if starts.size == 0:
            continue
        est = gap_estimates(model, clip, finger, m, starts)
        for k, v in est.items():
            every[k].extend(v)
        for k in METHODS:
            errs[k].extend(_rms(e, tr) for e, tr in zip(est[k], est["truth"], strict=True))
    return GapErrors(finger, m, {k: np.asarray(v) for k, v in errs.items()}), every


__all__ = [
    "FIT_MAX_FRAMES",
    "GAP_MS",
    "METHODS",
    "MOTION_DEG",
    "Clip",
    "GapErrors",
    "channel_values",
    "clip_of",
    "frames_of",
    "gap_errors",
    "gap_estimates",
    "gap_starts",
    "resampled",
]
