"""Pure decoding of glove frames: ``can.Message`` in, checked samples out, every discard counted.

Checks, in order, for each frame (:meth:`Decoder.feed`):

1. error frames, remote frames, unknown IDs (or an extended ID where the layout has a
   standard one) and wrong lengths are dropped;
2. the CRC: a frame that fails it is dropped *before* anything else is read from it, so
   a corrupted frame never touches the counter or sequence state;
3. the values: a joint signal outside its DBC range is dropped (``out_of_range``);
4. the rolling counter against the sequence number: both must advance by the same
   amount since the message's last accepted frame (modulo the counter's range), else
   the frame is dropped (``counter``);
5. order: frames are put back in sequence order within a window of
   :attr:`Decoder.reorder_window` frames per message; a frame seen before is dropped
   (``duplicate``), one older than the window (``late``); the first frames of a message
   are held until the window is full, so that a reordered start is put right too; a gap
   in the sequence, once
   the window has passed it, counts its frames as ``lost``. With no sequence signal the
   rolling counter plays its part (gaps then only modulo the counter's range).

A timestamp earlier than the previous frame's is counted (``time_backwards``) but the
frame is kept: the sequence number, not the bus time, orders samples. A joint whose sensor
the status message flags (``SensorFaults``: bit ``4 * finger + joint``, fingers thumb..little,
joints MCP, PIP, DIP, ABD) is taken out of every sample from the status frame that sets its
bit to the one that clears it (``faulted`` counts the samples; each finger's span is
recorded): its readings are not data. A finger with no
accepted frame for ``stale_cycles`` cycle times is stale; each such span is recorded.
Nothing here raises on a frame.
"""

from __future__ import annotations

import bisect
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import can

from ..anthropometry import FINGERS
from ..canbus.codec import crc_ok, decode_values
from .calibration import Calibration
from .layout import GLOVE_JOINTS, GloveLayout, MessageLayout, StatusLayout

DROP_REASONS: tuple[str, ...] = (
    "error_frame",
    "remote",
    "unknown_id",
    "wrong_length",
    "crc",
    "out_of_range",
    "undecodable",
    "counter",
    "duplicate",
    "late",
)
"""Why a frame was dropped, in the order the checks run."""
REORDER_WINDOW = 4
"""Frames per message held back to put reordered frames in order (40 ms at 100 Hz)."""
STALE_CYCLES = 3
"""A finger is stale after this many cycle times with no accepted frame."""
RECENT = 64
"""Sequence numbers per message remembered to tell duplicates from late frames."""


@dataclass(slots=True)
class Sample:
    """Joint angles from one accepted frame.

    Attributes
    ----------
    t_s : float
        The frame's bus timestamp [s].
    sequence : int
        Sample sequence number, unwrapped (it keeps counting past the signal's range);
        -1 when the layout has no sequence signal.
    message : str
        DBC message name.
    angles_deg : dict
        ``(finger, joint) -> angle`` [deg], calibrated when a calibration is given.
    """

    t_s: float
    sequence: int
    message: str
    angles_deg: dict[tuple[str, str], float]


@dataclass
class GloveStatus:
    """The last status frame: battery [%], sample rate [Hz], sensor fault bits, serial."""

    t_s: float = float("nan")
    battery: float | None = None
    sample_rate: float | None = None
    sensor_faults: int = 0
    serial: int | None = None


