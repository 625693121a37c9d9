"""The method registry and :func:`solve`: method name -> a Trajectory with a typed result.

Families:

``joint``   interpolate the key-frame joint angles in time (no IK): ``joint-*``.
``paper``   the paper's six pipelines: interpolate the fingertip, then IK per frame.
``ik``      every other interpolation + IK pipeline (``<interp>+<ik>``).
``ocp``     the whole grasp as one trajectory optimisation: ``ocp*``.

Each entry has a tag (recommended, paper, baseline, experimental), the options class
of its family (:mod:`ocp_hand.options`) and a runner, imported on first use, so
listing the methods loads no solver. :func:`solve` is the one entry point of the
CLI, the reports, the bench and the scoring: it validates the key frames and the
options, runs the method, and measures what came out (key-frame and in-between
fingertip errors, bounds, roughness, frame statuses), warning when anything is
not a usable answer.
"""

from __future__ import annotations

import time
import warnings
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from . import ik, interpolate
from .errors import InputError, InputWarning, QualityWarning, SolverError
from .ik.reach import check_reach_3d
from .keyframes import (
    KeyFrames,
    check_bounds,
    check_cmc,
    check_dimension,
    check_reach,
    targets_at,
)
from .model import DEFAULT_DIP_PIP_RATIO, REACH_TOLERANCE
from .objects.correct import correct_keyframes
from .objects.measure import contact_errors, penetration
from .objects.shapes import check_ocp_shape
from .options import OPTION_CLASSES, JointOptions, option_names, parse_options
from .problem import Problem
from .registry import (
    BASELINE,
    EXPERIMENTAL,
    PAPER,
    RECOMMENDED,
    LoadTime,
    Registry,
    measure_loads,
)
from .result import (
    CONVERGED,
    DEGRADED,
    GOOD_FRAME_STATUSES,
    INTERPOLATED,
    KEYFRAME,
    FingerResult,
    FrameResult,
    Timings,
    TrajectoryResult,
)
from .sizing import MAX_ROWS, check_request, milliseconds_hint
from .synergy import load_for_keyframes
from .synergy.repair import RepairReport, repair_keyframes
from .timegrid import (
    TIME_TOL_S,
    frame_count,
    median,
    merge_times,
    output_span,
    problem_grid,
    sample_times,
)
from .trajectory import FingerTrajectory, MethodRun, Trajectory

Runner = Callable[..., MethodRun]
"""``run(*entry.meta["args"], problem, keyframes, times, options, grid) -> MethodRun``."""

REGISTRY: Registry[Runner] = Registry("method", hint="see `ocp-hand methods`")
"""Every method by name."""


_OPTION_TABLE = {"paper": "ik"}
"""Families whose options live in another family's table (the paper's pipelines: ``[ik]``)."""


def _add(
    name: str,
    description: str,
    tag: str,
    family: str,
    target: Runner | str,
    *,
    args: tuple[Any, ...] = (),
    overrides: Mapping[str, Any] | None = None,
    needs_angles: bool = False,
) -> None:
    REGISTRY.add(
        name,
        description,
        tag,
        target,
        family=family,
        args=args,
        overrides=dict(overrides or {}),
        needs_angles=needs_angles,
        options=OPTION_CLASSES[_OPTION_TABLE.get(family, family)],
    )


# ----------------------------------------------------------------------------- joint
def run_joint_space(
    interp: str,
    problem: Problem,
    keyframes: KeyFrames,
    times: Mapping[str, np.ndarray],
    options: JointOptions,
    grid: np.ndarray,
) -> MethodRun:
    """Interpolate each finger's key-frame joint angles in time, clipped to the bounds."""
    fingers: dict[str, FingerTrajectory] = {}
    clipped: dict[str, int] = {}
    for name in problem.hand.names:
        fg = problem.hand[name]
        kf = keyframes[name]
        q_key = kf.angles_rad(fg.fixed_deg, fg.rest_deg)
        t = np.asarray(times[name], dtype=float)
        tq = np.clip(t, kf.time_s[0], kf.time_s[-1])
        q = interpolate.interpolate_in_time(interp, kf.time_s, q_key, tq)
        q_clipped = np.clip(q, fg.lower_rad, fg.upper_rad)
        clipped[name] = int(np.any(np.abs(q_clipped - q) > 1e-12, axis=1).sum())
        on_key = np.isfinite(targets_at(kf.time_s, kf.time_s, t))
        frames = tuple(
            FrameResult(float(ti), KEYFRAME if k else INTERPOLATED)
            for ti, k in zip(t, on_key, strict=True)
        )
        fingers[name] = FingerTrajectory(
            fg, t, q_clipped, targets_at(kf.time_s, kf.tips(fg), t), frames
        )
    return MethodRun(fingers, clipped_frames=clipped, details={"interpolation": interp})


