"""CAN log files: every format python-can reads and writes, in one table.

:data:`FORMATS` says, by suffix, whether the recorder writes it (with python-can's writer
and file mode) and whether its lines are checked for a cut-off end. :func:`read_log`
reads every format through ``can.LogReader`` (ASC timestamps as absolute), after checking
it is whole: python-can's readers stop quietly at a cut-off BLF object and skip a line
they cannot parse. ``.mf4`` needs asammdf.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError

if TYPE_CHECKING:
    import can


@dataclass(frozen=True)
class LogFormat:
    """One log format python-can knows."""

    suffix: str
    writer_name: str | None = None
    """python-can's writer class, by name in ``can`` (None: read only; looked up on use,
    so that a process that only names the formats does not import python-can)."""
    mode: str = "w"
    """The writer's file mode."""
    lines: bool = False
    """A text format of one frame a line (its last line is checked for a cut-off end)."""

    @property
    def writer(self) -> Any:
        """python-can's writer class (None: read only)."""
        if self.writer_name is None:
            return None
        import can

        return getattr(can, self.writer_name)


FORMATS: dict[str, LogFormat] = {
    ".asc": LogFormat(".asc", "ASCWriter", "w", lines=True),
    ".blf": LogFormat(".blf", "BLFWriter", "wb"),
    ".csv": LogFormat(".csv", "CSVWriter", "w", lines=True),
    ".log": LogFormat(".log", "CanutilsLogWriter", "w", lines=True),
    ".mf4": LogFormat(".mf4"),
    ".trc": LogFormat(".trc", "TRCWriter", "w", lines=True),
}
"""Every log format, by suffix."""
LOG_SUFFIXES: tuple[str, ...] = tuple(FORMATS)
"""Log formats python-can reads, by suffix."""
WRITE_SUFFIXES: tuple[str, ...] = tuple(s for s, f in FORMATS.items() if f.writer_name is not None)
"""Formats the recorder writes."""
CSV_LOG_HEADER = "timestamp,arbitration_id,extended,remote,error,dlc,data"
"""The first line of python-can's CSV log format."""


def is_can_log(path: str | os.PathLike[str]) -> bool:
    """True for a CAN log python-can reads: by suffix, and a ``.csv`` by its first line (a
    key-frame CSV begins otherwise)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        try:
            with open(path, encoding="utf-8", errors="replace") as fh:
                return fh.readline().startswith("timestamp,arbitration_id")
        except OSError:
            return False
    return suffix in FORMATS


def check_log_suffix(path: str | os.PathLike[str]) -> str:
    """The log's suffix, or an :class:`InputError` naming the formats."""
    suffixes = [s.lower() for s in Path(path).suffixes]
    suffix = (
        suffixes[-2]
        if suffixes[-1:] == [".gz"] and len(suffixes) >= 2
        else Path(path).suffix.lower()
    )
    if suffix not in LOG_SUFFIXES:
        raise InputError(
            f"{path}: not a CAN log format python-can knows by its suffix "
            f"(known: {', '.join(LOG_SUFFIXES)})"
        )
    return suffix


def read_log(path: str | os.PathLike[str]) -> Iterator[can.Message]:
    """Every frame of a recorded log, in file order.

    Raises
    ------
    InputError
        A missing file, an unknown suffix, or a log that is truncated or corrupted
        (naming how many frames were read before it).
    """
    suffix = check_log_suffix(path)
    if not os.path.isfile(path):
        raise InputError(f"{path}: no such log file")
    if suffix == ".blf":
        check_blf(path)
    elif FORMATS[suffix].lines:
        check_text_log(path, suffix)
    import can

    kwargs = {"relative_timestamp": False} if suffix == ".asc" else {}
    n = 0
    try:
        with can.LogReader(path, **kwargs) as reader:
            for msg in reader:
                n += 1
                yield msg
    except InputError:
        raise
    except Exception as exc:  # every reader raises its own types on bad bytes
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(
            f"{path}: log is truncated or corrupted after frame {n}: {first}"
        ) from None


def check_text_log(path: str | os.PathLike[str], suffix: str) -> None:
    """Check a line-format log (ASC, candump ``.log``, CSV, TRC) before it is read:
    python-can's readers skip a line they cannot parse, so a cut-off file would be read
    short without a word. Every writer ends each line with a newline (a recorder killed
    while it records leaves whole lines up to its last flush); a CSV log starts with
    python-can's header.

    Raises
    ------
    InputError
        A last line without its newline (cut off), or a CSV file that is not a CAN log (a
        key-frame file, say).
    """
    with open(path, "rb") as fh:
        first = fh.readline(4096).decode("utf-8", errors="replace").strip()
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        fh.seek(max(0, size - 256))
        tail = fh.read()
    if suffix == ".csv" and first != CSV_LOG_HEADER:
        looks = (
            " (a key-frame file? give it to `ocp-hand solve --keyframes`)"
            if (first.startswith("time_s,") or first.startswith("#"))
            else ""
        )
        raise InputError(
            f"{path}: not a CAN log in python-can's CSV format: its first line is "
            f"{first[:60]!r}, not {CSV_LOG_HEADER!r}{looks}"
        )
    if size and not tail.endswith(b"\n"):
        raise InputError(f"{path}: log is truncated: its last line is cut off (no newline)")


def check_blf(path: str | os.PathLike[str]) -> int:
    """Walk a BLF file's object headers; the number of objects (log containers).

    python-can's reader stops quietly at a cut-off object; this names it.

    Raises
    ------
    InputError
        Not a BLF file, an object header that is not one (corrupted), or a last object
        that ends past the end of the file (truncated).
    """
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        head = fh.read(8)
        if len(head) < 8 or head[:4] != b"LOGG":
            raise InputError(f"{path}: not a BLF file (no LOGG header)")
        pos = int.from_bytes(head[4:8], "little")
        n = 0
        while pos < size:
            fh.seek(pos)
            obj = fh.read(16)
            if len(obj) < 16 or obj[:4] != b"LOBJ":
                raise InputError(
                    f"{path}: log is corrupted at byte {pos} (object {n + 1} has no LOBJ header)"
                )
            obj_size = int.from_bytes(obj[8:12], "little")
            if obj_size < 16 or pos + obj_size > size:
                raise InputError(
                    f"{path}: log is truncated at byte {size}: object {n + 1} at byte {pos} "
                    f"needs {obj_size} bytes"
                )
            pos += obj_size + obj_size % 4
            n += 1
    return n


__all__ = [
    "CSV_LOG_HEADER",
    "FORMATS",
    "LOG_SUFFIXES",
    "WRITE_SUFFIXES",
    "LogFormat",
    "check_blf",
    "check_log_suffix",
    "check_text_log",
    "is_can_log",
    "read_log",
]
