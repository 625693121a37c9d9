"""``ocp-hand glove``: simulator -> log -> key frames -> every solve method; calibration from
the command line; python-can's and cantools' own tools on our files; bad input one line, exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest
from conftest import PAPER, ROOT
from helpers import LAB_DBC, LAB_MAP, POSES, assert_one_line, held_poses_motion, run

from ocp_hand import methods
from ocp_hand.errors import InputError
from ocp_hand.glove.layout import load_layout
from ocp_hand.glove.simulate import GloveSimulator
from ocp_hand.keyframes import read_keyframes
from ocp_hand.problem import load_problem

POWER = ROOT / "data" / "full_hand_power_grasp_keyframes.csv"
FAULTS = ["--drop", "0.05", "--corrupt", "0.02", "--duplicate", "0.01", "--reorder", "0.01"]


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    """Five key frames of the paper's grasp (a CSV) and the simulator's BLF log of them."""
    d = tmp_path_factory.mktemp("glove")
    src = d / "short.csv"
    lines = PAPER.parent.joinpath("../data/paper_grasp_keyframes.csv").read_text().splitlines()
    src.write_text("\n".join([ln for ln in lines if not ln.startswith("#")][:6]) + "\n")
    assert main_ok("glove", "simulate", str(src), "-o", str(d / "short.blf"))
    return src, d / "short.blf"


@pytest.fixture(scope="module")
def short_keyframes(short_log):
    """The five key frames, and the same through the simulator and its log."""
    src, blf = short_log
    out = blf.with_name("kf.csv")
    assert main_ok("glove", "keyframes", str(blf), "-o", str(out))
    return read_keyframes(src), read_keyframes(out)


def main_ok(*argv: str) -> bool:
    from ocp_hand.cli import main

    return main(list(argv)) == 0


def solve_or_refusal(problem, kf, method):
    # a short iteration cap: this checks the glove's key frames are accepted, not accuracy
    options = {"max_iter": 100} if "+" in method else None
    try:
        return methods.solve(problem, kf, method, options=options)
    except InputError as exc:
        return str(exc).split(":")[-1]


@pytest.mark.parametrize("method", methods.REGISTRY.names())
@pytest.mark.slow
def test_glove_keyframes_work_with_every_method(short_keyframes, paper_problem, method):
    source, glove = short_keyframes
    assert len(glove["index"]) == 5
    a = solve_or_refusal(paper_problem, source, method)
    b = solve_or_refusal(paper_problem, glove, method)
    # a method refuses the glove's key frames exactly when it refuses the source's
    # (newton-forward needs equidistant nodes), and otherwise gives a finite trajectory
    assert type(a) is type(b), (a, b)
    if not isinstance(b, str):
        assert np.all(np.isfinite(b.fingers["index"].q_rad))


def test_simulator_and_decoder_summaries_agree(tmp_path, capsys):
    log, sim_json, kf_json = tmp_path / "f.log", tmp_path / "sim.json", tmp_path / "kf.json"
    status, err, out = run(
        capsys,
        "glove",
        "simulate",
        str(POWER),
        "-o",
        str(log),
        *FAULTS,
        "--outage",
        "0.3:0.2",
        "--error-frames",
        "0.01",
        "--seed",
        "11",
        "--summary-json",
        str(sim_json),
    )
    assert status == 0, err
    status, err, out = run(
        capsys,
        "glove",
        "keyframes",
        str(log),
        "-o",
        str(tmp_path / "kf.csv"),
        "--summary-json",
        str(kf_json),
    )
    assert status == 0, err
    sim, dec = json.loads(sim_json.read_text()), json.loads(kf_json.read_text())
    exp = sim["expected_decoder"]
    assert dec["dropped"]["crc"] == exp["crc"] > 0
    assert dec["dropped"]["duplicate"] == exp["duplicate"] > 0
    assert dec["dropped"]["error_frame"] == exp["error_frame"]
    assert dec["reordered"] == exp["reordered"]
    assert dec["lost"] == exp["lost"] and dec["decoded"] == exp["decoded"]
    assert dec["received"] == sim["sent"]
    assert len(dec["stale_spans"]) >= 5  # every finger during the outage
    assert "lost" in out


@pytest.mark.slow
def test_problem_can_name_a_can_log(tmp_path, capsys):
    log = tmp_path / "session.asc"
    assert main_ok("glove", "simulate", str(PAPER), "-o", str(log))
    problem = tmp_path / "glove.toml"
    text = PAPER.read_text()
    start = text.index("[keyframes]")
    end = text.index("[", start + 1)
    problem.write_text(
        text[:start] + '[keyframes]\ncan_log = "session.asc"\nperiod_s = 0.08\n\n' + text[end:]
    )
    assert load_problem(problem).can_log["log"] == log
    status, err, out = run(capsys, "solve", str(problem), "-o", str(tmp_path / "t.csv"))
    assert status == 0, err
    assert "optimised" in out


@pytest.mark.slow
def test_calibrate_from_the_command_line(tmp_path, capsys):
    layout = load_layout()
    distort = {("index", "mcp"): (1.25, -7.5), ("index", "pip"): (0.8, 3.0)}
    sim = GloveSimulator(layout, held_poses_motion(), distort=distort, serial=9, start_s=1.0)
    log = tmp_path / "poses.blf"
    with can.Logger(log) as w:
        for m in sim.frames():
            w.on_message_received(m)
    poses = tmp_path / "poses.toml"
    poses.write_text(POSES)
    cal = tmp_path / "cal.toml"
    status, err, out = run(
        capsys, "glove", "calibrate", str(log), "--poses", str(poses), "-o", str(cal)
    )
    assert status == 0, err
    assert "index mcp: gain 1.25" in out
    status, err, out = run(
        capsys,
        "glove",
        "keyframes",
        str(log),
        "-o",
        str(tmp_path / "k.csv"),
        "--calibration",
        str(cal),
    )
    assert status == 0, err
    kf = read_keyframes(tmp_path / "k.csv")
    t = kf["index"].time_s
    fist = (t >= 2.2) & (t <= 2.8)
    assert np.abs(kf["index"].angles_deg[fist, 1] - 85.0).max() < 0.02
    # the same calibration on a glove with another serial number is refused
    other = tmp_path / "other.blf"
    with can.Logger(other) as w:
        for m in GloveSimulator(layout, held_poses_motion(), serial=10, start_s=1.0).frames():
            w.on_message_received(m)
    status, err, _ = run(
        capsys,
        "glove",
        "keyframes",
        str(other),
        "-o",
        str(tmp_path / "k2.csv"),
        "--calibration",
        str(cal),
    )
    assert_one_line(status, err, "serial 9")
    assert not (tmp_path / "k2.csv").exists()


def test_lab_dbc_from_the_command_line(tmp_path, capsys):
    (tmp_path / "lab.dbc").write_text(LAB_DBC)
    (tmp_path / "lab.toml").write_text(LAB_MAP)
    lab = ["--dbc", str(tmp_path / "lab.dbc"), "--map", str(tmp_path / "lab.toml")]
    log = tmp_path / "lab.log"
    assert main_ok("glove", "simulate", str(POWER), "-o", str(log), "--rate", "50", *lab)
    status, err, _out = run(
        capsys, "glove", "keyframes", str(log), "-o", str(tmp_path / "k.csv"), *lab
    )
    assert status == 0, err
    assert read_keyframes(tmp_path / "k.csv").names == ("index", "middle")


@pytest.mark.slow
def test_cantools_decodes_a_simulated_candump_log(tmp_path):
    log = tmp_path / "sim.log"
    assert main_ok("glove", "simulate", str(PAPER), "-o", str(log))
    out = subprocess.run(
        [sys.executable, "-m", "cantools", "decode", str(ROOT / "data" / "glove.dbc")],
        input=log.read_text(),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "Glove_Index_A(" in out and "Sequence: 96" in out and "Glove_Status(" in out
    assert "Unknown" not in out


@pytest.mark.slow
def test_can_logconvert_round_trips_our_blf_through_asc(tmp_path):
    blf = tmp_path / "a.blf"
    assert main_ok("glove", "simulate", str(POWER), "-o", str(blf), *FAULTS, "--seed", "2")
    for src, dst in ((blf, tmp_path / "b.asc"), (tmp_path / "b.asc", tmp_path / "c.blf")):
        subprocess.run(
            [sys.executable, "-m", "can.logconvert", str(src), str(dst)],
            check=True,
            capture_output=True,
        )
    a, c = list(can.LogReader(blf)), list(can.LogReader(tmp_path / "c.blf"))
    assert len(a) == len(c) > 0
    for x, y in zip(a, c, strict=True):
        assert (x.arbitration_id, bytes(x.data), x.is_error_frame) == (
            y.arbitration_id,
            bytes(y.data),
            y.is_error_frame,
        )
        # ASC keeps microseconds relative to its start
        assert (x.timestamp - a[0].timestamp) == pytest.approx(
            y.timestamp - c[0].timestamp, abs=2e-6
        )


# -- bad input: one line, exit 2 ----------------------------------------------------------


def test_truncated_and_corrupted_logs(tmp_path, capsys):
    blf = tmp_path / "good.blf"
    assert main_ok("glove", "simulate", str(POWER), "-o", str(blf))
    data = blf.read_bytes()
    cases = {
        "cut.blf": data[: len(data) // 2],
        "garbage.blf": b"LOGG" + bytes(range(256)) * 4,
        "notblf.blf": b"hello, not a log\n" * 10,
        "bad.asc": b"date Sat Dec 12 16:20:54.977 2026\nbase hex  timestamps absolute\n"
        b" 0.000 1  102  Rx   d 8 zz zz\n",
    }
    for name, content in cases.items():
        p = tmp_path / name
        p.write_bytes(content)
        out = tmp_path / f"{name}.csv"
        status, err, _ = run(capsys, "glove", "keyframes", str(p), "-o", str(out))
        assert status == 2, (name, err)
        assert len(err) == 1 and name in err[0], (name, err)
        assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (
            ["glove", "record", "--interface", "no_such_bus", "--channel", "x", "-o", "r.blf"],
            "unknown CAN interface 'no_such_bus'",
        ),
        (
            [
                "glove",
                "record",
                "--interface",
                "socketcan",
                "--channel",
                "nosuchcan9",
                "-o",
                "r.blf",
            ],
            "cannot open CAN bus socketcan/nosuchcan9",
        ),
        (
            [
                "glove",
                "simulate",
                str(POWER),
                "--interface",
                "socketcan",
                "--channel",
                "nosuchcan8",
            ],
            "cannot open CAN bus socketcan/nosuchcan8",
        ),
        (["glove", "keyframes", "missing.blf", "-o", "k.csv"], "no such log file"),
        (["glove", "keyframes", "x.pdf", "-o", "k.csv"], "not a CAN log format"),
        (["glove", "simulate", str(POWER), "-o", "s.blf", "--drop", "1.5"], "probability"),
        (["glove", "simulate", str(POWER), "-o", "s.blf", "--outage", "5:1"], "must lie inside"),
        (["glove", "simulate", str(POWER), "-o", "s.blf", "--outage", "soon"], "START_S:LENGTH_S"),
        (["glove", "simulate", "cyberglove:1:scissors", "-o", "s.blf"], "cyberglove:SUBJECT"),
        (["glove", "simulate", str(POWER)], "give -o LOG or --interface"),
        (["glove", "keyframes", "-o", "k.csv"], "give a LOG"),
    ],
)
def test_bad_glove_arguments(tmp_path, capsys, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    status, err, _ = run(capsys, *argv)
    assert_one_line(status, err, needle)
    assert not any(tmp_path.iterdir())


def test_map_naming_a_message_the_dbc_lacks(tmp_path, capsys):
    (tmp_path / "lab.dbc").write_text(LAB_DBC.replace("HandFlex2", "OtherMessage"))
    (tmp_path / "lab.toml").write_text(LAB_MAP)
    status, err, _ = run(
        capsys,
        "glove",
        "keyframes",
        "x.blf",
        "-o",
        str(tmp_path / "k.csv"),
        "--dbc",
        str(tmp_path / "lab.dbc"),
        "--map",
        str(tmp_path / "lab.toml"),
    )
    assert_one_line(status, err, "unknown DBC message")
    assert "HandFlex2" in err[0]


def test_calibration_for_another_layout(tmp_path, capsys):
    (tmp_path / "lab.dbc").write_text(LAB_DBC)
    (tmp_path / "lab.toml").write_text(LAB_MAP)
    log = tmp_path / "own.blf"
    assert main_ok("glove", "simulate", str(POWER), "-o", str(log))
    poses = tmp_path / "p.toml"
    poses.write_text("[poses.flat]\nfrom_s = 0.0\nto_s = 0.1\nangles_deg = { mcp = 0.0 }\n")
    cal = tmp_path / "cal.toml"
    assert main_ok("glove", "calibrate", str(log), "--poses", str(poses), "-o", str(cal))
    capsys.readouterr()
    status, err, _ = run(
        capsys,
        "glove",
        "keyframes",
        str(log),
        "-o",
        str(tmp_path / "k.csv"),
        "--calibration",
        str(cal),
        "--dbc",
        str(tmp_path / "lab.dbc"),
        "--map",
        str(tmp_path / "lab.toml"),
    )
    assert_one_line(status, err, "made for glove layout 'ocp-hand reference glove'")


def test_existing_log_kept_when_simulate_fails(tmp_path, capsys):
    out = tmp_path / "s.blf"
    out.write_bytes(b"precious")
    status, _, _ = run(capsys, "glove", "simulate", str(tmp_path / "missing.csv"), "-o", str(out))
    assert status == 2 and out.read_bytes() == b"precious"
    assert [p.name for p in tmp_path.iterdir()] == ["s.blf"]


def test_record_refuses_an_unknown_suffix(tmp_path, capsys):
    status, err, _ = run(
        capsys,
        "glove",
        "record",
        "--interface",
        "virtual",
        "--channel",
        "t",
        "-o",
        str(tmp_path / "r.mf4"),
    )
    assert_one_line(status, err, "cannot write .mf4")
    assert Path(tmp_path).exists()


def test_record_keeps_an_existing_log(tmp_path, capsys):
    old = tmp_path / "session.blf"
    old.write_bytes(b"precious")
    status, err, _ = run(
        capsys, "glove", "record", "--interface", "virtual", "--channel", "keep", "-o", str(old)
    )
    assert_one_line(status, err, "exists")
    assert old.read_bytes() == b"precious"


def test_glove_keyframes_for_the_3d_hand_carry_the_abduction(short_log, short_keyframes, tmp_path):
    """``glove keyframes --hand 3d``: each finger's 3D joints, the glove's abduction signal
    as the MCP's abduction (the simulator sends 0), flexion as the planar key frames have
    it, the cmc left to the problem (NaN)."""
    _, planar = short_keyframes
    _, blf = short_log
    out = tmp_path / "kf3.csv"
    assert main_ok("glove", "keyframes", str(blf), "--hand", "3d", "-o", str(out))
    kf = read_keyframes(out)
    assert kf.three_d
    index = kf["index"]
    assert index.joints == ("cmc", "mcp_abd", "mcp", "pip", "dip")
    assert np.isnan(index.angles_deg[:, 0]).all()
    np.testing.assert_allclose(index.angles_deg[:, 1], 0.0, atol=0.05)
    np.testing.assert_allclose(
        index.angles_deg[:, 2:], planar["index"].angles_deg[:, 1:], atol=1e-9
    )
