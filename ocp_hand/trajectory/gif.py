"""An animated GIF of every finger (matplotlib's animation through Pillow; matplotlib is
imported when a GIF is drawn). It writes the file it is given: atomic writes are the
caller's (:mod:`.formats`, or a report's folder written beside its target)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .motion import FingerMotion, chains


def write_gif(
    motion: dict[str, FingerMotion], path: str | os.PathLike[str], fps: float | None = None
) -> None:
    """An animated GIF of every finger (matplotlib's animation, Pillow writer)."""
    import matplotlib  # plotting only when a GIF is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    drawn = chains(motion)
    first = next(iter(motion.values()))
    n = first.time_s.size
    dt = float(np.median(np.diff(first.time_s))) if n > 1 else 1 / 24
    fig, axes = plt.subplots(1, len(drawn), figsize=(2.4 * len(drawn), 2.8), squeeze=False)
    lines = []
    for ax, (f, pts) in zip(axes[0], drawn.items(), strict=True):
        allp = pts.reshape(-1, 2)
        pad = 10.0
        ax.set_xlim(allp[:, 0].min() - pad, allp[:, 0].max() + pad)
        ax.set_ylim(allp[:, 1].min() - pad, allp[:, 1].max() + pad)
        ax.set_aspect("equal")
        ax.set_title(f, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        (ln,) = ax.plot(pts[0, :, 0], pts[0, :, 1], "-o", lw=3, ms=4)
        lines.append((ln, pts))

    def draw(i: int) -> list[Any]:
        for ln, pts in lines:
            ln.set_data(pts[i, :, 0], pts[i, :, 1])
        return [ln for ln, _ in lines]

    anim = FuncAnimation(fig, draw, frames=n, blit=True)
    try:
        anim.save(Path(path), writer=PillowWriter(fps=max(1, round(fps or 1.0 / dt))))
    finally:
        plt.close(fig)


__all__ = ["write_gif"]
