"""The glove protocol (data/glove.dbc and its map), the CRC, and a lab's own layout."""

from __future__ import annotations

import itertools
import os

import cantools
import pytest
from conftest import ROOT
from crccheck.crc import Crc8SaeJ1850
from helpers import LAB_DBC, LAB_MAP, lab_layout
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp_hand.canbus.codec import CRC8_TABLE, crc8, crc8_fast
from ocp_hand.errors import InputError
from ocp_hand.glove.layout import load_layout, parse_layout

DBC = ROOT / "data" / "glove.dbc"
MAP = ROOT / "data" / "glove_map.toml"
RIG_DBC = ROOT / "data" / "rig.dbc"
FINGERS = ("Thumb", "Index", "Middle", "Ring", "Little")


@pytest.fixture(scope="module")
def db():
    return cantools.database.load_file(DBC)


@pytest.fixture(scope="module")
def rig_db():
    return cantools.database.load_file(RIG_DBC)


def test_data_files_are_the_packaged_protocol():
    from ocp_hand.glove.layout import protocol_path
    from ocp_hand.rig.dbc import rig_dbc_path

    assert DBC.read_bytes() == protocol_path("glove.dbc").read_bytes()
    assert MAP.read_bytes() == protocol_path("glove_map.toml").read_bytes()
    assert RIG_DBC.read_bytes() == rig_dbc_path().read_bytes()


def test_the_glove_and_the_rig_have_a_protocol_each(db, rig_db):
    """The glove's DBC holds the glove's messages, the rig's its own; no frame ID is both."""
    assert all(m.name.startswith("Glove_") for m in db.messages)
    assert all(m.name.startswith("Rig_") or m.name == "EStop" for m in rig_db.messages)
    assert not {m.frame_id for m in db.messages} & {m.frame_id for m in rig_db.messages}


@pytest.mark.parametrize("which", ["glove", "rig"])
def test_every_message_is_classic_standard_and_fits(db, rig_db, which):
    for m in (db if which == "glove" else rig_db).messages:
        assert not m.is_extended_frame and m.frame_id < 0x800, m.name
        assert m.length == 8 and not m.is_fd
        bits = sorted((s.start, s.start + s.length) for s in m.signals)
        assert all(a[1] <= b[0] for a, b in itertools.pairwise(bits)), m.name


@pytest.mark.parametrize("finger", FINGERS)
def test_joint_frames_carry_angles_sequence_counter_crc(db, finger):
    a, b = db.get_message_by_name(f"Glove_{finger}_A"), db.get_message_by_name(f"Glove_{finger}_B")
    names = {s.name for s in a.signals} | {s.name for s in b.signals}
    assert {"MCP", "PIP", "DIP", "ABD", "Sequence", "Counter", "CRC"} <= names
    for m in (a, b):
        assert m.get_signal_by_name("Sequence").length == 16
        assert m.get_signal_by_name("Counter").length == 4
        assert m.get_signal_by_name("CRC").length == 8
        assert m.cycle_time == 10
    for m, j in ((a, "MCP"), (a, "PIP"), (b, "DIP"), (b, "ABD")):
        s = m.get_signal_by_name(j)
        assert s.is_signed and s.scale <= 0.01 and s.unit == "deg"


def test_status_rig_and_estop_messages(db, rig_db):
    st_ = db.get_message_by_name("Glove_Status")
    assert {"Battery", "SampleRate", "SensorFaults", "Serial", "Counter", "CRC"} <= {
        s.name for s in st_.signals
    }
    assert st_.cycle_time == 100
    for f in FINGERS:
        for kind in ("Setpoint", "Feedback"):
            m = rig_db.get_message_by_name(f"Rig_{kind}_{f}")
            assert {"MCP", "PIP", "DIP", "Counter", "CRC"} <= {s.name for s in m.signals}
    assert rig_db.get_message_by_name("Rig_Status").cycle_time == 100
    estop = rig_db.get_message_by_name("EStop")
    others = [*db.messages, *(m for m in rig_db.messages if m is not estop)]
    assert estop.frame_id < min(m.frame_id for m in others)


def test_crc_check_value():
    # the catalogue check value of CRC-8/SAE-J1850 over "123456789"
    assert crc8(b"123456789") == 0x4B == crc8_fast(b"123456789")
    assert len(CRC8_TABLE) == 256


@given(st.binary(min_size=0, max_size=16))
def test_fast_crc_equals_crccheck(data):
    assert crc8_fast(data) == Crc8SaeJ1850.calc(data)


