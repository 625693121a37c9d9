"""Motion out: BVH for animation tools, an animated GIF, a self-contained HTML player.

**Reading.** :func:`read_trajectory` reads what ``ocp-hand solve`` wrote (CSV or JSON):
per finger, the times and the angles (cmc, mcp, pip, dip) [deg], and the joint positions
of the first frame, from which the link lengths are measured.

**BVH** (:func:`bvh_text`). Units mm, frame time from the trajectory's (uniform) step.
Hierarchy: ``ROOT Hand`` (channels ``Xposition Yposition Zposition Zrotation Xrotation
Yrotation``, all zero) and, per finger, a chain ``<finger>_cmc -> _mcp -> _pip -> _dip ->
End Site``, each joint with channels ``Zrotation Xrotation Yrotation``. The finger lies
in the x-y plane, y along the straight finger; the fingers sit side by side along z,
:data:`FINGER_SPACING_MM` apart (thumb at z = 0). Rest offsets: the cmc joint at the
hand's origin (plus its z), then each link's length along +y (metacarpal, proximal,
middle, distal; the End Site is the fingertip). The model's angles are measured from +y
toward +x (flexion); a BVH Zrotation turns +y toward -x, so ``Zrotation = -angle`` and
the other two channels are 0. Blender's importer reads this as is.

**GIF** (:func:`write_gif`): matplotlib's animation through Pillow. **HTML**
(:func:`player_html`): one page, the trajectory inline as JSON, a canvas that draws
every finger, with play, pause, a scrubber and a speed control; no network access.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._io import AtomicFile, atomic_write_text, read_text
from ..errors import InputError

FINGER_SPACING_MM = 20.0
"""Distance between neighbouring fingers along z in the BVH [mm]."""
JOINT_NAMES = ("cmc", "mcp", "pip", "dip")
ANGLE_COLUMNS = ("cmc_deg", "mcp_deg", "pip_deg", "dip_deg")
POINT_COLUMNS = (
    "mcp_x_mm",
    "mcp_y_mm",
    "pip_x_mm",
    "pip_y_mm",
    "dip_x_mm",
    "dip_y_mm",
    "tip_x_mm",
    "tip_y_mm",
)


@dataclass(frozen=True)
class FingerMotion:
    """One finger of a written trajectory."""

    finger: str
    time_s: np.ndarray
    angles_deg: np.ndarray
    """(n, 4): cmc, mcp, pip, dip."""
    lengths_mm: tuple[float, float, float, float]
    """Metacarpal, proximal, middle, distal, measured from the first frame's points."""


def _lengths(points: np.ndarray) -> tuple[float, float, float, float]:
    """Link lengths from one frame's (mcp, pip, dip, tip) points, the base at the origin."""
    chain = np.vstack([[0.0, 0.0], points.reshape(4, 2)])
    d = np.linalg.norm(np.diff(chain, axis=0), axis=1)
    return (float(d[0]), float(d[1]), float(d[2]), float(d[3]))


def read_trajectory(path: str | os.PathLike[str]) -> dict[str, FingerMotion]:
    """Read a trajectory CSV or JSON that ``ocp-hand solve`` wrote.

    Raises
    ------
    InputError
        A file that is not such a trajectory (naming the row or key).
    """
    text = read_text(path, "trajectory file")
    if str(path).lower().endswith(".json"):
        return _read_json(text, str(path))
    rows = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    reader = csv.DictReader(io.StringIO("\n".join(rows)))
    need = ("time_s", "finger", *ANGLE_COLUMNS, *POINT_COLUMNS)
    missing = [c for c in need if c not in (reader.fieldnames or [])]
    if missing:
        raise InputError(
            f"{path}: not a trajectory CSV from `ocp-hand solve` (no column {missing[0]!r})"
        )
    acc: dict[str, list[list[float]]] = {}
    for n, row in enumerate(reader, start=2):
        try:
            vals = [float(row[c]) for c in need[2:]] + [float(row["time_s"])]
        except (TypeError, ValueError):
            raise InputError(f"{path}: row {n}: a value is not a number") from None
        bad = [c for c, v in zip((*need[2:], "time_s"), vals, strict=True) if not math.isfinite(v)]
        if bad:
            raise InputError(f"{path}: row {n}: {bad[0]} is not a finite number")
        acc.setdefault(row["finger"], []).append(vals)
    if not acc:
        raise InputError(f"{path}: no trajectory rows")
    out = {}
    for f, rows_of in acc.items():
        a = np.array(rows_of)
        out[f] = FingerMotion(f, a[:, -1], a[:, 0:4], _lengths(a[0, 4:12]))
    return out


