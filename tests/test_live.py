"""The live loop in demo mode (glove simulator, live loop and dbc rig simulator on virtual
buses): it follows, never sends a setpoint outside the bounds or rate limits, holds on a
stale glove, stops on an emergency stop or a rig fault, and refuses bad configuration."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import can
import numpy as np
import pytest
from conftest import FULL_HAND, PAPER
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ocp_hand.actuation import PLANAR_RIG_JOINTS, actuated_joints, rig_limits
from ocp_hand.canbus.codec import crc_ok, decode_values, load_dbc
from ocp_hand.cli import main
from ocp_hand.errors import InputError
from ocp_hand.glove.layout import load_layout
from ocp_hand.glove.simulate import Faults, motion_from_keyframes, motion_from_samples
from ocp_hand.live.demo import RIG_CHANNEL, run_demo
from ocp_hand.live.loop import (
    TICK_MARGIN_S,
    TICK_MIN_GAIN_S,
    TICK_QUANTILE,
    LiveConfig,
    LiveLoop,
    reception_time,
    tick_shift,
)
from ocp_hand.live.solver import SOLVERS
from ocp_hand.problem import load_problem
from ocp_hand.rig.dbc import DbcRig, DbcRigSimulator, RigFaults, rig_dbc_path
from ocp_hand.sources import load_keyframes
from ocp_hand.sources.cyberglove import find_repetition, load_repetitions
from ocp_hand.synergy.fit import fit_model

LAYOUT = load_layout()
RIG_DB = load_dbc(rig_dbc_path())
SETPOINTS = {m.frame_id: m for m in RIG_DB.messages if m.name.startswith("Rig_Setpoint_")}
ESTOP_ID = RIG_DB.get_message_by_name("EStop").frame_id


class RigBusTap:
    """Every setpoint (and emergency stop) on a rig channel, decoded, with its time."""

    def __init__(self, channel: str):
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.setpoints: list[tuple[float, str, np.ndarray]] = []
        self.estops: list[float] = []
        self.ids: list[int] = []
        """Every frame's identifier."""
        self.notifier = can.Notifier(self.bus, [self.on_frame], timeout=0.05)

    def on_frame(self, msg: can.Message) -> None:
        self.ids.append(msg.arbitration_id)
        m = SETPOINTS.get(msg.arbitration_id)
        if msg.arbitration_id == ESTOP_ID:
            self.estops.append(msg.timestamp)
        if m is None:
            return
        assert crc_ok(bytes(msg.data), 7)
        v = decode_values(m, bytes(msg.data))
        finger = m.name.removeprefix("Rig_Setpoint_").lower()
        self.setpoints.append((msg.timestamp, finger, np.array([v["MCP"], v["PIP"], v["DIP"]])))

    def close(self) -> None:
        self.notifier.stop()
        self.bus.shutdown()

    def check_limits(self, problem, max_rate: float, rate_hz: float) -> None:
        """Every setpoint inside the bounds; consecutive ones of a finger within the rate."""
        last: dict[str, np.ndarray] = {}
        res = 0.01 + 1e-9  # the DBC's resolution
        for _, f, v in self.setpoints:
            b = problem.hand[f].bounds_deg
            lo = np.array([b[j][0] for j in ("mcp", "pip", "dip")])
            hi = np.array([b[j][1] for j in ("mcp", "pip", "dip")])
            assert np.all(v >= lo - res) and np.all(v <= hi + res), (f, v)
            if f in last:
                assert np.all(np.abs(v - last[f]) <= max_rate / rate_hz + 2 * res), (f, v, last[f])
            last[f] = v


def demo(problem, motion, tag, config=None, **kw):
    tap = RigBusTap(RIG_CHANNEL + tag)
    try:
        r = run_demo(problem, LAYOUT, motion, config or LiveConfig(), tag=tag, **kw)
    finally:
        tap.close()
    return r, tap


@pytest.fixture(scope="module")
def paper():
    p = load_problem(PAPER)
    return p, motion_from_keyframes(load_keyframes(p), 100.0)


