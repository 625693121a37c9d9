"""The report as one self-contained web page (``index.html``): figures embedded as SVG,
the metrics table sortable by a click on its header, no network access needed."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

from .conclusions import Claim
from .figures import Figure
from .markdown import columns, fmt

STYLE = """
body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;font-size:13px;margin:1em 0}
th,td{border:1px solid #ccc;padding:3px 6px;text-align:right}
th{background:#eee;cursor:pointer} td:first-child,th:first-child{text-align:left}
.reproduced{color:#060;font-weight:bold} .not{color:#a00;font-weight:bold}
figure{margin:1.5em 0} figcaption{font-size:14px;color:#444;max-width:900px}
figure svg{max-width:100%;height:auto}
"""
SORT_JS = """
document.querySelectorAll('table.sortable th').forEach(function(th, col){
  th.addEventListener('click', function(){
    var body = th.closest('table').tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    var asc = th.dataset.asc !== '1'; th.dataset.asc = asc ? '1' : '0';
    rows.sort(function(a, b){
      var x = a.cells[col].dataset.v, y = b.cells[col].dataset.v;
      var fx = parseFloat(x), fy = parseFloat(y);
      var c = (isNaN(fx) || isNaN(fy)) ? String(x).localeCompare(String(y)) : fx - fy;
      return asc ? c : -c;
    });
    rows.forEach(function(r){ body.appendChild(r); });
  });
});
"""


def _svg(path: Path) -> str:
    text = path.read_text(encoding="utf-8")
    start = text.find("<svg")
    return text[start:] if start >= 0 else ""


def page(
    title: str,
    description: str,
    command: str,
    metrics: dict[str, dict[str, Any]],
    failures: dict[str, str],
    figures: list[Figure],
    claims: list[Claim],
    findings_html: list[str],
    folder: Path,
    player: tuple[str, str] | None = None,
) -> str:
    """The page's HTML; figures are read from ``folder`` (their SVG files) and inlined;
    ``player``, ``(method, page)``, is the 3D player's page (:mod:`ocp_hand.trajectory.player`)
    of that method's trajectory, inlined in a frame before the figures."""
    e = html.escape
    out = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>Method comparison: {e(title)}</title><style>{STYLE}</style></head><body>",
        f"<h1>Method comparison: {e(title)}</h1><p>{e(description)}</p>",
        f"<p>Regenerate: <code>{e(command)}</code></p>",
        "<h2>Metrics</h2><p>Click a column header to sort.</p>",
        "<table class='sortable'><thead><tr><th>method</th><th>status</th><th>frames</th>",
    ]
    cols = columns(metrics)
    out += [f"<th>{e(h)}</th>" for _, h, _ in cols]
    out.append("</tr></thead><tbody>")
    for m, v in metrics.items():
        frames = ", ".join(f"{k} {n}" for k, n in v["frame_statuses"].items())
        cells = [
            f"<td data-v='{e(str(m))}'>{e(m)}</td>",
            f"<td data-v='{e(v['status'])}'>{e(v['status'])}</td>",
            f"<td data-v='{e(frames)}'>{e(frames)}</td>",
        ]
        for k, _, spec in cols:
            val = v.get(k)
            sort_v = "" if val is None else str(val)
            cells.append(f"<td data-v='{e(sort_v)}'>{e(fmt(val, spec))}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    for m, why in failures.items():
        out.append(
            f"<tr><td data-v='{e(m)}'>{e(m)}</td><td data-v='failed' colspan='"
            f"{2 + len(cols)}'>failed: {e(why)}</td></tr>"
        )
    out.append("</tbody></table>")
    out.append("<h2>The paper's claims, measured</h2><table><tr><th>claim</th><th>rule</th>")
    out.append("<th>measured</th><th>verdict</th></tr>")
    for c in claims:
        cls = "reproduced" if c.verdict == "reproduced" else "not"
        out.append(
            f"<tr><td>{e(c.claim)}</td><td>{e(c.rule)}</td><td>{e(c.measured)}</td>"
            f"<td class='{cls}'>{e(c.verdict)}</td></tr>"
        )
    out.append("</table><h2>Beyond the paper</h2><ul>")
    out += [f"<li>{s}</li>" for s in findings_html]
    out.append("</ul>")
    if player is not None:
        method, player_page = player
        out.append(
            f"<h2>The grasp in 3D ({e(method)})</h2><p>Drag to orbit, the wheel to zoom; the "
            "key frames are marked in orange under the scrubber (also alone: "
            "<a href='player.html'>player.html</a>).</p>"
            f"<iframe title='the grasp in 3D' srcdoc='{e(player_page, quote=True)}' "
            "style='width:700px;height:640px;border:0'></iframe>"
        )
    out.append("<h2>Figures</h2>")
    for fig in figures:
        out.append(
            f"<figure id='{e(fig.stem)}'>{_svg(folder / f'{fig.stem}.svg')}"
            f"<figcaption><b>{e(fig.title)}.</b> {e(fig.caption)}</figcaption></figure>"
        )
    out.append(f"<script>{SORT_JS}</script></body></html>")
    return "\n".join(out)
