"""Method-comparison reports: run the methods, measure them, draw and write it all.

``ocp-hand report PROBLEM [--methods a,b] [-o DIR]`` runs the problem's ``compare`` list
(or ``--methods``), and writes into DIR, built beside it and swapped in whole at the end
(an interrupted report leaves the old one):

* ``index.html``: one self-contained page (figures inlined as SVG, the metrics table
  sortable, the 3D player of the first method inlined; no network access);
* ``report.md``; ``metrics.json`` (every method's metrics, the claims, the findings);
* every figure as PNG and SVG (:mod:`.figures`), ``grasp.gif`` and ``player.html``.

Modules: :mod:`.metrics`, :mod:`.figures`, :mod:`.conclusions`, :mod:`.markdown`,
:mod:`.html`; motion out (BVH, glTF, GIF, the 3D player) is :mod:`ocp_hand.trajectory`.
"""

from __future__ import annotations

import html as html_lib
import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import AtomicDirectory, OutputLock, json_text
from ..errors import OcpHandError
from ..keyframes import KeyFrames
from ..methods import solve
from ..objects.correct import correct_keyframes
from ..objects.measure import object_metrics
from ..problem import Problem
from ..scoring import score_repetition
from ..sources.cyberglove import find_repetition
from ..trajectory import Trajectory
from ..trajectory.gif import write_gif
from ..trajectory.motion import motion_of
from ..trajectory.player import player_html
from . import conclusions, figures
from .html import page
from .markdown import markdown
from .metrics import method_metrics

REPORT = "report.md"
INDEX = "index.html"
PLAYER = "player.html"
"""The 3D player of the report's first method (inlined in :data:`INDEX` too)."""
METRICS_JSON = "metrics.json"
GIF = "grasp.gif"
FAR_START = ("linear+newton", "linear+dfp")
"""Pipelines also run from the zero start, for the paper's "worse from a far start"."""

Progress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class MethodOutcome:
    """One method's run in a comparison: its trajectory, or why it failed."""

    method: str
    trajectory: Trajectory | None
    error: str = ""

    @property
    def failed(self) -> bool:
        """True when the method raised instead of making a trajectory."""
        return self.trajectory is None


def _run(problem: Problem, keyframes: KeyFrames, method: str, **kw: Any) -> MethodOutcome:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the result carries them
            return MethodOutcome(method, solve(problem, keyframes, method, **kw))
    except OcpHandError as exc:
        return MethodOutcome(method, None, str(exc))


def compare(
    problem: Problem,
    keyframes: KeyFrames,
    methods: Sequence[str],
    progress: Progress | None = None,
) -> list[MethodOutcome]:
    """Run ``methods`` on ``problem``; a method that fails is recorded, not raised."""
    out = []
    for k, m in enumerate(methods):
        if progress is not None:
            progress(k, len(methods), m)
        out.append(_run(problem, keyframes, m))
    if progress is not None:
        progress(len(methods), len(methods), "")
    return out


def _ground_truth(
    problem: Problem, methods: Sequence[str]
) -> tuple[dict[str, dict[str, Any]], tuple[np.ndarray, dict[str, np.ndarray]] | None]:
    """For a CyberGlove problem: each method scored at the recorded samples between key
    frames, and the recording itself (for the figure)."""
    cg = problem.cyberglove
    if cg is None:
        return {}, None
    rep = find_repetition(cg["directory"], cg["subject"], cg["object"], cg["repetition"])
    scores = score_repetition(problem, rep, methods, cg["step_s"])
    if problem.hand.dim == 3:  # every joint of the finger (the 3D hand's columns)
        return scores, (rep.time_s, {f: rep.angles_3d(f) for f in problem.hand.names})
    return scores, (rep.time_s, {f: rep.angles_deg[f] for f in problem.hand.names})


def _md_to_html(text: str) -> str:
    s = html_lib.escape(text)
    s = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", s)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", s)


