"""A glove simulator: motion in, glove frames out, with faults injected on request.

The motion is sampled at the glove's rate: key frames are joined by a cubic Hermite
curve with Catmull-Rom slopes (it passes through every key frame; a sample that falls
on a key time *is* that key frame), a CyberGlove repetition by linear interpolation
of its recorded samples. Each sample becomes one frame per layout message (through
cantools, with sequence, counter and CRC), the status message every
:data:`STATUS_EVERY` samples.

Faults (:class:`Faults`) are drawn per glove frame from one seeded generator, at most
one per frame: dropped, corrupted (one bit of the payload flipped, so its CRC fails),
duplicated (sent twice in a row) or reordered (sent just after the next frame of the
same message); error frames are inserted between frames; an outage sends nothing,
status included, for its span. A lost finger (``lose_finger``) sends none of its frames for
its span while the others go on; a sensor fault (``sensor_fault``) sends the finger's
frames with its readings stuck at the span's first and its bits set in the status
message's ``SensorFaults`` (bit ``4 * finger + joint``, fingers thumb..little, joints MCP,
PIP, DIP, ABD), with a status frame sent, before the sample's frames, wherever the bits
change. The first and last samples, the frame after a reordered one and
the status messages get no random faults, so every fault is visible to the decoder:
what the decoder must count is :meth:`Injected.expected`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field

import can
import numpy as np

from ..anthropometry import FINGERS
from ..canbus.codec import encode_frame
from ..errors import InputError, unknown_name
from ..keyframes import KeyFrames, joints_3d
from .keyframes import GLOVE_TO_3D
from .layout import GLOVE_JOINTS, GloveLayout

STATUS_EVERY = 10
"""Samples between status frames (100 ms at 100 Hz)."""
FRAME_SPACING_S = 50e-6
"""Bus time between the frames of one sample [s]."""


@dataclass(frozen=True)
class Motion:
    """Glove readings at the sample rate.

    Attributes
    ----------
    rate_hz : float
        Sample rate [Hz].
    angles_deg : dict
        ``(finger, joint) -> (n,)`` readings [deg] at ``i / rate_hz``, i = 0..n-1.
    source : str
        What was played.
    """

    rate_hz: float
    angles_deg: dict[tuple[str, str], np.ndarray]
    source: str

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(next(iter(self.angles_deg.values())).size)

    @property
    def fingers(self) -> tuple[str, ...]:
        """The fingers it moves, in its order."""
        return tuple(dict.fromkeys(f for f, _ in self.angles_deg))

    def held_to(self, length_s: float) -> Motion:
        """This motion, then its last reading held until ``length_s`` [s] (as a glove that
        goes on streaming while the hand is still); itself when it is that long already."""
        n = int(np.floor(length_s * self.rate_hz + 1e-9)) + 1
        if n <= self.n:
            return self
        pad = {
            k: np.concatenate([v, np.full(n - v.size, v[-1])]) for k, v in self.angles_deg.items()
        }
        return Motion(self.rate_hz, pad, self.source)


def _hermite(t_key: np.ndarray, y_key: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cubic Hermite through ``(t_key, y_key)`` with Catmull-Rom (finite-difference) slopes."""
    m = np.gradient(y_key, t_key)
    i = np.clip(np.searchsorted(t_key, t, side="right") - 1, 0, t_key.size - 2)
    h = t_key[i + 1] - t_key[i]
    s = np.clip((t - t_key[i]) / h, 0.0, 1.0)
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * y_key[i] + h10 * h * m[i] + h01 * y_key[i + 1] + h11 * h * m[i + 1]


