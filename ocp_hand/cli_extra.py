"""Subcommands beyond solve/methods: bench, reports, data converters."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import BLOCKS, run_bench

    if args.list:
        for name, fn in BLOCKS.items():
            print(f"{name:16s} {(fn.__doc__ or '').strip().splitlines()[0]}")
        return 0
    written = run_bench(args.blocks or None, Path(args.out), repeats=args.repeats)
    for name, path in written.items():
        print(f"{name}: {path}")
    return 0


def add_commands(sub: Any) -> None:
    """Add the extra subcommands to the ``ocp-hand`` subparsers ``sub``."""
    b = sub.add_parser("bench", help="run benchmarks, JSON into reports/bench/")
    b.add_argument("blocks", nargs="*", help="blocks to run (default: all; --list shows them)")
    b.add_argument("--out", default="reports/bench", help="output directory")
    b.add_argument("--repeats", type=int, default=3, help="timed repeats per measurement")
    b.add_argument("--list", action="store_true", help="list the blocks")
    b.set_defaults(func=_cmd_bench)
