"""Estimates of a lost finger's joints from the others (the synergy model) and from its own
key frames (PCHIP), offline across a gap and live after a loss.

Offline, a gap of ``m`` lost key frames between the finger's key frames at ``t0`` and ``t1``
gets ``w * synergy + (1 - w) * pchip`` with ``w`` the model's rule
(:meth:`~ocp_hand.synergy.model.SynergyModel.weight`), where

* ``synergy(t) = cond(t) + r0 + (r1 - r0) (t - t0) / (t1 - t0)``: the conditional mean given
  the other fingers at ``t``, plus the finger's residual (measured minus conditional mean)
  at the gap's ends, interpolated linearly (one end held at the clip's start or end);
* ``pchip(t)``: PCHIP through the finger's own key frames.

Live (:mod:`ocp_hand.live.repair`, and ``live`` in :mod:`ocp_hand.synergy.evaluate`), a
finger lost since its last key frame at ``t0`` gets ``cond(t) + r0``: with the ``change``
model, its last frame moved by the conditional mean of its change given the others' change
since ``t0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..keyframes import KeyFrames
from .model import SynergyModel, channel_of


def residual_bridge(
    t_s: np.ndarray,
    t0: float | None,
    r0: np.ndarray | None,
    t1: float | None,
    r1: np.ndarray | None,
) -> np.ndarray:
    """The residual at times ``t_s`` inside a gap: linear from ``r0`` at ``t0`` to ``r1`` at
    ``t1``, the one end held where the other is None (both None: 0), ``(k, j)``."""
    t = np.asarray(t_s, dtype=float)[:, None]
    if r0 is not None and r1 is not None and t0 is not None and t1 is not None:
        w = (t - t0) / (t1 - t0)
        return np.asarray(r0) + (np.asarray(r1) - np.asarray(r0)) * w
    r = r0 if r0 is not None else r1
    if r is None:
        return np.zeros((t.shape[0], 0))
    return np.broadcast_to(np.asarray(r, dtype=float), (t.shape[0], np.size(r))).copy()


def pchip_across(t_known: np.ndarray, y_known: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """PCHIP through ``(t_known, y_known)`` (``(n, j)``, n >= 2) at ``t_s``, held constant
    outside the known span (a gap at a clip's start or end)."""
    from scipy.interpolate import PchipInterpolator

    t = np.clip(np.asarray(t_s, dtype=float), t_known[0], t_known[-1])
    return np.asarray(PchipInterpolator(t_known, y_known, axis=0)(t))


GRID_TOL_S = 1e-6
"""Key-frame times this close are the same time."""


@dataclass
class RepairReport:
    """What a repair did: per finger, its repaired key frames and the gaps they filled."""

    method: str
    model: str
    repaired: dict[str, int] = field(default_factory=dict)
    gaps: list[dict[str, Any]] = field(default_factory=list)
    """``{"finger", "from_s", "to_s", "frames", "synergy_weight"}`` per gap."""
    notes: list[str] = field(default_factory=list)

    @property
    def total(self) -> int:
        """Key frames repaired, every finger."""
        return sum(self.repaired.values())

    def as_dict(self) -> dict[str, Any]:
        """Plain types, for the result's details."""
        return {
            "method": self.method,
            "model": self.model,
            "repaired": dict(self.repaired),
            "total": self.total,
            "gaps": list(self.gaps),
            "notes": list(self.notes),
        }

    def line(self) -> str:
        """One line for the terminal."""
        if not self.total:
            return f"repair ({self.method}): no key frame missing"
        per = ", ".join(f"{f} {n}" for f, n in self.repaired.items() if n)
        return f"repair ({self.method}): {self.total} key frames filled in ({per})"


def _grid(keyframes: KeyFrames) -> np.ndarray:
    t = np.sort(np.concatenate([kf.time_s for kf in keyframes.fingers.values()]))
    keep = np.concatenate([[True], np.diff(t) > GRID_TOL_S])
    return t[keep]


def _at(times: np.ndarray, t: float) -> int:
    """Index of ``t`` in sorted ``times`` (within :data:`GRID_TOL_S`), else -1."""
    i = int(np.searchsorted(times, t - GRID_TOL_S))
    return i if i < times.size and abs(times[i] - t) <= GRID_TOL_S else -1


def _runs(missing: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` of each run of True."""
    out = []
    k = 0
    while k < missing.size:
        if missing[k]:
            j = k
            while j < missing.size and missing[j]:
                j += 1
            out.append((k, j))
            k = j
        else:
            k += 1
    return out


def repair_keyframes(
    keyframes: KeyFrames, model: SynergyModel, model_name: str = "synergy model"
) -> tuple[KeyFrames, RepairReport]:
    """Fill in every finger's missing key frames (see the module docstring).

    The grid is every time at which some finger has a key frame; a finger's key frame is
    missing at a grid time it lacks. Each run of missing key frames (a gap) is filled:
    a joint the model has by the rule's blend of the synergy estimate and PCHIP, given
    the channels of the other fingers present at every time from the gap's last key frame
    before to its first after (no such channel: PCHIP); a joint the model lacks but the
    finger's key frames give (a planar cmc, the glove's middle abduction) by PCHIP; a joint
    they leave empty (NaN: its rest value in the solve) stays empty. A gap at a clip's
    start or end holds the residual of its one end (the synergy estimate alone). Fingers
    with fingertip targets instead of angles are not repaired (noted).
    """
    report = RepairReport("synergy", model_name)
    grid = _grid(keyframes)
    # every finger's value of every model channel at every grid time (NaN: none)
    values = np.full((grid.size, len(model.channels)), np.nan)
    channel_cols: dict[str, list[tuple[int, int]]] = {}
    for name, kf in keyframes.fingers.items():
        if kf.angles_deg is None:
            continue
        pairs = []
        for col, joint in enumerate(kf.joints):
            ch = channel_of(name, joint, kf.three_d)
            if ch in model.channels:
                pairs.append((col, model.channels.index(ch)))
        channel_cols[name] = pairs
        idx = np.array([_at(grid, t) for t in kf.time_s])
        for col, c in pairs:
            values[idx, c] = kf.angles_deg[:, col]
    fingers = dict(keyframes.fingers)
    for name, kf in keyframes.fingers.items():
        have = np.array([_at(kf.time_s, t) >= 0 for t in grid])
        if have.all():
            continue
        if kf.angles_deg is None:
            report.notes.append(
                f"{name}: {int((~have).sum())} key frames missing, not "
                "repaired (fingertip targets, no angles)"
            )
            continue
        pairs = channel_cols.get(name, [])
        lost = tuple(c for _, c in pairs)
        add_t: list[np.ndarray] = []
        add_a: list[np.ndarray] = []
        for start, stop in _runs(~have):
            before = start - 1 if start > 0 else None
            after = stop if stop < grid.size else None
            tg = grid[start:stop]
            span = slice(start if before is None else before, stop if after is None else after + 1)
            others = [
                c
                for c in range(len(model.channels))
                if c not in lost and np.all(np.isfinite(values[span, c]))
            ]
            seen = tuple(others)
            est = np.full((tg.size, len(kf.joints)), np.nan)
            for col in range(len(kf.joints)):
                known = kf.angles_deg[:, col]
                if np.all(np.isfinite(known)):
                    est[:, col] = pchip_across(kf.time_s, known, tg)
            m = stop - start
            w = model.weight(name, m) if before is not None and after is not None else 1.0
            if lost and seen and w > 0:
                cond = model.conditional_mean(seen, values[:, list(seen)][span], lost)
                k0 = 0 if before is None else 1
                r0 = None if before is None else values[before, list(lost)] - cond[0]
                r1 = None if after is None else values[after, list(lost)] - cond[-1]
                t0 = None if before is None else grid[before]
                t1 = None if after is None else grid[after]
                syn = cond[k0 : k0 + m] + residual_bridge(tg, t0, r0, t1, r1)
                for j, (col, _) in enumerate(pairs):
                    est[:, col] = w * syn[:, j] + (1 - w) * est[:, col] if w < 1 else syn[:, j]
            elif lost and not seen:
                report.notes.append(
                    f"{name}: a gap at {tg[0]:g}-{tg[-1]:g} s has no other "
                    "finger throughout; filled from its own key frames"
                )
                w = 0.0
            add_t.append(tg)
            add_a.append(est)
            report.gaps.append(
                {
                    "finger": name,
                    "from_s": float(tg[0]),
                    "to_s": float(tg[-1]),
                    "frames": int(m),
                    "synergy_weight": float(w if lost and seen else 0.0),
                }
            )
        t_all = np.concatenate([kf.time_s, *add_t])
        a_all = np.vstack([kf.angles_deg, *add_a])
        flag = np.concatenate(
            [
                kf.repaired if kf.repaired is not None else np.zeros(len(kf), bool),
                np.ones(sum(t.size for t in add_t), bool),
            ]
        )
        rows = np.concatenate(
            [np.asarray(kf.rows or [0] * len(kf)), -np.ones(flag.size - len(kf), int)]
        )
        order = np.argsort(t_all, kind="stable")
        fingers[name] = replace(
            kf,
            time_s=t_all[order],
            angles_deg=a_all[order],
            rows=tuple(int(r) for r in rows[order]) if kf.rows else (),
            repaired=flag[order],
        )
        report.repaired[name] = int(flag.size - len(kf))
    out = KeyFrames(
        fingers, keyframes.source, (*keyframes.notes, *report.notes), keyframes.row_label
    )
    return out, report


__all__ = [
    "RepairReport",
    "pchip_across",
    "repair_keyframes",
    "residual_bridge",
]
