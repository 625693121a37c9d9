"""The paper's claims, each beside our numbers, marked by a rule the page states.

Each :class:`Claim` says what the paper claims, the rule that decides it, the numbers we
measured, and the verdict: ``reproduced``, ``not reproduced``, or ``not measured`` (the
report did not run the methods the rule needs). Then the findings the paper does not
make: the redundancy, what the trajectory optimisation does with it, real-data accuracy.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..trajectory import Trajectory

INTERP_TOL_MM = 2.0
"""The interpolation "matters little" when no two interpolations' in-between fingertip
targets differ by more than this [mm] (about 1 % of the paper's 180 mm finger)."""
IK_SPREAD_DEG = 5.0
"""The IK method "matters much" when two IK methods' joint angles differ by more than
this at some frame [deg], on the same fingertip targets."""
SD_SMOOTH_DEG = 5.0
SD_ACCURATE_MM = 0.01
"""Steepest descent is "smooth and accurate" when its roughness is at most this [deg] and
its in-between fingertip error at most this [mm]."""
FLUCTUATION_RATIO = 2.0
"""Newton and DFP "fluctuate" when their roughness is at least this times steepest
descent's; "worse from a far start" when it grows from the warm to the zero start."""

REPRODUCED, NOT_REPRODUCED, NOT_MEASURED = "reproduced", "not reproduced", "not measured"


@dataclass(frozen=True)
class Claim:
    """One claim of the paper, our rule, numbers and verdict."""

    claim: str
    rule: str
    measured: str
    verdict: str


def _max_pairwise_mm(targets: dict[str, np.ndarray]) -> tuple[float, str]:
    best, pair = 0.0, ""
    for (a, ta), (b, tb) in itertools.combinations(targets.items(), 2):
        d = float(np.nanmax(np.linalg.norm(ta - tb, axis=1)))
        if d > best:
            best, pair = d, f"{a} vs {b}"
    return best, pair


def paper_claims(
    runs: dict[str, Trajectory], far_start: dict[str, Trajectory] | None = None
) -> list[Claim]:
    """The four claims of the paper, decided on the first finger of the runs."""
    out = []
    f = next(iter(next(iter(runs.values())).fingers)) if runs else ""
    # 1. interpolation matters little
    targets = {
        m.split("+")[0]: t.fingers[f].target_mm
        for m, t in runs.items()
        if m.endswith("+sd") and t.fingers[f].target_mm is not None
    }
    rule1 = (
        f"the in-between fingertip targets of every pair of interpolations (with the same IK) "
        f"differ by at most {INTERP_TOL_MM:g} mm"
    )
    if len(targets) >= 2:
        d, pair = _max_pairwise_mm(targets)  # type: ignore[arg-type]
        out.append(
            Claim(
                "The interpolation method matters little.",
                rule1,
                f"largest difference {d:.3g} mm ({pair}) over {len(targets)} interpolations",
                REPRODUCED if d <= INTERP_TOL_MM else NOT_REPRODUCED,
            )
        )
    else:
        out.append(Claim("The interpolation method matters little.", rule1, "-", NOT_MEASURED))
    # 2. IK matters much
    ik = {m: t for m, t in runs.items() if m.startswith("linear+")}
    rule2 = (
        f"two IK methods on the same targets (linear interpolation) differ by more than "
        f"{IK_SPREAD_DEG:g} deg in some joint at some frame"
    )
    if len(ik) >= 2:
        spread, pair = 0.0, ""
        for (a, ta), (b, tb) in itertools.combinations(ik.items(), 2):
            d = float(np.degrees(np.abs(ta.fingers[f].q_rad - tb.fingers[f].q_rad)).max())
            if d > spread:
                spread, pair = d, f"{a} vs {b}"
        out.append(
            Claim(
                "The IK method matters much.",
                rule2,
                f"largest difference {spread:.3g} deg ({pair})",
                REPRODUCED if spread > IK_SPREAD_DEG else NOT_REPRODUCED,
            )
        )
    else:
        out.append(Claim("The IK method matters much.", rule2, "-", NOT_MEASURED))
    # 3. steepest descent smooth and accurate
    sd = runs.get("linear+sd")
    rule3 = (
        f"linear+sd's roughness <= {SD_SMOOTH_DEG:g} deg and in-between fingertip error "
        f"<= {SD_ACCURATE_MM:g} mm"
    )
    if sd is not None:
        r = sd.result
        ok = r.roughness_deg <= SD_SMOOTH_DEG and r.inbetween_error_mm <= SD_ACCURATE_MM
        out.append(
            Claim(
                "Steepest descent is smooth and accurate.",
                rule3,
                f"roughness {r.roughness_deg:.3g} deg, in-between error "
                f"{r.inbetween_error_mm:.3g} mm, frames {r.status_summary()}",
                REPRODUCED if ok else NOT_REPRODUCED,
            )
        )
    else:
        out.append(Claim("Steepest descent is smooth and accurate.", rule3, "-", NOT_MEASURED))
    # 4. Newton and quasi-Newton fluctuate, worse from a far start
    rule4 = (
        f"linear+newton's and linear+dfp's roughness >= {FLUCTUATION_RATIO:g} x linear+sd's, "
        f"and larger from the zero start than from the warm start"
    )
    nt, dfp = runs.get("linear+newton"), runs.get("linear+dfp")
    if sd is not None and nt is not None and dfp is not None:
        base = max(sd.result.roughness_deg, 1e-12)
        ratios = {m: t.result.roughness_deg / base for m, t in (("newton", nt), ("dfp", dfp))}
        fluct = all(v >= FLUCTUATION_RATIO for v in ratios.values())
        far_txt, worse = "far start not run", None
        if far_start:
            worse = all(
                far_start[m].result.roughness_deg > runs[m].result.roughness_deg
                for m in far_start
                if m in runs
            )
            far_txt = ", ".join(
                f"{m} zero start {far_start[m].result.roughness_deg:.3g} deg vs warm "
                f"{runs[m].result.roughness_deg:.3g} deg"
                for m in far_start
            )
        verdict = (
            REPRODUCED if fluct and worse else NOT_REPRODUCED if worse is not None else NOT_MEASURED
        )
        out.append(
            Claim(
                "Newton and quasi-Newton fluctuate, more so from a far start.",
                rule4,
                f"roughness / sd's: newton {ratios['newton']:.3g}, dfp {ratios['dfp']:.3g}; "
                f"{far_txt}",
                verdict,
            )
        )
    else:
        out.append(
            Claim(
                "Newton and quasi-Newton fluctuate, more so from a far start.",
                rule4,
                "-",
                NOT_MEASURED,
            )
        )
    return out


def beyond_the_paper(
    runs: dict[str, Trajectory],
    metrics: dict[str, dict[str, Any]],
    redundancy: dict[str, Any],
) -> list[str]:
    """What our measurements show that the paper does not say, as sentences."""
    out = []
    if redundancy:
        lo, hi = redundancy["mcp_range_deg"]
        landed = redundancy["landed"]
        at = redundancy.get("joints", ["mcp", "pip", "dip"]).index("mcp")
        mcps = [q[at] for q in landed.values()]
        spread = (
            f"; the methods on it landed {max(mcps) - min(mcps):.1f} deg of MCP apart"
            if len(mcps) > 1
            else ""
        )
        out.append(
            f"**Redundancy.** The {redundancy['finger']} fingertip point at t = "
            f"{redundancy['time_s']:.3f} s is reached "
            f"by every pose with MCP between {lo:.1f} and {hi:.1f} deg (a one-parameter family "
            f"within the bounds){spread}. Frame-wise IK picks one of them by where its "
            f"iteration starts; that, not accuracy, is what makes Newton's trajectories jump."
        )
    ocp = metrics.get("ocp")
    pipes = {m: v for m, v in metrics.items() if "+" in m and v.get("roughness_deg") is not None}
    if ocp and pipes and ocp.get("jerk_rms_deg_s3") is not None:
        best = min(pipes, key=lambda m: pipes[m]["jerk_rms_deg_s3"] or math.inf)
        out.append(
            f"**What the trajectory optimisation does with it.** `ocp` chooses among those "
            f"poses by smoothness and the glove's angles: RMS jerk "
            f"{ocp['jerk_rms_deg_s3']:.3g} deg/s^3 against {pipes[best]['jerk_rms_deg_s3']:.3g} "
            f"for the smoothest pipeline ({best}), key-frame fingertip error "
            f"{ocp['keyframe_tip_error_mm']:.2g} mm, bound violation "
            f"{ocp['bound_violation_deg']:.2g} deg."
        )
    truth = {
        m: v["joint_rms_vs_truth_deg"]
        for m, v in metrics.items()
        if v.get("joint_rms_vs_truth_deg") is not None
    }
    if truth:
        ranked = sorted(truth.items(), key=lambda kv: kv[1])
        out.append(
            "**Real-data accuracy.** Joint RMS error against the recorded samples between key "
            "frames: " + ", ".join(f"{m} {v:.3g} deg" for m, v in ranked) + "."
        )
    return out
