"""What a new user meets in the first hour: every case of "A newcomer's first hour", and
one more case of each principle behind them.

* the first use of the compiled kernel is announced and never breaks a timeout;
* a target that is not a regular file is refused, a symlink is written through;
* a request is sized before it is solved, and refused with the estimate past a limit;
* every number a user types is range-checked up front;
* every output is valid in its format (strict JSON: no NaN);
* concurrent runs onto one output refuse, never mix;
* a bench block whose inputs are missing writes nothing; a missed target fails ``--check``;
* timings exclude start-up, or show it apart.
"""

from __future__ import annotations

import errno
import json
import os
import threading
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import FULL_HAND, PAPER, ROOT
from helpers import assert_one_line, run

from ocp_hand import _io, progress, sizing
from ocp_hand.cli import main
from ocp_hand.errors import InputError
from ocp_hand.ocp import warmup


def strict_json(path: Path) -> object:
    """The JSON document at ``path``, refusing NaN and infinities (what strict parsers do)."""

    def refuse(name: str) -> None:
        raise ValueError(f"{path}: {name} is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("traj") / "t.csv"
    assert main(["solve", str(PAPER), "--method", "joint-linear", "-o", str(out)]) == 0
    return out


def fifo(tmp_path: Path, name: str) -> Path:
    p = tmp_path / name
    os.mkfifo(p)
    return p


# ---------------------------------------------------------------- outputs that are not files
@pytest.mark.parametrize("fmt", ["bvh", "gif", "html"])
def test_export_to_a_fifo_is_refused_and_leaves_it(tmp_path, capsys, trajectory, fmt):
    """``export -o /dev/full`` (as root) replaced the device node with a regular file; a
    FIFO stands in for a file that is not regular."""
    target = fifo(tmp_path, f"out.{fmt}")
    status, err, _ = run(capsys, "export", str(trajectory), "--format", fmt, "-o", str(target))
    assert_one_line(status, err, f"{target}: cannot write: is a FIFO")
    assert target.is_fifo()


def test_solve_through_a_symlink_writes_its_target(tmp_path, capsys):
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real.name)
    assert main(["solve", str(PAPER), "--method", "joint-linear", "-o", str(link)]) == 0
    assert link.is_symlink() and link.resolve() == real.resolve()
    assert real.read_text().startswith("time_s,finger,")


@pytest.mark.slow
def test_export_through_a_symlink_writes_its_target(tmp_path, trajectory):
    """The principle on one more case: a GIF written through its link."""
    real = tmp_path / "real.gif"
    real.write_bytes(b"old")
    link = tmp_path / "link.gif"
    link.symlink_to(real)
    assert main(["export", str(trajectory), "--format", "gif", "-o", str(link)]) == 0
    assert link.is_symlink() and real.read_bytes()[:6] == b"GIF89a"


def test_glove_simulate_to_a_fifo_is_refused(tmp_path, capsys):
    """The principle on one more case: a CAN log."""
    target = fifo(tmp_path, "s.blf")
    status, err, _ = run(capsys, "glove", "simulate", str(PAPER), "-o", str(target))
    assert_one_line(status, err, "is a FIFO")
    assert target.is_fifo()


@pytest.mark.parametrize(
    "argv",
    [
        ["solve", str(PAPER), "--method", "joint-linear", "-o", "{d}"],
        ["export", "{t}", "--format", "bvh", "-o", "{d}"],
        ["export", "{t}", "--format", "gif", "-o", "{d}"],
    ],
)
def test_a_directory_as_output_says_so_and_names_it(tmp_path, capsys, trajectory, argv):
    """``-o DIR`` said "unknown output format '(none)'", and ``export -o DIR`` named a
    hidden ``.partial`` file."""
    d = tmp_path / "outdir"
    d.mkdir()
    filled = [a.format(d=d, t=trajectory) for a in argv]
    status, err, _ = run(capsys, *filled)
    assert_one_line(status, err, f"{d}: cannot write: is a directory")
    assert list(d.iterdir()) == []


