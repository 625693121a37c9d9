"""The paper's pipeline: interpolate the fingertip between key frames, then IK per frame.

For each finger and each output time:

* at a key-frame time the angles are the key frame's own (when the key frames
  carry angles; with fingertip targets only, the key frame is solved by IK too);
* elsewhere the fingertip target comes from :func:`ocp_hand.interpolate.paper_inbetween`
  (X linear in time, Y from the interpolant of Y(X); the time fallback when the
  key-frame X is not monotonic) and the angles from the IK method, started by the
  initial-point policy:

  ``warm``      the latest known pose: the previous output frame's solution, or the key
                frame before when one lies between the two;
  ``keyframe``  the angles of the key frame before the frame;
  ``mid``       the middle of each joint's range;
  ``zero``      all joints at 0 deg (clipped into the bounds): the far start under
                which the paper saw Newton and DFP do badly.

Options (``[ik]`` in the problem file, or ``options`` to :func:`ocp_hand.methods.solve`):
``start``, ``max_iter``, ``tol_mm`` (default 1e-7), ``regularise`` (weight of the pull
toward the start point [mm^2/rad^2], 0 in the paper), ``couple_dip_pip`` (true for
k = 2/3, or a number k; off in the paper), ``on_nonmonotonic`` ("time" or "error").
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import interpolate
from ..errors import InputError, unknown_name
from ..keyframes import KeyFrames
from ..model import Finger
from ..problem import Problem
from ..trajectory import FingerTrajectory, Trajectory
from . import START_POLICIES, IKProblem, solve_ik
from .problem import DEFAULT_COUPLING

PIPELINE_OPTIONS = (
    "start",
    "max_iter",
    "tol_mm",
    "regularise",
    "couple_dip_pip",
    "on_nonmonotonic",
    "on_non_descent",
)


def _coupling(value: Any) -> float | None:
    if value is None or value is False:
        return None
    if value is True:
        return DEFAULT_COUPLING
    if isinstance(value, int | float) and value >= 0:
        return float(value)
    raise InputError(f"couple_dip_pip must be true, false or a ratio >= 0, got {value!r}")


def _start_point(
    policy: str,
    finger: Finger,
    prob: IKProblem,
    q_prev: np.ndarray | None,
    q_key_before: np.ndarray,
) -> np.ndarray:
    if policy == "warm":
        return prob.x_of(q_prev if q_prev is not None else q_key_before)
    if policy == "keyframe":
        return prob.x_of(q_key_before)
    if policy == "mid":
        return 0.5 * (prob.lb + prob.ub)
    if policy == "zero":
        return prob.project(np.zeros(prob.n))
    raise unknown_name("IK start policy", policy, START_POLICIES)


def solve_finger(
    finger: Finger,
    t_key: np.ndarray,
    tip_key: np.ndarray,
    q_key: np.ndarray | None,
    t: np.ndarray,
    interp: str,
    ik: str,
    options: Mapping[str, Any],
) -> FingerTrajectory:
    """One finger through the paper's pipeline.

    Parameters
    ----------
    finger : Finger
        The finger.
    t_key : ndarray, shape (n,)
        Key-frame times [s].
    tip_key : ndarray, shape (n, 2)
        Key-frame fingertip positions [mm].
    q_key : ndarray, shape (n, 4), or None
        Key-frame joint angles [rad], if known.
    t : ndarray, shape (m,)
        Output times [s].
    interp, ik : str
        Interpolation and IK method names.
    options : dict
        Pipeline options (see the module docstring).
    """
    for key in options:
        if key not in PIPELINE_OPTIONS:
            raise unknown_name("IK option", key, PIPELINE_OPTIONS)
    policy = str(options.get("start", "warm"))
    if policy not in START_POLICIES:
        raise unknown_name("IK start policy", policy, START_POLICIES)
    couple = _coupling(options.get("couple_dip_pip"))
    cmc = float(q_key[0, 0]) if q_key is not None else None
    prob = IKProblem(
        finger, couple=couple, regularise=float(options.get("regularise", 0.0)), cmc_rad=cmc
    )
    tol_mm = float(options.get("tol_mm", 1e-7))
    max_iter = options.get("max_iter")
    extra = {}
    if ik == "newton" and "on_non_descent" in options:
        extra["on_non_descent"] = options["on_non_descent"]
    tc = np.clip(t, t_key[0], t_key[-1])
    targets, mode = interpolate.paper_inbetween(
        t_key, tip_key, tc, interp, options.get("on_nonmonotonic", "time")
    )
    q_out = np.zeros((t.size, 4))
    frames: list[dict[str, Any]] = []
    q_prev: np.ndarray | None = None
    t_prev = -np.inf
    if q_key is None:
        # fingertip-only key frames: solve them first, from mid-range
        q_key = np.zeros((t_key.size, 4))
        for k in range(t_key.size):
            prob.set_target(tip_key[k], 0.5 * (prob.lb + prob.ub))
            x0 = 0.5 * (prob.lb + prob.ub) if k == 0 else prob.x_of(q_key[k - 1])
            q_key[k] = solve_ik(ik, prob, x0, max_iter=max_iter, tol_mm=tol_mm, **extra).q
    for i, ti in enumerate(tc):
        k_before = int(np.clip(np.searchsorted(t_key, ti, side="right") - 1, 0, t_key.size - 1))
        on_key = np.flatnonzero(np.abs(t_key - ti) <= 1e-9)
        if on_key.size:
            q_out[i] = q_key[on_key[0]]
            targets[i] = tip_key[on_key[0]]
            res = float(np.linalg.norm(finger.tip(q_out[i]) - targets[i]))
            frames.append(
                {
                    "time_s": float(t[i]),
                    "method": "keyframe",
                    "status": "keyframe",
                    "residual_mm": res,
                }
            )
        else:
            if t_key[k_before] > t_prev:  # a key frame passed since the last output frame:
                q_prev = q_key[k_before]  # it is the latest known pose (warm start)
            x0 = _start_point(policy, finger, prob, q_prev, q_key[k_before])
            prob.set_target(targets[i], x0)
            r = solve_ik(ik, prob, x0, max_iter=max_iter, tol_mm=tol_mm, **extra)
            q_out[i] = r.q
            frames.append({"time_s": float(t[i]), **r.as_dict()})
        q_prev, t_prev = q_out[i], ti
    return FingerTrajectory(finger, t.copy(), q_out, targets, frames, {"inbetween_mode": mode})


def run_pipeline(
    interp: str,
    ik: str,
    name: str,
    problem: Problem,
    keyframes: KeyFrames,
    times: Mapping[str, np.ndarray],
    options: dict[str, Any],
) -> Trajectory:
    """The paper's pipeline over every finger of the problem."""
    from ..methods import keyframe_tips

    opts = {**problem.ik, **options}
    fingers: dict[str, FingerTrajectory] = {}
    modes: dict[str, str] = {}
    t0 = time.perf_counter()
    for fname in problem.hand.names:
        fg = problem.hand[fname]
        kf = keyframes[fname]
        q_key = kf.angles_rad(fg.fixed_deg) if kf.angles_deg is not None else None
        tips = keyframe_tips(problem, keyframes, fname)
        ft = solve_finger(fg, kf.time_s, tips, q_key, np.asarray(times[fname]), interp, ik, opts)
        modes[fname] = ft.info["inbetween_mode"]
        fingers[fname] = ft
    solved = [f for ft in fingers.values() for f in (ft.frames or []) if f["method"] != "keyframe"]
    statuses: dict[str, int] = {}
    for f in solved:
        statuses[f["status"]] = statuses.get(f["status"], 0) + 1
    stats = {
        "interpolation": interp,
        "ik": ik,
        "start": opts.get("start", "warm"),
        "inbetween_mode": modes,
        "frames_solved": len(solved),
        "statuses": statuses,
        "iterations": int(sum(f["iterations"] for f in solved)),
        "nfev": int(sum(f["nfev"] for f in solved)),
        "max_residual_mm": float(max((f["residual_mm"] for f in solved), default=0.0)),
        "ik_time_s": float(sum(f["wall_time_s"] for f in solved)),
        "wall_time_s": time.perf_counter() - t0,
    }
    return Trajectory(fingers, name, stats=stats)
