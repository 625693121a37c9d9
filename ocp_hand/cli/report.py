"""``ocp-hand report`` and ``ocp-hand bench``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .._io import atomic_write_text
from ..bench import (
    BLOCKS,
    DEFAULT_DATA,
    DEFAULT_OUT,
    BenchContext,
    resolve_problems_dir,
    run_bench,
)
from ..bench.summary import summary_markdown
from ..errors import InputError
from ..methods import REGISTRY, check_problem_methods
from ..problem import load_problem
from ..report import INDEX, write_report
from ..report.export import player_html, read_trajectory, write_bvh, write_gif
from ..sources import load_keyframes


def new_directory_name(name: str, where: Path = Path(".")) -> Path:
    """``where/name``, or ``name-2``, ``name-3``, ... : the first that does not exist."""
    candidate = where / name
    k = 2
    while candidate.exists():
        candidate = where / f"{name}-{k}"
        k += 1
    return candidate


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
    if args.output is not None:
        out = Path(args.output)
        if out.exists() and not out.is_dir():
            raise InputError(f"{out}: -o must name a directory; it is a file")
    else:
        out = new_directory_name(problem.name)
    keyframes = load_keyframes(problem)
    progress = None if args.quiet or not sys.stderr.isatty() else _progress_bar
    outcomes = write_report(problem, keyframes, methods, out, progress=progress)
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
    """Write a trajectory that ``solve`` wrote as BVH, an animated GIF or an HTML player."""
    motion = read_trajectory(args.trajectory)
    out = Path(args.output)
    if args.format == "bvh":
        write_bvh(motion, out)
    elif args.format == "gif":
        write_gif(motion, out)
    else:
        atomic_write_text(out, player_html(motion, Path(args.trajectory).stem))
    n = next(iter(motion.values())).time_s.size
    print(f"{args.trajectory}: {len(motion)} finger(s), {n} frames -> {out} ({args.format})")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """Run benchmark blocks, or list them, or print the summary tables."""
    if args.list:
        for e in BLOCKS:
            print(f"{e.name:16s} {e.description}")
        return 0
    if args.summary:
        print(summary_markdown(Path(args.out)))
        return 0
    if args.repeats < 1:
        raise InputError(f"--repeats must be >= 1, got {args.repeats}")
    ctx = BenchContext(resolve_problems_dir(args.problems), Path(args.data), args.repeats)
    for name, path in run_bench(args.blocks or None, Path(args.out), ctx).items():
        print(f"{name}: {path}")
    return 0


def add_commands(sub: Any) -> None:
    """Add ``report`` and ``bench`` to the ``ocp-hand`` subparsers ``sub``."""
    r = sub.add_parser(
        "report", help="method-comparison report (web page, Markdown, metrics, figures)"
    )
    r.add_argument("problem", help="problem TOML file")
    r.add_argument("--methods", help="comma-separated methods (default: the problem's compare)")
    r.add_argument(
        "-o",
        "--output",
        help="report directory, replaced whole (default: a new folder named after the "
        "problem in the current directory)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    r.set_defaults(func=cmd_report)

    e = sub.add_parser("export", help="a trajectory from `solve` as BVH, GIF or an HTML player")
    e.add_argument("trajectory", help="trajectory CSV or JSON written by `ocp-hand solve`")
    e.add_argument("--format", choices=("bvh", "gif", "html"), required=True)
    e.add_argument("-o", "--output", required=True, help="file to write")
    e.set_defaults(func=cmd_export)

    b = sub.add_parser("bench", help="run benchmarks, one JSON file per block")
    b.add_argument("blocks", nargs="*", help="blocks to run (default: all; --list shows them)")
    b.add_argument("--out", default=str(DEFAULT_OUT), help="output directory [reports/bench]")
    b.add_argument(
        "--problems",
        help="problems directory (default: ./problems if present, else the built-in "
        "synthetic problems)",
    )
    b.add_argument(
        "--data", default=str(DEFAULT_DATA), help="CyberGlove data directory [%(default)s]"
    )
    b.add_argument("--repeats", type=int, default=3, help="timed repeats per measurement")
    b.add_argument("--list", action="store_true", help="list the blocks")
    b.add_argument(
        "--summary", action="store_true", help="print Markdown tables of the JSON already in --out"
    )
    b.set_defaults(func=cmd_bench)
