"""A glove's CAN layout: which DBC message and signal carries which finger joint.

The project's own protocol is ``glove.dbc`` (also at ``data/glove.dbc``) with its map
``glove_map.toml``; a lab with another glove passes its own DBC and a map in the same
format (``--dbc THEIRS.dbc --map THEIRS.toml``) and nothing else changes. The map
names, per message, the signals that carry joint angles (finger, joint, scale,
offset, sign), and which signals are the sample sequence number, the rolling counter
and the CRC; a ``[status]`` table names the heartbeat's signals. Map format::

    [glove]
    name = "our glove"
    sample_rate_hz = 100.0        # used when no status message says otherwise
    crc = "crc8-sae-j1850"        # the CRC of every message that has a crc signal

    [status]                      # optional
    message = "Glove_Status"
    sample_rate = "SampleRate"    # each optional
    battery = "Battery"
    sensor_faults = "SensorFaults"
    serial = "Serial"
    counter = "Counter"
    crc = "CRC"

    [[messages]]
    message = "Glove_Index_A"
    sequence = "Sequence"         # optional: the sample number (wraps at its bit length)
    counter = "Counter"           # optional: rolling counter (wraps at its bit length)
    crc = "CRC"                   # optional: 8 bits on a byte boundary
    signals.MCP = { finger = "index", joint = "mcp", scale = 1.0, offset = 0.0, sign = 1 }

Angle [deg] = ``sign * (scale * DBC physical value + offset)``; a calibration (see
:mod:`ocp_hand.glove.calibration`) then maps it to the anatomical angle.

The CRC is CRC-8 SAE J1850 (:mod:`ocp_hand.canbus.codec`).
"""

from __future__ import annotations

import hashlib
import os
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

from cantools.database.can import Database, Message

from .._io import read_bytes, read_text
from ..anthropometry import FINGERS
from ..canbus.codec import CRC_KINDS, parse_dbc
from ..errors import InputError, unknown_name

GLOVE_JOINTS: tuple[str, ...] = ("mcp", "pip", "dip", "abd")
"""Joints a glove reports per finger: flexion of MCP, PIP, DIP [deg] and MCP abduction."""


def protocol_path(name: str = "glove.dbc") -> Path:
    """Path of a file of the project's own protocol (``glove.dbc``, ``glove_map.toml``)."""
    return Path(str(resources.files("ocp_hand.glove").joinpath(name)))


@dataclass(frozen=True)
class JointSignal:
    """One DBC signal carrying one joint angle."""

    signal: str
    finger: str
    joint: str
    scale: float = 1.0
    offset: float = 0.0
    sign: float = 1.0
    minimum: float = float("-inf")
    """Smallest DBC physical value accepted (the DBC signal's minimum)."""
    maximum: float = float("inf")


@dataclass(frozen=True)
class MessageLayout:
    """One glove message: its DBC message, joint signals and integrity signals."""

    message: Message
    joints: tuple[JointSignal, ...]
    sequence: str | None = None
    sequence_modulus: int = 0
    counter: str | None = None
    counter_modulus: int = 0
    crc: str | None = None
    crc_byte: int = -1
    """Payload byte holding the CRC; the CRC covers every other byte."""
    cycle_s: float = 0.0
    """Cycle time [s] from the DBC (``GenMsgCycleTime``), 0 when it has none."""

    @cached_property
    def fingers(self) -> tuple[str, ...]:
        """Fingers this message carries joints of."""
        return tuple(dict.fromkeys(j.finger for j in self.joints))


@dataclass(frozen=True)
class StatusLayout:
    """The glove's status and heartbeat message."""

    message: Message
    signals: dict[str, str]
    """``role -> signal name``: roles sample_rate, battery, sensor_faults, serial."""
    counter: str | None = None
    counter_modulus: int = 0
    crc: str | None = None
    crc_byte: int = -1
    cycle_s: float = 0.0


@dataclass(frozen=True)
class GloveLayout:
    """A glove's whole CAN layout: its messages by frame ID and the status message."""

    name: str
    dbc: Database
    messages: dict[int, MessageLayout]
    status: StatusLayout | None
    sample_rate_hz: float
    source: str
    fingerprint: str = ""
    """Hash of the DBC and map text: a calibration names the layout it was made for."""
    notes: tuple[str, ...] = field(default=())

    @property
    def fingers(self) -> tuple[str, ...]:
        """Fingers the layout carries, in anatomical order."""
        have = {f for m in self.messages.values() for f in m.fingers}
        return tuple(f for f in FINGERS if f in have)

    def joints_of(self, finger: str) -> tuple[str, ...]:
        """Joints the layout carries for ``finger``."""
        have = {j.joint for m in self.messages.values() for j in m.joints if j.finger == finger}
        return tuple(j for j in GLOVE_JOINTS if j in have)

    def message_named(self, name: str) -> MessageLayout:
        """The glove message of DBC name ``name``."""
        for m in self.messages.values():
            if m.message.name == name:
                return m
        raise unknown_name("glove message", name, [m.message.name for m in self.messages.values()])


