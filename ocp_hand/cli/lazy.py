"""Commands imported when they run, so that what one command needs (python-can, the report
machinery, tqdm) costs the others nothing at start-up."""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable


def lazy(module: str, name: str) -> Callable[[argparse.Namespace], int]:
    """The command ``module.name``, imported on its first call."""

    def run(args: argparse.Namespace) -> int:
        return int(getattr(importlib.import_module(module), name)(args))

    run.__name__ = name
    return run