@pytest.mark.parametrize("solver_in", sorted(SOLVERS))
@pytest.mark.realtime
def test_the_rig_follows_the_glove_within_bounds_and_rates(paper, solver_in):
    """The solver on a thread of the live process and in a process of its own."""
    problem, motion = paper
    r, tap = demo(problem, motion, f"-follow-{solver_in}", LiveConfig(solver_in=solver_in))
    assert r.stats.stopped_by == "duration"
    # a 1 s grasp at up to 190 deg/s: one stall of this shared machine (an idle 10 ms loop
    # here wakes up to 40 ms late) weighs a lot on it (7 deg RMS seen with the other core
    # busy), so this checks only that it follows at all; the acceptance figure (2 deg) is
    # checked on the 11 s CyberGlove repetition below
    assert r.follow_rms_deg <= 15.0, r.follow_rms_deg
    assert r.stats.solves >= 10 and r.stats.setpoints_sent == len(tap.setpoints)
    tap.check_limits(problem, LiveConfig().max_rate_deg_s, LiveConfig().rate_hz)
    assert r.glove_counts["lost"] == 0 and r.glove_counts["dropped_total"] == 0
    lat = r.stats.as_dict()["latency"]
    assert lat["n"] >= 10  # measured for every solved key frame
    # the phase moves at most once a batch of solution arrivals (ALIGN_FIRST, then every
    # ALIGN_SOLUTIONS of them)
    assert r.stats.as_dict()["tick_shifts"] == r.stats.tick_shifts <= r.stats.solves
    # only setpoints that carry a new solution leave the schedule, by at most early_s
    early = [j for j in r.stats.jitter_s if j < 0.0]
    assert len(early) == r.stats.early_sends <= r.stats.solves
    # ticks held for a solution on its way: at most one a key frame, and only while solving
    assert r.stats.late_sends <= r.stats.late_holds <= r.stats.keyframes
    assert min(r.stats.jitter_s) >= -LiveConfig().early_s - 1e-9
    # the latency's parts: one of each per solved key frame, in time order
    st = r.stats
    assert len(st.to_bus_s) == len(st.latency_s)
    assert len(st.to_solver_s) == len(st.in_solver_s) == len(st.from_solver_s) == st.solves
    for part in (st.to_solver_s, st.in_solver_s, st.from_solver_s, st.to_bus_s):
        assert min(part) >= 0.0
    assert r.stats.as_dict()["latency_parts"]["to_bus"]["n"] == lat["n"]


@pytest.mark.realtime
def test_the_loop_applies_its_real_time_settings_and_gives_them_back(paper):
    """Asked for a SCHED_FIFO priority and a CPU latency request, the loop says what it was
    granted, runs as before, and leaves the caller's thread as it found it."""
    problem, motion = paper
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    config = LiveConfig(rt_priority=3, cpu_latency_us=0)
    r, tap = demo(problem, motion, "-realtime", config)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    granted = r.stats.as_dict()["realtime"]
    assert granted["scheduler"] == "SCHED_FIFO 3" or granted["scheduler"].startswith(
        "not permitted"
    ), granted
    assert granted["cpu_latency"] == "0 us" or granted["cpu_latency"].startswith("not made")
    assert granted["scheduler"] in r.stats.line() and granted["cpu_latency"] in r.stats.line()
    assert r.stats.stopped_by == "duration" and r.stats.solves >= 10
    assert r.stats.setpoints_sent == len(tap.setpoints)
    tap.check_limits(problem, config.max_rate_deg_s, config.rate_hz)


def _after_shift(waits, shift, period, early, quantile, margin, late=0.0):
    """Mean wait after the shift (solutions within ``early`` before a tick, or ``late``
    after one, go at once) and whether it keeps the limits (at most ``quantile`` of them,
    and one of ten or more, nearer than the margin to the edge ``late`` after a tick; as
    many just after that edge). ``shift`` may be an array of shifts: then arrays, one entry
    a shift."""
    shifts = np.atleast_1d(np.asarray(shift, dtype=float))[:, None]
    late = np.broadcast_to(np.asarray(late, dtype=float), (len(waits),))
    to_tick = (np.asarray(waits)[None, :] + shifts) % period
    held = to_tick > period - late  # came within ``late`` after a tick: it waited for it
    wait = np.where(held, 0.0, np.maximum(to_tick - early, 0.0)).mean(axis=1)
    to_edge = (to_tick + late) % period
    allowed = max(float(len(waits) >= 10), quantile * len(waits))
    ok = ((to_edge < margin - 1e-12).sum(axis=1) <= allowed) & (
        (to_edge > period / 2).sum(axis=1) <= allowed
    )
    if np.ndim(shift) == 0:
        return float(wait[0]), bool(ok[0])
    return wait, ok