@pytest.mark.parametrize("fmt", ["bvh", "gif", "gltf"])
def test_a_full_disk_during_export_names_the_file(tmp_path, capsys, monkeypatch, trajectory, fmt):
    """The disk filling while writing: one line naming the output (it said "?"), the old
    file untouched, no temporary left (the binary formats' own writers fail the same way)."""
    out = tmp_path / f"o.{'glb' if fmt == 'gltf' else fmt}"
    out.write_bytes(b"precious")

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    if fmt == "gif":
        from PIL import Image

        monkeypatch.setattr(Image.Image, "save", full)
    elif fmt == "gltf":
        import pygltflib

        monkeypatch.setattr(pygltflib.GLTF2, "save_binary", full)
    else:
        monkeypatch.setattr(_io, "_write_all", full)
    status, err, _ = run(capsys, "export", str(trajectory), "--format", fmt, "-o", str(out))
    assert_one_line(status, err, f"{out}: cannot write: no space left on device")
    assert out.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]


def test_a_full_disk_during_glove_simulate_names_the_log(tmp_path, capsys, monkeypatch):
    import can

    out = tmp_path / "s.blf"

    def full(self, msg):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(can.BLFWriter, "on_message_received", full)
    status, err, _ = run(capsys, "glove", "simulate", str(PAPER), "-o", str(out))
    assert_one_line(status, err, f"{out}: cannot write: no space left on device")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- requests sized first
@pytest.mark.parametrize(
    ("argv", "keyframes", "needle"),
    [
        (["--fps", "1e9"], None, "960,000,001 output rows"),
        ([], "0,index,0,0,0\n1e6,index,10,10,10\n", "24,000,001 output rows"),
        (["--max-rows", "10"], None, "past the limit of 10"),
    ],
)
def test_a_request_too_large_is_refused_with_its_size(tmp_path, capsys, argv, keyframes, needle):
    """Two key frames 1e6 s apart, or fps = 1e9, ran until the kernel killed the process for
    memory; now the rows are counted first. One more case: ``--max-rows``."""
    extra = []
    if keyframes is not None:
        kf = tmp_path / "kf.csv"
        kf.write_text("time_s,finger,mcp_deg,pip_deg,dip_deg\n" + keyframes)
        extra = ["--keyframes", str(kf)]
    out = tmp_path / "o.csv"
    status, err, _ = run(capsys, "solve", str(PAPER), *extra, *argv, "-o", str(out))
    assert_one_line(status, err, needle)
    assert "GB of memory" in err[0] and not out.exists()


def test_a_request_past_the_free_memory_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sizing, "available_memory", lambda: 10_000_000)  # 10 MB free
    out = tmp_path / "o.csv"
    status, err, _ = run(capsys, "solve", str(PAPER), "--fps", "2000", "-o", str(out))
    assert_one_line(status, err, "more than this machine has free (0.01 GB)")


def test_key_frames_in_milliseconds_get_a_hint(tmp_path, capsys):
    """Key frames in milliseconds were taken as seconds without a hint."""
    kf = tmp_path / "ms.csv"
    rows = "".join(f"{80 * k},index,{2 * k},{3 * k},{2 * k}\n" for k in range(6))
    kf.write_text("time_s,finger,mcp_deg,pip_deg,dip_deg\n" + rows)
    status, err, _ = run(
        capsys, "solve", str(PAPER), "--keyframes", str(kf), "--method", "joint-linear",
        "-o", str(tmp_path / "o.csv"),
    )  # fmt: skip
    assert status == 0
    assert any("80 s apart: are their times in milliseconds?" in e for e in err), err


