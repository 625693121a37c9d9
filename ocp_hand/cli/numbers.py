"""Range-checked numbers for the command line: every number a user types is checked when
the arguments are parsed (finite, in its range), so that a bad one is a one-line usage
error with exit status 2 before any work starts.

>>> import argparse
>>> p = argparse.ArgumentParser()
>>> _ = p.add_argument("--fps", type=number(">0", unit="1/s"))
>>> p.parse_args(["--fps", "24"]).fps
24.0
"""

from __future__ import annotations

import argparse
import math
import operator
from collections.abc import Callable
from typing import NoReturn

_OPS: dict[str, Callable[[float, float], bool]] = {
    ">": operator.gt,
    ">=": operator.ge,
    "<": operator.lt,
    "<=": operator.le,
}


def _bound(text: str) -> tuple[str, float]:
    op = text[:2] if text[:2] in _OPS else text[:1]
    if op not in _OPS:
        raise ValueError(f"not a bound: {text!r}")
    return op, float(text[len(op) :])


def number(
    *bounds: str, integer: bool = False, unit: str = "", what: str = ""
) -> Callable[[str], float | int]:
    """An argparse ``type`` for a finite number within ``bounds``.

    Parameters
    ----------
    *bounds : str
        Each ``">0"``, ``">=1"``, ``"<=1"``, ... (all must hold).
    integer : bool
        A whole number (returned as ``int``).
    unit : str
        The unit, for the message (``"s"``, ``"Hz"``).
    what : str
        What the number is, for the message (``"a probability"``); default ``"a finite
        number"`` or ``"a whole number"``.

    Returns
    -------
    callable
        ``text -> value``; raises :class:`argparse.ArgumentTypeError` with what is wrong
        (``must be a finite number > 0 [s], got 'inf'``).
    """
    checks = [_bound(b) for b in bounds]
    what = what or ("a whole number" if integer else "a finite number")
    rule = " and ".join(f"{op} {v:g}" for op, v in checks)
    want = f"{what}{' ' + rule if rule else ''}{f' [{unit}]' if unit else ''}"

    def parse(text: str) -> float | int:
        try:
            value: float | int = int(text, 10) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {want}, got {text!r}") from None
        if not math.isfinite(value) or not all(_OPS[op](value, v) for op, v in checks):
            raise argparse.ArgumentTypeError(f"must be {want}, got {text!r}")
        return value

    parse.__name__ = "integer" if integer else "number"  # argparse names the type in errors
    return parse


POSITIVE = number(">0")
"""A finite number > 0."""
NON_NEGATIVE = number(">=0")
"""A finite number >= 0."""
SECONDS = number(">0", unit="s")
"""A duration or period > 0 [s]."""
AT_SECONDS = number(">=0", unit="s")
"""A time from the start >= 0 [s]."""
COUNT = number(">=1", integer=True)
"""A whole number >= 1."""
PROBABILITY = number(">=0", "<=1", what="a probability")
"""A probability in [0, 1]."""


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (what is wrong and
    where to read more) with exit status 2, not the usage block and then the error."""

    def error(self, message: str) -> NoReturn:
        tool = self.prog.split()[0]
        self.exit(2, f"{tool}: error: {message} (see `{self.prog} --help`)\n")


__all__ = [
    "AT_SECONDS",
    "COUNT",
    "NON_NEGATIVE",
    "POSITIVE",
    "PROBABILITY",
    "SECONDS",
    "OneLineParser",
    "number",
]
