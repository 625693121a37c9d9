"""The decoder on bytes: CRC first, counters, order, every discard counted by reason; and
the simulator -> decoder loop, clean and with faults, in memory and through every log format."""

from __future__ import annotations

import can
import numpy as np
import pytest
from conftest import ROOT
from helpers import lab_layout
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp_hand.canbus.codec import crc8
from ocp_hand.canbus.logs import read_log
from ocp_hand.glove.decode import DROP_REASONS, Decoder
from ocp_hand.glove.keyframes import decode_all, joint_series, series_to_keyframes
from ocp_hand.glove.layout import load_layout
from ocp_hand.glove.simulate import Faults, GloveSimulator, motion_from_keyframes
from ocp_hand.keyframes import read_keyframes

LAYOUT = load_layout()
INDEX_A = LAYOUT.message_named("Glove_Index_A")
POWER = ROOT / "data" / "full_hand_power_grasp_keyframes.csv"
RESOLUTION_DEG = 0.005  # half of the protocol's 0.01 deg


def frame(seq, mcp=1.0, pip=2.0, counter=None, t=None, crc_ok=True, msg=INDEX_A, length=8):
    """An Index_A frame encoded by cantools, its CRC by crccheck (optionally wrong)."""
    values = {"MCP": mcp, "PIP": pip, "Sequence": seq % 65536, "CRC": 0}
    values["Counter"] = (seq if counter is None else counter) % 16
    data = bytearray(msg.message.encode(values, strict=False))
    data[7] = crc8(bytes(data[:7])) ^ (0 if crc_ok else 0x01)
    return can.Message(
        timestamp=seq * 0.01 if t is None else t,
        arbitration_id=msg.message.frame_id,
        is_extended_id=False,
        data=bytes(data[:length]),
    )


def run(frames, **kw):
    dec = Decoder(LAYOUT, **kw)
    out = []
    for f in frames:
        out += dec.feed(f)
    out += dec.flush()
    return dec, out


def test_in_order_frames_decode_to_their_angles():
    dec, out = run([frame(s, mcp=s * 0.5, pip=-s) for s in range(10)])
    assert [s.sequence for s in out] == list(range(10))
    assert [s.angles_deg[("index", "mcp")] for s in out] == pytest.approx(
        [s * 0.5 for s in range(10)]
    )
    assert out[3].angles_deg[("index", "pip")] == pytest.approx(-3.0)
    c = dec.counts
    assert (c.received, c.decoded, c.lost, c.reordered, sum(c.dropped.values())) == (
        10,
        10,
        0,
        0,
        0,
    )


def test_bad_crc_is_dropped_before_it_touches_counter_state():
    # a corrupted frame claiming sequence 7 must not make 1..6 look lost, nor 7 a duplicate
    frames = [frame(0), frame(7, crc_ok=False), *[frame(s) for s in range(1, 9)]]
    dec, out = run(frames)
    assert dec.counts.dropped["crc"] == 1
    assert [s.sequence for s in out] == list(range(9))
    assert dec.counts.lost == 0 and dec.counts.dropped["duplicate"] == 0


def test_gap_counts_lost_duplicate_and_late_dropped():
    seqs = [0, 1, 2, 5, 5, 6, 7, 8, 9, 10, 11, 3]  # 3, 4 lost; 5 twice; 3 arrives too late
    dec, out = run([frame(s) for s in seqs])
    c = dec.counts
    assert c.lost == 2 and c.dropped["duplicate"] == 1 and c.dropped["late"] == 1
    assert [s.sequence for s in out] == [0, 1, 2, *range(5, 12)]


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_reordering_within_the_window_is_undone(data):
    n = 40
    order = list(range(n))
    i = 1
    while i < n:  # disjoint swaps of neighbours keep every frame within the window
        if data.draw(st.booleans()):
            order[i - 1], order[i] = order[i], order[i - 1]
            i += 1
        i += 1
    dec, out = run([frame(s) for s in order])
    assert [s.sequence for s in out] == list(range(n))
    assert dec.counts.lost == 0 and sum(dec.counts.dropped.values()) == 0
    assert dec.counts.reordered == sum(1 for i in range(1, n) if order[i] < max(order[:i]))


def test_sequence_wraps_at_16_bits():
    dec, out = run([frame(s) for s in range(65530, 65545)])
    assert [s.sequence for s in out] == list(range(65530, 65545))
    assert dec.counts.lost == 0


def test_counter_that_disagrees_with_the_sequence_is_dropped():
    dec, out = run([frame(0), frame(1), frame(2, counter=9), frame(3)])
    assert dec.counts.dropped["counter"] == 1
    assert [s.sequence for s in out] == [0, 1, 3]


def test_every_kind_of_bad_frame_is_counted_and_nothing_raises():
    bad = [
        can.Message(is_error_frame=True, timestamp=0.001),
        can.Message(arbitration_id=INDEX_A.message.frame_id, is_remote_frame=True, dlc=8),
        can.Message(arbitration_id=0x7FF, data=b"\x00" * 8, is_extended_id=False),
        can.Message(arbitration_id=INDEX_A.message.frame_id, data=b"\x00" * 8, is_extended_id=True),
        frame(1, length=6),
        frame(2, mcp=300.0),  # representable in 16 bits, outside the DBC range [-180, 180]
        can.Message(arbitration_id=INDEX_A.message.frame_id, data=b"", is_extended_id=False),
    ]
    dec, out = run([frame(0), *bad, frame(1)])
    d = dec.counts.dropped
    assert (d["error_frame"], d["remote"], d["unknown_id"], d["wrong_length"]) == (1, 1, 2, 2)
    assert d["out_of_range"] == 1
    assert [s.sequence for s in out] == [0, 1]
    assert set(dec.counts.as_dict()["dropped"]) == set(DROP_REASONS)


