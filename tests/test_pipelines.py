"""The paper's pipelines and the nlopt ones through `ocp-hand solve`."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import PAPER, closed_form_points

from ocp_hand import methods
from ocp_hand.cli import main
from ocp_hand.trajectory import CSV_COLUMNS

NLOPT_PIPELINES = [n for n in methods.names() if n.startswith("linear+nlopt-")]
PIPELINES = list(methods.PAPER_PIPELINES) + NLOPT_PIPELINES + ["linear+ipopt", "linear+closed"]


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("method", PIPELINES)
@pytest.mark.slow
def test_pipeline_csv(tmp_path: Path, method: str, paper_problem, paper_keyframes):
    out = tmp_path / "t.csv"
    # steepest descent's cap is 20000 iterations; 3000 leaves the same 3 frames at the cap
    cap = ["-O", "max_iter=3000"] if method.endswith("+sd") else []
    assert main(["solve", str(PAPER), "--method", method, *cap, "-o", str(out)]) == 0
    rows = _rows(out)
    assert len(rows) == 24
    finger = paper_problem.hand["index"]
    q = np.array([[float(r[f"{j}_deg"]) for j in ("cmc", "mcp", "pip", "dip")] for r in rows])
    pos = np.array([[float(r[c]) for c in CSV_COLUMNS[6:]] for r in rows])
    np.testing.assert_allclose(pos, closed_form_points(q, finger.lengths_mm), atol=1e-9)
    lo, hi = np.degrees(finger.lower_rad), np.degrees(finger.upper_rad)
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)


@pytest.mark.parametrize("method", ["linear+sd", "newton+dfp", "linear+nlopt-slsqp"])
def test_keyframes_are_honoured(tmp_path: Path, method: str, paper_problem, paper_keyframes):
    out = tmp_path / "k.csv"
    argv = ["solve", str(PAPER), "--method", method, "--sample-at", "keyframes", "-o", str(out)]
    assert main(argv) == 0
    rows = _rows(out)
    kf = paper_keyframes["index"]
    finger = paper_problem.hand["index"]
    expected_tip = finger.tip(kf.angles_rad(finger.fixed_deg))
    tip = np.array([[float(r["tip_x_mm"]), float(r["tip_y_mm"])] for r in rows])
    np.testing.assert_allclose([float(r["time_s"]) for r in rows], kf.time_s, atol=1e-9)
    assert np.max(np.linalg.norm(tip - expected_tip, axis=1)) < 1e-9


@pytest.mark.slow
def test_json_has_per_frame_records(tmp_path: Path):
    out = tmp_path / "t.json"
    assert (
        main(["solve", str(PAPER), "--method", "linear+dfp", "--ik-start", "zero", "-o", str(out)])
        == 0
    )
    doc = json.loads(out.read_text())
    frames = doc["fingers"]["index"]["frames"]
    assert len(frames) == 24
    solved = [f["solver"] for f in frames if "solver" in f]
    assert len(solved) == 23  # 24 frames; only 0 s is also a key frame (80 ms vs 1/24 s)
    assert [f["status"] for f in frames].count("keyframe") == 1
    for f in solved:
        assert f["method"] == "dfp"
        for key in (
            "status",
            "iterations",
            "nfev",
            "ngev",
            "wall_time_s",
            "residual_mm",
            "success",
            "message",
        ):
            assert key in f
    assert doc["result"]["details"]["options"]["start"] == "zero"
    assert doc["result"]["statuses"] == {
        s: sum(1 for f in frames if f["status"] == s) for s in {f["status"] for f in frames}
    }


@pytest.mark.slow
def test_far_start_makes_newton_rough_and_sd_smooth(paper_problem, paper_keyframes):
    """The paper's finding: from a far start Newton fluctuates; steepest descent is smooth."""

    def roughness(method: str, start: str) -> float:
        opts = {"start": start, **({"max_iter": 3000} if method.endswith("+sd") else {})}
        tr = methods.solve(paper_problem, paper_keyframes, method, options=opts)
        return tr.result.roughness_deg  # largest second difference [deg]

    sd = roughness("linear+sd", "warm")
    assert roughness("linear+newton", "zero") > 5 * sd
    assert roughness("linear+dfp", "zero") > 5 * sd


def test_bad_start_policy(tmp_path: Path, capsys):
    assert (
        main(
            [
                "solve",
                str(PAPER),
                "--method",
                "linear+sd",
                "--ik-start",
                "far",
                "-o",
                str(tmp_path / "x.csv"),
            ]
        )
        == 2
    )
    assert "known: warm, keyframe, mid, zero" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_tip_only_keyframes(tmp_path: Path, paper_problem, paper_keyframes):
    """Key frames with fingertip targets only are solved by IK at the key frames too."""
    finger = paper_problem.hand["index"]
    kf = paper_keyframes["index"]
    tips = finger.tip(kf.angles_rad(finger.fixed_deg))
    path = tmp_path / "tips.csv"
    lines = ["time_s,finger,tip_x_mm,tip_y_mm"] + [
        f"{t:.6f},index,{x:.12f},{y:.12f}" for t, (x, y) in zip(kf.time_s, tips, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "o.csv"
    base = ["solve", str(PAPER), "--keyframes", str(path), "-o", str(out)]
    assert main([*base, "--method", "linear+ipopt", "--sample-at", "keyframes"]) == 0
    rows = _rows(out)
    tip = np.array([[float(r["tip_x_mm"]), float(r["tip_y_mm"])] for r in rows])
    assert np.max(np.linalg.norm(tip - tips, axis=1)) < 1e-6
    # joint-space methods need angles
    assert main([*base, "--method", "joint-linear"]) == 2