_JOINT_METHODS = {
    "joint-linear": ("linear", BASELINE, "joint angles interpolated linearly in time (no IK)"),
    "joint-spline": (
        "cubic-spline",
        BASELINE,
        "joint angles by cubic spline in time, clipped to the bounds",
    ),
    "joint-pchip": (
        "pchip",
        RECOMMENDED,
        "joint angles by PCHIP in time (monotone, no overshoot); fastest, glove angles only",
    ),
    "joint-akima": ("akima", BASELINE, "joint angles by Akima spline in time, clipped"),
}
for _name, (_interp, _tag, _desc) in _JOINT_METHODS.items():
    _add(_name, _desc, _tag, "joint", run_joint_space, args=(_interp,), needs_angles=True)


# ----------------------------------------------------------------------------- pipelines
PAPER_PIPELINES = (
    "linear+sd",
    "newton+sd",
    "linear+newton",
    "newton+newton",
    "linear+dfp",
    "newton+dfp",
)
"""The paper's six pipelines (interpolation + IK)."""


def _pipelines(registry: Registry[Runner]) -> None:
    for interp_entry in interpolate.REGISTRY:
        for ik_entry in ik.REGISTRY:
            name = f"{interp_entry.name}+{ik_entry.name}"
            if name in PAPER_PIPELINES:
                tag, family = PAPER, "paper"
            elif interp_entry.tag == PAPER or ik_entry.tag == PAPER:
                tag, family = EXPERIMENTAL, "ik"
            else:
                tag, family = BASELINE, "ik"
            _add(
                name,
                f"fingertip by the paper's scheme with {interp_entry.name} Y(X), then IK per "
                f"frame: {ik_entry.description}",
                tag,
                family,
                "ocp_hand.ik.pipeline:run_pipeline",
                args=(interp_entry.name, ik_entry.name),
            )


REGISTRY.add_provider(_pipelines)


# ----------------------------------------------------------------------------- ocp
_OCP_METHODS: dict[str, tuple[dict[str, Any], str, str]] = {
    "ocp": (
        {},
        RECOMMENDED,
        "one CasADi trajectory optimisation: min jerk, fingertip equality at key frames, "
        "glove angles as soft target",
    ),
    "ocp-joint": (
        {"keyframe_mode": "joint"},
        RECOMMENDED,
        "trajectory optimisation with the key-frame joint angles as equalities",
    ),
    "ocp-tip": (
        {"keyframe_mode": "tip"},
        EXPERIMENTAL,
        "trajectory optimisation with fingertip equality only (slides along the redundancy)",
    ),
    "ocp-coupled": (
        {"couple_dip_pip": DEFAULT_DIP_PIP_RATIO},
        EXPERIMENTAL,
        "trajectory optimisation with DIP = 2/3 PIP coupling",
    ),
    "ocp-ipopt": (
        {"solver": "ipopt"},
        BASELINE,
        "trajectory optimisation by IPOPT (CasADi nlpsol) on the same formulation",
    ),
    "ocp-fast": (
        {"solver": "fast"},
        BASELINE,
        "trajectory optimisation by the structure-exploiting solver alone (no fallback)",
    ),
}
for _name, (_over, _tag, _desc) in _OCP_METHODS.items():
    _add(_name, _desc, _tag, "ocp", "ocp_hand.ocp:run_ocp", overrides=_over)


