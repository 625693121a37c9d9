"""``ocp-hand synergies fit|show``: the hand-synergy model (:mod:`ocp_hand.synergy`).

Only the argument parser lives here; the commands are imported when one runs."""

from __future__ import annotations

from typing import Any

from .data import DEFAULT_CYBERGLOVE_DIR
from .lazy import lazy
from .numbers import number

COMMANDS = "ocp_hand.cli.synergies_commands"


def add_commands(sub: Any) -> None:
    """Add ``synergies`` and its subcommands to the ``ocp-hand`` subparsers ``sub``."""
    s = sub.add_parser(
        "synergies", help="the hand-synergy model that fills in a finger the glove loses"
    )
    ssub = s.add_subparsers(dest="synergies_command", required=True, metavar="SYNERGIES_COMMAND")
    f = ssub.add_parser("fit", help="fit a model and its repair rule from CyberGlove recordings")
    f.add_argument(
        "data", nargs="?", default=DEFAULT_CYBERGLOVE_DIR, help="directory with the .mat files"
    )
    f.add_argument("-o", "--output", required=True, help="model file to write (.npz)")
    f.add_argument(
        "--exclude-subject",
        type=number(integer=True),
        help="leave this subject (1-7) out (a held-out fold)",
    )
    f.add_argument(
        "--kind",
        choices=("change", "posture"),
        default="change",
        help="change: joint changes over 80 ms-1 s (default); posture: the angles",
    )
    f.set_defaults(func=lazy(COMMANDS, "cmd_fit"))
    w = ssub.add_parser("show", help="print what a model holds")
    w.add_argument("model", nargs="?", help="model file (default: the shipped model)")
    w.set_defaults(func=lazy(COMMANDS, "cmd_show"))
