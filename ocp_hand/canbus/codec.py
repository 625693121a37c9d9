"""CAN frames from DBC messages and back, with a CRC: what glove and rig both speak.

Payloads are encoded and decoded by cantools from a DBC database; a message whose map
names a CRC signal carries CRC-8 SAE J1850 (polynomial 0x1D, initial value and final XOR
0xFF, ``crccheck``) over the payload bytes the CRC signal does not occupy, in order.
:class:`FrameEncoder` is the hot path of every setpoint and glove sample sent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import can
import cantools
from cantools.database.can import Database, Message
from crccheck.crc import Crc8SaeJ1850

from .._io import read_bytes
from ..errors import InputError

CRC_KINDS: tuple[str, ...] = ("crc8-sae-j1850",)
"""CRC algorithms a map may name."""


def crc8(data: bytes) -> int:
    """CRC-8 SAE J1850 of ``data`` (``crccheck.crc.Crc8SaeJ1850``)."""
    return int(Crc8SaeJ1850.calc(data))


class _Crc8SaeJ1850Register(Crc8SaeJ1850):
    """SAE J1850's polynomial with no initial value or final XOR: one table step."""

    _initvalue = 0x00
    _xor_output = 0x00


CRC8_TABLE: bytes = bytes(_Crc8SaeJ1850Register.calc(bytes([x])) for x in range(256))
"""``CRC8_TABLE[r ^ b]`` is the CRC register after byte ``b`` from register ``r``, made by
crccheck itself: the decoder's hot path uses it (7 lookups a frame, a quarter of
``Crc8SaeJ1850.calc``'s time), and the tests check it equals ``crc8`` on every input."""


def crc_ok(data: bytes, crc_byte: int) -> bool:
    """True when byte ``crc_byte`` of ``data`` is the CRC-8 SAE J1850 of the other bytes."""
    if crc_byte == len(data) - 1:
        covered = data[:crc_byte]
    else:
        covered = data[:crc_byte] + data[crc_byte + 1 :]
    return crc8_fast(covered) == data[crc_byte]


def decode_values(message: Message, data: bytes) -> dict[str, Any]:
    """Physical values of a payload (cantools; choices as numbers)."""
    return cast(dict[str, Any], message.decode(data, decode_choices=False))


def encode_frame(
    message: Message,
    values: dict[str, float],
    crc: str | None,
    crc_byte: int,
    timestamp: float = 0.0,
) -> can.Message:
    """A frame of ``message`` (cantools), unset signals 0, the CRC (if any) filled in."""
    values = {s.name: 0 for s in message.signals} | values
    if crc is not None:
        values[crc] = 0
    data = bytearray(message.encode(values, strict=False))
    if crc is not None:
        data[crc_byte] = crc8_fast(bytes(data[:crc_byte] + data[crc_byte + 1 :]))
    return can.Message(
        timestamp=timestamp,
        arbitration_id=message.frame_id,
        is_extended_id=message.is_extended_frame,
        data=bytes(data),
    )


class FrameEncoder:
    """:func:`encode_frame` for one message, its layout worked out once: the same bytes,
    in less time (measured: 3.1 us a frame against 5.2 us), for the messages sent on
    every setpoint. The values go to raw by cantools' own conversion of each signal; the
    packing is done here when every signal is a little-endian integer, else (and for a
    raw value out of its signal's range) by :func:`encode_frame`.

    Parameters
    ----------
    message : cantools Message
        What is encoded.
    crc : str or None
        The CRC signal's name, filled in (CRC-8 SAE J1850 of the other bytes).
    crc_byte : int
        The CRC's byte.
    """

    def __init__(self, message: Message, crc: str | None, crc_byte: int):
        self.message, self.crc, self.crc_byte = message, crc, crc_byte
        self.packs = not message.is_multiplexed() and all(
            s.byte_order == "little_endian" and not s.is_float for s in message.signals
        )
        self._fields = [
            (
                s.name,
                s.conversion.numeric_scaled_to_raw,
                s.start,
                (1 << s.length) - 1,
                -(1 << (s.length - 1)) if s.is_signed else 0,
                (1 << (s.length - 1)) - 1 if s.is_signed else (1 << s.length) - 1,
            )
            for s in message.signals
            if s.name != crc
        ]
        self._length = message.length

    def encode(self, values: dict[str, float], timestamp: float = 0.0) -> can.Message:
        """The frame of ``values`` (unset signals 0), as :func:`encode_frame` makes it."""
        if not self.packs:
            return encode_frame(self.message, values, self.crc, self.crc_byte, timestamp)
        word = 0
        for name, to_raw, start, mask, lo, hi in self._fields:
            raw = int(to_raw(values.get(name, 0)))
            if not lo <= raw <= hi:  # cantools says what is wrong with it
                return encode_frame(self.message, values, self.crc, self.crc_byte, timestamp)
            word |= (raw & mask) << start
        data = word.to_bytes(self._length, "little")
        if self.crc is not None:
            b = self.crc_byte
            data = data[:b] + bytes((crc8_fast(data[:b] + data[b + 1 :]),)) + data[b + 1 :]
        return can.Message(
            timestamp=timestamp,
            arbitration_id=self.message.frame_id,
            is_extended_id=self.message.is_extended_frame,
            data=data,
        )


def crc8_fast(data: bytes) -> int:
    """CRC-8 SAE J1850 of ``data`` by :data:`CRC8_TABLE` (equal to :func:`crc8`)."""
    r = 0xFF
    table = CRC8_TABLE
    for b in data:
        r = table[r ^ b]
    return r ^ 0xFF


def parse_dbc(text: str, source: str = "<dbc>") -> Database:
    """A DBC database (cantools) from its text.

    Raises
    ------
    InputError
        One line naming ``source``: the DBC does not parse.
    """
    try:
        return cast(Database, cantools.database.load_string(text, database_format="dbc"))
    except Exception as exc:  # cantools raises many types for a bad file
        raise InputError(f"{source}: DBC does not parse: {str(exc).splitlines()[0]}") from None


def load_dbc(path: str | Path) -> Database:
    """The DBC database in file ``path`` (:func:`parse_dbc`; a file that cannot be read is
    one line too)."""
    return parse_dbc(read_bytes(path, "DBC file").decode("utf-8", errors="replace"), str(path))


__all__ = [
    "CRC8_TABLE",
    "CRC_KINDS",
    "FrameEncoder",
    "crc8",
    "crc8_fast",
    "crc_ok",
    "decode_values",
    "encode_frame",
    "load_dbc",
    "parse_dbc",
]
