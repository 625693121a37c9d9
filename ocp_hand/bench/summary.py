"""Markdown tables of the benchmark JSON files (``ocp-hand bench --summary``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def summary_markdown(out_dir: Path) -> str:
    """Markdown tables of the benchmark JSON files in ``out_dir`` (for the README)."""
    lines: list[str] = []

    def load(name: str) -> dict[str, Any] | None:
        p = out_dir / f"{name}.json"
        return json.loads(p.read_text()) if p.exists() else None

    ik_doc = load("ik_paper")
    if ik_doc:
        lines += [
            "**IK pipelines on the paper problem** (`ik_paper`: `linear+<ik>`, 23 solved "
            "frames per grasp; roughness = largest second difference of a joint angle "
            "between 24 fps frames)",
            "",
            "| pipeline | start | per grasp [ms] | per frame [ms] | median iterations | "
            "max tip error [mm] | roughness [deg] | frame statuses |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in ik_doc["results"].values():
            st = ", ".join(f"{a} {b}" for a, b in r["statuses"].items())
            lines.append(
                f"| {r['method']} | {r['start']} | {r['grasp_time_s'] * 1e3:.1f} | "
                f"{r['time_per_frame_s'] * 1e3:.2f} | {r['iterations_median']:.0f} | "
                f"{r['residual_mm_max']:.1e} | {r['roughness_deg']:.1f} | {st} |"
            )
        lines.append("")
    for name, title in (
        ("ocp_paper", "OCP on the paper problem (`ocp_paper`)"),
        ("ocp_full_hand", "OCP, five fingers, 1 s at 120 fps (`ocp_full_hand`)"),
    ):
        doc = load(name)
        if not doc:
            continue
        lines += [
            f"**{title}**; targets: "
            + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in doc["targets"].items()),
            "",
            "| variant | solver | variables | build [ms] | cold median [ms] | "
            "warm median [ms] | iterations cold/warm | max key-frame error [mm] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for v, r in doc["ocp"].items():
            lines.append(
                f"| {v} | {r['solver']} | {r['variables']} | {r['build_s'] * 1e3:.0f} | "
                f"{r['cold_solve_median_s'] * 1e3:.2f} | "
                f"{r['warm_solve_median_s'] * 1e3:.2f} | "
                f"{r['cold_iterations_median']:.0f}/{r['warm_iterations_median']:.0f} | "
                f"{r['max_keyframe_error_mm']:.1e} |"
            )
        if "baselines" in doc:
            b = doc["baselines"]
            main = next(iter(doc["ocp"].values()))
            lines += [
                "",
                f"Same grasp, same run: `linear+sd` {b['linear+sd']['grasp_time_s']:.2f} s "
                f"per grasp ({main['speedup_warm_vs_linear_sd']:.0f}x the OCP's warm solve), "
                f"`linear+nlopt-slsqp` {b['linear+nlopt-slsqp']['grasp_time_s'] * 1e3:.1f} ms "
                f"({main['speedup_warm_vs_slsqp']:.1f}x).",
            ]
        lines.append("")
    real = load("real_data")
    if real and "summary" in real:
        lines += [
            f"**Real data** (`real_data`: {real['repetitions']} CyberGlove repetitions, "
            f"key frames every 80 ms, scored at the recorded samples in between; paper "
            f"pipelines on {real['paper_pipelines_on']}); targets: "
            + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in real["targets"].items())
            + f"; OCP / best spline = {real['ocp_vs_best_spline_ratio']:.3f}",
            "",
            "| fingers:method | n | joint RMS median [deg] | p90 | fingertip RMS median [mm] "
            "| p90 | max key-frame tip error [mm] | time median [s] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for k, s in real["summary"].items():
            j, t = s["joint_rms_deg"], s["tip_rms_mm"]
            if not j.get("n"):
                continue
            lines.append(
                f"| {k} | {j['n']} | {j['median']:.3f} | {j['p90']:.3f} | "
                f"{t['median']:.3f} | {t['p90']:.3f} | "
                f"{s['keyframe_tip_error_mm']['max']:.1e} | "
                f"{s['time_s']['median']:.3f} |"
            )
        lines.append("")
    cli = load("cli_startup")
    if cli and "results" in cli:
        lines += [
            f"**CLI start-up** (`cli_startup`: whole processes, median of {cli['runs']}, "
            "interleaved with `python -c pass`); targets: "
            + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in cli["targets"].items()),
            "",
            "| command | median [s] | p90 [s] | over `python -c pass` [s] |",
            "|---|---|---|---|",
        ]
        for k, r in cli["results"].items():
            lines.append(
                f"| `{k}` | {r['median_s']:.3f} | {r['p90_s']:.3f} | {r['over_python_s']:.3f} |"
            )
        lines.append("")
    sweep = load("real_sweep")
    if sweep and "configs" in sweep:
        b = sweep["baseline_joint_linear_joint_rms_deg"]
        lines += [
            f"**OCP defaults on real data** (`real_sweep`: index finger, "
            f"{sweep['repetitions']} repetitions; `joint-linear` on the same: "
            f"{b['median']:.3f} deg median joint RMS)",
            "",
            "| OCP configuration | joint RMS median [deg] | p90 | fingertip RMS median [mm] "
            "| max key-frame tip error [mm] |",
            "|---|---|---|---|---|",
        ]
        for k, c in sweep["configs"].items():
            j, t = c["joint_rms_deg"], c["tip_rms_mm"]
            if j.get("n"):
                lines.append(
                    f"| {k} | {j['median']:.3f} | {j['p90']:.3f} | {t['median']:.3f} | "
                    f"{c['max_keyframe_tip_error_mm']:.1e} |"
                )
        lines.append("")
    return "\n".join(lines)