# ----------------------------------------------------------------------------- lookup
def names() -> tuple[str, ...]:
    """All registered method names."""
    return REGISTRY.names()


def get(name: str) -> Runner:
    """The runner of the method ``name`` (imported on first use)."""
    return REGISTRY.get(name)


def check_problem_methods(problem: Problem) -> None:
    """Every method a problem names (default, compare) must be registered."""
    for key, name in [("methods.default", problem.default_method)] + [
        (f"methods.compare[{i}]", n) for i, n in enumerate(problem.compare)
    ]:
        if name not in REGISTRY:
            raise InputError(f"{problem.source}: key {key}: {REGISTRY.unknown(name)}")


def method_options(
    problem: Problem, method: str, options: Mapping[str, Any] | None = None, where: str = "option "
) -> Any:
    """The options a method runs with: its family's table of the problem, then the method's
    own overrides, then ``options``; an option the method does not take is an error."""
    entry = REGISTRY.entry(method)
    cls = entry.meta["options"]
    table = _OPTION_TABLE.get(entry.family, entry.family)
    base = {"ik": problem.ik, "ocp": problem.ocp}.get(table, JointOptions())
    opts = parse_options(cls, entry.meta["overrides"], f"method {method}: ", base)
    values = dict(options or {})
    unknown = [k for k in values if k not in option_names(cls)]
    if unknown:
        takes = ", ".join(option_names(cls)) or "none"
        raise InputError(
            f"{where}{unknown[0]!r}: method {method!r} ({entry.family} family) does not take "
            f"it; its options: {takes}"
        )
    return parse_options(cls, values, where, opts)


# ----------------------------------------------------------------------------- solve
def _input_warnings(
    problem: Problem, keyframes: KeyFrames, grid: np.ndarray, fps: float | None
) -> list[str]:
    out = check_cmc(keyframes, problem.hand)
    rate = problem.fps if fps is None else fps
    if grid.size < 2:
        out.append(
            f"{problem.source}: the output grid has {grid.size} frame(s) at {rate:g} fps over "
            f"the span; fewer than two output frames"
        )
    steps = np.concatenate([np.diff(keyframes[f].time_s) for f in keyframes.names])
    step = median(steps)
    if steps.size and rate < 1.0 / step - 1e-9:
        out.append(
            f"{problem.source}: output rate {rate:g} fps is below the key-frame rate "
            f"{1.0 / step:.4g} per s: the output skips key frames"
        )
    hint = milliseconds_hint(keyframes[keyframes.names[0]].time_s)
    if hint:
        out.append(f"{keyframes.source}: {hint.removeprefix('; ')}")
    t_last = keyframes.span_s[1]
    if problem.end_s is not None and problem.end_s > t_last + TIME_TOL_S:
        out.append(
            f"{problem.source}: key output.end_s = {problem.end_s:g} s is past the last key "
            f"frame ({t_last:g} s); frames after it hold the last key frame's pose"
        )
    if problem.start_s is not None and problem.start_s < keyframes.span_s[0] - TIME_TOL_S:
        out.append(
            f"{problem.source}: key output.start_s = {problem.start_s:g} s is before the first "
            f"key frame ({keyframes.span_s[0]:g} s); frames before it hold the first pose"
        )
    return out


