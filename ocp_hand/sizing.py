"""How big a request is, before it is solved: output rows and memory, refused past a limit.

A solve makes one output row per frame per finger; two key frames a day apart at 24 fps, or
a rate of 1e9 frames a second, would run until the operating system kills the process.
:func:`check_request` counts the rows without making them and estimates the memory, and
refuses a request past :data:`MAX_ROWS` (``--max-rows``) or past the memory the machine
has free, with the estimate in the message.

The memory figures are measured (``ocp-hand solve`` on the CyberGlove problem at 1000 and
4000 fps, and on power-grasp streams of 60 s and 300 s, peak resident set against the row
and key-frame counts): up to 3.5 kB a row (an IK pipeline's per-frame records written as
JSON; CSV about 0.7 kB), and 11 kB a key frame in the trajectory optimisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .timegrid import median_step_s

MAX_ROWS = 1_000_000
"""Output rows (frames times fingers) a solve makes at most unless told otherwise
(``max_rows``, ``--max-rows``): 40 s of five fingers at 1000 fps, about 4 GB at worst."""
BYTES_PER_ROW = 4096
"""Memory an output row takes at most, the writers' text included [bytes]."""
BYTES_PER_KEYFRAME = 12 * 1024
"""Memory a key frame takes in the trajectory optimisation at most [bytes]."""
MEMORY_SHARE = 0.8
"""The part of the machine's free memory a request may take."""
MS_HINT_SPACING_S = 10.0
"""Key frames a median of this far apart or more [s] look like times in milliseconds."""


@dataclass(frozen=True)
class RequestSize:
    """The size of one solve, counted before it runs."""

    rows: int
    """Output rows: frames times fingers."""
    keyframes: int
    """Key frames, every finger's."""
    bytes: int
    """Estimated peak memory of the solve and its output [bytes]."""


def available_memory() -> int | None:
    """Memory the machine has free for a new request [bytes] (``MemAvailable`` of
    /proc/meminfo); None where that cannot be read."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def milliseconds_hint(times_s: np.ndarray) -> str:
    """A hint when key-frame times look like milliseconds (a median spacing of
    :data:`MS_HINT_SPACING_S` or more), else ''."""
    step = median_step_s(times_s)
    if not step >= MS_HINT_SPACING_S:
        return ""
    return (
        f"; the key frames are a median {step:g} s apart: are their times in milliseconds? "
        "(time_s is in seconds)"
    )


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def check_request(
    rows: int,
    keyframes: int,
    what: str,
    max_rows: int = MAX_ROWS,
    hint: str = "",
    memory: int | None = None,
) -> RequestSize:
    """Refuse a request past ``max_rows`` output rows or past the free memory.

    Parameters
    ----------
    rows, keyframes : int
        Output rows and key frames of the request.
    what : str
        How the rows come about, for the message (``"1 finger x 2.4e+07 frames"``).
    max_rows : int
        The limit (``--max-rows``).
    hint : str
        Appended to the message (:func:`milliseconds_hint`).
    memory : int, optional
        Free memory [bytes]; default :func:`available_memory`.

    Raises
    ------
    InputError
        One line with the rows, the estimate and the limit.
    """
    size = RequestSize(rows, keyframes, rows * BYTES_PER_ROW + keyframes * BYTES_PER_KEYFRAME)
    if rows > max_rows:
        raise InputError(
            f"the request makes {rows:,} output rows ({what}; about {_gb(size.bytes)} of "
            f"memory), past the limit of {max_rows:,} (--max-rows N raises it){hint}"
        )
    free = available_memory() if memory is None else memory
    if free is not None and size.bytes > MEMORY_SHARE * free:
        raise InputError(
            f"the request needs about {_gb(size.bytes)} of memory ({rows:,} output rows, "
            f"{keyframes:,} key frames), more than this machine has free ({_gb(free)}){hint}"
        )
    return size


__all__ = [
    "BYTES_PER_KEYFRAME",
    "BYTES_PER_ROW",
    "MAX_ROWS",
    "RequestSize",
    "available_memory",
    "check_request",
    "milliseconds_hint",
]
