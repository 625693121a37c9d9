"""The method-comparison report (a folder written whole or not at all: web page, Markdown,
metrics, figures) and motion out (BVH parsed back by a reader written from the grammar
here, the GIF, the HTML player)."""

from __future__ import annotations

import json
import os
import re
from dataclasses import replace

import numpy as np
import pytest
from conftest import FULL_HAND, PAPER

from ocp_hand.cli import main
from ocp_hand.methods import solve
from ocp_hand.problem import load_problem
from ocp_hand.sources import load_keyframes
from ocp_hand.trajectory import read_trajectory, write_trajectory

PIPELINES = "ocp,joint-linear,linear+sd,linear+newton,linear+dfp,newton+sd"


@pytest.fixture(scope="module")
def paper_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "cmp"
    assert main(["report", str(PAPER), "--methods", PIPELINES, "-o", str(out), "--quiet"]) == 0
    return out


@pytest.mark.slow
def test_report_folder_structure(paper_report):
    names = {p.name for p in paper_report.iterdir()}
    assert {"index.html", "report.md", "metrics.json", "grasp.gif"} <= names
    doc = json.loads((paper_report / "metrics.json").read_text())
    for fig in doc["figures"]:
        assert fig["caption"] and fig["title"]
        png = (paper_report / f"{fig['stem']}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        assert (paper_report / f"{fig['stem']}.svg").read_text().lstrip().startswith("<?xml")
    stems = {f["stem"] for f in doc["figures"]}
    assert {
        "interpolation_points",
        "ik_points_angles",
        "grasp_sequence",
        "solve_time",
        "redundancy",
    } <= stems
    assert (paper_report / "grasp.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")


@pytest.mark.slow
def test_report_numbers_are_the_methods_own(paper_report, paper_problem, paper_keyframes):
    from ocp_hand.methods import solve

    doc = json.loads((paper_report / "metrics.json").read_text())
    assert set(doc["methods"]) == set(PIPELINES.split(","))
    traj = solve(paper_problem, paper_keyframes, "linear+newton")
    m = doc["methods"]["linear+newton"]
    assert m["roughness_deg"] == pytest.approx(traj.result.roughness_deg, rel=1e-9)
    assert m["frame_statuses"] == traj.result.statuses
    assert doc["methods"]["ocp"]["keyframe_tip_error_mm"] < 1e-6
    # jerk from third differences: the optimisation is far smoother than Newton's pipeline
    assert (
        doc["methods"]["ocp"]["jerk_rms_deg_s3"]
        < doc["methods"]["linear+newton"]["jerk_rms_deg_s3"] / 5
    )


@pytest.mark.slow
def test_every_paper_claim_has_a_verdict_and_numbers(paper_report):
    doc = json.loads((paper_report / "metrics.json").read_text())
    claims = {c["claim"]: c for c in doc["claims"]}
    assert len(claims) == 4
    for c in claims.values():
        assert c["verdict"] in ("reproduced", "not reproduced")
        assert re.search(r"\d", c["measured"]) and c["rule"]
    assert claims["The IK method matters much."]["verdict"] == "reproduced"
    assert any("Redundancy" in f for f in doc["findings"])
    red = doc["redundancy"]
    assert red["mcp_range_deg"][1] > red["mcp_range_deg"][0]
    assert "linear+newton" in red["landed"]


def test_redundancy_family_reaches_the_point(paper_problem):
    from ocp_hand.report.figures import family_of_poses

    finger = paper_problem.hand["index"]
    target = np.array([140.5, 42.7])
    fam = family_of_poses(finger, target)
    assert fam.shape[0] > 50
    q = np.radians(np.column_stack([np.full(len(fam), finger.cmc_deg), fam]))
    assert np.abs(finger.tip(q) - target).max() < 1e-9


@pytest.mark.slow
def test_page_is_self_contained_and_sortable(paper_report):
    page = (paper_report / "index.html").read_text()
    assert page.count("<svg") >= 5 and "class='sortable'" in page
    assert not re.search(r"(src|href)=['\"]https?://", page)  # nothing from the network
    assert "reproduced" in page and "linear+newton" in page


@pytest.mark.slow
def test_report_replaces_old_whole_and_default_folder(tmp_path, monkeypatch):
    out = tmp_path / "cmp"
    assert main(["report", str(PAPER), "--methods", "joint-linear", "-o", str(out), "--quiet"]) == 0
    (out / "stale.txt").write_text("old")
    assert main(["report", str(PAPER), "--methods", "joint-linear", "-o", str(out), "--quiet"]) == 0
    assert not (out / "stale.txt").exists() and (out / "index.html").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper_single_finger").mkdir()
    (tmp_path / "paper_single_finger" / "mine.txt").write_text("keep")
    assert main(["report", str(PAPER), "--methods", "joint-linear", "--quiet"]) == 0
    assert (tmp_path / "paper_single_finger" / "mine.txt").read_text() == "keep"
    assert (tmp_path / "paper_single_finger-2" / "index.html").exists()


def test_report_unknown_method_and_file_output(tmp_path, capsys):
    assert main(["report", str(PAPER), "--methods", "nope", "-o", str(tmp_path / "x")]) == 2
    assert "unknown method 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    f = tmp_path / "x.md"
    f.write_text("precious")
    assert main(["report", str(PAPER), "--methods", "joint-linear", "-o", str(f)]) == 2
    assert "it is a file" in capsys.readouterr().err
    assert f.read_text() == "precious"


@pytest.mark.slow
def test_report_on_the_cyberglove_problem_measures_against_the_recording(tmp_path, cyberglove_dir):
    problem = PAPER.parent / "cyberglove_reach_to_grasp.toml"
    out = tmp_path / "cg"
    assert (
        main(["report", str(problem), "--methods", "ocp,joint-pchip", "-o", str(out), "--quiet"])
        == 0
    )
    doc = json.loads((out / "metrics.json").read_text())
    for m in ("ocp", "joint-pchip"):
        assert 0 < doc["methods"][m]["joint_rms_vs_truth_deg"] < 5
    assert (out / "ground_truth.png").exists()


# -- motion out ---------------------------------------------------------------------------


def parse_bvh(text: str):
    """A BVH reader written from the grammar: HIERARCHY (ROOT/JOINT/End Site, OFFSET,
    CHANNELS) then MOTION (Frames, Frame Time, one line of channel values per frame)."""
    tokens = text.split()
    pos = 0
    joints, channels = [], []

    def expect(t):
        nonlocal pos
        assert tokens[pos] == t, (tokens[pos], t)
        pos += 1

    def node(kind):
        nonlocal pos
        if kind == "End":
            expect("Site")
            name = None
        else:
            name = tokens[pos]
            pos += 1
        expect("{")
        expect("OFFSET")
        offset = [float(tokens[pos + i]) for i in range(3)]
        pos += 3
        if name is not None:
            expect("CHANNELS")
            n = int(tokens[pos])
            chans = tokens[pos + 1 : pos + 1 + n]
            pos += 1 + n
            joints.append((name, offset))
            channels.extend((name, c) for c in chans)
        while tokens[pos] != "}":
            k = tokens[pos]
            pos += 1
            node(k)
        expect("}")

    expect("HIERARCHY")
    expect("ROOT")
    node("ROOT")
    expect("MOTION")
    expect("Frames:")
    frames = int(tokens[pos])
    pos += 1
    expect("Frame")
    expect("Time:")
    dt = float(tokens[pos])
    pos += 1
    values = np.array([float(v) for v in tokens[pos:]]).reshape(frames, len(channels))
    return joints, channels, dt, values


def test_bvh_parses_back_to_the_same_angles(tmp_path, capsys):
    traj = tmp_path / "hand.csv"
    assert main(["solve", str(FULL_HAND), "--method", "joint-pchip", "-o", str(traj)]) == 0
    bvh = tmp_path / "hand.bvh"
    assert main(["export", str(traj), "--format", "bvh", "-o", str(bvh)]) == 0
    joints, channels, dt, values = parse_bvh(bvh.read_text())
    motion = read_trajectory(traj)
    assert dt == pytest.approx(1 / 24, abs=1e-6)
    assert len(joints) == 1 + 4 * len(motion)
    for f, m in motion.items():
        # the planar finger's bones turn about their own -z by the model's angle (Zrotation,
        # printed with 6 decimals), abduction (Xrotation) 0; the metacarpal holds the
        # finger's place on the palm too
        for j, bone in ((1, "proximal"), (2, "intermediate"), (3, "distal")):
            col = channels.index((f"{f}_{bone}", "Zrotation"))
            assert np.abs(-values[:, col] - m.angles_deg[:, j]).max() <= 5e-7
            assert np.abs(values[:, channels.index((f"{f}_{bone}", "Xrotation"))]).max() == 0
        offsets = dict(joints)
        assert offsets[f"{f}_proximal"] == pytest.approx([0, m.lengths_mm[0], 0], abs=1e-6)


@pytest.mark.slow
def test_html_player_and_gif(tmp_path, capsys):
    traj = tmp_path / "p.json"
    assert main(["solve", str(PAPER), "--method", "ocp", "-o", str(traj)]) == 0
    page = tmp_path / "p.html"
    assert main(["export", str(traj), "--format", "html", "-o", str(page)]) == 0
    text = page.read_text()
    data = json.loads(re.search(r"id='motion'>(.*?)</script>", text, re.S).group(1))
    assert len(data["time_s"]) == 24 and len(data["fingers"]["index"][0]) == 5
    assert "http" not in text
    # the key frames the solve started from, marked (the paper's every 80 ms)
    kf = load_keyframes(load_problem(PAPER))["index"].time_s
    np.testing.assert_allclose(data["keyframe_s"], kf, atol=1e-12)
    # each point 3D, in the palm frame: the planar finger on the palm (its base away from 0)
    assert len(data["fingers"]["index"][0][0]) == 3 and data["fingers"]["index"][0][0] != [0, 0, 0]
    gif = tmp_path / "p.gif"
    assert main(["export", str(traj), "--format", "gif", "-o", str(gif)]) == 0
    assert gif.read_bytes()[:3] == b"GIF"


@pytest.mark.parametrize("fps", [24.0, 120.0])
def test_the_gif_plays_the_clip_at_its_length(tmp_path, fps):
    """Every frame drawn up to 25 fps, every k-th above it; the delays add up to the clip's
    length to a hundredth of a second, each at least 2/100 s (what viewers honour)."""
    from PIL import Image

    from ocp_hand.trajectory.gif import frame_stride

    problem = replace(load_problem(PAPER), fps=fps)
    traj = solve(problem, load_keyframes(problem), "joint-pchip")
    out = tmp_path / "p.gif"
    write_trajectory(traj, out)
    t = traj.fingers["index"].time_s
    stride = frame_stride(float(np.median(np.diff(t))))
    assert stride == (1 if fps <= 25 else 5)
    with Image.open(out) as im:
        delays = []
        for k in range(im.n_frames):
            im.seek(k)
            delays.append(im.info["duration"])
    # Pillow folds a frame equal to the one before into that one's delay
    assert len(range(0, t.size, stride)) - 3 <= len(delays) <= len(range(0, t.size, stride))
    assert min(delays) >= 20
    length_ms = (t[-1] - t[0] + stride * np.median(np.diff(t))) * 1000.0
    assert abs(sum(delays) - length_ms) <= 10.0  # the rounded times' differences


def test_export_bad_input(tmp_path, capsys):
    bad = tmp_path / "kf.csv"
    bad.write_text("time_s,finger,mcp_deg\n0,index,1\n")
    assert main(["export", str(bad), "--format", "bvh", "-o", str(tmp_path / "x.bvh")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a trajectory CSV" in err[0]
    assert main(["export", str(tmp_path / "missing.csv"), "--format", "bvh", "-o", "x.bvh"]) == 2
    assert not os.path.exists("x.bvh")
