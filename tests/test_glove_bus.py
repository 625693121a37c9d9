"""Buses: the virtual bus in-process (live source, recorder, a bus that fails and is
reopened), and across processes only inside a private network namespace the test makes
(``unshare -n``, loopback up, a multicast route on it): a recorder killed with SIGKILL, and
a log written by ``python -m can.logger``."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import can
import pytest
from conftest import PAPER, ROOT
from helpers import FailingOnceBus

from ocp_hand.canbus.bus import BusConfig, LiveSource, open_bus
from ocp_hand.canbus.logs import check_blf, read_log
from ocp_hand.canbus.record import LogRecorder
from ocp_hand.errors import InputError
from ocp_hand.glove.decode import Decoder
from ocp_hand.glove.keyframes import decode_all
from ocp_hand.glove.layout import load_layout
from ocp_hand.glove.simulate import GloveSimulator, motion_from_keyframes, send_paced
from ocp_hand.keyframes import read_keyframes

LAYOUT = load_layout()
POWER = ROOT / "data" / "full_hand_power_grasp_keyframes.csv"


def wait_for(cond, timeout=5.0):
    t0 = time.monotonic()
    while not cond() and time.monotonic() - t0 < timeout:
        time.sleep(0.005)
    return cond()


def test_live_source_records_every_frame(tmp_path, no_leaked_bus):
    sim = GloveSimulator(LAYOUT, motion_from_keyframes(read_keyframes(POWER), 100.0), start_s=0.0)
    frames = list(sim.frames())
    rec = LogRecorder(tmp_path / "live.blf")
    got: list[can.Message] = []
    source = LiveSource(BusConfig("virtual", "glove-live"), [rec, got.append]).start()
    tx = can.Bus(interface="virtual", channel="glove-live")
    try:
        send_paced(iter(frames), tx.send, realtime=False)
        assert wait_for(lambda: len(got) == len(frames))
    finally:
        tx.shutdown()
        source.stop()
        rec.stop()
    logged = list(read_log(tmp_path / "live.blf"))
    assert [(m.arbitration_id, bytes(m.data)) for m in logged] == [
        (m.arbitration_id, bytes(m.data)) for m in frames
    ]
    assert check_blf(tmp_path / "live.blf") >= 1
    d = decode_all(logged, Decoder(LAYOUT))
    assert d.counts.decoded == sim.injected.glove_frames and d.counts.lost == 0


def test_a_bus_that_fails_is_reopened_and_the_gap_recorded(no_leaked_bus):
    opened: list[can.BusABC] = []
    attempts = {"n": 0}

    def opener(config):
        attempts["n"] += 1
        if attempts["n"] == 2:  # the first reopening attempt finds no adapter
            raise InputError("cannot open CAN bus virtual/flaky: no such device")
        bus = FailingOnceBus(channel=config.channel) if not opened else open_bus(config)
        opened.append(bus)
        return bus

    got: list[can.Message] = []
    source = LiveSource(
        BusConfig("virtual", "flaky"), [got.append], opener=opener, backoff_s=(0.01, 0.05)
    ).start()
    tx = can.Bus(interface="virtual", channel="flaky")
    try:
        for i in range(100):
            tx.send(can.Message(arbitration_id=0x100, data=bytes([i])))
        assert wait_for(lambda: source.failed)
        source.supervise()
        assert source.reopens == 1 and len(source.gaps) == 1
        assert "adapter went away" in source.gaps[0][2] or "no such device" in source.gaps[0][2]
        before = len(got)
        for i in range(10):
            tx.send(can.Message(arbitration_id=0x101, data=bytes([i])))
        assert wait_for(lambda: len(got) == before + 10)
        assert attempts["n"] == 3
    finally:
        tx.shutdown()
        source.stop()


# -- across processes, in a network namespace of the test's own ----------------------------

GROUP = "239.74.163.2"
"""A multicast group used only inside the test's own network namespace."""


def _netns_available() -> bool:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    try:
        import msgpack  # noqa: F401  (python-can's udp_multicast needs it)
    except ImportError:
        return False
    probe = subprocess.run(
        ["unshare", "-rn", "sh", "-c", "ip link set lo up && ip link set lo multicast on"],
        capture_output=True,
    )
    return probe.returncode == 0


needs_netns = pytest.mark.skipif(
    not _netns_available(), reason="no private network namespace (unshare -rn) or no msgpack"
)
OCP = f"{sys.executable} -c 'from ocp_hand.cli import run; run()'"
LOGGER = (
    f"{sys.executable} -c 'import runpy, signal, sys; "
    "signal.signal(signal.SIGINT, signal.default_int_handler); "  # & in sh ignores SIGINT
    'sys.argv[0] = "can.logger"; runpy.run_module("can.logger", run_name="__main__")\''
)
"""``python -m can.logger``, with Ctrl-C restored (a shell's background job ignores it)."""
WAIT_FOR_FILE = "for _ in $(seq 300); do [ -e {path} ] && break; sleep 0.1; done"
"""Shell that waits (up to 30 s) for a recorder's output file: ``glove record`` opens the
bus before it makes the file, so a frame sent after this is heard, however long a busy
machine takes to start it."""
FIRST_FRAME = (
    f"{sys.executable} -c 'import can; "
    'can.Bus(interface="udp_multicast", channel="{group}").recv(30)\''
)
"""Shell that waits (up to 30 s) for the first frame on the bus: a simulator's start-up on a
busy machine can take longer than a fixed sleep allows (measured: a fresh clone's run,
nothing sent before the recorder was killed 2 s after the simulator started)."""
NETNS_SETUP = (
    "set -e; ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo"
)


