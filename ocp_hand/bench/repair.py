"""Bench block ``repair``: a lost finger filled in, leave-one-subject-out on the CyberGlove
recordings (each subject's gaps scored with a model and rule fitted without that subject;
:mod:`ocp_hand.synergy.evaluate` says what a gap and its error are)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..anthropometry import FINGERS
from ..errors import InputError
from ..sources.cyberglove import X_FILE, load_repetitions
from ..synergy.evaluate import GAP_MS, METHODS, clip_of, frames_of, gap_errors
from ..synergy.fit import fit_model
from . import BenchContext

LIVE_TARGET = {"index": 0.15, "middle": 0.40, "ring": 0.40, "little": 0.40}
"""Live: the least fraction below holding, per finger (240-1000 ms gaps)."""
OFFLINE_TARGET = {"middle": 0.25, "ring": 0.25}
"""Offline: the least fraction below PCHIP, per finger (480-1000 ms gaps)."""
OFFLINE_WORST = 0.02
"""Offline: the most above PCHIP on any finger and gap length."""


def loso_errors(
    reps: list[Any], kind: str, gap_ms: tuple[int, ...], rule: bool = True
) -> dict[tuple[str, int], dict[str, np.ndarray]]:
    """Per ``(finger, gap_ms)``, every method's errors [deg] over every held-out subject's
    gaps, each fold's model fitted without its subject."""
    out: dict[tuple[str, int], dict[str, list[np.ndarray]]] = {}
    for subject in sorted({r.subject for r in reps}):
        model = fit_model(reps, exclude_subject=subject, kind=kind, rule=rule)
        clips = [clip_of(r, model.period_s) for r in reps if r.subject == subject]
        for finger in FINGERS:
            for g in gap_ms:
                ge, _ = gap_errors(model, clips, finger, frames_of(g, model.period_s))
                acc = out.setdefault((finger, g), {k: [] for k in METHODS})
                for k in METHODS:
                    acc[k].append(ge.errors[k])
    return {key: {k: np.concatenate(v) for k, v in d.items()} for key, d in out.items()}


def _table(errors: dict[tuple[str, int], dict[str, np.ndarray]]) -> dict[str, Any]:
    rows: dict[str, Any] = {}
    for (finger, g), e in errors.items():
        med = {k: float(np.median(v)) if v.size else float("nan") for k, v in e.items()}
        rows[f"{finger}@{g}ms"] = {
            "finger": finger,
            "gap_ms": g,
            "gaps": int(e["hold"].size),
            "median_rms_deg": med,
            "live_below_hold": 1 - med["live"] / med["hold"],
            "offline_below_pchip": 1 - med["offline"] / med["pchip"],
            "synergy_below_pchip": 1 - med["synergy"] / med["pchip"],
        }
    return rows


def bench_repair(ctx: BenchContext) -> dict[str, Any]:
    """Leave-one-subject-out gap errors of holding, live repair, PCHIP, the synergy bridge
    and the offline rule, for every finger and gap of :data:`~ocp_hand.synergy.evaluate.GAP_MS`;
    the same for the ``posture`` model (the simplest one, for comparison); the targets."""
    if not (ctx.data_dir / X_FILE).exists():
        raise InputError(f"bench: repair needs the CyberGlove data at {ctx.data_dir}")
    reps = list(load_repetitions(ctx.data_dir))
    t0 = time.perf_counter()
    change = _table(loso_errors(reps, "change", GAP_MS))
    t_change = time.perf_counter() - t0
    posture = _table(loso_errors(reps, "posture", GAP_MS, rule=False))
    live_ok = {
        f: all(change[f"{f}@{g}ms"]["live_below_hold"] >= share for g in GAP_MS)
        for f, share in LIVE_TARGET.items()
    }
    offline_ok = {
        f: all(change[f"{f}@{g}ms"]["offline_below_pchip"] >= share for g in GAP_MS if g >= 480)
        for f, share in OFFLINE_TARGET.items()
    }
    worst = min(r["offline_below_pchip"] for r in change.values())
    return {
        "data": str(ctx.data_dir),
        "protocol": (
            "leave-one-subject-out over 7 subjects; key frames every 80 ms; one finger's "
            "key frames lost for the gap, the others present; gaps tile each repetition "
            "and count where the finger moves >= 10 deg; error: RMS over the finger's "
            "channels and the gap's key frames; median over the gaps"
        ),
        "fit_and_score_s": t_change,
        "change_model": change,
        "posture_model": {
            k: {"median_rms_deg": v["median_rms_deg"], "gaps": v["gaps"]}
            for k, v in posture.items()
        },
        "worst_offline_below_pchip": worst,
        "targets": {
            **{
                f"live_{f}_ge_{int(s * 100)}pct_below_hold": live_ok[f]
                for f, s in LIVE_TARGET.items()
            },
            **{
                f"offline_{f}_ge_{int(s * 100)}pct_below_pchip": offline_ok[f]
                for f, s in OFFLINE_TARGET.items()
            },
            "offline_never_2pct_above_pchip": worst >= -OFFLINE_WORST,
        },
    }


__all__ = ["bench_repair", "loso_errors"]
