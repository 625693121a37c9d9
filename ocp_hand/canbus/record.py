"""Recording every frame as it arrives, so that a kill loses at most the last 100 ms.

:class:`LogRecorder` is a python-can listener around python-can's own writer for the
file's suffix (``can.Logger``): BLF, ASC (absolute timestamps), candump ``.log``,
CSV, TRC. Every :data:`FLUSH_S` (from a timer, and on the next frame after it) the
writer's buffer goes to the operating system: for BLF that closes a log container and
rewrites the file header, so a BLF file cut off by SIGKILL is still a complete,
readable file up to its last flush; the line formats are readable at every line. A
process killed by SIGINT, SIGTERM or SIGKILL keeps everything up to its last flush
(the OS holds written data after the process is gone).
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import can

from .._io import os_error
from ..errors import InputError
from .logs import FORMATS, WRITE_SUFFIXES, check_log_suffix

FLUSH_S = 0.02
"""Largest time a received frame waits in memory before it is handed to the OS [s]."""
BUFFER_BYTES = 1 << 22
"""File buffer [bytes]: 4 MiB, some 40 s of a busy 1 Mbit/s bus, far above one flush."""


class LogRecorder(can.Listener):
    """Writes every frame to ``path``, flushed at least every ``flush_s`` seconds.

    Thread-safe: frames arrive on the notifier's thread, the flush timer has its own.

    Raises
    ------
    InputError
        A suffix the recorder cannot write, or a file that cannot be created.
    """

    def __init__(self, path: str | os.PathLike[str], flush_s: float = FLUSH_S):
        suffix = check_log_suffix(path)
        if suffix not in WRITE_SUFFIXES:
            raise InputError(f"{path}: cannot record to {suffix} (use {', '.join(WRITE_SUFFIXES)})")
        self.path = Path(path)
        self.flush_s = float(flush_s)
        writer_type, mode = FORMATS[suffix].writer, FORMATS[suffix].mode
        try:
            # a buffer larger than any flush interval's data: bytes reach the OS only at a
            # flush, in one write, so a kill never leaves half a BLF container or a half line
            fh = open(self.path, mode, buffering=BUFFER_BYTES)
        except OSError as exc:
            raise os_error(self.path, "create the log", exc) from None
        self._fh, self._writer_type = fh, writer_type
        # python-can's ASC writer dates its header when it is made: made at the first frame,
        # the file's absolute timestamps are the frames' own
        self.writer: Any = None if suffix == ".asc" else writer_type(fh)
        self.frames = 0
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self._stop = threading.Event()
        self._timer = threading.Thread(target=self._flush_loop, name="log-flush", daemon=True)
        self._timer.start()

    def on_message_received(self, msg: can.Message) -> None:
        """Write one frame (and flush when the last flush is ``flush_s`` old)."""
        with self._lock:
            if self.writer is None:
                self.writer = self._writer_type(self._fh)
            self.writer.on_message_received(msg)
            self.frames += 1
            if time.monotonic() - self._last_flush >= self.flush_s:
                self._flush_locked()

    def _flush_locked(self) -> None:
        w = self.writer
        if isinstance(w, can.BLFWriter):
            # close the open container and keep the header's sizes and counts current
            w._flush()
            f = w.file
            end = f.tell()
            f.seek(0)
            w._write_header(end)
            f.seek(end)
        w.file.flush()
        self._last_flush = time.monotonic()

    def flush(self) -> None:
        """Hand everything received so far to the operating system."""
        with self._lock:
            if self.writer is not None and not self.writer.file.closed:
                self._flush_locked()

    def _flush_loop(self) -> None:
        while not self._stop.wait(self.flush_s / 2):
            self.flush()

    def stop(self) -> None:
        """Flush, finish the file (BLF header) and close it."""
        self._stop.set()
        if self._timer.is_alive():
            self._timer.join(timeout=1.0)
        with self._lock:
            if self.writer is None:
                self.writer = self._writer_type(self._fh)
            if not self.writer.file.closed:
                self.writer.stop()


__all__ = ["FLUSH_S", "WRITE_SUFFIXES", "LogRecorder"]
