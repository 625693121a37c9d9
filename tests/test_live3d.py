"""The 3D hand on the rig: which joints a rig drives (``[rig] actuated``), the setpoint
frames that carry them (decoded here by cantools from the DBC, not by our decoder), a
CiA 402 node per driven joint, and the live loop from glove abduction to rig setpoints."""

from __future__ import annotations

import time
from pathlib import Path

import can
import numpy as np
import pytest
from helpers import assert_one_line, run

from ocp_hand.actuation import actuated_joints, rig_limits
from ocp_hand.canbus.codec import crc_ok, decode_values, load_dbc
from ocp_hand.errors import InputError
from ocp_hand.glove.layout import load_layout
from ocp_hand.glove.simulate import motion_from_keyframes
from ocp_hand.live.demo import run_demo
from ocp_hand.live.loop import LiveConfig, LiveLoop
from ocp_hand.problem import load_problem, parse_problem
from ocp_hand.rig.dbc import DbcRig, DbcRigSimulator, rig_dbc_path
from ocp_hand.sources import load_keyframes

ROOT = Path(__file__).resolve().parents[1]
HAND_3D = ROOT / "problems" / "full_hand_3d_power_grasp.toml"
PAPER = ROOT / "problems" / "paper_single_finger.toml"
LAYOUT = load_layout(None, None)
RIG_DB = load_dbc(rig_dbc_path())


@pytest.fixture(scope="module")
def hand3d():
    return load_problem(HAND_3D)


def _with_rig(problem_path: Path, rig_toml: str, tmp_path: Path) -> Path:
    text = problem_path.read_text().replace(
        'file = "../data/', f'file = "{(ROOT / "data").as_posix()}/'
    )
    out = tmp_path / "with_rig.toml"
    out.write_text(text + "\n[rig]\n" + rig_toml + "\n")
    return out


def test_the_rig_drives_every_free_joint_or_what_its_configuration_says(hand3d):
    """ "all": every joint not fixed nor bound to one value (the index's and middle's cmc
    have bounds [0, 0]; the palm arch is free here); "flexion": no abduction; a list: those
    joints of each finger. The planar finger: MCP, PIP, DIP, as ever."""
    every = actuated_joints(hand3d.hand)
    assert every["thumb"] == ("cmc", "cmc_abd", "mcp", "ip")
    assert every["index"] == every["middle"] == ("mcp_abd", "mcp", "pip", "dip")
    assert every["ring"] == every["little"] == ("cmc", "mcp_abd", "mcp", "pip", "dip")
    flexion = actuated_joints(hand3d.hand, "flexion")
    assert flexion["thumb"] == ("cmc", "mcp", "ip")
    assert flexion["index"] == ("mcp", "pip", "dip")
    assert flexion["ring"] == ("cmc", "mcp", "pip", "dip")
    named = actuated_joints(hand3d.hand, ("mcp", "mcp_abd"))
    assert named["thumb"] == ("mcp",) and named["index"] == ("mcp_abd", "mcp")
    paper = load_problem(PAPER)
    assert actuated_joints(paper.hand) == {"index": ("mcp", "pip", "dip")}
    assert actuated_joints(paper.hand, "flexion") == {"index": ("mcp", "pip", "dip")}
    with pytest.raises(InputError, match="no finger of the problem has joint 'wrist'"):
        actuated_joints(hand3d.hand, ("wrist",))
    with pytest.raises(InputError, match="would drive no joint of the index"):
        actuated_joints(paper.hand, ("cmc",))  # the planar cmc is given, never driven


@pytest.mark.parametrize(
    ("rig_toml", "needle"),
    [
        ('actuated = "everything"', "expected 'all' or 'flexion' or a list of joints"),
        ('actuated = ["mcp", "wrist"]', "no finger of the problem has joint 'wrist'"),
        ("actuated = []", "expected a non-empty list of joint names"),
        ('actuated = "all"\nspeed = 3', "unknown key 'rig.speed'"),
    ],
)
def test_a_bad_rig_table_is_one_line(tmp_path, capsys, rig_toml, needle):
    problem = _with_rig(HAND_3D, rig_toml, tmp_path)
    out = tmp_path / "out.csv"
    status, err, _ = run(capsys, "solve", str(problem), "-o", str(out))
    assert_one_line(status, err, needle)
    assert not out.exists()