def motion_from_keyframes(
    keyframes: KeyFrames, rate_hz: float, duration_s: float | None = None
) -> Motion:
    """Readings through the key frames' joint angles, from their first time; after the
    last key frame (when ``duration_s`` is longer) the last pose is held."""
    if not rate_hz > 0:
        raise InputError(f"--rate must be > 0 Hz, got {rate_hz:g}")
    t0, t1 = keyframes.span_s
    length = (t1 - t0) if duration_s is None else float(duration_s)
    if not length > 0:
        raise InputError(f"--duration must be > 0 s, got {length:g}")
    t = np.arange(int(np.floor(length * rate_hz + 1e-9)) + 1) / rate_hz
    out = {}
    for f, k in keyframes.fingers.items():
        if k.angles_deg is None:
            raise InputError(
                f"{keyframes.source}: finger {f!r} has fingertip targets only; the glove "
                f"simulator plays joint angles"
            )
        tk = k.time_s - t0
        if k.three_d:  # each glove joint from the 3D joint it measures (GLOVE_TO_3D)
            played = np.minimum(t, tk[-1])
            for g, col in _glove_columns_3d(f, k.joints).items():
                y = np.nan_to_num(k.angles_deg[:, col]) if col is not None else None
                out[(f, g)] = np.zeros(t.size) if y is None else _hermite(tk, y, played)
            continue
        for c, j in enumerate(("mcp", "pip", "dip"), start=1):
            out[(f, j)] = _hermite(tk, k.angles_deg[:, c], np.minimum(t, tk[-1]))
        out[(f, "abd")] = np.zeros(t.size)
    return Motion(float(rate_hz), out, keyframes.source)


def _glove_columns_3d(finger: str, joints: tuple[str, ...]) -> dict[str, int | None]:
    """``glove joint -> column`` of the 3D joint it measures among ``joints`` (None: the
    glove joint measures none of them, as the 3D thumb's PIP: it reads 0)."""
    measured = {g: j for j, g in GLOVE_TO_3D[finger].items()}
    return {
        g: joints.index(measured[g]) if g in measured and measured[g] in joints else None
        for g in GLOVE_JOINTS
    }


def motion_from_samples_3d(
    time_s: np.ndarray, angles: dict[str, np.ndarray], rate_hz: float, source: str
) -> Motion:
    """Readings resampled (linearly) from recorded samples of the 3D hand: ``finger -> (n,
    joints)`` in :func:`~ocp_hand.keyframes.joints_3d` order; each glove joint from the 3D
    joint it measures (:data:`~ocp_hand.glove.keyframes.GLOVE_TO_3D`, abduction included)."""
    t = np.arange(int(np.floor((time_s[-1] - time_s[0]) * rate_hz + 1e-9)) + 1) / rate_hz
    out = {}
    for f, a in angles.items():
        for g, col in _glove_columns_3d(f, joints_3d(f)).items():
            out[(f, g)] = (
                np.zeros(t.size) if col is None else np.interp(t, time_s - time_s[0], a[:, col])
            )
    return Motion(float(rate_hz), out, source)


def motion_from_samples(
    time_s: np.ndarray, angles: dict[str, np.ndarray], rate_hz: float, source: str
) -> Motion:
    """Readings resampled (linearly) from recorded samples: ``finger -> (n, 3)`` MCP, PIP, DIP."""
    t = np.arange(int(np.floor((time_s[-1] - time_s[0]) * rate_hz + 1e-9)) + 1) / rate_hz
    out = {}
    for f, a in angles.items():
        for c, j in enumerate(("mcp", "pip", "dip")):
            out[(f, j)] = np.interp(t, time_s - time_s[0], a[:, c])
        out[(f, "abd")] = np.zeros(t.size)
    return Motion(float(rate_hz), out, source)


