"""The ``ocp-hand`` command: one thin module per command group, over the library.

=============  =============================================================
``solve``      :mod:`ocp_hand.cli.solve` (``solve``, ``methods``)
``data``       :mod:`ocp_hand.cli.data` (``make-keyframes``, ``keyframes-from-cyberglove``)
``report``     :mod:`ocp_hand.cli.report` (``report``, ``bench``)
``glove``      :mod:`ocp_hand.cli.glove` (``glove record|keyframes|calibrate|simulate``)
``live``       :mod:`ocp_hand.cli.live` (``live``, ``rig simulate``)
``batch``      :mod:`ocp_hand.cli.batch` (``batch``)
``synergies``  :mod:`ocp_hand.cli.synergies` (``synergies fit|show``)
=============  =============================================================

Exit status: 0 done; 1 a solver failed; 2 bad input or an OS error (one line on
stderr, no traceback); 3 a quality warning under ``--strict`` (nothing written); 4 the
rig stopped ``live`` (an emergency stop, a drive fault, a following error, a rig gone
silent; its stats written first); 130 interrupted; 141 standard output closed early
(quietly, as Unix tools do).
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence

from .._io import os_error
from .._versions import ocp_hand_version
from ..errors import OcpHandError, SolverError, StrictError
from . import batch, data, glove, live, report, solve, synergies
from .numbers import OneLineParser

GROUPS = (solve, data, report, glove, live, batch, synergies)
"""Command-group modules; each has ``add_commands(subparsers)``."""

EXIT_SOLVER = 1
EXIT_INPUT = 2
EXIT_STRICT = 3
EXIT_INTERRUPT = 130
EXIT_PIPE = 141


class _Version(argparse.Action):
    """``--version``: the installed version, read only when asked for."""

    def __call__(self, parser: argparse.ArgumentParser, *args: object) -> None:
        print(f"ocp-hand {ocp_hand_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ocp-hand``."""
    p = OneLineParser(
        prog="ocp-hand",
        description="Key frames of a human grasp to a smooth, valid joint trajectory.",
    )
    p.add_argument("--version", action=_Version, nargs=0, help="show the version and exit")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in GROUPS:
        group.add_commands(sub)
    return p


def _print_warnings(caught: list[warnings.WarningMessage]) -> None:
    seen = set()
    for w in caught:
        msg = str(w.message)
        if issubclass(w.category, UserWarning) and msg not in seen:
            seen.add(msg)
            print(f"ocp-hand: warning: {msg}", file=sys.stderr)


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the exit flush cannot fail."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ocp-hand``; returns the exit status."""
    caught: list[warnings.WarningMessage] = []
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, or a usage error (argparse's status)
            return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_INPUT
        with warnings.catch_warnings(record=True) as caught_now:
            warnings.simplefilter("always", UserWarning)
            try:
                status = int(args.func(args))
            finally:
                caught = list(caught_now)
        _print_warnings(caught)
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_PIPE
    except KeyboardInterrupt:
        print("ocp-hand: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT
    except StrictError as exc:
        _print_warnings(caught)
        print(f"ocp-hand: error: {exc}", file=sys.stderr)
        return EXIT_STRICT
    except SolverError as exc:
        _print_warnings(caught)
        print(f"ocp-hand: error: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    except OcpHandError as exc:
        _print_warnings(caught)
        print(f"ocp-hand: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as exc:  # an OS failure the library did not name itself
        _print_warnings(caught)
        print(f"ocp-hand: error: {os_error(exc.filename or '?', 'failed', exc)}", file=sys.stderr)
        return EXIT_INPUT


def run() -> None:
    """Console-script entry: :func:`main`, then exit with its status at once.

    Every output is written and closed (atomically, on disk) by then, so the interpreter's
    teardown (every module's objects freed, CasADi's and numpy's included: about 40 ms of
    each command) is skipped: standard output and error are flushed and the process exits.
    """
    status = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:
        status = EXIT_PIPE
    except (OSError, ValueError):
        pass
    os._exit(status)


__all__ = ["build_parser", "main", "run"]
