"""An animated GIF of every finger, drawn with Pillow into a fixed palette (no colour
quantisation), one panel a finger (the 3D hand seen on the palm, :data:`~.motion.PALM_VIEW`).

**Frame rate.** A GIF's frame delays are whole hundredths of a second, and viewers hold a
delay under 2/100 s longer, so a trajectory faster than :data:`GIF_MAX_FPS` is drawn at
every k-th frame (the smallest k that brings it to that rate or below), each delay the
rounded difference of the drawn frames' times (delays that add up to the clip's length).
It writes the file it is given: atomic writes are the caller's (:mod:`.formats`, or a
report's folder written beside its target)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from .motion import FingerMotion, chains

GIF_MAX_FPS = 25.0
"""The highest frame rate drawn [frames/s] (see the module docstring)."""

PANEL_PX = (180, 220)
"""Each finger's panel, width and height [px]."""

_PALETTE = [255, 255, 255, 31, 119, 180, 214, 39, 40, 51, 51, 51, 200, 200, 200]
_WHITE, _BONE, _JOINT, _TEXT, _GRID = range(5)


def frame_stride(dt_s: float) -> int:
    """Every how many frames one is drawn, for a trajectory step ``dt_s`` [s]."""
    return max(1, math.ceil((1.0 / dt_s) / GIF_MAX_FPS - 1e-9)) if dt_s > 0 else 1


def write_gif(motion: dict[str, FingerMotion], path: str | os.PathLike[str]) -> None:
    """An animated GIF of every finger (see the module docstring)."""
    drawn = chains(motion)
    first = next(iter(motion.values()))
    t = first.time_s
    n = t.size
    dt = float(np.median(np.diff(t))) if n > 1 else 1 / 24
    picks = np.arange(0, n, frame_stride(dt))
    w, h = PANEL_PX
    pad = 12.0
    panels = []
    for k, (f, pts) in enumerate(drawn.items()):
        allp = pts.reshape(-1, 2)
        lo, hi = allp.min(axis=0) - pad, allp.max(axis=0) + pad
        scale = min((w - 8) / (hi[0] - lo[0]), (h - 26) / (hi[1] - lo[1]))
        # panel pixels: x right, y down; the model's second coordinate up
        x = (pts[..., 0] - lo[0]) * scale + k * w + 4
        y = h - 4 - (pts[..., 1] - lo[1]) * scale
        panels.append((f, np.stack([x, y], axis=-1)))
    frames = []
    for i in picks:
        im = Image.new("P", (w * len(panels), h), _WHITE)
        im.putpalette(_PALETTE)
        draw = ImageDraw.Draw(im)
        for k, (f, px) in enumerate(panels):
            if k:
                draw.line([(k * w, 0), (k * w, h)], fill=_GRID)
            draw.text((k * w + 6, 4), f, fill=_TEXT)
            line = [tuple(p) for p in px[i].tolist()]
            draw.line(line, fill=_BONE, width=4, joint="curve")
            for cx, cy in line:
                draw.ellipse((cx - 3, cy - 3, cx + 3, cy + 3), fill=_JOINT)
        frames.append(im)
    # delays in hundredths: differences of the rounded times (the clip keeps its length)
    stamps = np.round(np.append(t[picks], t[picks[-1]] + dt * frame_stride(dt)) * 100.0)
    delays = np.maximum(np.diff(stamps), 2).astype(int) * 10  # [ms], Pillow's unit
    frames[0].save(
        Path(path),
        format="GIF",
        save_all=True,
        append_images=frames[1:],
        duration=delays.tolist(),
        loop=0,
        optimize=False,
    )


__all__ = ["GIF_MAX_FPS", "PANEL_PX", "frame_stride", "write_gif"]