class FrameTap:
    """Every rig setpoint frame on a channel, decoded by cantools from the DBC."""

    def __init__(self, channel: str):
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.frames: list[tuple[str, dict[str, float]]] = []
        self.notifier = can.Notifier(self.bus, [self.on_frame], timeout=0.05)

    def on_frame(self, msg: can.Message) -> None:
        try:
            m = RIG_DB.get_message_by_frame_id(msg.arbitration_id)
        except KeyError:
            return
        if m.name.startswith("Rig_Setpoint"):
            assert crc_ok(bytes(msg.data), 7)
            self.frames.append((m.name, decode_values(m, bytes(msg.data))))

    def close(self) -> None:
        self.notifier.stop()
        self.bus.shutdown()


@pytest.mark.parametrize("actuated", ["all", "flexion"])
def test_the_dbc_rig_carries_every_driven_joint_and_only_those(hand3d, actuated):
    """Setpoints of the 3D hand go out in Rig_Setpoint_<F> and Rig_Setpoint3D_<F>, each
    joint in the signal of its name (0.01 deg); a joint not driven is 0, and a message
    with no driven joint is not sent; the simulated rig takes each joint's target and
    answers with its positions in Rig_Feedback and Rig_Feedback3D."""
    joints = actuated_joints(hand3d.hand, actuated)
    channel = f"rig3d-{actuated}"
    limits = rig_limits({f.name: f.bounds_deg for f in hand3d.hand.fingers}, joints)
    start = {
        f: np.array([min(max(5.0, lo), hi) for lo, hi in lim.values()]) for f, lim in limits.items()
    }
    sim = DbcRigSimulator(can.Bus(interface="virtual", channel=channel), limits, start)
    tap = FrameTap(channel)
    rig = DbcRig(can.Bus(interface="virtual", channel=channel), joints)
    try:
        measured = rig.start(timeout_s=2.0)
        for f in joints:  # the rig's feedback of every driven joint, in order
            np.testing.assert_allclose(measured[f], start[f], atol=0.01 + 1e-9)
        rng = np.random.default_rng(3)
        wanted = {
            f: np.array([rng.uniform(lo, hi) for lo, hi in limits[f].values()]) for f in joints
        }
        rig.send(wanted)
        time.sleep(0.1)
    finally:
        rig.stop()
        sim.stop()
        tap.close()
    sent = {name: v for name, v in tap.frames}
    for f, js in joints.items():
        title = f.capitalize()
        carried = {}
        for name in (f"Rig_Setpoint_{title}", f"Rig_Setpoint3D_{title}"):
            if name not in sent:
                continue
            for s, v in sent[name].items():
                if s not in ("Counter", "Mode", "CRC"):
                    carried[s.lower()] = v
        for k, j in enumerate(js):
            assert carried[j] == pytest.approx(wanted[f][k], abs=0.005 + 1e-9), (f, j)
        assert all(v == 0 for j, v in carried.items() if j not in js), (f, carried)
        # the 3D message goes out exactly when a joint outside MCP, PIP, DIP is driven
        assert (f"Rig_Setpoint3D_{title}" in sent) == bool(set(js) - {"mcp", "pip", "dip"})
        np.testing.assert_allclose(sim.targets[f], wanted[f], atol=0.005 + 1e-9)
    if actuated == "flexion":  # a rig without abduction: no abduction frame of a long finger
        assert "Rig_Setpoint3D_Index" not in sent and "Rig_Setpoint3D_Middle" not in sent


def test_a_driven_joint_no_message_carries_is_refused_before_sending():
    with pytest.raises(InputError, match=r"has no Rig_Setpoint signal for index\.wrist"):
        DbcRig(can.Bus(interface="virtual", channel="rig3d-bad"), {"index": ("mcp", "wrist")})


def test_the_canopen_rig_has_a_node_per_driven_joint(hand3d):
    from ocp_hand.rig.cia402 import assign_node_ids

    joints = actuated_joints(hand3d.hand)
    ids = assign_node_ids(joints)
    assert list(ids) == [(f, j) for f, js in joints.items() for j in js]
    assert sorted(ids.values()) == list(range(1, 23))  # 4 + 4 + 4 + 5 + 5 driven joints
    flex = assign_node_ids(actuated_joints(hand3d.hand, "flexion"))
    assert len(flex) == 3 + 3 + 3 + 4 + 4 and not any(j.endswith("_abd") for _, j in flex)
    with pytest.raises(InputError, match=r"drives no joint index\.mcp_abd"):
        assign_node_ids(actuated_joints(hand3d.hand, "flexion"), "index.mcp_abd=40")


