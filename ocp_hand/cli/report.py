"""``ocp-hand report`` and ``ocp-hand bench``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..bench import (
    BLOCKS,
    DEFAULT_DATA,
    DEFAULT_OUT,
    BenchContext,
    missed_targets,
    resolve_problems_dir,
    run_bench,
)
from ..bench.summary import summary_markdown
from ..errors import InputError, StrictError
from ..trajectory.formats import format_names
from .lazy import lazy
from .numbers import COUNT

COMMANDS = "ocp_hand.cli.report_commands"


def cmd_bench(args: argparse.Namespace) -> int:
    """Run benchmark blocks, or list them, or print the summary tables."""
    if args.list:
        for e in BLOCKS:
            print(f"{e.name:16s} {e.description}")
        return 0
    out = Path(args.out)
    if args.summary:
        if not any(out.glob("*.json")):
            raise InputError(f"{out}: no benchmark results here (run `ocp-hand bench` first)")
        print(summary_markdown(out))
        return _check(args, out, args.blocks or None)
    ctx = BenchContext(resolve_problems_dir(args.problems), Path(args.data), args.repeats)
    run = run_bench(args.blocks or None, out, ctx)
    for name, path in run.written.items():
        print(f"{name}: {path}")
    for name, why in run.skipped.items():
        print(f"ocp-hand: bench {name}: not run, nothing written: {why}", file=sys.stderr)
    if args.blocks and run.skipped:
        raise InputError(f"bench: {len(run.skipped)} block(s) could not run here (see above)")
    return _check(args, out, list(run.written))


def _check(args: argparse.Namespace, out: Path, names: list[str] | None) -> int:
    """With ``--check``: every target missed on stderr, and exit status 3 if any."""
    if not args.check:
        return 0
    missed = missed_targets(out, names)
    for m in missed:
        print(f"ocp-hand: target not met: {m}", file=sys.stderr)
    if missed:
        raise StrictError(f"bench --check: {len(missed)} target(s) not met")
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
    r.set_defaults(func=lazy(COMMANDS, "cmd_report"))

    e = sub.add_parser(
        "export", help="a trajectory from `solve` as BVH, glTF, OpenXR joints, GIF or a player"
    )
    e.add_argument("trajectory", help="trajectory CSV or JSON written by `ocp-hand solve`")
    e.add_argument(
        "--format",
        required=True,
        help=f"one of {', '.join(format_names(from_file=True))}",
    )
    e.add_argument("-o", "--output", required=True, help="file to write, with the format's suffix")
    e.set_defaults(func=lazy(COMMANDS, "cmd_export"))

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
    b.add_argument("--repeats", type=COUNT, default=3, help="timed repeats per measurement")
    b.add_argument("--list", action="store_true", help="list the blocks")
    b.add_argument(
        "--summary", action="store_true", help="print Markdown tables of the JSON already in --out"
    )
    b.add_argument(
        "--check",
        action="store_true",
        help="exit 3 when a target of the blocks run (or, with --summary, in --out) is not met",
    )
    b.set_defaults(func=cmd_bench)
