"""The methods registry: method name -> pipeline that turns key frames into a Trajectory.

Families:

``joint-*``            interpolate the key-frame joint angles in time (no IK).
``<interp>+<ik>``      the paper's pipeline: interpolate the fingertip between key
                       frames, then solve each frame's angles by IK (see ``ocp_hand.ik``).
``ocp*``               the whole grasp as one trajectory optimisation (``ocp_hand.ocp``).

Every method takes the same arguments and returns a :class:`~ocp_hand.trajectory.Trajectory`;
:func:`solve` is the one entry point the CLI, the reports and the bench use.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import interpolate
from .errors import InputError, unknown_name
from .keyframes import KeyFrames, check_bounds
from .problem import Problem
from .trajectory import FingerTrajectory, Trajectory, output_times

Runner = Callable[[Problem, KeyFrames, Mapping[str, np.ndarray], dict[str, Any]], Trajectory]


@dataclass(frozen=True)
class Method:
    """A registered method.

    Attributes
    ----------
    name : str
        Registry name, e.g. ``joint-linear`` or ``linear+sd``.
    description : str
        One line for ``ocp-hand methods``.
    family : str
        ``joint``, ``paper``, ``ik`` or ``ocp``.
    run : callable
        ``run(problem, keyframes, times, options) -> Trajectory``; ``times``
        maps each finger to the times to sample [s].
    needs_angles : bool
        Whether the key frames must carry joint angles.
    """

    name: str
    description: str
    family: str
    run: Runner
    needs_angles: bool = False


_REGISTRY: dict[str, Method] = {}
_LOADERS: list[Callable[[], None]] = []


def register(method: Method) -> None:
    """Add a method to the registry."""
    _REGISTRY[method.name] = method


def _load_all() -> None:
    while _LOADERS:
        _LOADERS.pop(0)()


def add_loader(loader: Callable[[], None]) -> None:
    """Register a callable that registers more methods the first time the registry is read."""
    _LOADERS.append(loader)


def names() -> tuple[str, ...]:
    """All registered method names."""
    _load_all()
    return tuple(_REGISTRY)


def all_methods() -> tuple[Method, ...]:
    """All registered methods."""
    _load_all()
    return tuple(_REGISTRY.values())


def get(name: str) -> Method:
    """The method registered as ``name``; an unknown name lists the known ones."""
    _load_all()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise unknown_name("method", name, tuple(_REGISTRY)) from None


def sample_times(
    problem: Problem, keyframes: KeyFrames, sample_at: str = "grid", fps: float | None = None
) -> dict[str, np.ndarray]:
    """Times to sample per finger [s].

    Parameters
    ----------
    sample_at : {"grid", "keyframes"}
        ``grid``: the output grid at ``fps`` over the key-frame span (or the
        problem's ``start_s``/``end_s``); ``keyframes``: each finger's own
        key-frame times.
    """
    if sample_at == "keyframes":
        return {f: keyframes[f].time_s.copy() for f in problem.hand.names}
    if sample_at != "grid":
        raise unknown_name("sampling", sample_at, ("grid", "keyframes"))
    t0, t1 = keyframes.span_s
    start = t0 if problem.start_s is None else problem.start_s
    end = t1 if problem.end_s is None else problem.end_s
    grid = output_times(start, end, problem.fps if fps is None else fps, problem.include_end)
    return dict.fromkeys(problem.hand.names, grid)


def solve(
    problem: Problem,
    keyframes: KeyFrames,
    method: str | None = None,
    *,
    fps: float | None = None,
    sample_at: str = "grid",
    clip: bool = False,
    options: dict[str, Any] | None = None,
    times: Mapping[str, np.ndarray] | None = None,
) -> Trajectory:
    """Run a method on a problem's key frames.

    Parameters
    ----------
    problem : Problem
        Hand, bounds and output grid.
    keyframes : KeyFrames
        Key frames (checked against the bounds here).
    method : str, optional
        Registered method name; the problem's default if None.
    fps : float, optional
        Output rate [1/s], overriding the problem's.
    sample_at : {"grid", "keyframes"}
        Where to sample the result.
    clip : bool
        Clip out-of-bound key-frame angles (with a warning) instead of failing.
    options : dict, optional
        Method options (e.g. ``{"start": "zero"}`` for IK).
    times : dict, optional
        ``finger -> times [s]`` to sample instead of ``sample_at`` (e.g. a glove's own
        sample times, for scoring).

    Returns
    -------
    Trajectory
    """
    for key, name in [("methods.default", problem.default_method)] + [
        (f"methods.compare[{i}]", n) for i, n in enumerate(problem.compare)
    ]:
        if name not in names():
            raise InputError(
                f"{problem.source}: key {key}: unknown method {name!r} (see `ocp-hand methods`)"
            )
    m = get(method or problem.default_method)
    for f in problem.hand.names:
        keyframes[f]  # raises a clear error for a finger the file lacks
    if m.needs_angles and not keyframes.has_angles:
        raise InputError(
            f"{keyframes.source}: method {m.name!r} needs key-frame joint angles "
            "(mcp_deg, pip_deg, dip_deg); the file has fingertip targets only"
        )
    kf = check_bounds(keyframes, problem.hand, clip=clip)
    if times is None:
        times = sample_times(problem, kf, sample_at, fps)
    else:
        sample_at = "given"
    opts = dict(options or {})
    if m.family == "ocp":  # the OCP's nodes include the output grid whatever is sampled
        opts["output_grid"] = sample_times(problem, kf, "grid", fps)[problem.hand.names[0]]
    t_start = time.perf_counter()
    traj = m.run(problem, kf, times, opts)
    traj.stats.setdefault("wall_time_s", time.perf_counter() - t_start)
    traj.stats["sample_at"] = sample_at
    traj.problem = problem.name
    return traj


def keyframe_tips(problem: Problem, keyframes: KeyFrames, finger: str) -> np.ndarray:
    """Key-frame fingertip positions [mm]: the file's targets, or FK of its angles."""
    kf = keyframes[finger]
    if kf.tip_mm is not None:
        return kf.tip_mm
    fg = problem.hand[finger]
    return fg.tip(kf.angles_rad(fg.fixed_deg))


def targets_at(t_key: np.ndarray, tips: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Fingertip targets at times ``t``: the key-frame tip where ``t`` is a key time, else NaN."""
    out = np.full((t.size, 2), np.nan)
    idx = np.searchsorted(t_key, t)
    for i, k in enumerate(idx):
        for kk in (k - 1, k):
            if 0 <= kk < t_key.size and abs(t_key[kk] - t[i]) <= 1e-9:
                out[i] = tips[kk]
    return out


def _joint_space(method_name: str, interp: str) -> Runner:
    def run(
        problem: Problem,
        keyframes: KeyFrames,
        times: Mapping[str, np.ndarray],
        options: dict[str, Any],
    ) -> Trajectory:
        fingers: dict[str, FingerTrajectory] = {}
        clipped = 0
        for name in problem.hand.names:
            fg = problem.hand[name]
            kf = keyframes[name]
            q_key = kf.angles_rad(fg.fixed_deg)
            t = np.asarray(times[name], dtype=float)
            tq = np.clip(t, kf.time_s[0], kf.time_s[-1])
            q = interpolate.interpolate_in_time(interp, kf.time_s, q_key, tq)
            q_clipped = np.clip(q, fg.lower_rad, fg.upper_rad)
            clipped += int(np.any(np.abs(q_clipped - q) > 1e-12, axis=1).sum())
            tips = keyframe_tips(problem, keyframes, name)
            fingers[name] = FingerTrajectory(fg, t, q_clipped, targets_at(kf.time_s, tips, t))
        return Trajectory(
            fingers, method_name, stats={"interpolation": interp, "clipped_frames": clipped}
        )

    return run


_JOINT_METHODS = {
    "joint-linear": ("linear", "joint angles interpolated linearly in time (no IK)"),
    "joint-spline": ("cubic-spline", "joint angles by cubic spline in time, clipped to bounds"),
    "joint-pchip": ("pchip", "joint angles by PCHIP in time (monotone, no overshoot)"),
    "joint-akima": ("akima", "joint angles by Akima spline in time, clipped to bounds"),
}
for _name, (_interp, _desc) in _JOINT_METHODS.items():
    register(Method(_name, _desc, "joint", _joint_space(_name, _interp), needs_angles=True))


PAPER_PIPELINES = (
    "linear+sd",
    "newton+sd",
    "linear+newton",
    "newton+newton",
    "linear+dfp",
    "newton+dfp",
)
"""The paper's six pipelines (interpolation + IK)."""


def _register_ik_pipelines() -> None:
    from functools import partial

    from . import ik
    from .ik.pipeline import run_pipeline

    for interp in interpolate.names():
        for ik_name in ik.names():
            name = f"{interp}+{ik_name}"
            family = "paper" if name in PAPER_PIPELINES else "ik"
            desc = (
                f"fingertip by the paper's scheme with {interp} Y(X), "
                f"then IK per frame: {ik.get(ik_name).description}"
            )
            register(Method(name, desc, family, partial(run_pipeline, interp, ik_name, name)))


add_loader(_register_ik_pipelines)


def _register_ocp() -> None:
    from functools import partial

    from .ocp import OCP_METHODS, available_solvers, run_ocp

    for name, (overrides, desc) in OCP_METHODS.items():
        if overrides.get("solver", "ipopt") not in available_solvers():
            continue
        register(Method(name, desc, "ocp", partial(run_ocp, name, overrides), needs_angles=False))


add_loader(_register_ocp)
