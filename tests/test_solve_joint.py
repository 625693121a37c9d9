"""The whole path file -> trajectory with the joint-space methods (foundation acceptance)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import FULL_HAND, PAPER, closed_form_points

from ocp_hand import methods
from ocp_hand.cli import main
from ocp_hand.keyframes import (
    keyframes_to_csv,
    keyframes_to_json,
    parse_keyframes_csv,
    parse_keyframes_json,
    read_keyframes,
)
from ocp_hand.problem import load_problem
from ocp_hand.trajectory import CSV_COLUMNS

JOINT_METHODS = methods.REGISTRY.names(family="joint")


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_paper_joint_linear_csv(tmp_path: Path, paper_problem, paper_keyframes):
    out = tmp_path / "traj.csv"
    assert main(["solve", str(PAPER), "--method", "joint-linear", "-o", str(out)]) == 0
    rows = read_rows(out)
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    t = np.array([float(r["time_s"]) for r in rows])
    np.testing.assert_allclose(t, np.arange(24) / 24.0, atol=1e-9)  # 24 fps over [0, 0.96]
    q = np.array([[float(r[f"{j}_deg"]) for j in ("cmc", "mcp", "pip", "dip")] for r in rows])
    finger = paper_problem.hand["index"]
    pos = np.array([[float(r[c]) for c in CSV_COLUMNS[6:]] for r in rows])
    np.testing.assert_allclose(pos, closed_form_points(q, finger.lengths_mm), atol=1e-9)
    lo, hi = np.degrees(finger.lower_rad), np.degrees(finger.upper_rad)
    assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)
    kf = paper_keyframes["index"]
    for k, tk in enumerate(kf.time_s):
        hit = np.flatnonzero(np.abs(t - tk) < 1e-9)
        if hit.size:  # only 0 s is on both the 24 fps grid and the 80 ms key frames
            np.testing.assert_allclose(q[hit[0], 1:], kf.angles_deg[k, 1:], atol=1e-9)


@pytest.mark.parametrize("method", JOINT_METHODS)
@pytest.mark.parametrize("problem_path", [PAPER, FULL_HAND])
def test_joint_methods_at_keyframes(method, problem_path):
    problem = load_problem(problem_path)
    kf = read_keyframes(problem.keyframes_path)
    traj = methods.solve(problem, kf, method, sample_at="keyframes")
    for name, ft in traj.fingers.items():
        fg = problem.hand[name]
        np.testing.assert_allclose(ft.q_rad, kf[name].angles_rad(fg.fixed_deg), atol=1e-12)
        assert np.nanmax(ft.residual_mm) < 1e-9
        assert ft.bound_violation_deg() == 0.0


def test_sorted_by_finger_then_time(tmp_path: Path):
    out = tmp_path / "traj.csv"
    assert main(["solve", str(FULL_HAND), "--method", "joint-pchip", "-o", str(out)]) == 0
    rows = read_rows(out)
    keys = [(r["finger"], float(r["time_s"])) for r in rows]
    order = ["thumb", "index", "middle", "ring", "little"]
    assert keys == sorted(keys, key=lambda k: (order.index(k[0]), k[1]))
    assert len(rows) == 5 * 24


def test_json_output_has_metadata(tmp_path: Path):
    out = tmp_path / "traj.json"
    assert (
        main(["solve", str(PAPER), "--method", "joint-linear", "--fps", "60", "-o", str(out)]) == 0
    )
    doc = json.loads(out.read_text())
    assert doc["method"] == "joint-linear" and doc["problem"] == "paper_single_finger"
    assert "casadi" in doc["versions"]
    assert len(doc["fingers"]["index"]["time_s"]) == 58  # 0 .. 0.95 s at 60 fps
    assert len(doc["fingers"]["index"]["residual_mm"]) == 58


@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_keyframe_round_trip(fmt, paper_keyframes):
    if fmt == "csv":
        back = parse_keyframes_csv(keyframes_to_csv(paper_keyframes, "comment"), "x")
    else:
        back = parse_keyframes_json(keyframes_to_json(paper_keyframes), "x")
    a, b = paper_keyframes["index"], back["index"]
    np.testing.assert_allclose(a.time_s, b.time_s)
    np.testing.assert_allclose(a.angles_deg, b.angles_deg, atol=1e-6)


def test_tip_target_keyframes_parse():
    text = "time_s,finger,tip_x_mm,tip_y_mm\n0,index,100,120\n0.1,index,110,100\n"
    kf = parse_keyframes_csv(text, "t.csv")
    assert kf["index"].angles_deg is None
    np.testing.assert_allclose(kf["index"].tip_mm, [[100, 120], [110, 100]])


def test_methods_listing(capsys):
    assert main(["methods", "--json"]) == 0
    listed = {r["name"] for r in json.loads(capsys.readouterr().out)}
    assert listed == set(methods.names())
