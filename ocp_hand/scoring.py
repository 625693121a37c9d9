"""Scoring methods against real recordings: the samples between key frames.

For each repetition, key frames are taken every 80 ms (see
:mod:`ocp_hand.cyberglove`); every method reconstructs the trajectory at the
recorded sample times between them, and is scored by the joint RMS error [deg]
over MCP, PIP and DIP and the fingertip RMS error [mm] (forward kinematics of the
recorded angles against that of the reconstruction, same finger model).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from .cyberglove import Repetition
from .errors import OcpHandError
from .methods import keyframe_tips, solve
from .problem import Problem


def score_repetition(
    problem: Problem,
    rep: Repetition,
    methods: Sequence[str],
    step_s: float = 0.08,
    fingers: Sequence[str] | None = None,
    options: dict[str, dict[str, Any]] | None = None,
) -> dict[str, dict[str, Any]]:
    """Score methods on one repetition.

    Parameters
    ----------
    problem : Problem
        Hand and bounds (its key-frame source is ignored).
    rep : Repetition
        The recording.
    methods : sequence of str
        Registered method names.
    step_s : float
        Key-frame spacing [s].
    fingers : sequence of str, optional
        Fingers to score (default: the problem's).
    options : dict, optional
        ``method -> options`` passed to :func:`ocp_hand.methods.solve`.

    Returns
    -------
    dict
        ``method -> {joint_rms_deg, tip_rms_mm, keyframe_tip_error_mm, time_s, error}``.
    """
    names = tuple(fingers or problem.hand.names)
    prob = replace(problem, hand=type(problem.hand)(tuple(problem.hand[f] for f in names)))
    cmc = prob.hand.fingers[0].fixed_deg.get("cmc", 45.0)
    kf = rep.keyframes(step_s, names, cmc_deg=cmc)
    idx = rep.between(step_s)
    t_key = kf[names[0]].time_s
    t_all = np.union1d(t_key, rep.time_s[idx])
    is_key = np.isin(t_all, t_key)
    key_tips = {f: keyframe_tips(prob, kf, f) for f in names}
    out: dict[str, dict[str, Any]] = {}
    for m in methods:
        t0 = time.perf_counter()
        try:
            traj = solve(
                prob, kf, m, times=dict.fromkeys(names, t_all), options=(options or {}).get(m)
            )
        except OcpHandError as exc:
            out[m] = {"error": str(exc)}
            continue
        wall = time.perf_counter() - t0
        jerr, terr, kf_err = [], [], 0.0
        for f in names:
            fg = prob.hand[f]
            q_true = np.radians(np.column_stack([np.full(idx.size, cmc), rep.angles_deg[f][idx]]))
            q_all = traj.fingers[f].q_rad
            q = q_all[~is_key]
            jerr.append(np.degrees(q[:, 1:] - q_true[:, 1:]).ravel())
            terr.append(np.linalg.norm(fg.tip(q) - fg.tip(q_true), axis=1))
            tip_key = key_tips[f]
            kf_err = max(
                kf_err, float(np.max(np.linalg.norm(fg.tip(q_all[is_key]) - tip_key, axis=1)))
            )
        out[m] = {
            "joint_rms_deg": float(np.sqrt(np.mean(np.concatenate(jerr) ** 2))),
            "tip_rms_mm": float(np.sqrt(np.mean(np.concatenate(terr) ** 2))),
            "keyframe_tip_error_mm": kf_err,
            "stats": {
                k: traj.stats[k]
                for k in ("solver", "iterations", "fallback", "statuses")
                if k in traj.stats
            },
            "time_s": wall,
        }
    return out


def summarise(values: Sequence[float]) -> dict[str, float]:
    """Median and 90th percentile (and count) of finite values."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "median": float(np.median(v)), "p90": float(np.percentile(v, 90))}
