"""A self-contained HTML player (:func:`player_html`): one page, the trajectory inline as
JSON, a canvas that draws every finger, with play, pause, a scrubber and a speed control;
no network access."""

from __future__ import annotations

import json

import numpy as np

from .motion import FingerMotion, chains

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
    drawn = chains(motion)
    first = next(iter(motion.values()))
    dt = float(np.median(np.diff(first.time_s))) if first.time_s.size > 1 else 1 / 24
    data = {
        "time_s": [round(float(v), 6) for v in first.time_s],
        "frame_time_s": dt,
        "fingers": {f: np.round(p, 3).tolist() for f, p in drawn.items()},
    }
    payload = json.dumps(data).replace("</", "<\\/")
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>{title}</title></head><body style='font-family:sans-serif'>"
        f"<h3>{title}</h3><canvas id='c' width='{220 * len(drawn)}' height='320'></canvas><br>"
        "<button id='play'>play</button> <input id='scrub' type='range' min='0' value='0' "
        "style='width:400px'> <span id='t'></span> speed <select id='speed'>"
        "<option value='0.25'>0.25x</option><option value='0.5'>0.5x</option>"
        "<option value='1' selected>1x</option><option value='2'>2x</option></select>"
        f"<script type='application/json' id='motion'>{payload}</script>"
        f"<script>{PLAYER_JS}</script></body></html>"
    )


__all__ = ["PLAYER_JS", "player_html"]
