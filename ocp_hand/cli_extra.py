"""Subcommands added by later modules (bench, reports, data converters)."""

from __future__ import annotations

import argparse
from typing import Any


def add_commands(sub: Any) -> None:
    """Add the extra subcommands to the ``ocp-hand`` subparsers ``sub``."""
    _ = argparse
