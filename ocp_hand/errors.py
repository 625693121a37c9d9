"""Exception types shared by every module.

Every error a user can cause by bad input is an :class:`InputError`; the CLI
prints its message as one line and exits with status 2.
"""

from __future__ import annotations


class OcpHandError(Exception):
    """Base class of every error raised on purpose by ocp_hand."""


class InputError(OcpHandError, ValueError):
    """Bad user input: a file, a row, a key or a value that is wrong.

    The message names where (file, row, column or key) and what is wrong, on
    one line.
    """


class UnknownNameError(InputError, KeyError):
    """A name looked up in a registry that does not hold it.

    The message lists the known names.
    """

    def __str__(self) -> str:  # KeyError would quote the message otherwise
        return str(self.args[0]) if self.args else ""


class SolverError(OcpHandError, RuntimeError):
    """A solver did not reach a usable answer; no trajectory is written."""


def unknown_name(kind: str, name: str, known: list[str] | tuple[str, ...]) -> UnknownNameError:
    """Build the error for an unknown registry name.

    Parameters
    ----------
    kind : str
        What was looked up, e.g. ``"interpolation"``.
    name : str
        The name that was asked for.
    known : sequence of str
        The names that exist.
    """
    return UnknownNameError(f"unknown {kind} {name!r}; known: {', '.join(sorted(known))}")