def _read_json(text: str, source: str) -> dict[str, FingerMotion]:
    try:
        doc = json.loads(text)
        fingers = doc["fingers"]
        out = {}
        for f, d in fingers.items():
            t = np.asarray(d["time_s"], dtype=float)
            q = np.column_stack([np.asarray(d[c], dtype=float) for c in ANGLE_COLUMNS])
            pts = np.array([d[c][0] for c in POINT_COLUMNS], dtype=float)
            for key, arr in (("time_s", t), ("angles", q), ("points", pts)):
                if not np.all(np.isfinite(arr)):
                    raise InputError(
                        f"{source}: fingers.{f}: {key} hold a value that is not a finite number"
                    )
            out[f] = FingerMotion(f, t, q, _lengths(pts))
    except (ValueError, KeyError, TypeError, IndexError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{source}: not a trajectory JSON from `ocp-hand solve` ({exc})") from None
    if not out:
        raise InputError(f"{source}: no fingers")
    return out


def bvh_text(motion: dict[str, FingerMotion], precision: int = 6) -> str:
    """The BVH file of a trajectory (see the module docstring)."""
    first = next(iter(motion.values()))
    t = first.time_s
    for m in motion.values():
        if m.time_s.shape != t.shape or not np.allclose(m.time_s, t):
            raise InputError("BVH needs every finger on the same frames")
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0 / 24.0
    lines = [
        "HIERARCHY",
        "ROOT Hand",
        "{",
        "  OFFSET 0.000000 0.000000 0.000000",
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    for k, (f, m) in enumerate(motion.items()):
        offsets = [
            (0.0, 0.0, k * FINGER_SPACING_MM),
            *((0.0, m.lengths_mm[i], 0.0) for i in range(3)),
        ]
        depth = 1
        for name, off in zip(JOINT_NAMES, offsets, strict=True):
            pad = "  " * depth
            lines += [
                f"{pad}JOINT {f}_{name}",
                f"{pad}{{",
                f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}",
                f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation",
            ]
            depth += 1
        pad = "  " * depth
        lines += [
            f"{pad}End Site",
            f"{pad}{{",
            f"{pad}  OFFSET 0.000000 {m.lengths_mm[3]:.6f} 0.000000",
            f"{pad}}}",
        ]
        for d in range(depth - 1, 0, -1):
            lines.append("  " * d + "}")
    lines += ["}", "MOTION", f"Frames: {t.size}", f"Frame Time: {dt:.6f}"]
    spec = f".{precision}f"
    for i in range(t.size):
        vals = [0.0] * 6
        for m in motion.values():
            for j in range(4):
                vals += [-float(m.angles_deg[i, j]), 0.0, 0.0]
        lines.append(" ".join(format(v + 0.0, spec) for v in vals))
    return "\n".join(lines) + "\n"


def write_bvh(motion: dict[str, FingerMotion], path: str | os.PathLike[str]) -> None:
    """Write :func:`bvh_text` atomically."""
    atomic_write_text(path, bvh_text(motion))


def _chains(motion: dict[str, FingerMotion]) -> dict[str, np.ndarray]:
    """``finger -> (n, 5, 2)`` base, mcp, pip, dip, tip positions [mm] from the angles."""
    out = {}
    for f, m in motion.items():
        acc = np.radians(np.cumsum(m.angles_deg, axis=1))
        seg = np.stack([np.sin(acc), np.cos(acc)], axis=2) * np.asarray(m.lengths_mm)[None, :, None]
        pts = np.concatenate([np.zeros((acc.shape[0], 1, 2)), np.cumsum(seg, axis=1)], axis=1)
        out[f] = pts
    return out


def write_gif(
    motion: dict[str, FingerMotion], path: str | os.PathLike[str], fps: float | None = None
) -> None:
    """An animated GIF of every finger (matplotlib's animation, Pillow writer)."""
    import matplotlib  # plotting only when a GIF is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    chains = _chains(motion)
    first = next(iter(motion.values()))
    n = first.time_s.size
    dt = float(np.median(np.diff(first.time_s))) if n > 1 else 1 / 24
    fig, axes = plt.subplots(1, len(chains), figsize=(2.4 * len(chains), 2.8), squeeze=False)
    lines = []
    for ax, (f, pts) in zip(axes[0], chains.items(), strict=True):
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
        with AtomicFile(path) as tmp:
            anim.save(tmp, writer=PillowWriter(fps=max(1, round(fps or 1.0 / dt))))
    finally:
        plt.close(fig)


PLAYER_JS = r"""
const D = JSON.parse(document.getElementById('motion').textContent);
const cv = document.getElementById('c'), ctx = cv.getContext('2d');
const scrub = document.getElementById('scrub'), speed = document.getElementById('speed');
const label = document.getElementById('t'), btn = document.getElementById('play');
const names = Object.keys(D.fingers), n = D.time_s.length;
scrub.max = n - 1;
let all = []; names.forEach(f => D.fingers[f].forEach(fr => fr.forEach(p => all.push(p))));
const xs = all.map(p => p[0]), ys = all.map(p => p[1]);
const x0 = Math.min(...xs) - 10, x1 = Math.max(...xs) + 10, y0 = Math.min(...ys) - 10, y1 = Math.max(...ys) + 10;
const cell = cv.width / names.length, sc = Math.min(cell / (x1 - x0), cv.height / (y1 - y0));
function draw(i) {
  ctx.fillStyle = '#fff'; ctx.fillRect(0, 0, cv.width, cv.height);
  names.forEach((f, k) => {
    const pts = D.fingers[f][i];
    ctx.strokeStyle = '#1f77b4'; ctx.lineWidth = 5; ctx.beginPath();
    pts.forEach((p, j) => { const X = k * cell + (p[0] - x0) * sc, Y = cv.height - (p[1] - y0) * sc;
      if (j === 0) ctx.moveTo(X, Y); else ctx.lineTo(X, Y); });
    ctx.stroke(); ctx.fillStyle = '#d62728';
    pts.forEach(p => { ctx.beginPath(); ctx.arc(k * cell + (p[0] - x0) * sc, cv.height - (p[1] - y0) * sc, 4, 0, 7); ctx.fill(); });
    ctx.fillStyle = '#333'; ctx.font = '14px sans-serif'; ctx.fillText(f, k * cell + 8, 18);
  });
  label.textContent = D.time_s[i].toFixed(3) + ' s';
}
let i = 0, playing = false, last = null, acc = 0;
function tick(ts) {
  if (!playing) return;
  if (last !== null) acc += (ts - last) / 1000 * parseFloat(speed.value);
  last = ts;
  const dt = D.frame_time_s;
  while (acc >= dt) { acc -= dt; i = (i + 1) % n; }
  scrub.value = i; draw(i); requestAnimationFrame(tick);
}
btn.onclick = () => { playing = !playing; btn.textContent = playing ? 'pause' : 'play'; last = null; if (playing) requestAnimationFrame(tick); };
scrub.oninput = () => { i = parseInt(scrub.value); draw(i); };
draw(0);
"""


def player_html(motion: dict[str, FingerMotion], title: str = "grasp") -> str:
    """One self-contained page that plays the trajectory (see the module docstring)."""
    chains = _chains(motion)
    first = next(iter(motion.values()))
    dt = float(np.median(np.diff(first.time_s))) if first.time_s.size > 1 else 1 / 24
    data = {
        "time_s": [round(float(v), 6) for v in first.time_s],
        "frame_time_s": dt,
        "fingers": {f: np.round(p, 3).tolist() for f, p in chains.items()},
    }
    payload = json.dumps(data).replace("</", "<\\/")
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>{title}</title></head><body style='font-family:sans-serif'>"
        f"<h3>{title}</h3><canvas id='c' width='{220 * len(chains)}' height='320'></canvas><br>"
        "<button id='play'>play</button> <input id='scrub' type='range' min='0' value='0' "
        "style='width:400px'> <span id='t'></span> speed <select id='speed'>"
        "<option value='0.25'>0.25x</option><option value='0.5'>0.5x</option>"
        "<option value='1' selected>1x</option><option value='2'>2x</option></select>"
        f"<script type='application/json' id='motion'>{payload}</script>"
        f"<script>{PLAYER_JS}</script></body></html>"
    )


__all__ = [
    "FINGER_SPACING_MM",
    "FingerMotion",
    "bvh_text",
    "player_html",
    "read_trajectory",
    "write_bvh",
    "write_gif",
]