def in_netns(script: str, cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    """Run a shell script in a new user and network namespace (loopback only)."""
    return subprocess.run(
        ["unshare", "-rn", "sh", "-c", NETNS_SETUP + "\n" + textwrap.dedent(script)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.netns
@needs_netns
@pytest.mark.parametrize(
    ("sig", "suffix"), [("KILL", ".blf"), ("KILL", ".asc"), ("TERM", ".blf"), ("INT", ".log")]
)
def test_a_killed_recorder_keeps_all_but_the_last_100_ms(tmp_path, sig, suffix):
    src = tmp_path / "paper.csv"
    src.write_text((ROOT / "data" / "paper_grasp_keyframes.csv").read_text())
    r = in_netns(
        f"""
        {OCP} glove record --interface udp_multicast --channel {GROUP} -o rec{suffix} &
        REC=$!
        {WAIT_FOR_FILE.format(path="rec" + suffix)}
        {OCP} glove simulate paper.csv --interface udp_multicast --channel {GROUP} \\
            --duration 4 --summary-json sim.json &
        SIM=$!
        {FIRST_FRAME.format(group=GROUP)}
        sleep 1.0
        python3 -c 'import time; print(repr(time.time()))' > kill_time
        kill -{sig} $REC
        wait $SIM
        """,
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    kill_time = float((tmp_path / "kill_time").read_text())
    recorded = list(read_log(tmp_path / f"rec{suffix}"))  # readable: no cut container or line
    assert recorded, "nothing recorded"
    motion = motion_from_keyframes(read_keyframes(src), 100.0, 4.0)
    expected = list(GloveSimulator(LAYOUT, motion, start_s=0.0).frames())
    n = len(recorded)
    assert [(m.arbitration_id, bytes(m.data)) for m in recorded] == [
        (m.arbitration_id, bytes(m.data)) for m in expected[:n]
    ], "the recording is not the sent frames in order"
    # every frame the simulator sent up to 100 ms before the kill is in the file
    t_first = recorded[0].timestamp
    due = [m for m in expected if m.timestamp - expected[0].timestamp <= kill_time - t_first - 0.1]
    assert n >= len(due), (n, len(due))
    assert n < len(expected)  # the kill did cut the recording short
    if sig != "KILL":  # a clean stop: everything received is in the file
        assert (tmp_path / f"rec{suffix}").stat().st_size > 0
    sim = json.loads((tmp_path / "sim.json").read_text())
    assert sim["sent"] == len(expected)


@pytest.mark.netns
@needs_netns
def test_a_log_from_python_can_logger_gives_key_frames(tmp_path):
    r = in_netns(
        f"""
        {LOGGER} -i udp_multicast -c {GROUP} -f logger.log &
        LOG=$!
        sleep 1.0
        {OCP} glove simulate {PAPER} --interface udp_multicast --channel {GROUP}
        sleep 0.3
        kill -INT $LOG
        wait $LOG || true
        {OCP} glove keyframes logger.log -o kf.csv --summary-json s.json
        """,
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["lost"] == 0 and summary["dropped_total"] == 0
    kf = read_keyframes(tmp_path / "kf.csv")
    source = read_keyframes(ROOT / "data" / "paper_grasp_keyframes.csv")
    assert len(kf["index"]) == len(source["index"])
    assert abs(kf["index"].angles_deg[:, 1:] - source["index"].angles_deg[:, 1:]).max() <= 0.005


@pytest.mark.slow
def test_key_frames_from_a_live_bus(tmp_path, capsys):
    import threading

    from ocp_hand.cli import main

    sim = GloveSimulator(
        LAYOUT,
        motion_from_keyframes(
            read_keyframes(PAPER.parent / "../data/paper_grasp_keyframes.csv"), 100.0
        ),
    )

    def play():
        time.sleep(0.3)
        tx = can.Bus(interface="virtual", channel="glove-kf")
        try:
            send_paced(sim.frames(), tx.send, realtime=True)
        finally:
            tx.shutdown()

    player = threading.Thread(target=play)
    player.start()
    status = main(
        [
            "glove",
            "keyframes",
            "--interface",
            "virtual",
            "--channel",
            "glove-kf",
            "--duration",
            "2.0",
            "-o",
            str(tmp_path / "kf.csv"),
        ]
    )
    player.join()
    assert status == 0, capsys.readouterr().err
    assert len(read_keyframes(tmp_path / "kf.csv")["index"]) == 13