def test_3d_key_frames_play_their_abduction_on_the_glove(hand3d):
    """The glove simulator plays a 3D key-frame file's abduction (mcp_abd, the thumb's
    cmc_abd) and the thumb's IP on its DIP signal, through every key frame."""
    kf = load_keyframes(hand3d)
    motion = motion_from_keyframes(kf, 100.0)
    for f, k in kf.fingers.items():
        abd = "cmc_abd" if f == "thumb" else "mcp_abd"
        idx = np.rint((k.time_s - k.time_s[0]) * 100.0).astype(int)
        col = k.joints.index(abd)
        np.testing.assert_allclose(
            motion.angles_deg[(f, "abd")][idx], k.angles_deg[:, col], atol=1e-9
        )
    thumb = kf["thumb"]
    idx = np.rint((thumb.time_s - thumb.time_s[0]) * 100.0).astype(int)
    np.testing.assert_allclose(
        motion.angles_deg[("thumb", "dip")][idx],
        thumb.angles_deg[:, thumb.joints.index("ip")],
        atol=1e-9,
    )


def test_the_live_loop_needs_the_gloves_abduction_for_the_3d_hand(hand3d, tmp_path):
    """A glove layout without abduction signals cannot give the 3D hand's key frames."""
    from ocp_hand.live.loop import check_live

    text = (ROOT / "data" / "glove_map.toml").read_text()
    no_abd = "\n".join(line for line in text.splitlines() if 'joint = "abd"' not in line)
    path = tmp_path / "map.toml"
    path.write_text(no_abd)
    layout = load_layout(ROOT / "data" / "glove.dbc", path)
    with pytest.raises(InputError, match=r"glove layout has no thumb\.abd"):
        check_live(hand3d, layout, LiveConfig())
    check_live(load_problem(PAPER), layout, LiveConfig())  # the planar hand does without


@pytest.mark.realtime
def test_the_rig_follows_the_3d_hand(hand3d):
    """The whole chain on virtual buses with the 3D hand: the glove's abduction into the
    key frames, the sliding window in 3D, every driven joint in the setpoints, within its
    bounds and rate limit; the rig's joints the glove measures follow it."""
    motion = motion_from_keyframes(load_keyframes(hand3d), 100.0)
    tap = FrameTap("ocp-hand-demo-rig-3d")
    try:
        r = run_demo(hand3d, LAYOUT, motion, LiveConfig(), tag="-3d")
    finally:
        tap.close()
    st = r.stats
    assert st.stopped_by == "duration" and st.solves >= 10 and st.solve_failures == 0
    assert r.follow_rms_deg <= 15.0, r.follow_rms_deg  # see the planar test in test_live
    names = {name for name, _ in tap.frames}
    assert {f"Rig_Setpoint3D_{f.capitalize()}" for f in hand3d.hand.names} <= names
    joints = actuated_joints(hand3d.hand)
    for _, positions in r.rig_history:
        for f, pos in positions.items():
            b = hand3d.hand[f].bounds_deg
            lo = np.array([b[j][0] for j in joints[f]])
            hi = np.array([b[j][1] for j in joints[f]])
            assert np.all(pos >= lo - 1e-9) and np.all(pos <= hi + 1e-9)
    # the rig's index abduction followed the glove's (the power grasp closes the spread)
    abd = np.array([h[1]["index"][0] for h in r.rig_history])
    assert abd.max() - abd.min() > 5.0


def test_a_3d_problem_with_a_flexion_rig_builds_its_loop(hand3d):
    """``[rig] actuated = "flexion"``: the loop's limiter and worker columns have only the
    flexion joints."""
    p = parse_problem(
        HAND_3D.read_text() + '\n[rig]\nactuated = "flexion"\n', str(HAND_3D), HAND_3D.parent
    )
    bus = can.Bus(interface="virtual", channel="flex-3d")
    try:
        loop = LiveLoop(p, LAYOUT, bus, _NoRig(), LiveConfig())  # type: ignore[arg-type]
    finally:
        bus.shutdown()
    assert loop.rig_joints["index"] == ("mcp", "pip", "dip")
    assert loop.rig_joints["thumb"] == ("cmc", "mcp", "ip")
    assert loop.limiter.lower_deg["thumb"].shape == (3,)


class _NoRig:
    """Stands for a rig a loop is built with and never started."""

    state = None
