"""Every bad input: exit status 2, one line on stderr naming what is wrong, no output file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from conftest import PAPER

GOOD = "time_s,finger,mcp_deg,pip_deg,dip_deg\n0.0,index,0,0,0\n0.08,index,10,10,10\n"

BAD_KEYFRAMES = {
    "missing file": (None, "does not exist"),
    "empty file": ("", "is empty"),
    "binary garbage": (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", "binary"),
    "not utf-8": (b"time_s,finger\n\xff\xfe\xfa,index\n", "not UTF-8"),
    "missing column": (
        "time_s,finger,mcp_deg,pip_deg\n0,index,0,0\n0.1,index,1,1\n",
        "missing column 'dip_deg'",
    ),
    "misspelt column": (
        "time_s,finger,mcp_deg,pip_deg,dip_dge\n0,index,0,0,0\n",
        "unknown column 'dip_dge'",
    ),
    "non-numeric": (GOOD.replace("10,10,10", "10,ten,10"), "line 3, column pip_deg"),
    "nan": (GOOD.replace("10,10,10", "10,nan,10"), "not finite"),
    "inf": (GOOD.replace("0.08,", "inf,"), "not finite"),
    "unknown finger": (GOOD.replace("0.08,index", "0.08,pinky"), "unknown finger 'pinky'"),
    "one key frame": ("time_s,finger,mcp_deg,pip_deg,dip_deg\n0.0,index,0,0,0\n", "at least 2"),
    "duplicated time": (GOOD + "0.08,index,11,11,11\n", "repeats"),
    "time goes back": (GOOD + "0.04,index,11,11,11\n", "goes back"),
    "out of bounds": (GOOD.replace("10,10,10", "10,10,99"), "dip_deg = 99 outside bounds [0, 80]"),
    "header only": ("time_s,finger,mcp_deg,pip_deg,dip_deg\n", "header only"),
    "ragged row": (GOOD + "0.16,index,1,1\n", "fields"),
    "bad json": ('{"fingers": {"index": {"time_s": [0, 1], "mcp_deg": [0]}}}', "as long as"),
}


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ocp_hand.cli", *args], capture_output=True, text=True, timeout=120
    )


def assert_clean_failure(proc: subprocess.CompletedProcess[str], needle: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert needle in lines[0], lines[0]


@pytest.mark.parametrize("case", list(BAD_KEYFRAMES))
def test_bad_keyframes(tmp_path: Path, case: str):
    content, needle = BAD_KEYFRAMES[case]
    kf = tmp_path / ("kf.json" if case == "bad json" else "kf.csv")
    if content is not None:
        kf.write_bytes(content if isinstance(content, bytes) else content.encode())
    out = tmp_path / "out.csv"
    proc = run_cli("solve", str(PAPER), "--keyframes", str(kf), "-o", str(out))
    assert_clean_failure(proc, needle)
    assert str(kf.name) in proc.stderr
    assert not out.exists()
    assert not list(tmp_path.glob(".out.csv*"))  # no temporary left behind


def test_existing_output_survives_a_failure(tmp_path: Path):
    out = tmp_path / "out.csv"
    out.write_text("precious\n")
    kf = tmp_path / "kf.csv"
    kf.write_text(GOOD.replace("10,10,10", "10,ten,10"))
    proc = run_cli("solve", str(PAPER), "--keyframes", str(kf), "-o", str(out))
    assert proc.returncode == 2
    assert out.read_text() == "precious\n"


def test_clip_clips_and_warns(tmp_path: Path):
    kf = tmp_path / "kf.csv"
    kf.write_text(GOOD.replace("10,10,10", "70,10,99"))
    out = tmp_path / "out.csv"
    proc = run_cli("solve", str(PAPER), "--keyframes", str(kf), "--clip", "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "mcp_deg = 70 outside bounds [0, 60] -> 60" in proc.stderr
    assert "dip_deg = 99 outside bounds [0, 80] -> 80" in proc.stderr
    assert out.exists()


BAD_PROBLEMS = {
    "unknown key": ("[hand]\nfingers=['index']\ncolour='red'\n", "unknown key 'hand.colour'"),
    "wrong type": ("[hand]\nfingers=['index']\n[output]\nfps='fast'\n", "key output.fps"),
    "bad value": ("[hand]\nfingers=['index']\n[output]\nfps=-3\n", "must be > 0"),
    "bad finger": ("[hand]\nfingers=['pinky']\n", "unknown finger 'pinky'"),
    "bad bounds": ("[hand]\nfingers=['index']\n[bounds_deg]\nmcp=[10, 0]\n", "bounds_deg.mcp"),
    "not toml": ("[hand\nfingers=", "not valid TOML"),
    "no hand": ("name='x'\n", "missing table [hand]"),
}


@pytest.mark.parametrize("case", list(BAD_PROBLEMS))
def test_bad_problem(tmp_path: Path, case: str):
    text, needle = BAD_PROBLEMS[case]
    prob = tmp_path / "p.toml"
    prob.write_text(text)
    out = tmp_path / "out.csv"
    proc = run_cli("solve", str(prob), "--keyframes", str(PAPER), "-o", str(out))
    assert_clean_failure(proc, needle)
    assert not out.exists()


def test_unknown_method_lists_known(tmp_path: Path):
    proc = run_cli("solve", str(PAPER), "--method", "magic", "-o", str(tmp_path / "o.csv"))
    assert_clean_failure(proc, "known:")
    assert "joint-linear" in proc.stderr


def test_bad_output_suffix(tmp_path: Path):
    proc = run_cli("solve", str(PAPER), "-o", str(tmp_path / "o.xlsx"))
    assert_clean_failure(proc, "unknown output format")