@given(st.binary(min_size=7, max_size=7), st.integers(0, 55))
def test_crc_detects_every_single_bit_error(data, bit):
    flipped = bytearray(data)
    flipped[bit // 8] ^= 1 << (bit % 8)
    assert crc8(bytes(flipped)) != crc8(data)


def test_own_layout_maps_every_joint():
    layout = load_layout()
    assert layout.fingers == ("thumb", "index", "middle", "ring", "little")
    for f in layout.fingers:
        assert layout.joints_of(f) == ("mcp", "pip", "dip", "abd")
    assert layout.status is not None and layout.sample_rate_hz == 100.0
    assert all(m.crc_byte == 7 for m in layout.messages.values())


def test_lab_layout_parses():
    layout = lab_layout()
    assert layout.fingers == ("index", "middle")
    m = layout.message_named("HandFlex")
    assert m.crc_byte == 0 and m.counter_modulus == 16 and m.sequence is None
    assert m.cycle_s == pytest.approx(0.02)


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (('message = "HandFlex2"', 'message = "HandFlex3"'), "unknown DBC message"),
        (("signals.MidDip", "signals.MidDipp"), "unknown signal of HandFlex2 'MidDipp'"),
        (('joint = "mcp" }\nsignals.MidPip', 'joint = "knuckle" }\nsignals.MidPip'), "glove joint"),
        (('finger = "middle", joint = "mcp"', 'finger = "index", joint = "mcp"'), "already"),
        (("sign = -1 }\nsignals.IdxDip", "sign = 2 }\nsignals.IdxDip"), "must be 1 or -1"),
        (('crc = "Chk"\nsignals.Mid', 'crc = "MidMcp"\nsignals.Mid'), "8-bit signal"),
        (("[glove]", "[glovee]"), "unknown map table"),
        (("sample_rate_hz = 50.0", "sample_rate_hz = -1"), "must be > 0"),
    ],
)
def test_bad_map_is_one_clear_error(change, needle):
    bad = LAB_MAP.replace(*change, 1)
    assert bad != LAB_MAP
    with pytest.raises(InputError) as exc:
        parse_layout(LAB_DBC, bad, "lab")
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_bad_dbc_and_half_a_layout(tmp_path):
    with pytest.raises(InputError, match="DBC does not parse"):
        parse_layout(LAB_DBC.replace("BO_ 1280", "BO_ twelve"), LAB_MAP, "broken.dbc")
    (tmp_path / "lab.dbc").write_text(LAB_DBC)
    with pytest.raises(InputError, match="go together"):
        load_layout(tmp_path / "lab.dbc", None)
    with pytest.raises(InputError, match=r"does not exist|no such|cannot"):
        load_layout(tmp_path / "lab.dbc", tmp_path / "missing.toml")
    assert os.path.exists(tmp_path / "lab.dbc")


@settings(max_examples=300, deadline=None)
@given(st.data())
@pytest.mark.slow
def test_the_frame_encoder_equals_encode_frame(data):
    """The precompiled encoder of the messages sent on every setpoint gives cantools'
    bytes (through :func:`encode_frame`) for any values in the signals' ranges, and what
    cantools refuses (a raw value past its signal's width) it refuses alike."""
    from ocp_hand.canbus.codec import FrameEncoder, encode_frame

    db = cantools.database.load_file(DBC)
    m = data.draw(st.sampled_from(db.messages))
    crc = "CRC" if any(s.name == "CRC" for s in m.signals) else None
    enc = FrameEncoder(m, crc, 7)
    assert enc.packs
    values = {}
    for s in m.signals:
        if s.name == crc or not data.draw(st.booleans()):
            continue  # unset signals are 0
        lo = s.minimum if s.minimum is not None else 0
        hi = s.maximum if s.maximum is not None else (1 << s.length) - 1
        if s.scale == 1 and s.offset == 0:
            values[s.name] = data.draw(st.integers(int(lo), int(hi)))
        else:
            values[s.name] = data.draw(st.floats(lo, hi, allow_nan=False))
    a, b = encode_frame(m, values, crc, 7), enc.encode(values)
    assert a.data == b.data
    assert (a.arbitration_id, a.is_extended_id) == (b.arbitration_id, b.is_extended_id)
    wide = next(s for s in m.signals if s.name != crc)
    too_big = {wide.name: (float(1 << wide.length) * wide.scale) + wide.offset + 10 * wide.scale}
    with pytest.raises(OverflowError):
        encode_frame(m, too_big, crc, 7)
    with pytest.raises(OverflowError):
        enc.encode(too_big)