def _crc_byte(msg: Message, signal: str, where: str) -> int:
    sig = msg.get_signal_by_name(signal)
    # one whole byte k starts at bit 8k (little endian) or 8k + 7 (big endian, MSB first)
    aligned = sig.start % 8 == (7 if sig.byte_order == "big_endian" else 0)
    if sig.length != 8 or not aligned or sig.is_signed or sig.scale != 1 or sig.offset:
        raise InputError(
            f"{where}: CRC signal {signal!r} of {msg.name} must be an unsigned, unscaled "
            f"8-bit signal on a byte boundary"
        )
    return int(sig.start // 8)


def _signal(msg: Message, name: Any, where: str) -> str:
    if not isinstance(name, str):
        raise InputError(f"{where}: must be a signal name (a string), got {name!r}")
    if name not in {s.name for s in msg.signals}:
        raise unknown_name(f"signal of {msg.name}", name, [s.name for s in msg.signals])
    return name


def _modulus(msg: Message, name: str) -> int:
    return 1 << msg.get_signal_by_name(name).length


def _cycle_s(msg: Message) -> float:
    return float(msg.cycle_time or 0) / 1000.0


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where}: must be a number, got {value!r}")
    return float(value)


def _message(db: Database, name: Any, where: str) -> Message:
    if not isinstance(name, str):
        raise InputError(f"{where}: must be a message name (a string), got {name!r}")
    try:
        return db.get_message_by_name(name)
    except KeyError:
        raise unknown_name(
            f"DBC message ({where})",
            name,
            [m.name for m in db.messages],
            "the DBC's messages: python -m cantools dump DBC",
        ) from None


def _joint_signals(msg: Message, table: Any, where: str) -> tuple[JointSignal, ...]:
    if not isinstance(table, dict) or not table:
        raise InputError(f"{where}: needs a table of joint signals")
    out = []
    for sig_name, spec in table.items():
        w = f"{where}.{sig_name}"
        _signal(msg, sig_name, w)
        if not isinstance(spec, dict):
            raise InputError(f"{w}: must be a table (finger, joint, scale, offset, sign)")
        unknown = set(spec) - {"finger", "joint", "scale", "offset", "sign"}
        if unknown:
            raise InputError(f"{w}: unknown key {sorted(unknown)[0]!r}")
        finger, joint = spec.get("finger"), spec.get("joint")
        if finger not in FINGERS:
            raise unknown_name(f"finger ({w})", str(finger), FINGERS)
        if joint not in GLOVE_JOINTS:
            raise unknown_name(f"glove joint ({w})", str(joint), GLOVE_JOINTS)
        sign = _number(spec.get("sign", 1), f"{w}.sign")
        if sign not in (1.0, -1.0):
            raise InputError(f"{w}.sign: must be 1 or -1, got {sign:g}")
        scale = _number(spec.get("scale", 1.0), f"{w}.scale")
        if scale == 0:
            raise InputError(f"{w}.scale: must not be 0")
        sig = msg.get_signal_by_name(sig_name)
        out.append(
            JointSignal(
                sig_name,
                finger,
                joint,
                scale,
                _number(spec.get("offset", 0.0), f"{w}.offset"),
                sign,
                float(sig.minimum) if sig.minimum is not None else float("-inf"),
                float(sig.maximum) if sig.maximum is not None else float("inf"),
            )
        )
    return tuple(out)