@settings(max_examples=150, deadline=None)
@example([0.0] * 8 + [0.005859375, 0.005], TICK_QUANTILE, 0.0, 0.0)
@given(
    st.lists(st.floats(0.0, 0.00999), min_size=1, max_size=60),
    st.sampled_from([TICK_QUANTILE, 0.1, 0.0]),
    st.sampled_from([0.0, 0.0015]),
    st.one_of(
        st.sampled_from([0.0, 0.002]),
        st.lists(st.floats(0.0, 0.002), min_size=60, max_size=60),
    ),
)
@pytest.mark.slow
def test_the_tick_shift_is_the_best_shift_within_the_limits(waits, quantile, early, late):
    """The law of the schedule's phase, against every shift on a 1 us grid: the shift is
    less than a period (the rate stays), keeps the limits, and no shift that keeps them
    waits less on average (none by more than the least gain, when it does not move); with
    late holds, waits and limits as the oracle counts them from what the loop does."""
    period, margin = 0.01, 0.0005
    if isinstance(late, list):  # each solution its own allowance (its time with the solver)
        late = np.array(late[: len(waits)])
    shift = tick_shift(waits, period, early, quantile, margin, late_s=late)
    assert 0.0 <= shift < period
    # a grid shift counts when the limits also hold 1 ns after it: a lone feasible point
    # (eight solutions exactly half a period before their tick, none past it) is an edge
    # of float arithmetic, not a phase the schedule could hold
    grid = np.arange(0, period, 1e-6)
    at_wait, at_ok = _after_shift(waits, grid, period, early, quantile, margin, late)
    _, ok_after = _after_shift(waits, grid + 1e-9, period, early, quantile, margin, late)
    feasible = at_wait[at_ok & ok_after]
    best = float(feasible.min()) if feasible.size else np.inf
    wait, ok = _after_shift(waits, shift, period, early, quantile, margin, late)
    if not feasible.size:
        return
    if shift > 0.0:
        assert ok and wait <= best + 1e-9
    else:
        assert ok and wait <= best + TICK_MIN_GAIN_S + 1e-9


@pytest.mark.parametrize(
    ("stamp", "expected"),
    [
        (1_800_000_000.0 - 0.0004, 1_800_000_000.0 - 0.0004),  # a kernel stamp: kept
        (1_800_000_000.0, 1_800_000_000.0),  # this instant
        (12_345.6, 1_800_000_000.0),  # an adapter counting from its boot: the time here
        (1_800_000_000.0 + 0.01, 1_800_000_000.0),  # from the future: the time here
        (1_800_000_000.0 - 5.0, 1_800_000_000.0),  # too old to be this frame's reception
        (None, 1_800_000_000.0),
        (0.0, 1_800_000_000.0),
    ],
)
def test_a_frame_is_stamped_by_its_bus_when_the_stamp_is_on_the_wall_clock(stamp, expected):
    assert reception_time(stamp, 1_800_000_000.0) == expected


