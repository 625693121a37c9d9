"""The compiled kernel made ready before its first timed use.

numba compiles :mod:`~ocp_hand.ocp.kernel` the first time each of its paths runs after an
install or an upgrade and keeps the result in its disk cache (beside the installed module,
or under ``NUMBA_CACHE_DIR``); later processes load it in about a second.
:func:`prepare_kernel` runs every path once, on small synthetic grasps (the object
exchange's on the handrail grasp), so that nothing compiles inside a live loop's deadline
or a worker's first solve; its two parts (:data:`WORKLOADS`) compile in two processes at
once, about two minutes on this project's 2-core machines; while it compiles it says so
(``ocp-hand compile`` runs it ahead of time; ``ocp-hand live`` and ``ocp-hand batch`` run
it before they start; the test suite's conftest before pytest-xdist's workers start).

Measure it with ``ocp-hand compile`` (its line gives the time; a second run loads the
cache).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..objects.distance import segment_signed_distance
from ..objects.scene import ObjectPath, bone_segments
from ..objects.shapes import Cylinder
from ..options import OcpOptions
from ..synth import builtin_problem, glove_noise, grasp_stream
from . import OcpSolver, compiled
from .objects import spline_bones

Announce = Callable[[str], None]


@dataclass(frozen=True)
class KernelReady:
    """What :func:`prepare_kernel` did."""

    compiled: bool
    """Whether something was compiled (False: everything came from numba's cache)."""
    seconds: float
    """Time it took [s]."""
    cache_dir: str
    """Where numba keeps the kernel's compiled code."""


def kernel_cache_state() -> tuple[bool | None, str]:
    """Whether numba's cache holds a current compile of the kernel's entry points (None:
    it cannot tell), and where that cache is. Imports numba, not the compile."""
    kernel = compiled.kernel_module()
    where = ""
    fresh: bool | None = True
    entries: list[Any] = [getattr(kernel, name, None) for name in ENTRY_POINTS]
    if not entries:
        return None, where
    for d in entries:
        try:
            cache = d._cache  # numba's FunctionCache: its index says what it holds
            where = str(cache.cache_path)
            fresh = fresh and bool(cache._cache_file._load_index())
        except (AttributeError, OSError, ValueError):
            return None, where
    return fresh, where


ENTRY_POINTS = (
    "solve_glove_flat",
    "touch_peaks",
    "violations",
    "sample_degrees",
    "value_columns",
    "chain_points",
    "spline_points",
    "segment_distances",
    "solve_objects",
    "object_search",
    "correct_poses_flat",
    "path_depths_flat",
    "placed_scene_flat",
    "pose_depths_flat",
    "pose_distances_flat",
    "knot_tips",
)
"""The kernel's functions that Python calls; the rest are compiled into them."""


def _planar_workload() -> None:
    """The planar hand's paths: a five-finger grasp cold and warm (touches settled), with
    the DIP coupled (key frames conditioned in Python), a sliding window on two threads
    without exact touches (the live loop's), a clip longer than the multiplier view takes
    (the stagewise view), the touch and violation searches and the sampler."""
    problem, kf = builtin_problem("full_hand_power_grasp")
    numba = replace(problem.ocp, kernel="numba")
    solver = OcpSolver(problem, numba)
    sol = solver.solve(kf)
    sol = solver.solve(kf, warm_start=sol)
    name = problem.hand.names[1]
    part = sol.fingers[name]
    part.degrees(np.linspace(*kf.span_s, 7))
    form, z = part.form, part.z
    compiled.violations(form, z)
    one = np.zeros(1, dtype=np.int64)
    compiled.touch_peaks(form, z, one, one, one, one + 1, np.full(1, 0.5))
    OcpSolver(problem, replace(numba, couple_dip_pip=2.0 / 3.0)).solve(kf)
    window = OcpSolver(problem, replace(numba, exact_touches=False, threads=2)).window(7)
    angles = {f: np.asarray(kf[f].angles_deg) for f in problem.hand.names}
    for i, t in enumerate(kf[name].time_s):
        window.push(float(t), {f: tuple(a[i]) for f, a in angles.items()})
    stream = grasp_stream(kf, problem.hand, np.random.default_rng(0), 4.0)
    OcpSolver(problem, numba).solve(stream)


def _spatial_workload() -> None:
    """The 3D hand's paths and the objects': the handrail power grasp cold and warm from
    new glove noise (its key frames moved out of the cylinder and onto it, the
    straight-path checks, the 3D solve, the object rows' exchange), a 3D finger's bones
    at poses and at spline times, a capsule's distance to each closed-form shape (one
    compile serves every shape), and the grasp of a moving object (its key frames' moves,
    its exchange)."""
    problem, kf = builtin_problem("handrail_power_grasp_3d")
    solver = OcpSolver(problem, replace(problem.ocp, kernel="numba"))
    sol = solver.solve(kf)
    solver.solve(glove_noise(kf, problem.hand, np.random.default_rng(0)), warm_start=sol)
    part = sol.fingers["index"]
    a, b = spline_bones(part.form, part.z, np.linspace(*kf.span_s, 5))
    bone_segments(part.form.finger, np.zeros((2, len(part.form.finger.joints))))
    segment_signed_distance(Cylinder(16.5, 80.0), a, b, 8.0)
    # a moving object (its key frames' moves in one compiled call, the object placed by its
    # path's splines there; the contact knots' rate rows where it is at each): the rail
    # carried 1 mm along its axis over the grasp
    rail = problem.objects[0]
    end = (rail.position_mm[0], rail.position_mm[1], rail.position_mm[2] + 1.0)
    path = ObjectPath(kf.span_s, (rail.position_mm, end), (rail.rotation_deg, rail.rotation_deg))
    carried = replace(problem, objects=(replace(rail, path=path),))
    OcpSolver(carried, replace(carried.ocp, kernel="numba")).solve(kf)


WORKLOADS: dict[str, Callable[[], None]] = {
    "planar": _planar_workload,
    "spatial": _spatial_workload,
}
"""Every path of the kernel, in two parts that share little of it, so that they compile
apart (numba compiles a function the first time a signature of it runs, in each process
whose disk cache lacks it): on 2 cores from an empty cache, both in about 110 s wall and
180 s of CPU in :func:`prepare_kernel`'s two processes (measure: ``ocp-hand compile`` with
an empty ``NUMBA_CACHE_DIR``)."""


def _workload() -> None:
    """Every path of the kernel once (:data:`WORKLOADS`)."""
    for run in WORKLOADS.values():
        run()


def _run_part(name: str) -> None:
    """One part of :data:`WORKLOADS` (in a child process of :func:`prepare_kernel`)."""
    WORKLOADS[name]()


def _compile_apart(jobs: int) -> int:
    """The parts of :data:`WORKLOADS` run in ``jobs`` child processes at once, each
    writing what it compiles into numba's disk cache; returns how many parts ran through.
    A part that fails, or processes that cannot be started, are left to the caller's own
    run of the workload, which then compiles what is missing and raises what it raises."""
    context = multiprocessing.get_context("spawn")
    done = 0
    try:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
            futures = [pool.submit(_run_part, name) for name in WORKLOADS]
            for f in futures:
                try:
                    f.result()
                except Exception:  # the caller's run of the workload says what went wrong
                    continue
                done += 1
    except OSError:  # no processes here: the caller compiles it all itself
        pass
    return done


def uses_kernel(options: OcpOptions) -> bool:
    """Whether a solver object with ``options`` runs the compiled kernel after its first
    solve (the fast solver, the ``kernel`` option not ``numpy``)."""
    return options.kernel != "numpy" and options.solver != "ipopt"


def prepare_kernel(announce: Announce | None = None, jobs: int | None = None) -> KernelReady:
    """Compile (or load from numba's cache) every path of the compiled kernel.

    Parameters
    ----------
    announce : callable, optional
        Gets one line when the compile starts (when the cache is not current, or after a
        second when that cannot be told) and one when it ends; on a terminal (standard
        error) the elapsed time is shown meanwhile. None: silent.
    jobs : int, optional
        Where the cache is not current: the parts of the kernel (:data:`WORKLOADS`)
        compile in this many child processes at once, then this process loads them from
        the cache. None: one a core, up to the parts' number; 1: all here.

    Returns
    -------
    KernelReady
    """
    t0 = time.perf_counter()
    fresh, where = kernel_cache_state()
    done = threading.Event()
    said: list[bool] = []

    def say_compiling() -> None:
        if announce is None or said:
            return
        said.append(True)
        announce(
            "compiling the solver kernel: once after an install or an upgrade, about "
            f"two minutes on 2 cores (cached in {where or 'numba cache'})"
        )

    def ticker() -> None:
        if fresh is None and done.wait(1.0):
            return
        say_compiling()
        while announce is not None and sys.stderr.isatty() and not done.wait(1.0):
            sys.stderr.write(f"\r  ... {time.perf_counter() - t0:.0f} s")
            sys.stderr.flush()

    watcher = None
    if fresh is not True:
        watcher = threading.Thread(target=ticker, name="kernel-compile", daemon=True)
        watcher.start()
    try:
        jobs = min(len(WORKLOADS), os.cpu_count() or 1) if jobs is None else jobs
        if fresh is not True and jobs > 1:
            _compile_apart(jobs)
        _workload()
    finally:
        done.set()
        if watcher is not None:
            watcher.join()
    seconds = time.perf_counter() - t0
    if said and announce is not None:
        if sys.stderr.isatty():
            sys.stderr.write("\r")
        announce(f"solver kernel ready in {seconds:.0f} s")
    return KernelReady(fresh is not True, seconds, where)


__all__ = [
    "ENTRY_POINTS",
    "WORKLOADS",
    "KernelReady",
    "kernel_cache_state",
    "prepare_kernel",
    "uses_kernel",
]
