"""Every error a user can cause: one line on stderr, exit 2 (3 under --strict), no traceback,
no partial file, an existing output untouched. In-process through ``main``, except one
subprocess test that the installed console script prints no traceback."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import PAPER, ROOT
from helpers import assert_one_line, run

from ocp_hand import _io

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
    "tip far beyond reach": (
        "time_s,finger,tip_x_mm,tip_y_mm\n0,index,0,180\n0.08,index,300,300\n",
        "beyond the finger's reach",
    ),
}


def no_temporaries(directory: Path) -> bool:
    return not [p for p in directory.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("case", list(BAD_KEYFRAMES))
def test_bad_keyframes(tmp_path: Path, capsys, case: str):
    content, needle = BAD_KEYFRAMES[case]
    kf = tmp_path / ("kf.json" if case == "bad json" else "kf.csv")
    if content is not None:
        kf.write_bytes(content if isinstance(content, bytes) else content.encode())
    out = tmp_path / "out.csv"
    status, err, _ = run(capsys, "solve", str(PAPER), "--keyframes", str(kf), "-o", str(out))
    assert_one_line(status, err, needle)
    assert kf.name in err[0]
    assert not out.exists()
    assert no_temporaries(tmp_path)


def test_existing_output_survives_a_failure(tmp_path: Path, capsys):
    out = tmp_path / "out.csv"
    out.write_text("precious\n")
    kf = tmp_path / "kf.csv"
    kf.write_text(GOOD.replace("10,10,10", "10,ten,10"))
    status, _, _ = run(capsys, "solve", str(PAPER), "--keyframes", str(kf), "-o", str(out))
    assert status == 2
    assert out.read_text() == "precious\n"


def test_clip_clips_and_warns(tmp_path: Path, capsys):
    kf = tmp_path / "kf.csv"
    kf.write_text(GOOD.replace("10,10,10", "70,10,99"))
    out = tmp_path / "out.csv"
    status, err, _ = run(
        capsys, "solve", str(PAPER), "--keyframes", str(kf), "--clip", "-o", str(out)
    )
    assert status == 0, err
    text = "\n".join(err)
    assert "mcp_deg = 70 outside bounds [0, 60] -> 60" in text
    assert "dip_deg = 99 outside bounds [0, 80] -> 80" in text
    assert out.exists()


BAD_PROBLEMS = {
    "unknown key": ("[hand]\nfingers=['index']\ncolour='red'\n", "unknown key 'hand.colour'"),
    "wrong type": ("[hand]\nfingers=['index']\n[output]\nfps='fast'\n", "key output.fps"),
    "bad value": ("[hand]\nfingers=['index']\n[output]\nfps=-3\n", "must be > 0"),
    "bad finger": ("[hand]\nfingers=['pinky']\n", "unknown finger 'pinky'"),
    "bad bounds": ("[hand]\nfingers=['index']\n[bounds_deg]\nmcp=[10, 0]\n", "bounds_deg.mcp"),
    "not toml": ("[hand\nfingers=", "not valid TOML"),
    "no hand": ("name='x'\n", "missing table [hand]"),
    "unknown ocp key": (
        "[hand]\nfingers=['index']\n[ocp]\nw_smooth=1\n",
        "key ocp: unknown option",
    ),
    "ocp wrong type": ("[hand]\nfingers=['index']\n[ocp]\nw_jerk='big'\n", "key ocp.w_jerk"),
    "ocp bad choice": (
        "[hand]\nfingers=['index']\n[ocp]\nkeyframe_mode='tips'\n",
        "key ocp.keyframe_mode: unknown keyframe_mode 'tips'",
    ),
    "ik negative": ("[hand]\nfingers=['index']\n[ik]\nregularise=-1\n", "key ik.regularise"),
    "ocp interpolation": (
        "[hand]\nfingers=['index']\n[ocp]\ninterpolation='pchp'\n",
        "key ocp.interpolation: unknown interpolation 'pchp'",
    ),
    "default method": (
        "[hand]\nfingers=['index']\n[methods]\ndefault='opc'\n",
        "key methods.default: unknown method 'opc'; did you mean 'ocp'",
    ),
}


@pytest.mark.parametrize("case", list(BAD_PROBLEMS))
def test_bad_problem(tmp_path: Path, capsys, case: str):
    text, needle = BAD_PROBLEMS[case]
    prob = tmp_path / "p.toml"
    prob.write_text(text)
    out = tmp_path / "out.csv"
    kf = ROOT / "data" / "paper_grasp_keyframes.csv"
    status, err, _ = run(capsys, "solve", str(prob), "--keyframes", str(kf), "-o", str(out))
    assert_one_line(status, err, needle)
    assert not out.exists()


def test_a_fingers_own_bad_bounds_name_the_key_once(tmp_path: Path, capsys):
    """A finger's own bound table: the file and the key, said once (not wrapped again as a
    [hand] error)."""
    prob = tmp_path / "p.toml"
    prob.write_text("[hand]\nfingers=['index']\n[bounds_deg.index]\nmcp=[10]\n")
    out = tmp_path / "out.csv"
    kf = ROOT / "data" / "paper_grasp_keyframes.csv"
    status, err, _ = run(capsys, "solve", str(prob), "--keyframes", str(kf), "-o", str(out))
    assert_one_line(status, err, f"{prob}: key bounds_deg.index.mcp: expected [low, high]")
    assert err[0].count(str(prob)) == 1 and "[hand]" not in err[0]
    assert not out.exists()


def test_unknown_method_suggests_the_closest(tmp_path: Path, capsys):
    status, err, _ = run(
        capsys, "solve", str(PAPER), "--method", "linear+sdd", "-o", str(tmp_path / "o.csv")
    )
    assert_one_line(status, err, "did you mean 'linear+sd'")
    assert len(err[0]) < 200  # not a list of a hundred names


def test_bad_output_suffix(tmp_path: Path, capsys):
    status, err, _ = run(capsys, "solve", str(PAPER), "-o", str(tmp_path / "o.xlsx"))
    assert_one_line(status, err, "unknown output format '.xlsx'")


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--ik-start", "zero", "--method", "ocp"], "method 'ocp' (ocp family) does not take it"),
        (["--option", "w_jerk=2", "--method", "linear+sd"], "'w_jerk': method 'linear+sd'"),
        (["--option", "start=zero", "--method", "joint-linear"], "its options: none"),
        (["--option", "w_jerk=-1", "--method", "ocp"], "option w_jerk: must be >= 0"),
        (["--option", "nonsense"], "expected KEY=VALUE"),
        (["--ik-start", "far", "--method", "linear+sd"], "unknown start 'far'"),
    ],
)
def test_option_the_method_does_not_take(tmp_path: Path, capsys, argv, needle):
    out = tmp_path / "o.csv"
    status, err, _ = run(capsys, "solve", str(PAPER), *argv, "-o", str(out))
    assert_one_line(status, err, needle)
    assert not out.exists()


def test_option_reaches_the_method(tmp_path: Path, capsys):
    out = tmp_path / "o.json"
    argv = ["solve", str(PAPER), "--method", "ocp", "-O", "keyframe_mode='joint'", "-o", str(out)]
    status, err, _ = run(capsys, *argv)
    assert status == 0, err
    import json

    assert json.loads(out.read_text())["result"]["details"]["options"]["keyframe_mode"] == "joint"


# ----------------------------------------------------------------------------- OS failures
def test_output_directory_missing(tmp_path: Path, capsys):
    out = tmp_path / "nowhere" / "o.csv"
    status, err, _ = run(capsys, "solve", str(PAPER), "--method", "joint-linear", "-o", str(out))
    assert_one_line(status, err, "does not exist")


def test_output_under_a_file(tmp_path: Path, capsys):
    (tmp_path / "file").write_text("x")
    out = tmp_path / "file" / "o.csv"
    status, err, _ = run(capsys, "solve", str(PAPER), "--method", "joint-linear", "-o", str(out))
    assert_one_line(status, err, "is not a directory")


def test_output_is_a_directory(tmp_path: Path, capsys):
    (tmp_path / "o.csv").mkdir()
    status, err, _ = run(
        capsys, "solve", str(PAPER), "--method", "joint-linear", "-o", str(tmp_path / "o.csv")
    )
    assert_one_line(status, err, "is a directory")


@pytest.mark.parametrize(
    ("code", "reason", "stage"),
    [
        (errno.EACCES, "permission denied", "create"),
        (errno.EROFS, "read-only file system", "create"),
        (errno.ENOSPC, "no space left on device", "write"),
        (errno.EDQUOT, "disk quota exceeded", "write"),
    ],
)
def test_write_failures(tmp_path: Path, capsys, monkeypatch, code, reason, stage):
    """The OS refusing the temporary file, or the disk filling while writing (root ignores
    permission bits, so the failures are injected where the OS would raise them)."""
    out = tmp_path / "o.csv"
    out.write_text("precious\n")

    def refuse(*args, **kwargs):
        raise OSError(code, os.strerror(code))

    if stage == "create":
        monkeypatch.setattr(_io.tempfile, "mkstemp", refuse)
    else:
        monkeypatch.setattr(_io, "_write_all", refuse)
    status, err, _ = run(capsys, "solve", str(PAPER), "--method", "joint-linear", "-o", str(out))
    assert_one_line(status, err, f"{out}: cannot write: {reason}")
    assert out.read_text() == "precious\n"
    assert no_temporaries(tmp_path)


def test_unreadable_input(tmp_path: Path, capsys, monkeypatch):
    real = Path.read_bytes

    def denied(self):
        if self.name == "paper_single_finger.toml":
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return real(self)

    monkeypatch.setattr(Path, "read_bytes", denied)
    status, err, _ = run(capsys, "solve", str(PAPER), "-o", str(tmp_path / "o.csv"))
    assert_one_line(status, err, "cannot read problem file: permission denied")


def test_interrupt_is_one_line(tmp_path: Path, capsys, monkeypatch):
    from ocp_hand.cli import solve as cli_solve

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_solve, "solve", interrupted)
    out = tmp_path / "o.csv"
    status, err, _ = run(capsys, "solve", str(PAPER), "-o", str(out))
    assert status == 130 and err == ["ocp-hand: interrupted"]
    assert not out.exists()


# ----------------------------------------------------------------------------- one real process
def _script() -> list[str]:
    exe = shutil.which("ocp-hand")
    return [exe] if exe else [sys.executable, "-c", "from ocp_hand.cli import run; run()"]


@pytest.mark.slow
def test_console_script_no_traceback_and_closed_stdout(tmp_path: Path):
    """The installed script, from outside the checkout: a bad input is one line; a reader
    that closes the pipe early gets a quiet exit, as with Unix tools."""
    proc = subprocess.run(
        [*_script(), "solve", str(tmp_path / "missing.toml"), "-o", "o.csv"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"ocp-hand: error: {tmp_path / 'missing.toml'}: problem file does not exist"
    ]
    p = subprocess.Popen(
        [*_script(), "methods"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path
    )
    assert p.stdout is not None and p.stderr is not None
    p.stdout.close()  # the reader goes away before the first line, like `| head -0`
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 141
    assert err == ""
    report = subprocess.run(
        [*_script(), "report", str(PAPER), "--methods", "joint-linear"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert report.returncode == 0, report.stderr
    assert (tmp_path / "paper_single_finger" / "report.md").exists()
