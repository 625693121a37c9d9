"""A self-contained 3D player (:func:`player_html`): one page, the trajectory inline as JSON,
a canvas that draws the hand in perspective; no network access, no library.

**What it shows.** Every finger's bones and joints (the hand's skeleton,
:mod:`.skeleton`: the 3D hand as the model moves it, a planar finger on the palm at its
base) and the palm between the metacarpals, drawn far to near, from the palmar side with
the fingers up, turned 35 deg about the vertical and tilted 20 deg at first.

**Controls.** Drag to orbit, the wheel (or the ``+`` and ``-`` buttons) to zoom; ``play`` /
``pause`` (or the space bar), the scrubber (or the arrow keys, a frame at a time), the
speed; the view buttons (palm, back, side, top). The key frames the trajectory was solved
from are marked on a strip under the scrubber, and the time reads ``key frame`` on one.
The page's address may set the first view: ``#frame=K&az=DEG&el=DEG&zoom=Z``.
"""

from __future__ import annotations

import html
import json

import numpy as np

from .motion import FingerMotion
from .skeleton import hand_skeleton

PLAYER_JS = r"""
const D = JSON.parse(document.getElementById('motion').textContent);
const cv = document.getElementById('c'), ctx = cv.getContext('2d');
const marks = document.getElementById('marks'), mctx = marks.getContext('2d');
const scrub = document.getElementById('scrub'), speed = document.getElementById('speed');
const label = document.getElementById('t'), btn = document.getElementById('play');
const names = Object.keys(D.fingers), n = D.time_s.length;
scrub.max = n - 1;
const V = {az: 35 * Math.PI / 180, el: 20 * Math.PI / 180, zoom: 1};
let lo = [1e9, 1e9, 1e9], hi = [-1e9, -1e9, -1e9];
names.forEach(f => D.fingers[f].forEach(fr => fr.forEach(p => {
  for (let a = 0; a < 3; a++) { lo[a] = Math.min(lo[a], p[a]); hi[a] = Math.max(hi[a], p[a]); }
})));
const C = [0, 1, 2].map(a => (lo[a] + hi[a]) / 2);
const R = Math.max(1, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2);
// the palm frame (x palmar, y distal, z ulnar) seen from the palmar side, fingers up:
// screen right = -z, up = y, toward the viewer = x; then the orbit (az about up, el about right)
function project(p) {
  let u = -(p[2] - C[2]), v = p[1] - C[1], w = p[0] - C[0];
  const ca = Math.cos(V.az), sa = Math.sin(V.az), ce = Math.cos(V.el), se = Math.sin(V.el);
  const u1 = ca * u + sa * w, w1 = -sa * u + ca * w;
  const v2 = ce * v - se * w1, w2 = se * v + ce * w1;
  const dist = 4 * R, s = V.zoom * 0.6 * Math.min(cv.width, cv.height) / R * dist / (dist - w2);
  return [cv.width / 2 + u1 * s, cv.height / 2 - v2 * s, w2, s];
}
function isKey(t) { return D.keyframe_s.some(k => Math.abs(k - t) <= D.frame_time_s / 2 + 1e-9); }
function draw(i) {
  ctx.fillStyle = '#fff'; ctx.fillRect(0, 0, cv.width, cv.height);
  const items = [];
  const palm = D.palm.map(([f, k]) => project(D.fingers[f][i][k]));
  if (palm.length > 2) items.push({z: palm.reduce((a, p) => a + p[2], 0) / palm.length, palm});
  names.forEach(f => {
    const pts = D.fingers[f][i].map(project);
    for (let k = 0; k + 1 < pts.length; k++)
      items.push({z: (pts[k][2] + pts[k + 1][2]) / 2, a: pts[k], b: pts[k + 1]});
    pts.forEach(p => items.push({z: p[2] + 0.01, joint: p}));
  });
  items.sort((x, y) => x.z - y.z);
  ctx.lineCap = 'round';
  for (const it of items) {
    if (it.palm) {
      ctx.fillStyle = 'rgba(244, 204, 180, 0.85)'; ctx.strokeStyle = '#c98f6f'; ctx.lineWidth = 1;
      ctx.beginPath(); it.palm.forEach((p, k) => k ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1]));
      ctx.closePath(); ctx.fill(); ctx.stroke();
    } else if (it.a) {
      ctx.strokeStyle = '#1f77b4'; ctx.lineWidth = Math.max(2, 7 * it.a[3]);
      ctx.beginPath(); ctx.moveTo(it.a[0], it.a[1]); ctx.lineTo(it.b[0], it.b[1]); ctx.stroke();
    } else {
      ctx.fillStyle = '#d62728'; ctx.beginPath();
      ctx.arc(it.joint[0], it.joint[1], Math.max(2, 4.5 * it.joint[3]), 0, 7); ctx.fill();
    }
  }
  const t = D.time_s[i];
  label.textContent = t.toFixed(3) + ' s' + (isKey(t) ? ' key frame' : '');
  mctx.clearRect(0, 0, marks.width, marks.height);
  const t0 = D.time_s[0], span = Math.max(D.time_s[n - 1] - t0, 1e-9);
  mctx.fillStyle = '#ff7f0e';
  D.keyframe_s.forEach(k => mctx.fillRect(Math.round((k - t0) / span * (marks.width - 2)), 0, 2, marks.height));
  mctx.fillStyle = '#333'; mctx.fillRect(Math.round((t - t0) / span * (marks.width - 2)), 0, 2, marks.height);
}
let i = 0, playing = false, last = null, acc = 0;
function tick(ts) {
  if (!playing) return;
  if (last !== null) acc += (ts - last) / 1000 * parseFloat(speed.value);
  last = ts;
  while (acc >= D.frame_time_s) { acc -= D.frame_time_s; i = (i + 1) % n; }
  scrub.value = i; draw(i); requestAnimationFrame(tick);
}
function toggle() { playing = !playing; btn.textContent = playing ? 'pause' : 'play'; last = null; if (playing) requestAnimationFrame(tick); }
function go(k) { i = Math.min(n - 1, Math.max(0, k)); scrub.value = i; draw(i); }
btn.onclick = toggle;
scrub.oninput = () => go(parseInt(scrub.value));
const VIEWS = {palm: [0, 0], back: [180, 0], side: [90, 0], top: [0, 80]};
document.querySelectorAll('[data-view]').forEach(b => b.onclick = () => {
  const [az, el] = VIEWS[b.dataset.view]; V.az = az * Math.PI / 180; V.el = el * Math.PI / 180; draw(i); });
document.getElementById('zin').onclick = () => { V.zoom *= 1.25; draw(i); };
document.getElementById('zout').onclick = () => { V.zoom /= 1.25; draw(i); };
let drag = null;
cv.onpointerdown = e => { drag = [e.clientX, e.clientY, V.az, V.el]; cv.setPointerCapture(e.pointerId); };
cv.onpointermove = e => { if (!drag) return;
  V.az = drag[2] + (e.clientX - drag[0]) * 0.01;
  V.el = Math.max(-1.5, Math.min(1.5, drag[3] + (e.clientY - drag[1]) * 0.01)); draw(i); };
cv.onpointerup = () => { drag = null; };
cv.onwheel = e => { e.preventDefault(); V.zoom *= Math.exp(-e.deltaY * 0.001); draw(i); };
document.onkeydown = e => {
  if (e.key === ' ') { e.preventDefault(); toggle(); }
  else if (e.key === 'ArrowRight') go(i + 1); else if (e.key === 'ArrowLeft') go(i - 1);
};
const H = new URLSearchParams(location.hash.slice(1));
if (H.has('az')) V.az = parseFloat(H.get('az')) * Math.PI / 180;
if (H.has('el')) V.el = parseFloat(H.get('el')) * Math.PI / 180;
if (H.has('zoom')) V.zoom = parseFloat(H.get('zoom'));
go(H.has('frame') ? parseInt(H.get('frame')) : 0);
"""


