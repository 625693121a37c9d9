"""The ``ocp-hand report`` and ``ocp-hand export`` commands (parsers in
:mod:`ocp_hand.cli.report`): imported when one runs."""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from .._io import os_error
from ..errors import InputError
from ..methods import REGISTRY, check_problem_methods
from ..problem import load_problem
from ..report import INDEX, write_report
from ..sources import load_keyframes
from ..trajectory import export_motion, read_trajectory
from ..trajectory.formats import check_export


def new_directory_name(name: str, where: Path = Path(".")) -> Path:
    """``where/name``, or ``name-2``, ``name-3``, ... : the first that does not exist, made
    (empty) at once, so that two reports started together take two names."""
    k = 1
    while True:
        candidate = where / (name if k == 1 else f"{name}-{k}")
        try:
            candidate.mkdir()
            return candidate
        except FileExistsError:
            k += 1
        except OSError as exc:
            raise os_error(candidate, "cannot create", exc) from None


def cmd_report(args: argparse.Namespace) -> int:
    """Write a method-comparison report into a directory."""
    problem = load_problem(args.problem)
    check_problem_methods(problem)
    methods = args.methods.split(",") if args.methods else list(problem.compare)
    if not methods:  # every recommended and paper method
        methods = [*REGISTRY.names(tag="recommended"), *REGISTRY.names(tag="paper")]
    for m in methods:
        if m not in REGISTRY:
            raise InputError(f"--methods: {REGISTRY.unknown(m)}")
    keyframes = load_keyframes(problem)
    reserved = args.output is None
    if args.output is not None:
        out = Path(args.output)
        if out.exists() and not out.is_dir():
            raise InputError(f"{out}: -o must name a directory; it is a file")
    else:
        out = new_directory_name(problem.name)
    progress = None if args.quiet or not sys.stderr.isatty() else _progress_bar
    try:
        outcomes = write_report(problem, keyframes, methods, out, progress=progress)
    except BaseException:
        if reserved:  # the name taken for this report, still empty
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    failed = [o.method for o in outcomes if o.failed]
    degraded = [o.method for o in outcomes if o.trajectory and not o.trajectory.result.success]
    print(
        f"{problem.name}: {len(methods)} method(s)"
        + (f", {len(failed)} failed ({', '.join(failed)})" if failed else "")
        + (f", {len(degraded)} degraded ({', '.join(degraded)})" if degraded else "")
        + f" -> {out / INDEX}"
    )
    return 0


def _progress_bar(done: int, total: int, method: str) -> None:
    """``report [=====     ] 3/8 linear+sd`` on one line of stderr (a terminal only)."""
    width = 24
    filled = int(width * done / max(total, 1))
    end = "\n" if done == total else ""
    sys.stderr.write(
        f"\rreport [{'=' * filled}{' ' * (width - filled)}] {done}/{total} {method:30s}{end}"
    )
    sys.stderr.flush()


def cmd_export(args: argparse.Namespace) -> int:
    """Write a trajectory that ``solve`` wrote in another motion format (:data:`FORMATS`)."""
    # before any work: the format, its suffix, and an output that can be written (a
    # directory, a device or a FIFO is refused)
    out = check_export(args.format, args.output)
    motion = read_trajectory(args.trajectory)
    export_motion(motion, out, args.format, Path(args.trajectory).stem)
    n = next(iter(motion.values())).time_s.size
    print(f"{args.trajectory}: {len(motion)} finger(s), {n} frames -> {out} ({args.format})")
    return 0