def parse_layout(dbc_text: str, map_text: str, source: str = "<layout>") -> GloveLayout:
    """A :class:`GloveLayout` from DBC text and map TOML text.

    Raises
    ------
    InputError
        A DBC that does not parse, a map that names a message or signal the DBC lacks,
        a joint given twice, a CRC signal not on a byte, an unknown key.
    """
    db = parse_dbc(dbc_text, source)
    try:
        doc = tomllib.loads(map_text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: map is not valid TOML: {exc}") from None
    unknown = set(doc) - {"glove", "status", "messages"}
    if unknown:
        raise InputError(f"{source}: unknown map table [{sorted(unknown)[0]}]")
    glove = doc.get("glove", {})
    name = str(glove.get("name", "glove"))
    rate = _number(glove.get("sample_rate_hz", 100.0), f"{source}: glove.sample_rate_hz")
    if not rate > 0:
        raise InputError(f"{source}: glove.sample_rate_hz must be > 0, got {rate:g}")
    crc_kind = glove.get("crc", CRC_KINDS[0])
    if crc_kind not in CRC_KINDS:
        raise unknown_name(f"CRC ({source}: glove.crc)", str(crc_kind), CRC_KINDS)
    entries = doc.get("messages")
    if not isinstance(entries, list) or not entries:
        raise InputError(f"{source}: the map has no [[messages]]")
    messages: dict[int, MessageLayout] = {}
    seen: dict[tuple[str, str], str] = {}
    for i, entry in enumerate(entries):
        where = f"{source}: messages[{i}]"
        if not isinstance(entry, dict):
            raise InputError(f"{where}: must be a table")
        unknown = set(entry) - {"message", "sequence", "counter", "crc", "signals"}
        if unknown:
            raise InputError(f"{where}: unknown key {sorted(unknown)[0]!r}")
        msg = _message(db, entry.get("message"), f"{where}.message")
        if msg.frame_id in messages:
            raise InputError(f"{where}: message {msg.name} is mapped twice")
        joints = _joint_signals(msg, entry.get("signals"), f"{where}.signals")
        for j in joints:
            key = (j.finger, j.joint)
            if key in seen:
                raise InputError(f"{where}: {j.finger} {j.joint} is already carried by {seen[key]}")
            seen[key] = f"{msg.name}.{j.signal}"
        seq = entry.get("sequence")
        cnt = entry.get("counter")
        crc = entry.get("crc")
        messages[msg.frame_id] = MessageLayout(
            msg,
            joints,
            _signal(msg, seq, f"{where}.sequence") if seq is not None else None,
            _modulus(msg, seq) if seq is not None else 0,
            _signal(msg, cnt, f"{where}.counter") if cnt is not None else None,
            _modulus(msg, cnt) if cnt is not None else 0,
            _signal(msg, crc, f"{where}.crc") if crc is not None else None,
            _crc_byte(msg, crc, f"{where}.crc") if crc is not None else -1,
            _cycle_s(msg),
        )
    status = None
    if "status" in doc:
        st = doc["status"]
        where = f"{source}: status"
        roles = ("sample_rate", "battery", "sensor_faults", "serial")
        unknown = set(st) - {"message", "counter", "crc", *roles}
        if unknown:
            raise InputError(f"{where}: unknown key {sorted(unknown)[0]!r}")
        msg = _message(db, st.get("message"), f"{where}.message")
        if msg.frame_id in messages:
            raise InputError(f"{where}: message {msg.name} is also a joint message")
        cnt, crc = st.get("counter"), st.get("crc")
        status = StatusLayout(
            msg,
            {r: _signal(msg, st[r], f"{where}.{r}") for r in roles if r in st},
            _signal(msg, cnt, f"{where}.counter") if cnt is not None else None,
            _modulus(msg, cnt) if cnt is not None else 0,
            _signal(msg, crc, f"{where}.crc") if crc is not None else None,
            _crc_byte(msg, crc, f"{where}.crc") if crc is not None else -1,
            _cycle_s(msg),
        )
    digest = hashlib.sha256(dbc_text.encode() + b"\0" + map_text.encode()).hexdigest()[:16]
    return GloveLayout(name, db, messages, status, rate, source, digest)


def load_layout(
    dbc: str | os.PathLike[str] | None = None, map_path: str | os.PathLike[str] | None = None
) -> GloveLayout:
    """The layout of DBC file ``dbc`` read through map ``map_path``; the project's own
    protocol when both are None.

    Raises
    ------
    InputError
        One of the two given without the other, a file that cannot be read, or a bad
        layout (see :func:`parse_layout`).
    """
    if (dbc is None) != (map_path is None):
        raise InputError("--dbc and --map go together: a lab's DBC needs its map, and back")
    dbc_p = Path(dbc) if dbc is not None else protocol_path("glove.dbc")
    map_p = Path(map_path) if map_path is not None else protocol_path("glove_map.toml")
    dbc_text = read_bytes(dbc_p, "DBC file").decode("utf-8", errors="replace")
    map_text = read_text(map_p, "glove map")
    return parse_layout(dbc_text, map_text, f"{dbc_p} + {map_p.name}")


__all__ = [
    "GLOVE_JOINTS",
    "GloveLayout",
    "JointSignal",
    "MessageLayout",
    "StatusLayout",
    "load_layout",
    "parse_layout",
    "protocol_path",
]