def test_timestamps_going_back_are_counted_not_dropped():
    dec, out = run([frame(0, t=1.0), frame(1, t=1.01), frame(2, t=0.5), frame(3, t=1.03)])
    assert dec.counts.time_backwards == 1 and len(out) == 4


def test_stale_spans_and_stale_fingers():
    times = [0.0, 0.01, 0.02, 0.2, 0.21]  # 180 ms with nothing: more than 3 cycles of 10 ms
    dec, _out = run([frame(s, t=t) for s, t in enumerate(times)])
    assert dec.counts.stale_spans == [("index", 0.02, 0.2)]
    assert "index" not in dec.stale(0.22) and "index" in dec.stale(0.26)
    assert "thumb" in dec.stale(0.0)  # never heard from


# -- simulator -> decoder ----------------------------------------------------------------


@pytest.fixture(scope="module")
def power():
    return read_keyframes(POWER)


def compare_keyframes(source, got):
    for f in source.names:
        assert np.allclose(got[f].time_s, source[f].time_s - source[f].time_s[0], atol=1e-9)
        err = np.abs(got[f].angles_deg[:, 1:] - source[f].angles_deg[:, 1:]).max()
        assert err <= RESOLUTION_DEG + 1e-9, (f, err)


def test_clean_simulation_reproduces_the_key_frames(power):
    sim = GloveSimulator(LAYOUT, motion_from_keyframes(power, 100.0), start_s=100.0)
    d = decode_all(sim.frames(), Decoder(LAYOUT))
    kf = series_to_keyframes(joint_series(d), 0.08, d.sample_rate_hz, "sim")
    compare_keyframes(power, kf)
    assert d.counts.lost == 0 and sum(d.counts.dropped.values()) == 0
    assert d.serial == 1 and d.sample_rate_hz == 100.0


ACCEPTANCE = Faults(drop=0.05, corrupt=0.02, duplicate=0.01, reorder=0.01, outage=(0.4, 0.2))


def decoder_view(counts):
    c = counts.as_dict()
    return {
        "crc": c["dropped"]["crc"],
        "duplicate": c["dropped"]["duplicate"],
        "error_frame": c["dropped"]["error_frame"],
        "reordered": c["reordered"],
        "lost": c["lost"],
        "decoded": c["decoded"],
        "status": c["status"],
    }


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
@pytest.mark.slow
def test_injected_faults_are_counted_exactly(power, seed):
    faults = Faults(**{**ACCEPTANCE.__dict__, "seed": seed, "error_frames": 0.01})
    sim = GloveSimulator(LAYOUT, motion_from_keyframes(power, 100.0, 3.0), faults, start_s=5.0)
    d = decode_all(sim.frames(), Decoder(LAYOUT))
    assert decoder_view(d.counts) == sim.injected.expected()
    inj = sim.injected
    assert min(inj.dropped, inj.corrupted, inj.duplicated, inj.reordered) > 0
    assert {f for f, _, _ in d.counts.stale_spans} == set(power.names)  # the outage


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log", ".csv", ".trc"])
def test_every_log_format_carries_the_faults_exactly(power, tmp_path, suffix):
    faults = Faults(**{**ACCEPTANCE.__dict__, "seed": 7})
    sim = GloveSimulator(LAYOUT, motion_from_keyframes(power, 100.0, 2.0), faults, start_s=1.7e9)
    path = tmp_path / f"glove{suffix}"
    with can.Logger(path) as writer:
        for msg in sim.frames():
            writer.on_message_received(msg)
    d = decode_all(read_log(path), Decoder(LAYOUT))
    assert decoder_view(d.counts) == sim.injected.expected()


def test_a_labs_own_layout_round_trips_through_the_simulator(power):
    lab = lab_layout()
    kf = read_keyframes(POWER)
    sim = GloveSimulator(lab, motion_from_keyframes(kf, 50.0), start_s=0.0)
    d = decode_all(sim.frames(), Decoder(lab))
    assert d.counts.decoded == 2 * sim.motion.n and d.counts.lost == 0
    got = series_to_keyframes(joint_series(d), 0.08, d.sample_rate_hz, "lab")
    assert got.names == ("index", "middle")
    for f in got.names:
        err = np.abs(got[f].angles_deg[:, 1:] - kf[f].angles_deg[:, 1:]).max()
        assert err <= 0.05 + 1e-9  # the lab's resolution is 0.1 deg


def test_lab_counter_without_sequence_finds_single_losses():
    lab = lab_layout()
    kf = read_keyframes(POWER)
    sim = GloveSimulator(lab, motion_from_keyframes(kf, 50.0), Faults(drop=0.05, seed=3), start_s=0)
    d = decode_all(sim.frames(), Decoder(lab))
    assert d.counts.lost == sim.injected.dropped > 0