def _finger_result(
    ft_all: FingerTrajectory,
    index_out: np.ndarray,
    index_key: np.ndarray,
    tips: np.ndarray,
    run: MethodRun,
) -> tuple[FingerTrajectory, FingerResult]:
    fg = ft_all.finger
    q_key = ft_all.q_rad[index_key]
    key_err = float(np.max(np.linalg.norm(fg.tip(q_key) - tips, axis=1))) if tips.size else 0.0
    ft = ft_all.subset(index_out)
    on_key = np.isin(index_out, index_key)
    res = ft.residual_mm
    between = np.isfinite(res) & ~on_key
    inbetween = float(res[between].max()) if between.any() else float("nan")
    beyond_n, beyond_mm = 0, 0.0
    if ft.target_mm is not None:
        has = np.isfinite(ft.target_mm[:, 0]) & ~on_key
        if has.any() and fg.dim == 2:  # the planar disc; a 3D in-between target is not checked
            past = fg.beyond_reach_mm(ft.target_mm[has], ft.q_rad[has, 0])
            over = past > REACH_TOLERANCE * fg.reach_mm
            beyond_n = int(over.sum())
            beyond_mm = float(past.max()) if beyond_n else 0.0
    frames = ft.frames or ()
    statuses = (
        dict(Counter(fr.status for fr in frames))
        if ft.frames is not None
        else {run.frame_status: int(ft.time_s.size)}
    )
    result = FingerResult(
        finger=fg.name,
        statuses=statuses,
        keyframe_error_mm=key_err,
        inbetween_error_mm=inbetween,
        bound_violation_deg=ft.bound_violation_deg(),
        roughness_deg=ft.roughness_deg(),
        targets_beyond_reach=beyond_n,
        beyond_reach_mm=beyond_mm,
        inbetween_mode=run.inbetween_mode.get(fg.name),
        clipped_frames=run.clipped_frames.get(fg.name, 0),
        frames=frames,
    )
    return ft, result


def _quality_warnings(method: str, fingers: Mapping[str, FingerResult]) -> list[str]:
    out = []
    for name, f in fingers.items():
        if f.not_converged:
            total = sum(f.statuses.values())
            bad = ", ".join(
                f"{s} {n}" for s, n in sorted(f.statuses.items()) if s not in GOOD_FRAME_STATUSES
            )
            out.append(
                f"{method}: {name}: {f.not_converged} of {total} frames did not converge "
                f"({bad}); their angles are the solver's last iterate"
            )
        if f.targets_beyond_reach:
            out.append(
                f"{method}: {name}: {f.targets_beyond_reach} in-between fingertip target(s) lie "
                f"outside the finger's reach (up to {f.beyond_reach_mm:.3g} mm past it): the "
                f"interpolant overshoots (a global polynomial through many key frames does; "
                f"linear or pchip do not)"
            )
    return out


def solve(
    problem: Problem,
    keyframes: KeyFrames,
    method: str | None = None,
    *,
    fps: float | None = None,
    sample_at: str = "grid",
    clip: bool = False,
    options: Mapping[str, Any] | None = None,
    times: Mapping[str, np.ndarray] | None = None,
    max_rows: int = MAX_ROWS,
    strict_objects_mm: float | None = None,
) -> Trajectory:
    """Run a method on a problem's key frames.

    Parameters
    ----------
    problem : Problem
        Hand, bounds and output grid.
    keyframes : KeyFrames
        Key frames (checked against the bounds and the reach here).
    method : str, optional
        Registered method name; the problem's default if None.
    fps : float, optional
        Output rate [1/s], overriding the problem's.
    sample_at : {"grid", "keyframes"}
        Where to sample the result.
    clip : bool
        Clip out-of-bound key-frame angles (with a warning) instead of failing.
    options : mapping, optional
        Options of the method's family (:mod:`ocp_hand.options`) over the problem's
        table, e.g. ``{"start": "zero"}`` for a pipeline; one the method does not
        take is an :class:`InputError`.
    times : mapping, optional
        ``finger -> times [s]`` to sample instead of ``sample_at`` (e.g. a glove's own
        sample times, for scoring).
    max_rows : int
        Output rows (frames times fingers) allowed; a larger request, or one that needs
        more memory than the machine has free, is refused before any work
        (:func:`~ocp_hand.sizing.check_request`).
    strict_objects_mm : float, optional
        With objects: a key frame deeper in one than this [mm] is an error instead of being
        moved out (:func:`~ocp_hand.objects.correct.correct_keyframes`).

    Returns
    -------
    Trajectory
        With ``result``, a :class:`~ocp_hand.result.TrajectoryResult`. Every quality
        warning in it is also issued as a :class:`~ocp_hand.errors.QualityWarning`. Its
        timings leave out the time the method's code took to import on its first use in
        the process (``timings.startup_s``).
    """
    with measure_loads() as loads:
        return _solve(
            problem,
            keyframes,
            method,
            fps,
            sample_at,
            clip,
            options,
            times,
            max_rows,
            loads,
            strict_objects_mm,
        )


