"""The ``ocp-hand batch`` command (:mod:`ocp_hand.batch`), run by :mod:`ocp_hand.cli.batch`."""

from __future__ import annotations

import argparse
import sys

from tqdm import tqdm

from ..batch import Executor, Outcome, expand_inputs, run_batch, summary_table
from ..errors import InputError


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
            args.problem,
            inputs,
            args.output,
            args.method,
            executor,
            args.format,
            progress,
            lambda m: print(f"ocp-hand: {m}", file=sys.stderr, flush=True),
        )
    finally:
        bar.close()
    print(summary_table(summary), file=sys.stderr)
    return 1 if summary["failed"] else 0