@dataclass
class DecodeCounts:
    """What the decoder saw: frames in, accepted, dropped by reason, lost, stale spans."""

    received: int = 0
    decoded: int = 0
    status: int = 0
    dropped: Counter[str] = field(default_factory=Counter)
    lost: int = 0
    reordered: int = 0
    time_backwards: int = 0
    stale_spans: list[tuple[str, float, float]] = field(default_factory=list)
    """``(finger, from_s, to_s)``: no accepted frame of the finger in between."""
    faulted: int = 0
    """Samples with a joint taken out because its sensor was flagged faulty."""
    fault_spans: list[tuple[str, float, float]] = field(default_factory=list)
    """``(finger, from_s, to_s)``: the finger's sensors flagged (to_s inf: to the end)."""

    def as_dict(self) -> dict[str, Any]:
        """Plain types, every reason present, for JSON."""
        return {
            "received": self.received,
            "decoded": self.decoded,
            "status": self.status,
            "dropped": {r: int(self.dropped.get(r, 0)) for r in DROP_REASONS},
            "dropped_total": int(sum(self.dropped.values())),
            "lost": self.lost,
            "reordered": self.reordered,
            "time_backwards": self.time_backwards,
            "stale_spans": [
                {"finger": f, "from_s": round(a, 6), "to_s": round(b, 6)}
                for f, a, b in self.stale_spans
            ],
            "faulted": self.faulted,
            "fault_spans": [
                {"finger": f, "from_s": round(a, 6), "to_s": round(b, 6) if b < 1e300 else None}
                for f, a, b in self.fault_spans
            ],
        }

    def line(self) -> str:
        """One line for the terminal."""
        drops = ", ".join(f"{r} {n}" for r, n in sorted(self.dropped.items()) if n) or "none"
        return (
            f"frames {self.received}: decoded {self.decoded}, status {self.status}, "
            f"dropped {sum(self.dropped.values())} ({drops}), lost {self.lost}, "
            f"reordered {self.reordered}, timestamps back {self.time_backwards}, "
            f"stale spans {len(self.stale_spans)}"
            + (
                f", sensor faults {len(self.fault_spans)} ({self.faulted} samples)"
                if self.fault_spans
                else ""
            )
        )


@dataclass
class _Order:
    """Per-message ordering state: the reorder buffer and what was released."""

    modulus: int
    released: int | None = None
    """Unwrapped key of the last released frame."""
    newest: int | None = None
    pending: dict[int, Sample] = field(default_factory=dict)
    recent: set[int] = field(default_factory=set)
    last_counter: tuple[int, int] | None = None
    """``(sequence, counter)`` of the last accepted frame, for the counter check."""

    def unwrap(self, key: int) -> int:
        ref = self.newest if self.newest is not None else key
        half = self.modulus // 2
        return ref + ((key - ref + half) % self.modulus) - half