@pytest.mark.slow
def test_a_long_clip_shows_its_progress(tmp_path):
    """1e6 key frames ran with no progress shown: the windows of a long clip report."""
    from ocp_hand import solve
    from ocp_hand.problem import load_problem
    from ocp_hand.sources import load_keyframes
    from ocp_hand.synth import grasp_stream

    problem = load_problem(FULL_HAND)
    stream = grasp_stream(load_keyframes(problem), problem.hand, np.random.default_rng(0), 30.0)
    seen: list[tuple[str, int, int]] = []
    with progress.reporting(lambda task, done, total: seen.append((task, done, total))):
        solve(problem, stream, "ocp", sample_at="keyframes")
    windows = [s for s in seen if "windows of a long clip" in s[0]]
    assert windows and windows[-1][1] == windows[-1][2] - 1 and windows[-1][2] >= 2


def test_stderr_progress_writes_lines_once_work_is_long():
    import io

    out = io.StringIO()
    shown = progress.StderrProgress(after_s=0.0, every_s=0.0, stream=out)
    shown("a task", 1, 3)
    shown("a task", 2, 3)
    assert out.getvalue().splitlines()[-1].startswith("ocp-hand: a task: 2 of 3")


# ---------------------------------------------------------------- numbers range-checked
@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["solve", str(PAPER), "--fps=inf", "-o", "x.csv"], "--fps: must be a finite number > 0"),
        (["glove", "simulate", str(PAPER), "--rate", "1000000", "-o", "x.blf"], "--rate: must"),
        (["rig", "simulate", "--interface", "virtual", "--channel", "x", "--time-constant", "0"],
         "--time-constant: must be a finite number > 0"),
        (["live", str(PAPER), "--demo", "--duration", "-1"], "--duration: must"),
        (["glove", "simulate", str(PAPER), "--drop", "nan", "-o", "x.blf"], "--drop: must be a"),
        (["live", str(PAPER), "--demo", "--window", "1"], "--window: must be a whole number >= 2"),
        (["batch", str(PAPER), "x", "-o", "o", "--workers", "2.5"], "--workers: must be a whole"),
    ],
)  # fmt: skip
def test_every_number_is_range_checked_up_front(tmp_path, capsys, monkeypatch, argv, needle):
    """``--fps=inf`` (OverflowError), ``--rate 1000000`` (OverflowError),
    ``--time-constant 0`` (ZeroDivisionError in a thread, exit 0), ``live --duration -1``
    (ran, exit 0); and more cases of the principle: NaN, a window of 1, a fraction of a
    worker."""
    monkeypatch.chdir(tmp_path)
    status, err, _ = run(capsys, *argv)
    assert_one_line(status, err, needle)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- inputs named, no traceback
@pytest.mark.parametrize("fmt", ["bvh", "gif", "html"])
def test_a_trajectory_holding_nan_is_refused_by_every_export(tmp_path, capsys, trajectory, fmt):
    """GIF raised a traceback, BVH and HTML wrote ``nan`` and exited 0."""
    bad = tmp_path / "nan.csv"
    lines = trajectory.read_text().splitlines()
    cells = lines[2].split(",")
    cells[3] = "nan"
    lines[2] = ",".join(cells)
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / f"o.{fmt}"
    status, err, _ = run(capsys, "export", str(bad), "--format", fmt, "-o", str(out))
    assert_one_line(status, err, f"{bad}: row 3: mcp_deg is not a finite number")
    assert not out.exists()


def test_key_frames_of_a_finger_the_problem_lacks_name_the_file(tmp_path, capsys):
    kf = tmp_path / "two.csv"
    kf.write_text(
        "time_s,finger,mcp_deg,pip_deg,dip_deg\n0,index,0,0,0\n0.1,index,9,9,9\n"
        "0,middle,0,0,0\n0.1,middle,9,9,9\n"
    )
    out = tmp_path / "o.csv"
    status, err, _ = run(capsys, "solve", str(PAPER), "--keyframes", str(kf), "-o", str(out))
    assert_one_line(status, err, f"{kf}: key frames for finger 'middle', which the problem")


