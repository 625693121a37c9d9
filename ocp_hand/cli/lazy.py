"""Commands imported when they run, so that what one command needs (python-can, the report
machinery, tqdm) costs the others nothing at start-up."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from ..registry import RECOMMENDED, Entry

Command = Callable[[argparse.Namespace], int]


def lazy(module: str, name: str) -> Command:
    """The command ``module.name``, imported on its first call (a registry entry's lazy
    load: :meth:`~ocp_hand.registry.Entry.load`)."""
    entry: Entry[Command] = Entry(name, f"the {name} command", RECOMMENDED, f"{module}:{name}")

    def run(args: argparse.Namespace) -> int:
        return int(entry.load()(args))

    run.__name__ = name
    return run