class Decoder:
    """Decodes one glove's frames (see the module docstring for the checks).

    Parameters
    ----------
    layout : GloveLayout
        The glove's messages.
    calibration : Calibration, optional
        Applied to every angle; None for the layout's angles as they are.
    reorder_window : int
        Frames per message held back to undo reordering.
    stale_cycles : float
        Cycle times without an accepted frame after which a finger is stale.
    """

    def __init__(
        self,
        layout: GloveLayout,
        calibration: Calibration | None = None,
        reorder_window: int = REORDER_WINDOW,
        stale_cycles: float = STALE_CYCLES,
    ):
        if calibration is not None:
            calibration.check_layout(layout)
        self.layout = layout
        self.calibration = calibration
        self.reorder_window = int(reorder_window)
        self.stale_cycles = float(stale_cycles)
        self.counts = DecodeCounts()
        self.status = GloveStatus()
        self._order = {
            fid: _Order(m.sequence_modulus or m.counter_modulus)
            for fid, m in layout.messages.items()
        }
        self._last_t = float("-inf")
        self._finger_last: dict[str, float] = {}
        self._fault_times: list[float] = []
        """Bus times at which the status message's fault bits changed, in order."""
        self._fault_bits: list[int] = []
        self._fault_open: dict[str, float] = {}
        # each finger's shortest message cycle [s] (the DBC's, else the sample period)
        self.cycle_s: dict[str, float] = {
            f: min(
                (m.cycle_s for m in layout.messages.values() if f in m.fingers and m.cycle_s),
                default=1.0 / layout.sample_rate_hz,
            )
            for f in layout.fingers
        }
        # per message, everything the hot path needs, looked up once
        self._plan: dict[int, tuple[MessageLayout, tuple[tuple[Any, ...], ...]]] = {}
        for fid, m in layout.messages.items():
            joints = []
            for j in m.joints:
                gain, offset = (
                    calibration.gain_offset(j.finger, j.joint)
                    if calibration is not None
                    else (1.0, 0.0)
                )
                # angle = gain * sign * (scale * v + offset_map) + offset = a * v + b
                a = gain * j.sign * j.scale
                b = gain * j.sign * j.offset + offset
                joints.append((j.signal, (j.finger, j.joint), j.minimum, j.maximum, a, b))
            self._plan[fid] = (m, tuple(joints))

    # -- the checks -----------------------------------------------------------------------

    def _drop(self, reason: str) -> list[Sample]:
        self.counts.dropped[reason] += 1
        return []

    def feed(self, msg: can.Message) -> list[Sample]:
        """Check and decode one frame; the samples it releases, in sequence order."""
        counts = self.counts
        counts.received += 1
        if msg.is_error_frame:
            return self._drop("error_frame")
        if msg.is_remote_frame:
            return self._drop("remote")
        t = float(msg.timestamp)
        if t < self._last_t:
            counts.time_backwards += 1
        else:
            self._last_t = t
        fid = msg.arbitration_id
        plan = self._plan.get(fid)
        if plan is None or msg.is_extended_id != plan[0].message.is_extended_frame:
            st = self.layout.status
            if st is not None and fid == st.message.frame_id:
                return self._status(msg, st)
            return self._drop("unknown_id")
        layout, joints = plan
        data = bytes(msg.data)
        if len(data) != layout.message.length:
            return self._drop("wrong_length")
        if layout.crc_byte >= 0 and not crc_ok(data, layout.crc_byte):
            return self._drop("crc")
        try:
            values = decode_values(layout.message, data)
        except Exception:  # cantools: a payload it cannot read
            return self._drop("undecodable")
        angles = {}
        for signal, key, lo, hi, a, b in joints:
            v = values[signal]
            if not lo <= v <= hi:
                return self._drop("out_of_range")
            angles[key] = a * v + b
        return self._order_frame(layout, values, Sample(t, -1, layout.message.name, angles))

    def _status(self, msg: can.Message, st: StatusLayout) -> list[Sample]:
        data = bytes(msg.data)
        if len(data) != st.message.length:
            return self._drop("wrong_length")
        if st.crc_byte >= 0 and not crc_ok(data, st.crc_byte):
            return self._drop("crc")
        try:
            values = decode_values(st.message, data)
        except Exception:
            return self._drop("undecodable")
        self.counts.status += 1
        s = self.status
        s.t_s = float(msg.timestamp)
        for role, sig in st.signals.items():
            v = values[sig]
            if role == "sensor_faults":
                self._faults_changed(s.t_s, int(v))
                s.sensor_faults = int(v)
            elif role == "serial":
                s.serial = int(v)
            else:
                setattr(s, role, float(v))
        return []

    def _faults_changed(self, t: float, bits: int) -> None:
        """Record a status frame's fault bits when they change (spans per finger)."""
        if bits == (self._fault_bits[-1] if self._fault_bits else 0):
            return
        self._fault_times.append(t)
        self._fault_bits.append(bits)
        n = len(GLOVE_JOINTS)
        for fi, finger in enumerate(FINGERS):
            on = bool((bits >> (n * fi)) & ((1 << n) - 1))
            if on and finger not in self._fault_open:
                self._fault_open[finger] = t
            elif not on and finger in self._fault_open:
                self.counts.fault_spans.append((finger, self._fault_open.pop(finger), t))

    def _bits_at(self, t: float) -> int:
        """The fault bits in effect at bus time ``t``."""
        k = bisect.bisect_right(self._fault_times, t)
        return self._fault_bits[k - 1] if k else 0

    def _order_frame(
        self, layout: MessageLayout, values: dict[str, Any], sample: Sample
    ) -> list[Sample]:
        order = self._order[layout.message.frame_id]
        key_signal = layout.sequence or layout.counter
        if key_signal is None:  # nothing to order by: accept as it comes
            return self._accept([sample], layout.fingers)
        key = order.unwrap(int(values[key_signal]))
        if layout.sequence is not None and layout.counter is not None:
            c = int(values[layout.counter])
            if order.last_counter is not None:
                s0, c0 = order.last_counter
                if (c - c0 - (key - s0)) % layout.counter_modulus != 0:
                    return self._drop("counter")
        if key in order.pending or key in order.recent:
            return self._drop("duplicate")
        if order.released is not None and key <= order.released:
            return self._drop("late")
        if layout.sequence is not None and layout.counter is not None:
            order.last_counter = (key, int(values[layout.counter]))
        if order.newest is not None and key < order.newest:
            self.counts.reordered += 1
        order.newest = key if order.newest is None else max(order.newest, key)
        sample.sequence = key if layout.sequence is not None else -1
        order.pending[key] = sample
        out: list[Sample] = []
        if order.released is None:  # the start: wait for a window's worth to find the first
            if len(order.pending) <= self.reorder_window:
                return out
            order.released = min(order.pending) - 1
        while order.pending:
            nxt = order.released + 1
            if nxt in order.pending:
                out.append(self._release(order, nxt))
            elif len(order.pending) > self.reorder_window:
                first = min(order.pending)
                self.counts.lost += first - nxt
                out.append(self._release(order, first))
            else:
                break
        return self._accept(out, layout.fingers)

    def _release(self, order: _Order, key: int) -> Sample:
        order.released = key
        order.recent.add(key)
        if len(order.recent) > 2 * RECENT:
            order.recent = {k for k in order.recent if k > key - RECENT}
        return order.pending.pop(key)

    def _accept(
        self, samples: list[Sample], fingers: tuple[str, ...] | None = None
    ) -> list[Sample]:
        for s in samples:
            self.counts.decoded += 1
            if self._fault_times:
                bits = self._bits_at(s.t_s)
                if bits:
                    n = len(GLOVE_JOINTS)
                    bad = [
                        key for key in s.angles_deg
                        if key[0] in FINGERS and key[1] in GLOVE_JOINTS
                        and (bits >> (n * FINGERS.index(key[0]) + GLOVE_JOINTS.index(key[1]))) & 1
                    ]  # fmt: skip
                    if bad:
                        self.counts.faulted += 1
                        for key in bad:
                            del s.angles_deg[key]
            for f in fingers or dict.fromkeys(f for f, _ in s.angles_deg):
                last = self._finger_last.get(f)
                limit = self.stale_cycles * self.cycle_s[f]
                if last is not None and s.t_s - last > limit + 1e-9:
                    self.counts.stale_spans.append((f, last, s.t_s))
                if last is None or s.t_s > last:
                    self._finger_last[f] = s.t_s
        return samples

    # -- the end of a stream, and the live questions -------------------------------------

    def flush(self) -> list[Sample]:
        """Release every held frame (at the end of a log); gaps still open count as lost,
        sensor faults still flagged are recorded to the end."""
        for finger, t in self._fault_open.items():
            self.counts.fault_spans.append((finger, t, float("inf")))
        self._fault_open = {}
        out = []
        for order in self._order.values():
            if order.pending and order.released is None:
                order.released = min(order.pending) - 1
            while order.pending:
                first = min(order.pending)
                assert order.released is not None
                self.counts.lost += first - order.released - 1
                out.append(self._release(order, first))
        out.sort(key=lambda s: (s.sequence, s.t_s))
        return self._accept(out)

    def stale(self, now_s: float) -> tuple[str, ...]:
        """Fingers with no accepted frame for ``stale_cycles`` cycle times before ``now_s``
        (every finger before its first frame)."""
        return tuple(
            f
            for f in self.layout.fingers
            if now_s - self._finger_last.get(f, float("-inf")) > self.stale_cycles * self.cycle_s[f]
        )


__all__ = ["DROP_REASONS", "DecodeCounts", "Decoder", "GloveStatus", "Sample"]