def test_a_demo_source_for_another_finger_is_one_line(tmp_path, capsys):
    """``live --demo --demo-source`` with another finger's key frames raised KeyError."""
    kf = tmp_path / "middle.csv"
    kf.write_text("time_s,finger,mcp_deg,pip_deg,dip_deg\n0,middle,0,0,0\n0.1,middle,9,9,9\n")
    status, err, _ = run(capsys, "live", str(PAPER), "--demo", "--demo-source", str(kf))
    assert_one_line(status, err, f"{kf}: no glove motion for finger 'index'")


@pytest.mark.parametrize(
    "argv",
    [
        ["live", str(PAPER), "--demo", "--demo-joint-stops", "little.pip@0.2"],
        ["rig", "simulate", "--interface", "virtual", "--channel", "fh", "--problem", str(PAPER),
         "--joint-stops", "little.pip@0.2"],
    ],
)  # fmt: skip
def test_a_joint_stop_on_a_finger_the_rig_lacks_is_one_line(capsys, argv):
    """It raised in a thread, then reported NaN RMS and exited 0."""
    status, err, _ = run(capsys, *argv)
    assert_one_line(status, err, "finger 'little' is not one of the rig's (index)")


@pytest.mark.parametrize("suffix", [".asc", ".log", ".trc", ".csv"])
def test_a_cut_off_line_log_is_refused(tmp_path, capsys, suffix):
    """A cut-off ASC, candump or TRC log was decoded silently (BLF and CSV were errors)."""
    log = tmp_path / f"g{suffix}"
    assert main(["glove", "simulate", str(PAPER), "-o", str(log)]) == 0
    capsys.readouterr()
    cut = tmp_path / f"cut{suffix}"
    data = log.read_bytes()
    # mid-line, three bytes before a line's end (the log's wall-clock stamps vary in length,
    # so a fixed byte count can land on a line's end: a whole log, measured on a .csv)
    cut.write_bytes(data[: data.index(b"\n", 3000) - 3])
    status, err, _ = run(capsys, "glove", "keyframes", str(cut), "-o", str(tmp_path / "k.csv"))
    assert_one_line(status, err, f"{cut}: log is truncated: its last line is cut off")


def test_a_key_frame_csv_given_as_a_can_log_says_what_it_is(tmp_path, capsys):
    """It said "truncated or corrupted after frame 0: not enough values to unpack"."""
    kf = tmp_path / "kf.csv"
    kf.write_text("time_s,finger,mcp_deg,pip_deg,dip_deg\n0,index,0,0,0\n0.1,index,9,9,9\n")
    status, err, _ = run(capsys, "glove", "keyframes", str(kf), "-o", str(tmp_path / "k.csv"))
    assert_one_line(status, err, "not a CAN log in python-can's CSV format")
    assert "a key-frame file?" in err[0]


def test_calibrate_refuses_a_name_that_is_not_toml(tmp_path, capsys):
    """``glove calibrate -o cal.csv`` wrote TOML under a ``.csv`` name."""
    status, err, _ = run(
        capsys, "glove", "calibrate", "x.blf", "--poses", "p.toml", "-o", str(tmp_path / "c.csv")
    )
    assert_one_line(status, err, "a calibration is written as TOML: name it .toml")


def test_msgpack_comes_with_a_plain_install():
    """python-can's ``udp_multicast`` needs msgpack, which only the test extra installed."""
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(d.startswith("msgpack") for d in deps)


# ---------------------------------------------------------------- exit codes
def test_an_unknown_batch_method_is_refused_up_front(tmp_path, capsys):
    """``batch --method ocpp`` marked every input failed and exited 1."""
    kf = tmp_path / "a.csv"
    kf.write_text("time_s,finger,mcp_deg,pip_deg,dip_deg\n0,index,0,0,0\n0.1,index,9,9,9\n")
    out = tmp_path / "out"
    status, err, _ = run(capsys, "batch", str(PAPER), str(kf), "-o", str(out), "--method", "ocpp")
    assert_one_line(status, err, "unknown method 'ocpp'")
    assert not out.exists()