def _solve(
    problem: Problem,
    keyframes: KeyFrames,
    method: str | None,
    fps: float | None,
    sample_at: str,
    clip: bool,
    options: Mapping[str, Any] | None,
    times: Mapping[str, np.ndarray] | None,
    max_rows: int,
    loads: LoadTime,
    strict_objects_mm: float | None = None,
) -> Trajectory:
    """:func:`solve`, its imports timed by ``loads``."""
    t_start = time.perf_counter()
    check_problem_methods(problem)
    name = method or problem.default_method
    entry = REGISTRY.entry(name)
    check_dimension(keyframes, problem.hand, problem.source)
    for f in problem.hand.names:
        keyframes[f]  # raises a clear error for a finger the file lacks
    extra = [f for f in keyframes.names if f not in problem.hand.names]
    if extra:
        raise InputError(
            f"{keyframes.source}: key frames for finger {extra[0]!r}, which the problem "
            f"{problem.name!r} does not have (its fingers: {', '.join(problem.hand.names)})"
        )
    if entry.meta["needs_angles"] and not keyframes.has_angles:
        raise InputError(
            f"{keyframes.source}: method {name!r} needs key-frame joint angles "
            "(mcp_deg, pip_deg, dip_deg); the file has fingertip targets only"
        )
    opts = method_options(problem, name, options)
    repair = None
    if problem.repair is not None:  # a finger's missing key frames, from the others
        model, model_name = load_for_keyframes(problem.repair["model"], keyframes)
        keyframes, repair = repair_keyframes(keyframes, model, model_name)
        keyframes = replace(keyframes, notes=(*keyframes.notes, repair.line()))
    _check_size(problem, keyframes, fps, sample_at, times, max_rows)
    kf = check_reach(check_bounds(keyframes, problem.hand, clip=clip), problem.hand)
    if problem.hand.dim == 3:
        kf = check_reach_3d(kf, problem.hand)
    moved = None
    if problem.objects and entry.family == "ocp":  # before any work: the rows' shapes
        for o in problem.objects:
            check_ocp_shape(o.shape)
    if problem.objects:  # key frames out of the objects, onto their contacts
        kf, moved = correct_keyframes(
            problem.hand, kf, problem.objects, problem.contacts, problem.phalanx_radius_mm,
            strict_objects_mm,
        )  # fmt: skip
    grid = problem_grid(problem, kf, fps)
    input_warnings = _input_warnings(problem, kf, grid, fps)
    if times is None:
        times = sample_times(problem, kf, sample_at, fps)
    else:
        sample_at = "given"
    merged = {f: merge_times(np.asarray(times[f], dtype=float), kf[f].time_s) for f in times}
    runner = entry.load()
    loaded = loads.seconds
    try:
        run = runner(*entry.meta["args"], problem, kf, {f: m[0] for f, m in merged.items()},
                     opts, grid)  # fmt: skip
    except SolverError as exc:
        if moved is None or not moved.crossings:
            raise
        raise SolverError(f"{exc}; {moved.crossing_line()}") from exc
    loaded_in_run = loads.seconds - loaded  # code a solver imported as it ran
    fingers: dict[str, FingerTrajectory] = {}
    results: dict[str, FingerResult] = {}
    for f in problem.hand.names:
        _, index_out, index_key = merged[f]
        fingers[f], results[f] = _finger_result(
            run.fingers[f], index_out, index_key, kf[f].tips(problem.hand[f]), run
        )
    quality = _quality_warnings(name, results)
    wall = time.perf_counter() - t_start - loads.seconds
    frame_solvers = [fr.solver for r in results.values() for fr in r.frames if fr.solver]
    iterations = sum(s.iterations for s in frame_solvers) + (
        run.solver.iterations if run.solver else 0
    )
    nfev = sum(s.nfev for s in frame_solvers) + (run.solver.nfev if run.solver else 0)
    bad = sum(r.not_converged for r in results.values())
    total = sum(sum(r.statuses.values()) for r in results.values())
    message = (
        f"{bad} of {total} frames not converged" if bad else f"all {total} frames usable"
    ) + (f"; {run.solver.message}" if run.solver else "")
    result = TrajectoryResult(
        method=name,
        status=DEGRADED if quality else CONVERGED,
        message=message,
        fingers=results,
        solver=run.solver,
        timings=Timings(
            wall_s=wall,
            solve_s=max(run.solve_time_s - loaded_in_run, 0.0)
            if np.isfinite(run.solve_time_s)
            else wall,
            build_s=run.build_time_s,
            startup_s=loads.seconds,
        ),
        iterations=iterations,
        nfev=nfev,
        sample_at=sample_at,
        fallback=run.fallback,
        warnings=tuple(quality),
        notes=tuple(kf.notes) + tuple(input_warnings),
        details={
            "options": _options_record(opts),
            **run.details,
            **({"objects": moved.as_dict()} if moved is not None else {}),
            **_repaired(kf, repair),
        },
    )
    for w in input_warnings:
        warnings.warn(w, InputWarning, stacklevel=3)
    for w in quality:
        warnings.warn(w, QualityWarning, stacklevel=3)
    keyframe_s = {f: keyframes[f].time_s.copy() for f in fingers if f in keyframes.fingers}
    traj = Trajectory(fingers, name, result, problem.name, keyframe_s)
    if moved is not None:  # how deep the answer goes at its frames (objects.measure)
        result.details["objects"]["trajectory"] = penetration(
            traj, problem.objects, problem.phalanx_radius_mm
        )
        if any(c.stay for c in problem.contacts):  # how far a held pad leaves the surface
            result.details["objects"]["stay_max_mm"] = contact_errors(
                traj, problem.objects, problem.contacts, problem.phalanx_radius_mm
            )["stay_max_mm"]
    return traj


