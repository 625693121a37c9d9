"""Output grids and sample times: where a trajectory is evaluated.

The output grid is ``start_s + k / fps`` for every ``k`` with the time not past
``end_s``; the span is the key frames' unless the problem's ``[output]`` table
says otherwise. Every method samples its trajectory on this grid (or at the
key-frame times, or at times the caller gives), so it is defined here once.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError, unknown_name
from .keyframes import KeyFrames
from .problem import Problem

SAMPLE_AT: tuple[str, ...] = ("grid", "keyframes")
"""Where ``solve`` samples: the output grid, or each finger's key-frame times."""

TIME_TOL_S = 1e-9
"""Two times closer than this [s] are the same time (a key frame on the output grid)."""


def output_times(start_s: float, end_s: float, fps: float, include_end: bool = False) -> np.ndarray:
    """The output grid ``start_s + k / fps`` for every ``k`` with the time ``<= end_s``.

    Parameters
    ----------
    start_s, end_s : float
        Span [s].
    fps : float
        Frame rate [1/s].
    include_end : bool
        Append ``end_s`` itself when it is not on the grid.

    Returns
    -------
    ndarray
        Frame times [s].
    """
    n = frame_count(start_s, end_s, fps)
    t = start_s + np.arange(n) / fps
    if include_end and end_s - t[-1] > TIME_TOL_S:
        t = np.append(t, end_s)
    return t


def frame_count(start_s: float, end_s: float, fps: float) -> int:
    """How many frames :func:`output_times` makes (without making them).

    Raises
    ------
    InputError
        A rate that is not a finite number > 0, or a span that is not finite or ends
        before it starts.
    """
    if not (math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a finite number > 0, got {fps}")
    if not (math.isfinite(start_s) and math.isfinite(end_s)):
        raise InputError(f"output span {start_s} s to {end_s} s is not finite")
    if not end_s >= start_s:
        raise InputError(f"output span end {end_s} s is before its start {start_s} s")
    return math.floor((end_s - start_s) * fps + TIME_TOL_S) + 1


def median(values: np.ndarray) -> float:
    """The median of finite values (NaN for none): as ``numpy.median``, without importing
    ``numpy.ma`` (which ``numpy.median`` does: 12 ms of every one-shot command's start-up)."""
    v = np.sort(np.asarray(values, dtype=float).ravel())
    n = v.size
    if n == 0:
        return float("nan")
    return float(v[n // 2]) if n % 2 else float(0.5 * (v[n // 2 - 1] + v[n // 2]))


def median_step_s(times_s: np.ndarray) -> float:
    """The median spacing of times [s] (NaN for fewer than two)."""
    return median(np.diff(np.sort(np.asarray(times_s, dtype=float))))


def output_span(problem: Problem, keyframes: KeyFrames) -> tuple[float, float]:
    """The output span [s]: the problem's ``start_s``/``end_s``, else the key frames'."""
    t0, t1 = keyframes.span_s
    start = t0 if problem.start_s is None else problem.start_s
    end = t1 if problem.end_s is None else problem.end_s
    return start, end


def problem_grid(problem: Problem, keyframes: KeyFrames, fps: float | None = None) -> np.ndarray:
    """The problem's output grid [s] over :func:`output_span` at ``fps`` (the problem's)."""
    start, end = output_span(problem, keyframes)
    return output_times(start, end, problem.fps if fps is None else fps, problem.include_end)


def sample_times(
    problem: Problem, keyframes: KeyFrames, sample_at: str = "grid", fps: float | None = None
) -> dict[str, np.ndarray]:
    """Times to sample per finger [s].

    Parameters
    ----------
    sample_at : {"grid", "keyframes"}
        ``grid``: :func:`problem_grid`; ``keyframes``: each finger's own key-frame times.
    fps : float, optional
        Output rate [1/s] for the grid (the problem's by default).
    """
    if sample_at == "keyframes":
        return {f: keyframes[f].time_s.copy() for f in problem.hand.names}
    if sample_at != "grid":
        raise unknown_name("sampling", sample_at, SAMPLE_AT)
    return dict.fromkeys(problem.hand.names, problem_grid(problem, keyframes, fps))


def merge_times(t: np.ndarray, extra: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sorted union of ``t`` and ``extra`` (times within :data:`TIME_TOL_S` merged).

    Returns
    -------
    merged : ndarray
        The union [s]; where a time of ``extra`` is within the tolerance of one of
        ``t``, the time of ``t`` is kept.
    index_t : ndarray of int
        Position of each time of ``t`` in ``merged``.
    index_extra : ndarray of int
        Position of each time of ``extra`` in ``merged``.
    """
    t = np.asarray(t, dtype=float)
    extra = np.asarray(extra, dtype=float)
    if t.size:
        pos = np.clip(np.searchsorted(t, extra), 1, t.size) - 1
        near = np.minimum(
            np.abs(extra - t[pos]), np.abs(extra - t[np.minimum(pos + 1, t.size - 1)])
        )
        new = extra[near > TIME_TOL_S]
    else:
        new = extra
    merged = np.union1d(t, new)

    return merged, nearest_index(merged, t), nearest_index(merged, extra)


def nearest_index(grid: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Index of the nearest time of the sorted ``grid`` for each of ``values``."""
    values = np.asarray(values, dtype=float)
    if grid.size == 0:
        return np.zeros(values.size, dtype=int)
    i = np.clip(np.searchsorted(grid, values), 0, grid.size - 1)
    j = np.clip(i - 1, 0, grid.size - 1)
    return np.where(np.abs(values - grid[j]) <= np.abs(values - grid[i]), j, i).astype(int)