def test_stats_json_into_a_directory_fails_before_the_run(tmp_path, capsys, monkeypatch):
    """``live --stats-json DIR`` failed only after the whole demo."""
    ran = []
    monkeypatch.setattr("ocp_hand.cli.live_commands.run_demo", lambda *a, **k: ran.append(1))
    status, err, _ = run(capsys, "live", str(PAPER), "--demo", "--stats-json", str(tmp_path))
    assert_one_line(status, err, "is a directory")
    assert ran == []


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--demo-drive-fault-at", "0.3"], "rig reports fault"),
        (["--demo-estop-at", "0.3"], "emergency stop"),
    ],
)
@pytest.mark.realtime
def test_a_rig_that_stops_the_stream_ends_live_with_status_4(tmp_path, capsys, argv, needle):
    """An e-stop, a joint stop, a silent rig and a drive fault ended ``live`` with exit 0;
    the stats are written first, in strict JSON ("within nan deg RMS" and bare NaN
    before)."""
    stats = tmp_path / "s.json"
    status = main(["live", str(PAPER), "--demo", *argv, "--stats-json", str(stats)])
    err = capsys.readouterr()
    assert status == 4, err.err
    assert needle in err.err and "nan" not in err.out
    doc = strict_json(stats)
    assert isinstance(doc, dict) and needle in doc["stopped_by"]


@pytest.mark.realtime
def test_a_clean_demo_counts_no_stale_hold(tmp_path, capsys):
    """Every clean demo reported ``stale holds 1`` (its glove stopped before the loop)."""
    stats = tmp_path / "s.json"
    assert main(["live", str(PAPER), "--demo", "--stats-json", str(stats)]) == 0
    doc = strict_json(stats)
    assert isinstance(doc, dict) and doc["stale_holds"] == 0, doc["stale_holds"]
    assert "within" in capsys.readouterr().out


# ---------------------------------------------------------------- concurrent runs
def test_two_reports_with_the_default_name_take_two_folders(tmp_path, monkeypatch):
    """Two ``report`` runs at once both said they wrote the default folder, and one was
    lost: the name is taken when the run starts."""
    from ocp_hand.cli.report_commands import new_directory_name

    names = []
    threads = [
        threading.Thread(target=lambda: names.append(new_directory_name("rep", tmp_path)))
        for _ in range(4)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(names)) == 4 and all(n.is_dir() for n in names)


@pytest.mark.parametrize(
    ("argv", "lock_of", "who"),
    [
        (["batch", str(PAPER), "{kf}", "-o", "{out}"], "{out}/batch", "ocp-hand batch"),
        (["report", str(PAPER), "--methods", "joint-linear", "-o", "{out}"], "{out}",
         "ocp-hand report"),
        (["glove", "record", "--interface", "virtual", "--channel", "lock-test", "--duration",
          "0.1", "--overwrite", "-o", "{out}.blf"], "{out}.blf", "ocp-hand glove record"),
    ],
)  # fmt: skip
def test_a_second_writer_of_one_output_is_refused(tmp_path, capsys, argv, lock_of, who):
    """Two ``batch`` runs into one folder mixed their outputs; two ``glove record`` into one
    file (one with ``--overwrite``) left a corrupt BLF; and a report: while one writes, the
    other is refused with the holder's pid, and nothing of it is written."""
    kf = tmp_path / "a.csv"
    kf.write_text("time_s,finger,mcp_deg,pip_deg,dip_deg\n0,index,0,0,0\n0.1,index,9,9,9\n")
    out = tmp_path / "out"
    fill = {"kf": kf, "out": out}
    Path(lock_of.format(**fill)).parent.mkdir(parents=True, exist_ok=True)
    with _io.OutputLock(lock_of.format(**fill), who):
        before = sorted(p.name for p in tmp_path.rglob("*"))
        status, err, _ = run(capsys, *(a.format(**fill) for a in argv))
        assert_one_line(status, err, f"another {who} is writing it (pid {os.getpid()})")
        assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_a_lock_left_by_a_dead_process_is_free(tmp_path):
    """The kernel drops a killed holder's lock: the next run takes it."""
    target = tmp_path / "out"
    (tmp_path / ".out.lock").write_text("12345\n")  # a stale lock file, no holder
    with _io.OutputLock(target):
        assert (tmp_path / ".out.lock").read_text().strip() == str(os.getpid())
    assert not (tmp_path / ".out.lock").exists()


