"""The CyberGlove reader, its key frames, and scoring on real recordings."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PROBLEMS

from ocp_hand.cli import main
from ocp_hand.errors import InputError
from ocp_hand.keyframes import read_keyframes
from ocp_hand.problem import load_problem
from ocp_hand.scoring import score_repetition
from ocp_hand.sources.cyberglove import angle_range_deg, find_repetition, load_repetitions


def test_repetitions(cyberglove_dir):
    reps = load_repetitions(cyberglove_dir)
    assert len(reps) == 140  # as the data's README says
    for rep in reps:
        assert np.all(np.diff(rep.time_s) > 0)
        assert 8.0 < rep.time_s[-1] - rep.time_s[0] < 13.0
    # flexion positive, degrees: the index MCP reaches about 110 deg of flexion
    assert 100 < angle_range_deg(cyberglove_dir)["index"][0, 1] < 120


def test_keyframes_every_80ms(cyberglove_dir):
    rep = find_repetition(cyberglove_dir, 1, "scissors", 1)
    kf = rep.keyframes(0.08)
    t = kf["index"].time_s
    assert np.all(np.diff(t) > 0)
    assert abs(np.median(np.diff(t)) - 0.08) < 0.02
    between = rep.between(0.08)
    assert not np.isin(rep.time_s[between], t).any()
    # the problem's bounds admit every recorded sample
    problem = load_problem(PROBLEMS / "cyberglove_reach_to_grasp.toml")
    for f, rng in angle_range_deg(cyberglove_dir).items():
        fg = problem.hand[f]
        for j, joint in enumerate(("mcp", "pip", "dip")):
            lo, hi = fg.bounds_deg[joint]
            assert lo <= rng[j, 0] and rng[j, 1] <= hi


def test_unknown_repetition(cyberglove_dir):
    with pytest.raises(InputError, match="no repetition 99"):
        find_repetition(cyberglove_dir, 1, "scissors", 99)
    with pytest.raises(InputError, match="known: scissors"):
        find_repetition(cyberglove_dir, 1, "hammer", 1)


def test_converter_cli(tmp_path, cyberglove_dir):
    out = tmp_path / "kf.csv"
    assert (
        main(
            [
                "keyframes-from-cyberglove",
                "--data",
                str(cyberglove_dir),
                "--subject",
                "2",
                "--object",
                "zip_tie",
                "--repetition",
                "2",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    kf = read_keyframes(out)
    assert kf.names == ("index", "middle", "ring", "little")
    rep = find_repetition(cyberglove_dir, 2, "zip_tie", 2)
    np.testing.assert_allclose(
        kf["index"].angles_deg[:, 1:],
        rep.angles_deg["index"][rep.keyframe_indices(0.08)],
        atol=1e-6,
    )


@pytest.mark.slow
def test_scoring_one_repetition(cyberglove_dir):
    problem = load_problem(PROBLEMS / "cyberglove_reach_to_grasp.toml")
    rep = find_repetition(cyberglove_dir, 3, "screwdriver", 1)
    res = score_repetition(problem, rep, ["joint-linear", "ocp"], fingers=["index"])
    for m in ("joint-linear", "ocp"):
        assert res[m]["keyframe_tip_error_mm"] <= 1e-6
        assert 0.0 < res[m]["joint_rms_deg"] < 5.0  # the noise floor is about 0.5 deg
    # the OCP stays close to the best joint-space interpolation on real data
    assert res["ocp"]["joint_rms_deg"] <= 1.5 * res["joint-linear"]["joint_rms_deg"]


def test_every_channel_onto_the_3d_hand(cyberglove_dir):
    """The 3D hand's joints from the raw sample rows, computed here from the columns by
    the rule the module states (sign flipped; abduction from the neighbour angles with the
    middle finger as reference; the palm arch onto the ring and little metacarpals)."""
    from scipy.io import loadmat

    from ocp_hand.sources.cyberglove import CHANNEL_NAMES, X_FILE

    rep = find_repetition(cyberglove_dir, 2, "screwdriver", 1)
    raw = np.asarray(loadmat(str(cyberglove_dir / X_FILE))["X_R2G_SUBJECTbyOBJECT"][1, 2])
    col = {c: -np.degrees(raw[:, i]) for i, c in enumerate(CHANNEL_NAMES)}
    n = rep.time_s.size  # the first repetition of the cell, repeated stamps dropped
    stamps = loadmat(str(cyberglove_dir / "t_R2G_SUBJECTbyOBJECT_raw.mat"))
    keep = np.concatenate([[True], np.diff(np.ravel(stamps["t_R2G_SUBJECTbyOBJECT"][1, 2])) > 0])
    first = np.flatnonzero(keep)[:n]

    def c(name: str) -> np.ndarray:
        return col[name][first]

    expect = {
        "thumb": [c("T_Rot"), c("T_ABD"), c("T_MCP"), c("T_IP")],
        "index": [0 * c("I_MCP"), c("I_ABD"), c("I_MCP"), c("I_PIP"), c("I_DIP")],
        "middle": [0 * c("M_MCP"), 0 * c("M_MCP"), c("M_MCP"), c("M_PIP"), c("M_DIP")],
        "ring": [0.5 * c("PA"), c("M_ABD"), c("R_MCP"), c("R_PIP"), c("R_DIP")],
        "little": [c("PA"), c("M_ABD") + c("R_ABD"), c("L_MCP"), c("L_PIP"), c("L_DIP")],
    }
    for f, cols in expect.items():
        np.testing.assert_allclose(rep.angles_3d(f), np.column_stack(cols), atol=1e-9)


def test_keyframes_from_cyberglove_write_every_3d_channel(cyberglove_dir, tmp_path):
    out = tmp_path / "k.csv"
    status = main(["keyframes-from-cyberglove", "--data", str(cyberglove_dir), "--hand", "3d",
                   "-o", str(out)])  # fmt: skip
    assert status == 0
    kf = read_keyframes(out)
    assert kf.three_d and kf.names == ("thumb", "index", "middle", "ring", "little")
    rep = find_repetition(cyberglove_dir, 1, "scissors", 1)
    direct = rep.keyframes_3d(0.08)
    for f in kf.names:
        assert kf[f].joints == direct[f].joints
        np.testing.assert_allclose(kf[f].angles_deg, direct[f].angles_deg, atol=1e-6)


@pytest.mark.slow
def test_the_3d_cyberglove_problem_solves_with_every_joint_in_3d(cyberglove_dir, tmp_path):
    from ocp_hand.sources.cyberglove import angle_range_3d_deg

    problem = load_problem(PROBLEMS / "cyberglove_full_hand_3d.toml")
    for f, rng in angle_range_3d_deg(cyberglove_dir).items():  # the bounds admit every sample
        fg = problem.hand[f]
        lo, hi = np.degrees(fg.lower_rad), np.degrees(fg.upper_rad)
        assert np.all(rng[:, 0] >= lo - 1e-9) and np.all(rng[:, 1] <= hi + 1e-9), f
    out = tmp_path / "out.csv"
    assert main(["solve", str(PROBLEMS / "cyberglove_full_hand_3d.toml"), "-o", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    for name in ("cmc_deg", "cmc_abd_deg", "mcp_abd_deg", "ip_deg", "tip_z_mm", "mcp_z_mm"):
        assert name in header
    rep = find_repetition(cyberglove_dir, 1, "scissors", 1)
    scores = score_repetition(problem, rep, ["ocp", "joint-pchip"])
    assert len(scores["ocp"]["joint_rms_by_joint_deg"]) == 21
    assert scores["ocp"]["keyframe_tip_error_mm"] <= 1e-6