@dataclass(frozen=True)
class Faults:
    """Fault probabilities per glove frame (at most one per frame) and an outage."""

    drop: float = 0.0
    corrupt: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    error_frames: float = 0.0
    """Probability of an error frame after each frame."""
    outage: tuple[float, float] | None = None
    """``(start_s, length_s)``: nothing sent in ``[start, start + length)``."""
    seed: int = 0
    lose_finger: tuple[tuple[str, float, float], ...] = ()
    """``(finger, start_s, length_s)``: none of the finger's frames sent then."""
    sensor_fault: tuple[tuple[str, float, float], ...] = ()
    """``(finger, start_s, length_s)``: the finger's sensors flagged faulty then."""

    def __post_init__(self) -> None:
        for name in ("drop", "corrupt", "duplicate", "reorder", "error_frames"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise InputError(
                    f"--{name.replace('_', '-')} must be a probability in [0, 1], got {p:g}"
                )
        if self.drop + self.corrupt + self.duplicate + self.reorder > 1.0:
            raise InputError("--drop, --corrupt, --duplicate and --reorder add up to more than 1")
        if self.outage is not None and not (self.outage[0] >= 0 and self.outage[1] > 0):
            raise InputError(
                f"--outage START:LENGTH needs START >= 0 and LENGTH > 0, got {self.outage}"
            )
        for flag, spans in (("lose-finger", self.lose_finger), ("sensor-fault", self.sensor_fault)):
            for finger, start, length in spans:
                if finger not in FINGERS:
                    raise unknown_name("finger", finger, FINGERS, where=f"--{flag}")
                if not (start >= 0 and length > 0):
                    raise InputError(
                        f"--{flag} {finger}:{start:g}:{length:g} needs START >= 0 and LENGTH > 0"
                    )

    def lost(self, finger: str, t_s: float) -> bool:
        """Whether ``finger``'s frames are not sent at ``t_s``."""
        return any(f == finger and a <= t_s < a + n for f, a, n in self.lose_finger)

    def faulted(self, finger: str, t_s: float) -> bool:
        """Whether ``finger``'s sensors are flagged faulty at ``t_s``."""
        return any(f == finger and a <= t_s < a + n for f, a, n in self.sensor_fault)


@dataclass
class Injected:
    """What the simulator sent and injected, frame by frame."""

    samples: int = 0
    glove_frames: int = 0
    """Glove (joint) frames the motion made, before faults."""
    status_frames: int = 0
    sent: int = 0
    """Frames put on the bus or in the log, error frames and duplicates included."""
    dropped: int = 0
    corrupted: int = 0
    duplicated: int = 0
    reordered: int = 0
    error_frames: int = 0
    outage_frames: int = 0
    """Glove frames not sent because of the outage."""
    outage_status_frames: int = 0
    finger_lost_frames: int = 0
    """Glove frames of a lost finger not sent (``lose_finger``)."""
    faulted_frames: int = 0
    """Glove frames sent with the finger's sensors flagged (``sensor_fault``)."""
    clipped: int = 0
    """Readings outside a signal's range, clipped to it before encoding."""

    def expected(self) -> dict[str, int]:
        """The decoder's counts these faults must give, exactly."""
        return {
            "crc": self.corrupted,
            "duplicate": self.duplicated,
            "error_frame": self.error_frames,
            "reordered": self.reordered,
            "lost": self.dropped + self.corrupted + self.outage_frames + self.finger_lost_frames,
            "decoded": self.glove_frames
            - self.dropped
            - self.corrupted
            - self.outage_frames
            - self.finger_lost_frames,
            "status": self.status_frames - self.outage_status_frames,
        }

    def as_dict(self) -> dict[str, object]:
        """Plain types for JSON, with the expected decoder counts."""
        return {**asdict(self), "expected_decoder": self.expected()}


@dataclass
class GloveSimulator:
    """Makes glove frames of ``motion`` on ``layout``.

    Parameters
    ----------
    layout : GloveLayout
        The protocol to speak.
    motion : Motion
        The readings to send (fingers the layout lacks are left out).
    faults : Faults
        What to inject.
    serial : int
        The glove's serial number (in the status message).
    distort : dict, optional
        ``(finger, joint) -> (gain, offset)``: the glove reads ``(angle - offset) / gain``,
        so that a calibration must find this gain and offset (tests of calibration).
    start_s : float
        Bus time of the first sample [s] (default: now).
    """

    layout: GloveLayout
    motion: Motion
    faults: Faults = field(default_factory=Faults)
    serial: int = 1
    distort: dict[tuple[str, str], tuple[float, float]] = field(default_factory=dict)
    start_s: float | None = None
    injected: Injected = field(default_factory=Injected)

    def _encode_glove(self, i: int) -> list[can.Message]:
        """One frame per layout message for sample ``i``."""
        out = []
        t = self._t0 + i / self.motion.rate_hz
        for k, m in enumerate(self.layout.messages.values()):
            values: dict[str, float] = {}
            have = False
            for j in m.joints:
                key = (j.finger, j.joint)
                if key not in self.motion.angles_deg:
                    values[j.signal] = 0.0
                    continue
                have = True
                at = self._stuck_at.get(j.finger, i)
                angle = float(self.motion.angles_deg[key][at])
                gain, offset = self.distort.get(key, (1.0, 0.0))
                reading = (angle - offset) / gain
                v = (reading / j.sign - j.offset) / j.scale
                if not j.minimum <= v <= j.maximum:
                    self.injected.clipped += 1
                    v = min(max(v, j.minimum), j.maximum)
                values[j.signal] = v
            if not have:
                continue
            if m.sequence is not None:
                values[m.sequence] = i % m.sequence_modulus
            if m.counter is not None:
                values[m.counter] = i % m.counter_modulus
            out.append(encode_frame(m.message, values, m.crc, m.crc_byte, t + k * FRAME_SPACING_S))
        return out

    def _encode_status(self, i: int, before: bool = False) -> can.Message | None:
        st = self.layout.status
        if st is None:
            return None
        values: dict[str, float] = {}
        roles = {
            "sample_rate": self.motion.rate_hz,
            "battery": max(0.0, 100.0 - i / self.motion.rate_hz / 60.0),
            "sensor_faults": self._fault_bits(i),
            "serial": self.serial,
        }
        for role, sig in st.signals.items():
            values[sig] = roles[role]
        if st.counter is not None:
            values[st.counter] = self._status_count % st.counter_modulus
        self._status_count += 1
        t = self._t0 + i / self.motion.rate_hz + len(self.layout.messages) * FRAME_SPACING_S
        if before:  # a change of the fault bits: sent ahead of the sample's frames
            t -= (len(self.layout.messages) + 1) * FRAME_SPACING_S
        return encode_frame(st.message, values, st.crc, st.crc_byte, t)

    def _fault_bits(self, i: int) -> int:
        """The status message's ``SensorFaults`` at sample ``i``."""
        t = i / self.motion.rate_hz
        bits = 0
        for fi, finger in enumerate(FINGERS):
            if self.faults.faulted(finger, t):
                for ji in range(len(GLOVE_JOINTS)):
                    bits |= 1 << (len(GLOVE_JOINTS) * fi + ji)
        return bits

    def frames(self) -> Iterator[can.Message]:
        """Every frame in bus order, faults injected; :attr:`injected` counts them."""
        self._t0 = time.time() if self.start_s is None else float(self.start_s)
        rng = np.random.default_rng(self.faults.seed)
        f = self.faults
        inj = self.injected = Injected(samples=self.motion.n)
        held: dict[int, can.Message] = {}
        protect: set[int] = set()  # frame IDs whose next frame must be clean
        cuts = np.cumsum([f.drop, f.corrupt, f.duplicate, f.reorder])
        last = self.motion.n - 1
        if f.outage is not None and not (
            0 < f.outage[0] and f.outage[0] + f.outage[1] < last / self.motion.rate_hz
        ):
            raise InputError(
                f"--outage {f.outage[0]:g}:{f.outage[1]:g} must lie inside the "
                f"{last / self.motion.rate_hz:g} s played, after its start and before its end"
            )
        self._status_count = 0
        self._stuck_at: dict[str, int] = {}
        bits = 0
        lost_ids = {
            finger: {fid for fid, m in self.layout.messages.items() if finger in m.fingers}
            for finger, _, _ in f.lose_finger
        }
        for i in range(self.motion.n):
            t_i = i / self.motion.rate_hz
            in_outage = f.outage is not None and f.outage[0] <= t_i < f.outage[0] + f.outage[1]
            next_out = f.outage is not None and (
                f.outage[0] <= (i + 1) / self.motion.rate_hz < f.outage[0] + f.outage[1]
            )
            for finger in {fg for fg, _, _ in f.sensor_fault}:
                if f.faulted(finger, t_i):
                    self._stuck_at.setdefault(finger, i)
                else:
                    self._stuck_at.pop(finger, None)
            now_bits = self._fault_bits(i)
            if now_bits != bits and not in_outage:
                bits = now_bits
                st = self._encode_status(i, before=True)
                if st is not None:
                    inj.status_frames += 1
                    inj.sent += 1
                    yield st
            gone = {fid for finger, ids in lost_ids.items() if f.lost(finger, t_i) for fid in ids}
            for msg in self._encode_glove(i):
                inj.glove_frames += 1
                fid = msg.arbitration_id
                if in_outage:
                    inj.outage_frames += 1
                    continue
                if fid in gone:
                    inj.finger_lost_frames += 1
                    continue
                if self._stuck_at and any(
                    fg in self._stuck_at for fg in self.layout.messages[fid].fingers
                ):
                    inj.faulted_frames += 1
                u = rng.random()
                clean = i in (0, last) or fid in protect
                protect.discard(fid)
                fault = "none" if clean else _pick(u, cuts)
                next_gone = any(
                    f.lost(fg, (i + 1) / self.motion.rate_hz)
                    for fg in self.layout.messages[fid].fingers
                )
                if fault == "reorder" and (i + 1 >= last or next_out or next_gone):
                    fault = "none"
                out: list[can.Message] = []
                if fault == "drop":
                    inj.dropped += 1
                elif fault == "corrupt":
                    inj.corrupted += 1
                    data = bytearray(msg.data)
                    bit = int(rng.integers(8 * len(data)))
                    data[bit // 8] ^= 1 << (bit % 8)
                    msg.data = data
                    out.append(msg)
                elif fault == "duplicate":
                    inj.duplicated += 1
                    out += [msg, _copy(msg, msg.timestamp + FRAME_SPACING_S / 4)]
                elif fault == "reorder":
                    inj.reordered += 1
                    held[fid] = msg
                    protect.add(fid)
                else:
                    out.append(msg)
                if fid in held and fault != "reorder":
                    late = held.pop(fid)
                    out.append(_copy(late, msg.timestamp + FRAME_SPACING_S / 4))
                for m in out:
                    inj.sent += 1
                    yield m
                    if f.error_frames and rng.random() < f.error_frames:
                        inj.error_frames += 1
                        inj.sent += 1
                        yield can.Message(
                            timestamp=m.timestamp + FRAME_SPACING_S / 8,
                            is_error_frame=True,
                            arbitration_id=0,
                            data=b"",
                        )
            if i % STATUS_EVERY == 0:
                st = self._encode_status(i)
                if st is not None:
                    inj.status_frames += 1
                    if in_outage:
                        inj.outage_status_frames += 1
                    else:
                        inj.sent += 1
                        yield st


def _pick(u: float, cuts: np.ndarray) -> str:
    for name, c in zip(("drop", "corrupt", "duplicate", "reorder"), cuts, strict=True):
        if u < c:
            return name
    return "none"


def _copy(msg: can.Message, timestamp: float) -> can.Message:
    return can.Message(
        timestamp=timestamp,
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        data=bytes(msg.data),
    )


def send_paced(
    frames: Iterator[can.Message],
    send: Callable[[can.Message], None],
    realtime: bool = True,
    stop: threading.Event | None = None,
) -> None:
    """Send ``frames`` through ``send``, each at its timestamp when ``realtime`` (the
    timestamps are bus times from the simulator's start; the schedule does not drift),
    until they end or ``stop`` is set."""
    t_wall0 = time.monotonic()
    t_bus0: float | None = None
    for msg in frames:
        if stop is not None and stop.is_set():
            return
        if realtime:
            if t_bus0 is None:
                t_bus0 = msg.timestamp
            delay = (msg.timestamp - t_bus0) - (time.monotonic() - t_wall0)
            if delay > 0:
                time.sleep(delay)
        send(msg)


__all__ = [
    "Faults",
    "GloveSimulator",
    "Injected",
    "Motion",
    "motion_from_keyframes",
    "motion_from_samples",
    "send_paced",
]