def player_data(motion: dict[str, FingerMotion]) -> dict[str, object]:
    """What the page plays: times, the key-frame times, every finger's points base to tip
    at every frame in the palm frame [mm], the palm's outline as (finger, point) pairs.

    The points are the skeleton's (:mod:`.skeleton`), or a 3D file's own where it does not
    carry the skeleton (a 3D trajectory CSV)."""
    first = next(iter(motion.values()))
    t = first.time_s
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1 / 24
    fingers: dict[str, list[object]] = {}
    if all(m.chain is None and m.points_mm is not None for m in motion.values()):
        for f, m in motion.items():
            assert m.points_mm is not None
            fingers[f] = np.round(m.points_mm, 2).tolist()
    else:
        sk = hand_skeleton(motion)
        for f in motion:
            bones = [i for i, b in enumerate(sk.bones) if b.finger == f]
            pts = np.concatenate([sk.head_mm[:, bones], sk.tip_mm(f)[:, None]], axis=1)
            fingers[f] = np.round(pts, 2).tolist()
    # the palm: the knuckles (each finger's second point) radial to ulnar, back along the
    # metacarpals' starts; the thumb's metacarpal closes it on the radial side
    long = [f for f in motion if f != "thumb"]
    outline = [(f, 1) for f in long] + [(f, 0) for f in reversed(long)]
    if "thumb" in motion:
        outline.append(("thumb", 0))
    keys = sorted({float(k) for m in motion.values() if m.keyframe_s is not None
                   for k in m.keyframe_s})  # fmt: skip
    return {
        "time_s": [round(float(v), 6) for v in t],
        "frame_time_s": dt,
        "keyframe_s": keys,
        "fingers": fingers,
        "palm": outline if len(long) >= 2 else [],
    }


def player_html(motion: dict[str, FingerMotion], title: str = "grasp") -> str:
    """One self-contained page that plays the trajectory in 3D (see the module docstring)."""
    payload = json.dumps(player_data(motion), separators=(",", ":")).replace("</", "<\\/")
    name = html.escape(title or "grasp")
    button = "<button data-view='{0}'>{0}</button>"
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>{name}</title></head><body style='font-family:sans-serif;margin:12px'>"
        f"<h3 style='margin:4px 0'>{name}</h3>"
        "<canvas id='c' width='640' height='480' style='border:1px solid #ddd;"
        "touch-action:none;cursor:grab'></canvas><br>"
        "<button id='play'>play</button> <input id='scrub' type='range' min='0' value='0' "
        "style='width:420px;vertical-align:middle'> <span id='t'></span><br>"
        "<canvas id='marks' width='420' height='8' style='margin-left:52px'></canvas><br>"
        "speed <select id='speed'><option value='0.1'>0.1x</option>"
        "<option value='0.25'>0.25x</option><option value='0.5'>0.5x</option>"
        "<option value='1' selected>1x</option><option value='2'>2x</option></select> view "
        + "".join(button.format(v) for v in ("palm", "back", "side", "top"))
        + " <button id='zin'>+</button><button id='zout'>-</button>"
        " <small>drag to orbit, wheel to zoom, space to play, arrows to step; key frames "
        "in orange</small>"
        f"<script type='application/json' id='motion'>{payload}</script>"
        f"<script>{PLAYER_JS}</script></body></html>"
    )


__all__ = ["PLAYER_JS", "player_data", "player_html"]