def test_the_tick_shift_examples():
    """Worked examples, with a margin of 0.5 ms."""
    m = 0.0005
    # solutions 0.5 ms after their tick, which waits 2 ms for them: no need to move
    assert tick_shift([0.0095] * 12, 0.01, 0.0015, margin_s=m, late_s=0.002) == 0.0
    # 1.8 ms after it: 0.2 ms before the held tick gives up, under the margin: 0.3 ms later
    assert tick_shift([0.0082] * 12, 0.01, 0.0015, margin_s=m, late_s=0.002) == pytest.approx(
        0.0003
    )
    assert tick_shift([0.008] * 12, 0.01, margin_s=m) == pytest.approx(
        0.0025
    )  # waits 8 ms -> 0.5 ms
    # with early sends the same: the margin still keeps them off the tick
    assert tick_shift([0.008] * 12, 0.01, 0.0015, margin_s=m) == pytest.approx(0.0025)
    # one in ten just missed its tick (waits a period): the ticks move 0.7 ms later
    waits = [0.0098] * 10 + [0.001] * 90
    assert tick_shift(waits, 0.01, margin_s=m) == pytest.approx(0.0007)
    # a held tick waits only for a key frame already with the solver: the same solutions,
    # 0.6 ms after their key frame's hand-over, are not held by a tick 0.3 ms later (0.9 ms
    # before the hand-over); the ticks move to the margin after the hand-over, 1.7 ms later
    late = np.full(12, 0.0006)
    assert tick_shift([0.0082] * 12, 0.01, 0.0015, margin_s=m, late_s=late) == pytest.approx(0.0017)
    # five solutions in a hundred 0.8 ms later than the rest: the quantile 0.1 lets them
    # arrive closer to the tick than the margin (on it), the default (one in a hundred)
    # puts them the margin before it
    waits = [0.0052] * 5 + [0.006] * 95
    assert tick_shift(waits, 0.01, 0.0, 0.1, margin_s=m) == pytest.approx(0.0048)
    assert tick_shift(waits, 0.01, margin_s=m) == pytest.approx(0.0053)
    assert tick_shift([0.0005] * 12, 0.01, margin_s=m) == 0.0  # already the margin before a tick
    assert tick_shift([0.0006] * 12, 0.01, 0.0015, margin_s=m) == 0.0  # sent at once, early
    assert tick_shift([], 0.01, margin_s=m) == 0.0
    # the default margin (a solution in the early window sends at once on its own thread)
    assert tick_shift([0.008] * 12, 0.01) == pytest.approx(0.01 - 0.008 + TICK_MARGIN_S)


@pytest.mark.realtime
def test_the_rig_follows_a_cyberglove_repetition(cyberglove_dir):
    problem = load_problem(PAPER.parent / "cyberglove_reach_to_grasp.toml")
    rep = find_repetition(cyberglove_dir, 1, "scissors", 1)
    motion = motion_from_samples(rep.time_s, rep.angles_deg, 100.0, rep.label)
    # the delay is the user's parameter: 0.25 s leaves room for this shared machine's
    # stalls (an idle 10 ms loop here wakes up to 90 ms late) on top of the solves
    config = LiveConfig(delay_s=0.25)
    r, tap = demo(problem, motion, "-cyberglove", config)
    assert r.follow_rms_deg <= 2.0, r.follow_rms_deg
    tap.check_limits(problem, LiveConfig().max_rate_deg_s, LiveConfig().rate_hz)


@pytest.mark.realtime
def test_faults_are_counted_and_an_outage_holds_then_resumes_smoothly():
    problem = load_problem(FULL_HAND)
    motion = motion_from_keyframes(load_keyframes(problem), 100.0, 2.0)
    faults = Faults(
        drop=0.05, corrupt=0.02, duplicate=0.01, reorder=0.01, outage=(0.7, 0.3), seed=4
    )
    r, tap = demo(problem, motion, "-faults", faults=faults)
    exp = r.injected["expected_decoder"]
    got = r.glove_counts
    assert got["dropped"]["crc"] == exp["crc"] > 0
    assert got["dropped"]["duplicate"] == exp["duplicate"]
    assert got["reordered"] == exp["reordered"]
    assert got["lost"] == exp["lost"] and got["decoded"] == exp["decoded"]
    assert r.stats.stale_holds >= 1  # the outage
    tap.check_limits(problem, LiveConfig().max_rate_deg_s, LiveConfig().rate_hz)


@pytest.mark.realtime
def test_an_emergency_stop_halts_the_stream_within_one_cycle(paper):
    problem, motion = paper
    r, tap = demo(problem, motion, "-estop", estop_at_s=0.5)
    assert "emergency stop" in r.stats.stopped_by
    assert tap.estops
    after = [t for t, _, _ in tap.setpoints if t > tap.estops[0]]
    assert len(after) <= len(problem.hand.names)  # at most the one cycle already under way


