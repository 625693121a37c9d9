"""Exception and warning types shared by every module.

Every error a user can cause by bad input is an :class:`InputError`; the CLI
prints its message as one line and exits with status 2. Warnings that say a
result is not what it looks like are :class:`QualityWarning` (``--strict``
turns them into exit status 3); warnings about the input are
:class:`InputWarning`.
"""

from __future__ import annotations

import difflib


class OcpHandError(Exception):
    """Base class of every error raised on purpose by ocp_hand."""


class InputError(OcpHandError, ValueError):
    """Bad user input: a file, a row, a key or a value that is wrong.

    The message names where (file, row, column or key) and what is wrong, on
    one line.
    """


class UnknownNameError(InputError, KeyError):
    """A name looked up in a registry that does not hold it.

    The message suggests the closest known names.
    """

    def __str__(self) -> str:  # KeyError would quote the message otherwise
        return str(self.args[0]) if self.args else ""


class SolverError(OcpHandError, RuntimeError):
    """A solver did not reach a usable answer; no trajectory is written."""


class StrictError(OcpHandError):
    """A quality warning under ``--strict``: the CLI exits with status 3, writing nothing."""


class OcpHandWarning(UserWarning):
    """Base class of ocp_hand's warnings."""


class InputWarning(OcpHandWarning):
    """The input is accepted but probably not what was meant (e.g. a column overridden)."""


class QualityWarning(OcpHandWarning):
    """The result is degraded: frames not converged, targets outside the workspace."""


def unknown_name(
    kind: str, name: str, known: list[str] | tuple[str, ...], hint: str = "", where: str = ""
) -> UnknownNameError:
    """The error for an unknown ``name`` among ``known``.

    Up to 8 known names are listed in full; past that only the closest three
    (by :func:`difflib.get_close_matches`) and ``hint``.

    Parameters
    ----------
    kind : str
        What was looked up, e.g. ``"interpolation"``.
    name : str
        The name that was asked for.
    known : sequence of str
        The names that exist.
    hint : str
        Where to see them all, e.g. ``"see `ocp-hand methods`"``.
    where : str
        The file and key it was read from, put first (``"p.toml: objects[0]"``).
    """
    known = list(known)
    if len(known) <= 8:
        tail = f"known: {', '.join(known)}" if known else "none are registered"
    else:
        close = difflib.get_close_matches(str(name), known, n=3, cutoff=0.5)
        tail = f"did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
        if hint:
            tail = f"{tail} ({hint})" if tail else hint
        tail = tail or f"{len(known)} are registered"
    head = f"{where}: " if where else ""
    return UnknownNameError(f"{head}unknown {kind} {name!r}; {tail}")
