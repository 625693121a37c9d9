"""``ocp-hand batch``: many inputs, one trajectory each (:mod:`ocp_hand.batch`).

Only the parser lives here; the command (:mod:`ocp_hand.cli.batch_commands`) is imported
when it runs, so that the batch machinery and tqdm cost the other commands nothing.
"""

from __future__ import annotations

from typing import Any

from ..trajectory.formats import format_names
from .data import DEFAULT_CYBERGLOVE_DIR
from .lazy import lazy
from .numbers import COUNT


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
    b.add_argument("--format", default="csv", choices=format_names(), help="output format (csv)")
    b.add_argument("--workers", type=COUNT, default=2, help="local worker processes (2)")
    b.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask scheduler")
    b.add_argument("--dask-local", type=COUNT, metavar="N", help="a Dask LocalCluster of N workers")
    b.add_argument(
        "--data", default=DEFAULT_CYBERGLOVE_DIR, help="CyberGlove data (cyberglove:all)"
    )
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.set_defaults(func=lazy("ocp_hand.cli.batch_commands", "cmd_batch"))
