"""Progress of long work, for whoever shows it.

The library calls :func:`report` at the steps of long work (the windows of a long clip);
a caller that shows progress installs a reporter with :func:`reporting` (the CLI's
:class:`StderrProgress`); with none installed, :func:`report` costs a global read.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

Reporter = Callable[[str, int, int], None]
"""``(task, done, total)``: ``done`` of ``total`` steps of ``task`` are finished."""

_reporter: Reporter | None = None
_lock = threading.Lock()


def report(task: str, done: int, total: int) -> None:
    """Tell the installed reporter, if any, that ``done`` of ``total`` steps of ``task`` are
    finished (from any thread)."""
    r = _reporter
    if r is not None:
        r(task, done, total)


@contextmanager
def reporting(reporter: Reporter | None) -> Iterator[None]:
    """Install ``reporter`` for the ``with`` block (the one before it afterwards)."""
    global _reporter
    with _lock:
        before, _reporter = _reporter, reporter
    try:
        yield
    finally:
        with _lock:
            _reporter = before


class StderrProgress:
    """Progress lines on a stream (standard error), once work has run ``after_s`` seconds:
    on a terminal one line rewritten at most every ``every_s``, elsewhere a line every
    ``every_s * 10`` (a log keeps a few lines, not thousands)."""

    def __init__(
        self,
        prefix: str = "ocp-hand",
        after_s: float = 2.0,
        every_s: float = 0.5,
        stream: TextIO | None = None,
    ):
        self.prefix = prefix
        self.after_s = after_s
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.every_s = every_s if self.tty else every_s * 10
        self._t0 = time.monotonic()
        self._last = -float("inf")
        self._shown = False
        self._lock = threading.Lock()

    def __call__(self, task: str, done: int, total: int) -> None:
        now = time.monotonic()
        with self._lock:
            if now - self._t0 < self.after_s or now - self._last < self.every_s:
                return
            self._last = now
            self._shown = True
            line = f"{self.prefix}: {task}: {done} of {total} ({now - self._t0:.0f} s)"
            self.stream.write(f"\r{line}\033[K" if self.tty else f"{line}\n")
            self.stream.flush()

    def close(self) -> None:
        """End the progress line (on a terminal)."""
        with self._lock:
            if self._shown and self.tty:
                self.stream.write("\n")
                self.stream.flush()


__all__ = ["Reporter", "StderrProgress", "report", "reporting"]
