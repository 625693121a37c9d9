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


def test_scoring_one_repetition(cyberglove_dir):
    problem = load_problem(PROBLEMS / "cyberglove_reach_to_grasp.toml")
    rep = find_repetition(cyberglove_dir, 3, "screwdriver", 1)
    res = score_repetition(problem, rep, ["joint-linear", "ocp"], fingers=["index"])
    for m in ("joint-linear", "ocp"):
        assert res[m]["keyframe_tip_error_mm"] <= 1e-6
        assert 0.0 < res[m]["joint_rms_deg"] < 5.0  # the noise floor is about 0.5 deg
    # the OCP stays close to the best joint-space interpolation on real data
    assert res["ocp"]["joint_rms_deg"] <= 1.5 * res["joint-linear"]["joint_rms_deg"]
