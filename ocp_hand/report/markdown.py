"""The report as Markdown (``report.md``)."""

from __future__ import annotations

import math
from typing import Any

from .conclusions import Claim
from .figures import Figure
from .metrics import METRICS

TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("keyframe_tip_error_mm", "key-frame tip error [mm]", ".1e"),
    ("inbetween_tip_error_mm", "in-between tip error [mm]", ".1e"),
    ("joint_rms_vs_truth_deg", "joint RMS vs recording [deg]", ".3f"),
    ("jerk_rms_deg_s3", "RMS jerk [deg/s^3]", ".3g"),
    ("jerk_max_deg_s3", "max jerk [deg/s^3]", ".3g"),
    ("roughness_deg", "roughness [deg]", ".2f"),
    ("bound_violation_deg", "bound violation [deg]", ".1e"),
    ("wall_s", "solve time [s]", ".3g"),
    ("iterations", "iterations", "d"),
)
"""The table's metric columns: key, header, format."""

OBJECT_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("penetration_mm", "deepest into an object [mm]", ".2g"),
    ("contact_error_mm", "contact error at key frames [mm]", ".1e"),
)
"""The columns a problem with objects adds (:mod:`ocp_hand.objects.measure`)."""


def columns(metrics: dict[str, dict[str, Any]]) -> tuple[tuple[str, str, str], ...]:
    """The table's columns for these metrics: :data:`TABLE_COLUMNS`, and
    :data:`OBJECT_COLUMNS` where the problem has objects."""
    with_objects = any("penetration_mm" in v for v in metrics.values())
    return TABLE_COLUMNS + (OBJECT_COLUMNS if with_objects else ())


def fmt(v: Any, spec: str) -> str:
    """A metric for a table cell (``-`` where it does not apply)."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec)


def markdown(
    title: str,
    description: str,
    command: str,
    metrics: dict[str, dict[str, Any]],
    failures: dict[str, str],
    figures: list[Figure],
    claims: list[Claim],
    findings: list[str],
) -> str:
    """The whole report as Markdown."""
    cols = columns(metrics)
    head = "| method | status | frames | " + " | ".join(h for _, h, _ in cols) + " |"
    lines = [
        f"# Method comparison: {title}",
        "",
        description,
        "",
        f"Regenerate: `{command}`",
        "",
        "## Metrics",
        "",
        head,
        "|" + "---|" * (3 + len(cols)),
    ]
    for m, v in metrics.items():
        frames = ", ".join(f"{k} {n}" for k, n in v["frame_statuses"].items())
        cells = " | ".join(fmt(v.get(k), spec) for k, _, spec in cols)
        lines.append(f"| {m} | {v['status']} | {frames} | {cells} |")
    for m, why in failures.items():
        lines.append(f"| {m} | **failed**: {why} |" + " - |" * (1 + len(cols)))
    lines += ["", "Metrics: " + "; ".join(f"`{k}` {d}" for k, d in METRICS.items()) + ".", ""]
    lines += ["## The paper's claims, measured", ""]
    lines += ["| claim | rule | measured | verdict |", "|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c.claim} | {c.rule} | {c.measured} | **{c.verdict}** |")
    lines += ["", "## Beyond the paper", ""]
    lines += [f"* {s}" for s in findings] or ["* (no method that shows it was run)"]
    lines += ["", "## Figures", ""]
    for fig in figures:
        lines += [f"### {fig.title}", "", f"![{fig.title}]({fig.stem}.png)", "", fig.caption, ""]
    return "\n".join(lines)