def _repaired(keyframes: KeyFrames, repair: RepairReport | None) -> dict[str, Any]:
    """``{"repair": ...}``: the key frames filled in, per finger (the file's marked ones and
    this solve's, :attr:`~ocp_hand.keyframes.FingerKeyFrames.repaired`) and what this
    solve's repair did; ``{}`` when none is and none was asked for."""
    counts = {
        name: int(kf.repaired.sum())
        for name, kf in keyframes.fingers.items()
        if kf.repaired is not None and kf.repaired.any()
    }
    if not counts and repair is None:
        return {}
    out: dict[str, Any] = {"repaired": counts, "total": sum(counts.values())}
    if repair is not None:
        out["this_solve"] = repair.as_dict()
    return {"repair": out}


def _check_size(
    problem: Problem,
    keyframes: KeyFrames,
    fps: float | None,
    sample_at: str,
    times: Mapping[str, np.ndarray] | None,
    max_rows: int,
) -> None:
    """Refuse a request too large to make (:func:`~ocp_hand.sizing.check_request`): the
    output grid's rows (every method makes the grid) or the rows sampled, whichever more."""
    start, end = output_span(problem, keyframes)
    rate = problem.fps if fps is None else fps
    frames = frame_count(start, end, rate)
    fingers = problem.hand.names
    if times is not None:
        sampled = sum(len(times[f]) for f in times)
    elif sample_at == "keyframes":
        sampled = sum(len(keyframes[f].time_s) for f in fingers)
    else:
        sampled = 0
    first = keyframes[fingers[0]].time_s
    check_request(
        max(frames * len(fingers), sampled),
        sum(len(keyframes[f].time_s) for f in fingers),
        f"{len(fingers)} finger(s) x {frames:,} frames: {end - start:g} s at {rate:g} fps",
        max_rows,
        milliseconds_hint(first),
    )


def _options_record(opts: Any) -> dict[str, Any]:
    return {k: getattr(opts, k) for k in option_names(type(opts))}


__all__ = [
    "PAPER_PIPELINES",
    "REGISTRY",
    "check_problem_methods",
    "get",
    "method_options",
    "names",
    "run_joint_space",
    "solve",
]
