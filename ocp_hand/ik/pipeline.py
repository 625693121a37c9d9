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

import numpy as np

from .. import interpolate
from ..keyframes import KeyFrames
from ..model import Finger
from ..options import IkOptions
from ..problem import Problem
from ..result import KEYFRAME, FrameResult
from ..trajectory import FingerTrajectory, MethodRun
from . import IKProblem, solve_ik


def _start_point(
    policy: str,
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
    return prob.project(np.zeros(prob.n))  # "zero"; the options class checks the name


def solve_finger(
    finger: Finger,
    t_key: np.ndarray,
    tip_key: np.ndarray,
    q_key: np.ndarray | None,
    t: np.ndarray,
    interp: str,
    ik: str,
    options: IkOptions,
) -> tuple[FingerTrajectory, str]:
    """One finger through the paper's pipeline.

    Parameters
    ----------
    finger : Finger
        The finger.
    t_key : ndarray, shape (n,)
        Key-frame times [s].
    tip_key : ndarray, shape (n, dim)
        Key-frame fingertip positions [mm].
    q_key : ndarray, shape (n, n_joints), or None
        Key-frame joint angles [rad], if known.
    t : ndarray, shape (m,)
        Output times [s].
    interp, ik : str
        Interpolation and IK method names.
    options : IkOptions
        Pipeline options.

    Returns
    -------
    trajectory : FingerTrajectory
        With one :class:`~ocp_hand.result.FrameResult` per time.
    mode : str
        The in-between scheme used: ``y-of-x`` or ``time``.
    """
    cmc = float(q_key[0, 0]) if q_key is not None and finger.dim == 2 else None
    prob = IKProblem(
        finger, couple=options.couple_dip_pip, regularise=options.regularise, cmc_rad=cmc
    )
    extra = {"on_non_descent": options.on_non_descent} if ik == "newton" else {}

    def run(x0: np.ndarray):  # type: ignore[no-untyped-def]
        return solve_ik(ik, prob, x0, max_iter=options.max_iter, tol_mm=options.tol_mm, **extra)

    tc = np.clip(t, t_key[0], t_key[-1])
    targets, mode = interpolate.paper_inbetween(
        t_key,
        tip_key,
        tc,
        interp,
        options.on_nonmonotonic,  # type: ignore[arg-type]
    )
    key_records: list[FrameResult | None] = [None] * t_key.size
    if q_key is None:
        # fingertip-only key frames: solve them first, from mid-range, then warm
        q_key = np.zeros((t_key.size, finger.n_joints))
        for k in range(t_key.size):
            x0 = 0.5 * (prob.lb + prob.ub) if k == 0 else prob.x_of(q_key[k - 1])
            prob.set_target(tip_key[k], x0)
            r = run(x0)
            q_key[k] = r.q
            key_records[k] = FrameResult(float(t_key[k]), r.status, r)
    q_out = np.zeros((t.size, finger.n_joints))
    frames: list[FrameResult] = []
    q_prev: np.ndarray | None = None
    t_prev = -np.inf
    for i, ti in enumerate(tc):
        k_before = int(np.clip(np.searchsorted(t_key, ti, side="right") - 1, 0, t_key.size - 1))
        on_key = np.flatnonzero(np.abs(t_key - ti) <= 1e-9)
        if on_key.size:
            k = int(on_key[0])
            q_out[i] = q_key[k]
            targets[i] = tip_key[k]
            rec = key_records[k]
            frames.append(
                FrameResult(float(t[i]), KEYFRAME)
                if rec is None
                else FrameResult(float(t[i]), rec.status, rec.solver)
            )
        else:
            if t_key[k_before] > t_prev:  # a key frame passed since the last output frame:
                q_prev = q_key[k_before]  # it is the latest known pose (warm start)
            x0 = _start_point(options.start, prob, q_prev, q_key[k_before])
            prob.set_target(targets[i], x0)
            r = run(x0)
            q_out[i] = r.q
            frames.append(FrameResult(float(t[i]), r.status, r))
        q_prev, t_prev = q_out[i], ti
    return FingerTrajectory(finger, t.copy(), q_out, targets, tuple(frames)), mode


def run_pipeline(
    interp: str,
    ik: str,
    problem: Problem,
    keyframes: KeyFrames,
    times: Mapping[str, np.ndarray],
    options: IkOptions,
    grid: np.ndarray,
) -> MethodRun:
    """The paper's pipeline over every finger of the problem (a method runner)."""
    fingers: dict[str, FingerTrajectory] = {}
    modes: dict[str, str] = {}
    t0 = time.perf_counter()
    for fname in problem.hand.names:
        fg = problem.hand[fname]
        kf = keyframes[fname]
        q_key = kf.angles_rad(fg.fixed_deg, fg.rest_deg) if kf.angles_deg is not None else None
        fingers[fname], modes[fname] = solve_finger(
            fg, kf.time_s, kf.tips(fg), q_key, np.asarray(times[fname]), interp, ik, options
        )
    return MethodRun(
        fingers,
        inbetween_mode=modes,
        solve_time_s=time.perf_counter() - t0,
        details={"interpolation": interp, "ik": ik},
    )