def write_report(
    problem: Problem,
    keyframes: KeyFrames,
    methods: Sequence[str],
    out_dir: Path,
    command: str = "",
    progress: Progress | None = None,
) -> list[MethodOutcome]:
    """Run the comparison and write the report's folder (see the module docstring); while
    it runs, another report into the same folder is refused."""
    with OutputLock(out_dir, "ocp-hand report"):
        return _write_report(problem, keyframes, methods, out_dir, command, progress)


def _write_report(
    problem: Problem,
    keyframes: KeyFrames,
    methods: Sequence[str],
    out_dir: Path,
    command: str,
    progress: Progress | None,
) -> list[MethodOutcome]:
    extra = [m for m in FAR_START if m in methods]
    moved = None
    if problem.objects:  # once for every method (each solve would move them the same way)
        keyframes, moved = correct_keyframes(
            problem.hand, keyframes, problem.objects, problem.contacts, problem.phalanx_radius_mm
        )
    outcomes = compare(problem, keyframes, methods, progress)
    far = {m: _run(problem, keyframes, m, options={"start": "zero"}) for m in extra}
    command = command or f"ocp-hand report {problem.source} -o {out_dir}"
    runs = {o.method: o.trajectory for o in outcomes if o.trajectory is not None}
    failures = {o.method: o.error for o in outcomes if o.trajectory is None}
    scores, truth = _ground_truth(problem, list(runs))
    metrics = {m: method_metrics(t, scores.get(m)) for m, t in runs.items()}
    if problem.objects:  # every method against the objects (contacts at the key frames)
        for m, t in runs.items():
            at_keys = None
            if problem.contacts:
                at_keys = _run(problem, keyframes, m, sample_at="keyframes").trajectory
            metrics[m].update(
                object_metrics(
                    t, problem.objects, problem.contacts, problem.phalanx_radius_mm, at_keys
                )
            )
    far_runs = {m: o.trajectory for m, o in far.items() if o.trajectory is not None}
    claims = conclusions.paper_claims(runs, far_runs or None)
    with AtomicDirectory(out_dir, lock=False) as tmp:
        figs, red = figures.figures_for(problem, keyframes, runs, tmp, truth)
        findings = conclusions.beyond_the_paper(runs, metrics, red)
        if moved is not None:
            findings.insert(0, f"Key frames and the objects: {moved.note()}.")
        seq = next((m for m in ("ocp", *runs) if m in runs), None)
        player = None
        if seq is not None:
            write_gif(motion_of(runs[seq]), tmp / GIF)
            player = (seq, player_html(motion_of(runs[seq]), f"{problem.name}: {seq}"))
            (tmp / PLAYER).write_text(player[1], encoding="utf-8")
        md = markdown(
            problem.name, problem.description, command, metrics, failures, figs, claims, findings
        )
        if seq is not None:
            md += f"\n![the grasp, animated ({seq})]({GIF})\n\nIn 3D: [{PLAYER}]({PLAYER})\n"
        (tmp / REPORT).write_text(md, encoding="utf-8")
        doc = {
            "format": "ocp_hand.report",
            "version": 1,
            "problem": problem.name,
            "command": command,
            "methods": metrics,
            "failed": failures,
            "claims": [asdict(c) for c in claims],
            "findings": findings,
            "redundancy": red,
            "figures": [asdict(f) for f in figs],
        }
        (tmp / METRICS_JSON).write_text(json_text(doc, indent=2), encoding="utf-8")
        (tmp / INDEX).write_text(
            page(
                problem.name,
                problem.description,
                command,
                metrics,
                failures,
                figs,
                claims,
                [_md_to_html(s) for s in findings],
                tmp,
                player,
            ),
            encoding="utf-8",
        )
    return outcomes


__all__ = [
    "GIF",
    "INDEX",
    "METRICS_JSON",
    "PLAYER",
    "REPORT",
    "MethodOutcome",
    "compare",
    "write_report",
]
