"""No silent bad answers: frame statuses, quality warnings, --strict, the typed result,
rounded fingertip key frames, and the input warnings a user would want."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import PAPER

from ocp_hand import FingerKeyFrames, KeyFrames, load_problem, solve
from ocp_hand.cli import main
from ocp_hand.errors import InputError, InputWarning, QualityWarning
from ocp_hand.keyframes import keyframes_to_csv, read_keyframes
from ocp_hand.model import REACH_TOLERANCE


def wave_keyframes(seconds: float = 3.2) -> KeyFrames:
    """A long recording: open-close-open-close, key frames every 80 ms, stretched when open."""
    t = np.round(np.arange(0, seconds, 0.08), 9)
    s = 0.5 - 0.5 * np.cos(2 * np.pi * t / 1.6)
    ang = np.column_stack([np.full(t.size, 45.0), 50 * s, 80 * s, 60 * s])
    return KeyFrames({"index": FingerKeyFrames("index", t, ang)}, "wave")


def test_result_is_typed_and_consistent(paper_problem, paper_keyframes):
    traj = solve(paper_problem, paper_keyframes, "linear+nlopt-slsqp")
    r = traj.result
    assert r.success and r.status == "converged"
    f = r.fingers["index"]
    assert sum(f.statuses.values()) == len(traj.fingers["index"].time_s) == len(f.frames)
    assert f.statuses == {"converged": 23, "keyframe": 1}
    assert r.keyframe_error_mm <= 1e-9
    solved = [fr.solver for fr in f.frames if fr.solver is not None]
    assert r.inbetween_error_mm == pytest.approx(max(s.residual_mm for s in solved))
    assert r.iterations == sum(s.iterations for s in solved)
    assert r.roughness_deg == pytest.approx(traj.fingers["index"].roughness_deg())
    assert r.timings.wall_s >= r.timings.solve_s > 0


@pytest.mark.slow
def test_keyframe_error_is_measured_off_the_grid(paper_problem, paper_keyframes):
    """Key frames every 80 ms are not on the 24 fps grid; the error is still measured there."""
    r = solve(paper_problem, paper_keyframes, "ocp").result
    assert 0 <= r.keyframe_error_mm <= 1e-6
    assert r.inbetween_error_mm != r.inbetween_error_mm  # NaN: no in-between targets


@pytest.mark.parametrize("method", ["lagrange+closed", "newton+closed"])
def test_global_polynomial_on_a_long_recording_warns(paper_problem, method):
    with pytest.warns(QualityWarning) as caught:
        traj = solve(paper_problem, wave_keyframes(), method)
    r = traj.result
    assert r.status == "degraded" and not r.success
    assert r.targets_beyond_reach > 0 and r.fingers["index"].beyond_reach_mm > 1000
    texts = [str(w.message) for w in caught]
    assert any("outside the finger's reach" in t for t in texts)
    assert any("did not converge" in t for t in texts)


def test_iteration_cap_warns(paper_problem, paper_keyframes):
    with pytest.warns(QualityWarning, match="did not converge .*max_iter"):
        traj = solve(paper_problem, paper_keyframes, "linear+sd", options={"max_iter": 3})
    assert traj.result.statuses["max_iter"] == 23


@pytest.mark.slow
def test_a_good_answer_does_not_warn(paper_problem, paper_keyframes):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert solve(paper_problem, paper_keyframes, "ocp").result.warnings == ()


def test_cli_summary_warning_and_strict(tmp_path: Path, capsys):
    kf = tmp_path / "wave.csv"
    kf.write_text(keyframes_to_csv(wave_keyframes()))
    out = tmp_path / "o.csv"
    argv = ["solve", str(PAPER), "--keyframes", str(kf), "--method", "lagrange+closed"]
    assert main([*argv, "-o", str(out)]) == 0
    cap = capsys.readouterr()
    assert "unreachable" in cap.out and "DEGRADED" in cap.out
    assert "ocp-hand: warning: lagrange+closed: index:" in cap.err
    assert "frames did not converge" in cap.err and "outside the finger's reach" in cap.err
    before = out.read_text()
    out2 = tmp_path / "strict.csv"
    assert main([*argv, "--strict", "-o", str(out2)]) == 3
    err = capsys.readouterr().err
    assert "--strict: 2 quality warning(s) above; nothing written" in err
    assert "Traceback" not in err
    assert not out2.exists()
    assert main([*argv, "--strict", "-o", str(out)]) == 3
    assert out.read_text() == before  # the existing output is untouched


@pytest.mark.slow
def test_strict_passes_a_good_solve(tmp_path: Path, capsys):
    out = tmp_path / "o.json"
    assert main(["solve", str(PAPER), "--strict", "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["result"]["status"] == "converged" and doc["result"]["warnings"] == []
    assert doc["result"]["statuses"] == {"optimised": 24}


# ----------------------------------------------------------------------------- rounding
def stretched_tips(problem, decimals: int) -> KeyFrames:
    """Fingertip key frames from the open (stretched) hand to a bend, written with
    ``decimals`` decimals, rounded up (away from the mcp joint: the worst case)."""
    fg = problem.hand["index"]
    s = np.linspace(0, 1, 6)
    q = np.radians(np.column_stack([np.full(6, 45.0), 40 * s, 60 * s, 40 * s]))
    tips = np.ceil(fg.tip(q) * 10**decimals) / 10**decimals
    t = np.round(np.arange(6) * 0.08, 9)
    return KeyFrames({"index": FingerKeyFrames("index", t, None, tips)}, f"{decimals} decimals")


@pytest.mark.parametrize("decimals", [3, 6])
@pytest.mark.parametrize("method", ["ocp-tip", "ocp", "linear+ipopt", "linear+closed"])
@pytest.mark.slow
def test_rounded_stretched_tip_is_accepted(paper_problem, decimals, method):
    kf = stretched_tips(paper_problem, decimals)
    fg = paper_problem.hand["index"]
    past = fg.beyond_reach_mm(kf["index"].tip_mm[0], np.radians(45.0))
    assert past > 0  # rounding put the stretched finger's tip a hair past reach
    traj = solve(paper_problem, kf, method)
    # within the rounding of the file, every key frame is met
    assert traj.result.keyframe_error_mm <= 10 ** (-decimals)
    assert traj.result.bound_violation_deg == 0.0


def test_tip_past_the_tolerance_is_a_clear_error(paper_problem):
    kf = stretched_tips(paper_problem, 6)
    tips = kf["index"].tip_mm.copy()
    d = paper_problem.hand["index"].mcp_position_mm(np.radians(45.0))
    tips[0] = d + (tips[0] - d) * (1 + 5 * REACH_TOLERANCE)
    bad = replace(kf, fingers={"index": replace(kf["index"], tip_mm=tips)})
    with pytest.raises(InputError, match="mm beyond the finger's reach") as err:
        solve(paper_problem, bad, "ocp")
    assert "0.000 mm" not in str(err.value)  # the distance in significant figures
    assert "line" not in str(err.value) and "t=0 s" in str(err.value)


# ----------------------------------------------------------------------------- input warnings
def test_cmc_column_overridden_warns(paper_problem, paper_keyframes):
    a = paper_keyframes["index"].angles_deg.copy()
    a[:, 0] = 30.0
    kf = replace(
        paper_keyframes, fingers={"index": replace(paper_keyframes["index"], angles_deg=a)}
    )
    with pytest.warns(InputWarning, match="cmc_deg .* overridden by the problem's fixed cmc = 45"):
        solve(paper_problem, kf, "joint-linear")


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"fps": 5.0}, "below the key-frame rate"),
        ({"fps": 0.5}, "fewer than two output frames"),
        ({"end_s": 1.5}, "past the last key frame"),
    ],
)
def test_output_grid_warnings(paper_problem, paper_keyframes, change, needle):
    with pytest.warns(InputWarning, match=needle):
        traj = solve(replace(paper_problem, **change), paper_keyframes, "joint-linear")
    if "end_s" in change:  # frames after the last key frame hold its pose
        q = traj.fingers["index"].q_rad
        t = traj.fingers["index"].time_s
        last = paper_keyframes["index"].angles_rad({"cmc": 45.0})[-1]
        np.testing.assert_allclose(q[t > 0.96], np.tile(last, ((t > 0.96).sum(), 1)))


def test_builtin_problems_equal_the_shipped_files():
    from conftest import FULL_HAND

    from ocp_hand.sources import load_keyframes
    from ocp_hand.synth import builtin_problem

    problems = FULL_HAND.parent
    for path in (PAPER, FULL_HAND, problems / "full_hand_3d_power_grasp.toml",
                 problems / "handrail_power_grasp_3d.toml"):  # fmt: skip
        shipped = load_problem(path)
        built, kf = builtin_problem(shipped.name)
        assert built.hand == shipped.hand and built.fps == shipped.fps
        assert built.description == shipped.description
        assert built.objects == shipped.objects and built.contacts == shipped.contacts
        files = load_keyframes(shipped)
        for f in shipped.hand.names:
            np.testing.assert_allclose(kf[f].angles_deg, files[f].angles_deg, atol=1e-6)
            np.testing.assert_allclose(kf[f].time_s, files[f].time_s, atol=1e-9)


def test_key_frames_written_read_back_the_same(tmp_path, paper_keyframes):
    """The public reader reads what the writer wrote, CSV and JSON, to the last digit."""
    from ocp_hand.keyframes import write_keyframes

    for suffix in (".csv", ".json"):
        path = tmp_path / f"kf{suffix}"
        write_keyframes(paper_keyframes, path)
        back = read_keyframes(path)
        for name, f in paper_keyframes.fingers.items():
            np.testing.assert_array_equal(back[name].time_s, f.time_s)
            np.testing.assert_allclose(back[name].angles_deg, f.angles_deg, rtol=0, atol=1e-9)
