"""Long clips in overlapping windows: each window a solve of its own, the clip stitched.

A finger with more key frames than the ``long_clip_keyframes`` option is solved in
windows: each owns :data:`WINDOW_CORE` consecutive knots and is solved with
:data:`WINDOW_MARGIN` more on each side; the clip takes each knot's unknowns (value, rate,
acceleration) from the window that owns it, and each window's bound rows on its own
segments. The optimum's dependence on far key frames decays geometrically along the
spline (measured on a 30 s five-finger power-grasp stream, the largest change of a core
knot's value against the whole clip's solve: 3e-5 rad with 4 knots of margin, 3e-7 with
8, 4e-10 with 16, 7e-14 with 24, 4e-15 with 32), so the stitched clip is the whole
clip's solution, to round-off away from the bounds and to the solvers' own tolerance
where a bound is touched (stated: 1e-6 deg; measured 6.2e-7 deg on that stream), at a
cost linear in the clip. The whole solve's active bound rows grow with the clip, and its
multiplier space with them: the whole power grasp streamed for 30 s took 0.46 s, for
1 minute 2.3-3.5 s, for 2 minutes 34 s.

Where one window hands over to the next is chosen off any bound row (:func:`hand_over`),
and the stitched clip is checked as a whole (the neighbours' agreement there,
:data:`SEAM_TOL`; key-frame fingertips; every bound everywhere); where it fails, the
finger is solved whole from it, with a warning (see :meth:`~ocp_hand.ocp.OcpSolver.
solve`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..keyframes import FingerKeyFrames
from .conditioning import FingerKeys
from .formulation import FingerFormulation, Rows
from .solution import FingerSolution

WINDOW_CORE = 64
"""Knots each window owns."""
WINDOW_MARGIN = 32
"""Knots each window is solved with on each side of those it owns."""
HAND_OVER_REACH = 8
"""Knots a hand-over may move from the planned core boundary (each window then keeps at
least ``WINDOW_MARGIN - HAND_OVER_REACH`` knots of margin beyond it)."""


class Window(NamedTuple):
    """One window: solved on knots ``start .. stop - 1``, it owns ``core_start ..
    core_stop - 1`` and the segments that start there."""

    start: int
    core_start: int
    core_stop: int
    stop: int


def windows(n_knots: int) -> list[Window]:
    """The windows of a clip of ``n_knots`` key frames: cores of :data:`WINDOW_CORE`
    knots (the last one the rest), each solved with :data:`WINDOW_MARGIN` knots more on
    each side where the clip has them."""
    out = []
    for c0 in range(0, n_knots, WINDOW_CORE):
        c1 = min(c0 + WINDOW_CORE, n_knots)
        if n_knots - c1 < WINDOW_CORE // 2 and c1 < n_knots:  # no short last core
            c1 = n_knots
        out.append(Window(max(0, c0 - WINDOW_MARGIN), c0, c1, min(n_knots, c1 + WINDOW_MARGIN)))
        if c1 == n_knots:
            break
    return out


def window_keyframes(
    name: str, raw: FingerKeyFrames, keys: FingerKeys | None, w: Window
) -> FingerKeyFrames:
    """The key frames a window solves: the glove's own (``keys`` None: every key frame is
    conditioned on its own, so a window's are the clip's), else the clip's conditioned
    ones (angles and fingertip targets), so that the windows solve the clip's knots."""
    sl = slice(w.start, w.stop)
    if keys is None:
        assert raw.angles_deg is not None
        return replace(
            raw,
            time_s=raw.time_s[sl],
            angles_deg=raw.angles_deg[sl],
            rows=(),
            repaired=None if raw.repaired is None else raw.repaired[sl],
        )
    return replace(
        raw,
        time_s=keys.time_s[sl],
        angles_deg=np.degrees(keys.q_rad[sl]),
        tip_mm=keys.tip_mm[sl],
        rows=(),
        repaired=None if raw.repaired is None else raw.repaired[sl],
    )


def stitch(
    form: FingerFormulation, parts: Sequence[tuple[Window, FingerSolution]]
) -> tuple[np.ndarray, Rows, float]:
    """The clip's unknowns and working rows from its windows' solutions: each knot's
    unknowns from the window that owns it, each window's rows on the segments it owns;
    and how far two neighbouring windows' unknowns (values, rates and accelerations, in
    scaled time) disagree at the knots on either side of where one hands over to the
    next, at most (the stitched clip's error against the whole clip's solution is of
    that order: the values alone say little, the glove's angles hold them).

    Where one window hands over to the next is chosen (:func:`hand_over`) within
    :data:`HAND_OVER_REACH` knots of the planned core boundary."""
    B = form.B
    zs = [sol.z.reshape(-1, B) for _, sol in parts]
    cuts = [0]
    for i in range(1, len(parts)):
        cuts.append(hand_over(parts[i - 1], parts[i], zs[i - 1], zs[i]))
    cuts.append(form.K)
    z = np.empty((form.K, B))
    rows = Rows.empty()
    seam = 0.0
    for i, (w, sol) in enumerate(parts):
        c0, c1 = cuts[i], cuts[i + 1]
        z[c0:c1] = zs[i][c0 - w.start : c1 - w.start]
        if i > 0:
            wa = parts[i - 1][0]
            at = np.arange(c0 - 1, c0 + 1)  # both sides of the hand-over
            diff = zs[i - 1][at - wa.start] - zs[i][at - w.start]
            seam = max(seam, float(np.abs(diff).max()))
        wr = sol.working
        if len(wr):
            seg = wr.key[:, 0] + w.start
            own = (seg >= c0) & (seg < min(c1, form.K - 1))
            if own.any():
                k = wr.key[own]
                rows = rows.concat(
                    form.point_rows(seg[own], k[:, 1], k[:, 2], k[:, 3], wr.tau[own])
                )
    return z.ravel(), rows, seam


def hand_over(
    first: tuple[Window, FingerSolution],
    then: tuple[Window, FingerSolution],
    z_first: np.ndarray,
    z_then: np.ndarray,
) -> int:
    """The knot where ``then`` takes over from ``first`` (the segment before it joins the
    two): within :data:`HAND_OVER_REACH` of the planned core boundary, one where neither
    window holds a bound row on the two segments beside it (the joined segment then has
    no touch that the two windows place a hair apart: measured, on a 5 min stream two
    such seams broke a bound by 3e-9 and 2e-10), and of those the one where the two
    agree best."""
    wa = first[0]
    wb = then[0]
    planned = wb.core_start
    lo = max(planned - HAND_OVER_REACH, wb.start + 1, wa.core_start + 1)
    hi = min(planned + HAND_OVER_REACH, wa.stop - 1, wb.core_stop - 1)
    busy = set()
    for w, sol in (first, then):
        if len(sol.working):
            busy.update((sol.working.key[:, 0] + w.start).tolist())
    best, best_key = planned, (True, np.inf)
    for c in range(lo, hi + 1):
        at = np.arange(c - 1, c + 1)
        gap = float(np.abs(z_first[at - wa.start] - z_then[at - wb.start]).max())
        key = ((c - 1) in busy or c in busy, gap)
        if key < best_key:
            best, best_key = c, key
    return best