# ---------------------------------------------------------------- bench
def test_a_bench_block_without_its_data_writes_nothing(tmp_path, capsys):
    """``bench real_data --data /nonexistent`` exited 0 and replaced the committed result
    with a "skipped" stub; one more case: ``cli_solve``."""
    out = tmp_path / "bench"
    out.mkdir()
    committed = out / "real_data.json"
    committed.write_text('{"block": "real_data", "kept": true}\n')
    for block in ("real_data", "cli_solve", "export"):
        status, err, _ = run(
            capsys, "bench", block, "--data", str(tmp_path / "nowhere"), "--out", str(out)
        )
        assert status == 2 and any("nothing written" in e for e in err), err
    assert committed.read_text() == '{"block": "real_data", "kept": true}\n'
    assert sorted(p.name for p in out.iterdir()) == ["real_data.json"]


def test_bench_summary_without_results_fails(tmp_path, capsys):
    status, err, _ = run(capsys, "bench", "--summary", "--out", str(tmp_path))
    assert_one_line(status, err, "no benchmark results here")


def test_bench_check_fails_on_a_missed_target(tmp_path, capsys):
    """A missed target printed "NOT met" and exited 0; ``--check`` exits 3."""
    doc = {"block": "ocp_paper", "targets": {"warm": True}, "inner": {"targets": {"x": False}}}
    (tmp_path / "ocp_paper.json").write_text(json.dumps(doc))
    (tmp_path / "batch.json").write_text(json.dumps({"targets": {"rate": {"met": False}}}))
    status = main(["bench", "--summary", "--check", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 3
    assert "ocp_paper: x" in err and "batch: rate" in err and "warm" not in err
    (tmp_path / "batch.json").unlink()
    doc["inner"]["targets"]["x"] = True
    (tmp_path / "ocp_paper.json").write_text(json.dumps(doc))
    assert main(["bench", "--summary", "--check", "--out", str(tmp_path)]) == 0


# ---------------------------------------------------------------- timings without start-up
@pytest.mark.slow
def test_a_solve_reports_its_start_up_apart(tmp_path):
    """The summary line of a one-shot ``joint-pchip`` said about 500 ms, start-up in; and
    in ``report`` the first OCP method carried 0.37 s of it. In a fresh interpreter the
    method's code loads on its first use: counted apart, not in the solve's time."""
    import subprocess
    import sys

    code = (
        "import json, sys\n"
        "from ocp_hand import load_problem, load_keyframes, solve\n"
        f"p = load_problem({str(PAPER)!r})\n"
        "t = solve(p, load_keyframes(p), 'joint-pchip').result.timings\n"
        "print(json.dumps([t.wall_s, t.startup_s, 'scipy.interpolate' in sys.modules]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    wall, startup, loaded = json.loads(done.stdout)
    assert loaded and startup > 0.0 and wall > 0.0


def test_registry_loads_are_timed_once_each():
    from ocp_hand.registry import Registry, measure_loads

    reg: Registry[object] = Registry("thing")
    reg.add("slow", "imports a module", "recommended", "json:dumps")
    with measure_loads() as clock:
        reg.get("slow")
        first = clock.seconds
        reg.get("slow")
    assert first > 0.0 and clock.seconds == first


def test_the_summary_line_shows_start_up_apart(paper_problem, paper_keyframes):
    from dataclasses import replace

    from ocp_hand import solve
    from ocp_hand.cli.solve import summary_line

    traj = solve(paper_problem, paper_keyframes, "joint-linear")
    timings = replace(traj.result.timings, wall_s=0.0123, startup_s=0.456)
    shown = replace(traj, result=replace(traj.result, timings=timings))
    line = summary_line(shown, "o.csv")
    assert "; 12.3 ms (and 456 ms loading the method's code) -> o.csv" in line


# ---------------------------------------------------------------- the compiled kernel
@pytest.mark.realtime
def test_the_live_demo_announces_the_kernels_compile(capsys, monkeypatch):
    """On a fresh install the live demo failed: "the solver did not start within 60 s"
    while the kernel compiled (68.5 s) with no message. Now the kernel is made ready before
    the loop starts, and its compile is announced: here the cache is said to be cold."""
    from ocp_hand.cli import live_commands

    cold = lambda: (False, "/cache")  # noqa: E731
    monkeypatch.setattr(warmup, "kernel_cache_state", cold)
    monkeypatch.setattr(live_commands, "kernel_cache_state", cold)
    status = main(["live", str(PAPER), "--demo", "--duration", "0.5"])
    err = capsys.readouterr().err
    assert status == 0, err
    assert "compiling the solver kernel" in err and "(cached in /cache)" in err
    assert "solver kernel ready in" in err


@pytest.mark.realtime
def test_a_current_kernel_cache_is_not_compiled_again(capsys):
    """With numba's cache current, the live demo says nothing of a compile."""
    assert main(["live", str(PAPER), "--demo", "--duration", "0.3"]) == 0
    assert "compiling" not in capsys.readouterr().err


@pytest.mark.slow
def test_ocp_hand_compile_says_where_the_kernel_is(capsys):
    """The principle on one more case: the kernel compiled ahead of time, on request."""
    assert main(["compile", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("solver kernel ") and "cached in " in out


@pytest.mark.slow
def test_the_compile_announcement_waits_for_a_cache_it_cannot_read(monkeypatch):
    """Where numba's cache cannot be read, the announcement comes only if the work takes
    longer than a second (a cache load does not)."""
    said: list[str] = []
    monkeypatch.setattr(warmup, "kernel_cache_state", lambda: (None, ""))
    ready = warmup.prepare_kernel(said.append)
    assert ready.compiled is True
    assert said == [] or said[-1].startswith("solver kernel ready in")


@pytest.mark.slow
def test_the_kernels_parts_compile_in_processes_of_their_own():
    """Each part of the kernel's workload runs through in a child process (its compile
    written to numba's cache there; here the cache is current, so they load it)."""
    assert len(warmup.WORKLOADS) >= 2
    assert warmup._compile_apart(2) == len(warmup.WORKLOADS)


@pytest.mark.slow
def test_the_kernels_workload_runs_every_entry_point(monkeypatch):
    """Every entry point of the kernel (``ENTRY_POINTS``, what the cache check reads) is
    called by the workload ``prepare_kernel`` compiles: else the cache never looks current
    after ``ocp-hand compile`` and every start announces a compile."""
    from ocp_hand.ocp import compiled

    kernel = compiled.kernel_module()
    calls = dict.fromkeys(warmup.ENTRY_POINTS, 0)
    for name in warmup.ENTRY_POINTS:
        entry = getattr(kernel, name)

        def counted(*args, _entry=entry, _name=name, **kwargs):
            calls[_name] += 1
            return _entry(*args, **kwargs)

        monkeypatch.setattr(kernel, name, counted)
    warmup._workload()
    assert [n for n, c in calls.items() if not c] == []


def test_sizing_refuses_in_the_library_too():
    with pytest.raises(InputError, match="past the limit of 5"):
        sizing.check_request(6, 0, "6 rows", max_rows=5, memory=10**12)
    assert sizing.check_request(5, 1, "5 rows", max_rows=5, memory=10**12).rows == 5
