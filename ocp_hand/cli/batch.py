"""``ocp-hand batch``: many inputs, one trajectory each (:mod:`ocp_hand.batch`)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from tqdm import tqdm

from ..batch import Executor, Outcome, expand_inputs, run_batch, summary_table
from ..errors import InputError
from .data import DEFAULT_CYBERGLOVE_DIR


def cmd_batch(args: argparse.Namespace) -> int:
    """Run the batch; exit 0 when every input succeeded, 1 when some failed."""
    if args.scheduler and args.dask_local:
        raise InputError("batch: --scheduler and --dask-local exclude each other")
    if args.workers < 1 or (args.dask_local is not None and args.dask_local < 1):
        raise InputError("batch: the number of workers must be >= 1")
    if args.scheduler:
        executor = Executor("dask", args.workers, args.scheduler)
    elif args.dask_local:
        executor = Executor("dask", args.dask_local)
    else:
        executor = Executor("local", args.workers)
    inputs = expand_inputs(args.inputs, args.data)
    # rate and ETA on a terminal; nothing in a log (tqdm's disable=None) or with --quiet
    bar = tqdm(
        total=len(inputs),
        unit="input",
        file=sys.stderr,
        leave=False,
        disable=True if args.quiet else None,
    )

    def progress(o: Outcome) -> None:
        bar.update(1)
        if o.status == "failed":
            bar.set_postfix_str(f"failed: {o.name}", refresh=False)

    try:
        summary = run_batch(
            args.problem, inputs, args.output, args.method, executor, args.format, progress
        )
    finally:
        bar.close()
    print(summary_table(summary), file=sys.stderr)
    return 1 if summary["failed"] else 0


def add_commands(sub: Any) -> None:
    """Add ``batch`` to the ``ocp-hand`` subparsers ``sub``."""
    b = sub.add_parser("batch", help="one trajectory per input: local processes or Dask")
    b.add_argument("problem", help="problem .toml (hand, bounds, options)")
    b.add_argument(
        "inputs",
        nargs="+",
        help="key-frame files, CAN logs, directories or globs of them, or cyberglove:all",
    )
    b.add_argument("-o", "--output", required=True, help="output directory")
    b.add_argument("--method", help="method (default: the problem's)")
    b.add_argument("--format", default="csv", choices=("csv", "json"), help="output format")
    b.add_argument("--workers", type=int, default=2, help="local worker processes (2)")
    b.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask scheduler")
    b.add_argument("--dask-local", type=int, metavar="N", help="a Dask LocalCluster of N workers")
    b.add_argument(
        "--data", default=DEFAULT_CYBERGLOVE_DIR, help="CyberGlove data (cyberglove:all)"
    )
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.set_defaults(func=cmd_batch)