@pytest.mark.parametrize(
    ("faults", "needle"),
    [
        (RigFaults(drive_fault_s=0.6), "rig reports fault"),
        (RigFaults(silent_s=0.6), "rig silent"),
        (RigFaults(joint_stops=("index", "pip", 0.5)), "rig reports fault"),
    ],
)
@pytest.mark.realtime
def test_a_rig_fault_stops_the_stream(paper, faults, needle):
    problem, motion = paper
    r, tap = demo(problem, motion, "-rigfault", rig_faults=faults)
    assert needle in r.stats.stopped_by, r.stats.stopped_by
    assert r.stats.rig_faults
    t_end = max(t for t, _, _ in tap.setpoints)
    assert t_end - tap.setpoints[0][0] < 0.6 + 0.5 + 0.35  # stopped soon after the fault


@pytest.mark.realtime
def test_ctrl_c_ramps_to_the_safe_pose(paper):
    problem, _ = paper
    bounds = rig_limits({f.name: f.bounds_deg for f in problem.hand.fingers})
    start = {"index": np.array([40.0, 50.0, 40.0])}
    sim = DbcRigSimulator(can.Bus(interface="virtual", channel="ctrlc-rig"), bounds, start)
    tap = RigBusTap("ctrlc-rig")
    glove = can.Bus(interface="virtual", channel="ctrlc-glove")
    rig = DbcRig(can.Bus(interface="virtual", channel="ctrlc-rig"), actuated_joints(problem.hand))
    loop = LiveLoop(problem, LAYOUT, glove, rig, LiveConfig(duration_s=30.0))
    timer = threading.Thread(
        target=lambda: (loop.ready.wait(60), time.sleep(0.3), os.kill(os.getpid(), signal.SIGINT))
    )
    timer.start()
    try:
        stats = loop.run()
    finally:
        timer.join()
        sim.stop()
        glove.shutdown()
        tap.close()
    assert stats.stopped_by == "interrupt" and stats.ramps_to_safe == 1
    last = [v for _, f, v in tap.setpoints if f == "index"][-1]
    assert np.allclose(last, [0.0, 0.0, 0.0], atol=0.011)
    tap.check_limits(problem, LiveConfig().max_rate_deg_s, LiveConfig().rate_hz)


@pytest.mark.parametrize(
    ("rig", "needle"), [("dbc", "did not answer"), ("canopen", "does not answer SDO")]
)
@pytest.mark.realtime
def test_a_rig_that_does_not_answer_gets_no_setpoint(tmp_path, capsys, rig, needle):
    """One line and status 2 (for CANopen not the library's log of each SDO abort too)."""
    tap = RigBusTap("nobody")
    try:
        status = main(
            [
                "live",
                str(PAPER),
                "--rig",
                rig,
                "--glove-interface",
                "virtual",
                "--glove-channel",
                "g-none",
                "--rig-interface",
                "virtual",
                "--rig-channel",
                "nobody",
                "--duration",
                "1",
            ]
        )
    finally:
        tap.close()
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and needle in err[0], err
    assert tap.setpoints == []
    # nor a CANopen target position (RPDO1), a SYNC or an NMT start
    assert not [i for i in tap.ids if 0x200 <= i < 0x280 or i in (0x80, 0x000)], tap.ids


@pytest.mark.realtime
def test_a_canopen_rig_that_does_not_answer_is_one_line_from_the_command():
    """The command as a user runs it (no test harness holding the log records): the
    canopen library's log of each SDO abort does not reach the terminal."""
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "ocp_hand",
            "live",
            str(PAPER),
            "--rig",
            "canopen",
            "--glove-interface",
            "virtual",
            "--glove-channel",
            "g",
            "--rig-interface",
            "virtual",
            "--rig-channel",
            "r",
            "--duration",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1 and "does not answer SDO" in err[0], err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--demo", "--rig", "dbcx"], "unknown rig back-end 'dbcx'"),
        (["--glove-interface", "nosuch", "--rig-interface", "virtual"], "unknown CAN interface"),
        (
            [
                "--glove-interface",
                "socketcan",
                "--glove-channel",
                "nocan7",
                "--rig-interface",
                "virtual",
            ],
            "cannot open CAN bus socketcan/nocan7",
        ),
        (["--rig-interface", "virtual"], "--glove-interface"),
        (["--demo", "--period", "0.085"], "whole number of glove samples"),
        (["--demo", "--send-early", "0.01"], "early_s must be in [0, the setpoint period)"),
        (["--demo", "--send-late", "0.004"], "early_s + late_s under half the setpoint period"),
        (["--demo", "--record", "demo.blf"], "--record records a real glove bus"),
        (["--demo", "--send-late-max", "0.001"], "late_max_s must be at least late_s"),
        (
            ["--demo", "--rt-priority", "120"],
            "--rt-priority: must be a whole number >= 0 and <= 99",
        ),
        (["--demo", "--cpu-latency", "-3"], "--cpu-latency: must be >= 0 [us] or 'none'"),
    ],
)
def test_bad_live_configuration(capsys, argv, needle):
    status = main(["live", str(PAPER), *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and needle in err[0], err


# -- the canopen rig: CiA 402 drives on canopen.LocalNode ----------------------------------


class RpdoTap:
    """Every RPDO1 target position on a CANopen rig channel, as (time, finger, joint, deg)."""

    def __init__(self, channel: str, fingers: tuple[str, ...]):
        from ocp_hand.rig.cia402 import assign_node_ids

        joints = dict.fromkeys(fingers, PLANAR_RIG_JOINTS)
        self.by_cob = {0x200 + nid: key for key, nid in assign_node_ids(joints).items()}
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.targets: list[tuple[float, str, str, float]] = []
        self.syncs = 0
        self.notifier = can.Notifier(self.bus, [self.on_frame], timeout=0.05)

    def on_frame(self, msg: can.Message) -> None:
        if msg.arbitration_id == 0x80:
            self.syncs += 1
        key = self.by_cob.get(msg.arbitration_id)
        if key is not None:
            counts = int.from_bytes(bytes(msg.data[:4]), "little", signed=True)
            self.targets.append((msg.timestamp, key[0], key[1], counts / 100.0))

    def close(self) -> None:
        self.notifier.stop()
        self.bus.shutdown()


@pytest.mark.realtime
def test_canopen_rig_follows_within_bounds_and_rates(paper):
    problem, motion = paper
    tap = RpdoTap(RIG_CHANNEL + "-co", problem.hand.names)
    try:
        r = run_demo(problem, LAYOUT, motion, LiveConfig(), tag="-co", rig_name="canopen")
    finally:
        tap.close()
    assert r.stats.stopped_by == "duration"
    assert r.follow_rms_deg <= 15.0, r.follow_rms_deg  # a 1 s clip: see the dbc test above
    assert tap.syncs >= r.stats.setpoints_sent  # one SYNC per setpoint cycle
    last: dict[tuple[str, str], float] = {}
    step = LiveConfig().max_rate_deg_s / LiveConfig().rate_hz + 0.02
    for _, f, j, v in tap.targets:
        lo, hi = problem.hand[f].bounds_deg[j]
        assert lo - 0.011 <= v <= hi + 0.011
        if (f, j) in last:
            assert abs(v - last[(f, j)]) <= step
        last[(f, j)] = v


@pytest.mark.realtime
def test_canopen_drive_fault_is_reported_and_stops_the_stream(paper):
    problem, motion = paper
    r = run_demo(
        problem,
        LAYOUT,
        motion,
        LiveConfig(),
        tag="-cofault",
        rig_name="canopen",
        rig_faults=RigFaults(drive_fault_s=0.4),
    )
    assert "EMCY 0x5441" in r.stats.stopped_by or "reports a fault" in r.stats.stopped_by
    assert r.stats.setpoints_sent < 100


@pytest.mark.realtime
def test_canopen_drive_that_never_enables_gets_no_setpoint(monkeypatch):
    from ocp_hand.rig import cia402

    original = cia402._Drive._write

    def refuse_enable(self, index, subindex, od, data):
        if index == 0x6040 and int.from_bytes(data, "little") & 0x8F == cia402.ENABLE:
            return  # stays Switched On
        original(self, index, subindex, od, data)

    monkeypatch.setattr(cia402._Drive, "_write", refuse_enable)
    limits = rig_limits({"index": {"mcp": (0, 60), "pip": (0, 95), "dip": (0, 80)}})
    sim = cia402.Cia402RigSimulator(can.Bus(interface="virtual", channel="co-never"), limits)
    tap = RpdoTap("co-never", ("index",))
    rig = cia402.Cia402Rig(
        can.Bus(interface="virtual", channel="co-never"),
        {"index": PLANAR_RIG_JOINTS},
        sdo_timeout_s=0.2,
    )
    try:
        with pytest.raises(InputError, match="did not reach Operation Enabled"):
            rig.start(timeout_s=0.3)
    finally:
        sim.stop()
        tap.close()
    assert tap.targets == [] and tap.syncs == 0


def test_eds_without_the_needed_objects(tmp_path, capsys):
    from ocp_hand.rig.cia402 import eds_path

    text = eds_path().read_text()
    start = text.index("[607A]")
    end = text.index("[607D]")
    bad = tmp_path / "bad.eds"
    bad.write_text(text[:start] + text[end:])
    status = main(
        [
            "live",
            str(PAPER),
            "--rig",
            "canopen",
            "--eds",
            str(bad),
            "--glove-interface",
            "virtual",
            "--glove-channel",
            "g-eds",
            "--rig-interface",
            "virtual",
            "--rig-channel",
            "r-eds",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert "0x607A (target position)" in err[0]


@pytest.mark.realtime
def test_a_glove_bus_that_fails_is_reopened_and_the_stream_goes_on(paper):
    from helpers import FailingOnceBus

    from ocp_hand.canbus.bus import BusConfig, LiveSource, open_bus
    from ocp_hand.glove.simulate import GloveSimulator, send_paced

    problem, motion = paper
    opened: list[can.BusABC] = []

    def opener(config):
        bus = (
            FailingOnceBus(channel=config.channel, fail_after=40)
            if not opened
            else open_bus(config)
        )
        opened.append(bus)
        return bus

    bounds = rig_limits({f.name: f.bounds_deg for f in problem.hand.fingers})
    sim = DbcRigSimulator(can.Bus(interface="virtual", channel="reopen-rig"), bounds)
    rig = DbcRig(can.Bus(interface="virtual", channel="reopen-rig"), actuated_joints(problem.hand))
    source = LiveSource(
        BusConfig("virtual", "reopen-glove"), [], opener=opener, backoff_s=(0.01, 0.05)
    )
    loop = LiveLoop(problem, LAYOUT, source, rig, LiveConfig(duration_s=1.6))
    tx = can.Bus(interface="virtual", channel="reopen-glove")

    def play():
        loop.ready.wait(60)
        send_paced(GloveSimulator(LAYOUT, motion).frames(), tx.send, realtime=True)

    player = threading.Thread(target=play)
    player.start()
    try:
        stats = loop.run()
    finally:
        player.join()
        tx.shutdown()
        sim.stop()
    assert stats.stopped_by == "duration"
    assert stats.glove_bus_reopens == 1 and len(stats.glove_bus_gaps_s) == 1
    assert stats.solves > 3  # key frames kept coming after the reopening


@pytest.mark.realtime
def test_a_solver_process_far_behind_has_key_frames_dropped_not_waited_for(monkeypatch, paper):
    """A worker process's push never waits: beyond IN_FLIGHT_MAX key frames unanswered
    (here no reply is read, so none is answered) the next ones are dropped and counted;
    once replies are read, pushes go through again."""
    import ocp_hand.live.solver as ls

    problem, _ = paper
    monkeypatch.setattr(ls, "IN_FLIGHT_MAX", 3)
    worker = ls.SolverProcess(problem, 4, 0.08)
    try:
        pose = {f.name: (f.cmc_deg, 10.0, 20.0, 10.0) for f in problem.hand.fingers}
        for k in range(5):  # never waits: the two beyond IN_FLIGHT_MAX are dropped at once
            worker.push(k, 0.08 * k, pose)
        assert worker.dropped == 2
        replies: list[ls.Reply] = []
        worker.listen(replies.append)
        deadline = time.monotonic() + 20.0
        while sum(r.consumed for r in replies) < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sum(r.consumed for r in replies) == 3
        worker.push(5, 0.4, pose)
        assert worker.dropped == 2
    finally:
        worker.close()


class _FailingBus(can.BusABC):
    """A rig bus whose sends fail after ``good`` of them (an adapter unplugged)."""

    def __init__(self, channel: str, good: int):
        self.inner = can.Bus(interface="virtual", channel=channel)
        self.good = good
        super().__init__(channel=channel)

    def send(self, msg, timeout=None):
        if self.good <= 0:
            raise can.CanOperationError("adapter gone")
        self.good -= 1
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout):
        return self.inner.recv(timeout), False

    def shutdown(self):
        self.inner.shutdown()
        super().shutdown()


@pytest.mark.realtime
def test_a_rig_bus_that_fails_stops_the_stream_as_a_rig_fault(paper):
    problem, _ = paper
    bounds = rig_limits({f.name: f.bounds_deg for f in problem.hand.fingers})
    sim = DbcRigSimulator(can.Bus(interface="virtual", channel="sendfail-rig"), bounds)
    glove = can.Bus(interface="virtual", channel="sendfail-glove")
    n_fingers = len(problem.hand.names)
    rig = DbcRig(_FailingBus("sendfail-rig", good=10 * n_fingers), actuated_joints(problem.hand))
    loop = LiveLoop(problem, LAYOUT, glove, rig, LiveConfig(duration_s=30.0))
    try:
        stats = loop.run()
    finally:
        sim.stop()
        glove.shutdown()
    assert stats.stopped_by.startswith("rig bus: a setpoint could not be sent (adapter gone")
    assert stats.rig_faults == [stats.stopped_by]
    assert stats.setpoints_sent == 10


@pytest.mark.realtime
def test_a_lost_finger_is_filled_in_from_the_others_better_than_held(cyberglove_dir, tmp_path):
    """Ring lost for 1 s while it moves most, the others on time, subject 1 and a model
    fitted without subject 1: the loop goes on (no stale hold), counts the repaired key
    frames, and inside the gap the rig's ring follows >= 40 % closer than by holding (the
    issue's live target). The loop runs on the recording from up to 1 s before the gap to
    0.6 s after it (both modes in real time: the whole 11 s repetition adds 18 s and nothing the
    gap's figure measures)."""
    problem = load_problem(PAPER.parent / "cyberglove_reach_to_grasp.toml")
    model = tmp_path / "fold.npz"
    fit_model(load_repetitions(cyberglove_dir), exclude_subject=1, rule=False).save(model)
    rep = find_repetition(cyberglove_dir, 1, "scissors", 1)
    a = rep.angles_deg["ring"][:, 0]
    t = rep.time_s - rep.time_s[0]
    starts = np.arange(0.3, t[-1] - 1.3, 0.1)
    gap_at = float(starts[np.argmax([np.ptp(a[(t >= s) & (t < s + 1.0)]) for s in starts])])
    keep = (t >= gap_at - 1.0) & (t <= gap_at + 1.6)
    start = gap_at - float(t[keep][0])  # the gap's start in the motion's own time
    angles = {f: v[keep] for f, v in rep.angles_deg.items()}
    motion = motion_from_samples(rep.time_s[keep], angles, 100.0, rep.label)
    faults = Faults(lose_finger=(("ring", start, 1.0),))
    gap = {}
    for mode in ("synergy", "hold"):
        config = LiveConfig(delay_s=0.25, on_finger_loss=mode, synergy_model=str(model))
        r, tap = demo(problem, motion, f"-lose-{mode}", config, faults=faults)
        assert r.stats.repaired_keyframes.get("ring", 0) >= 10, r.stats.repaired_keyframes
        assert r.stats.finger_losses == 1 and r.stats.stale_holds == 0
        tap.check_limits(problem, LiveConfig().max_rate_deg_s, LiveConfig().rate_hz)
        gap[mode] = r.follow(("ring",), (start + 0.1, start + 1.0))[0]
    assert gap["synergy"] <= 0.6 * gap["hold"], gap
