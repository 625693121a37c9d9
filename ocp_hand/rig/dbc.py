"""The ``dbc`` rig: setpoints, feedback, status and emergency stop as in its own DBC,
``rig.dbc`` (also at ``data/rig.dbc``).

Host -> rig: ``Rig_Setpoint_<Finger>`` (MCP, PIP, DIP [deg], Mode hold/track/ramp, a
rolling counter, CRC-8) per finger at the setpoint rate, and ``Rig_Setpoint3D_<Finger>``
(the 3D hand's other joints: CMC and MCP_ABD of a long finger; CMC, CMC_ABD and IP of the
thumb) beside it when the rig drives any of those. Rig -> host: ``Rig_Feedback_<Finger>``
and ``Rig_Feedback3D_<Finger>`` (measured positions, fault bits) every 10 ms and
``Rig_Status`` (state, fault bits) every 100 ms; anyone may send ``EStop``. Every frame
carries a counter and a CRC; a frame that fails either is ignored (and counted).

Which joint a signal carries is its name, lower-cased (``MCP_ABD`` is ``mcp_abd``): the
joints the rig drives (:mod:`~ocp_hand.actuation`) go in the messages that have them; a
message is sent when it carries any of them, its other joint signals 0 (a rig without that
joint ignores them). A driven joint that no message carries is an error before anything
is sent.

:class:`DbcRigSimulator` answers as such a rig would: a servo per joint
(:class:`~ocp_hand.rig.servo.ServoJoint`), feedback and status on time, and faults on
request (a joint that stops following, a drive fault, a rig that goes silent).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

import can
import numpy as np
from cantools.database.can import Message

from ..actuation import RigJoints
from ..canbus.codec import FrameEncoder, crc_ok, decode_values, encode_frame, load_dbc
from ..errors import InputError
from .base import HOLD, TRACK, RigBackend
from .safety import Setpoints
from .servo import ServoJoint

STATES = ("init", "ready", "tracking", "holding", "fault", "estop")
"""``Rig_Status.State`` values, in order."""
FAULT_DRIVE, FAULT_FOLLOWING, FAULT_LIMIT, FAULT_TIMEOUT, FAULT_SETPOINT = (1, 2, 4, 8, 16)
"""``Rig_Status.Faults`` bits."""
FOLLOWING_ERROR_DEG = 10.0
"""A joint further than this from its setpoint for :data:`FOLLOWING_TIME_S` is a fault."""
FOLLOWING_TIME_S = 0.1
POLL_FRAMES = 1000
"""Most frames one :meth:`DbcRig.poll` reads (a flooded bus cannot hold the caller)."""
SETPOINT_TIMEOUT_S = 0.1
"""Tracking without a setpoint for this long makes the rig hold (and say so)."""


def rig_dbc_path() -> Path:
    """The rig protocol's DBC, packaged with the module (``data/rig.dbc`` is a copy)."""
    return Path(str(resources.files("ocp_hand.rig").joinpath("rig.dbc")))


@lru_cache(maxsize=1)
def _messages() -> dict[str, Message]:
    return {m.name: m for m in load_dbc(rig_dbc_path()).messages}


def _finger_title(finger: str) -> str:
    return finger.capitalize()


NOT_JOINTS = frozenset({"Counter", "Mode", "Faults", "CRC"})
"""Signals of the setpoint and feedback messages that carry no joint."""


@dataclass(frozen=True)
class JointFrame:
    """One setpoint or feedback message of a finger, and where its joint signals go."""

    message: Message
    signals: tuple[str, ...]
    """Its joint signals, in the message's order."""
    slots: tuple[int | None, ...]
    """Per signal, its joint's index in the finger's driven joints (None: not driven)."""


def joint_frames(kind: str, finger: str, joints: tuple[str, ...]) -> tuple[JointFrame, ...]:
    """The ``Rig_<kind>_<Finger>`` and ``Rig_<kind>3D_<Finger>`` messages (``kind``:
    ``Setpoint`` or ``Feedback``) that carry any of ``joints``.

    Raises
    ------
    InputError
        A joint of ``joints`` that no such message carries.
    """
    msgs = _messages()
    title = _finger_title(finger)
    out = []
    carried: set[str] = set()
    for name in (f"Rig_{kind}_{title}", f"Rig_{kind}3D_{title}"):
        m = msgs.get(name)
        if m is None:
            continue
        signals = tuple(s.name for s in m.signals if s.name not in NOT_JOINTS)
        slots = tuple(joints.index(s.lower()) if s.lower() in joints else None for s in signals)
        carried.update(s.lower() for s in signals)
        if any(k is not None for k in slots):
            out.append(JointFrame(m, signals, slots))
    missing = [j for j in joints if j not in carried]
    if missing:
        raise InputError(
            f"rig 'dbc': {rig_dbc_path().name} has no Rig_{kind} signal for {finger}.{missing[0]}"
        )
    return tuple(out)


class DbcRig(RigBackend):
    """The host side of the ``dbc`` rig.

    Parameters
    ----------
    bus : can.BusABC
        The rig's bus (opened by the caller, shut down by :meth:`stop`).
    joints : dict
        ``finger -> joints to drive`` (:func:`~ocp_hand.actuation.actuated_joints`).
    """

    name = "dbc"

    def __init__(self, bus: can.BusABC, joints: RigJoints):
        super().__init__()
        self.bus = bus
        self.joints = dict(joints)
        self.fingers = tuple(joints)
        msgs = _messages()
        self._setpoint = {
            f: [(FrameEncoder(jf.message, "CRC", 7), jf) for jf in joint_frames("Setpoint", f, js)]
            for f, js in joints.items()
        }
        self._feedback: dict[int, tuple[str, JointFrame]] = {
            jf.message.frame_id: (f, jf)
            for f, js in joints.items()
            for jf in joint_frames("Feedback", f, js)
        }
        self._heard: dict[str, np.ndarray] = {
            f: np.full(len(js), np.nan) for f, js in joints.items()
        }
        """Each finger's driven joints as last heard (NaN: not yet)."""
        self._status = msgs["Rig_Status"]
        self._estop = msgs["EStop"]
        self._counter = {jf.message.name: 0 for fs in self._setpoint.values() for _, jf in fs}

    def poll(self) -> None:
        """Read the rig's frames since the last call (at most :data:`POLL_FRAMES`).

        The host reads its bus on the caller's thread, between setpoints, rather than on a
        bus thread of its own: on a bus that echoes a sender's own frames back to it (the
        ``udp_multicast`` interface), a bus thread woke up for each setpoint frame sent and
        took the interpreter lock from the sending thread. Measured in the live bench's
        runner, handing the five setpoint frames to the bus took 0.26-0.27 ms (p50) with
        that thread and 0.20 ms without it; the rest is the loopback multicast itself (0.06
        ms with no other process listening, 0.10 ms with one).
        """
        for _ in range(POLL_FRAMES):
            msg = self.bus.recv(0.0)
            if msg is None:
                return
            self._on_frame(msg)

    def _on_frame(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame or len(msg.data) != 8:
            return
        data = bytes(msg.data)
        fid = msg.arbitration_id
        st = self.state
        if fid == self._estop.frame_id:
            if not crc_ok(data, 7):
                st.bad_frames += 1
                return
            reason = decode_values(self._estop, data)["Reason"]
            with st.lock:
                st.estop = True
            st.fail(f"emergency stop received ({reason})")
            return
        if fid == self._status.frame_id:
            if not crc_ok(data, 7):
                st.bad_frames += 1
                return
            v = decode_values(self._status, data)
            state = STATES[int(v["State"])] if int(v["State"]) < len(STATES) else "?"
            with st.lock:
                st.state, st.faults, st.last_heard_s = state, int(v["Faults"]), time.monotonic()
            if state in ("fault", "estop") or int(v["Faults"]):
                st.fail(f"rig reports {state}, fault bits 0x{int(v['Faults']):04x}")
            return
        fb = self._feedback.get(fid)
        if fb is not None:
            if not crc_ok(data, 7):
                st.bad_frames += 1
                return
            f, jf = fb
            v = decode_values(jf.message, data)
            heard = self._heard[f]
            for s, k in zip(jf.signals, jf.slots, strict=True):
                if k is not None:
                    heard[k] = float(v[s])
            with st.lock:
                if not np.isnan(heard).any():
                    st.positions_deg[f] = heard.copy()
                st.last_heard_s = time.monotonic()

    def start(self, timeout_s: float = 2.0) -> Setpoints:
        """Wait for the rig's status and every finger's feedback; their positions."""
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            self.poll()
            with self.state.lock:
                have = self.state.state != "unknown" and all(
                    f in self.state.positions_deg for f in self.fingers
                )
            if have:
                break
            time.sleep(0.01)
        else:
            self.stop()
            raise InputError(
                f"rig 'dbc' did not answer within {timeout_s:g} s (no Rig_Status and "
                f"Rig_Feedback of {', '.join(self.fingers)}); no setpoint was sent"
            )
        reason = self.state.fault_reason
        if reason:
            self.stop()
            raise InputError(f"rig 'dbc' is not ready: {reason}; no setpoint was sent")
        with self.state.lock:
            return {f: v.copy() for f, v in self.state.positions_deg.items()}

    def send(self, setpoints: Setpoints, mode: int = TRACK) -> None:
        """The setpoint frames of every finger (one or two each: :func:`joint_frames`)."""
        counter = self._counter
        for f, v in setpoints.items():
            angles = np.asarray(v, dtype=float).tolist()
            for encoder, jf in self._setpoint[f]:
                name = jf.message.name
                c = counter[name]
                counter[name] = (c + 1) % 16
                values = {
                    s: angles[k] for s, k in zip(jf.signals, jf.slots, strict=True) if k is not None
                }
                values["Counter"], values["Mode"] = c, mode
                self.bus.send(encoder.encode(values))
            self.sent += 1

    def stop(self) -> None:
        """Shut the bus down."""
        self.bus.shutdown()


@dataclass
class RigFaults:
    """Faults a rig simulator injects, at times [s] from the start of the stream (the first
    setpoint, or for CANopen the first SYNC once operational)."""

    joint_stops: tuple[str, str, float] | None = None
    """``(finger, joint, at_s)``: that joint stops following (a following-error fault)."""
    drive_fault_s: float | None = None
    """A drive fault at this time."""
    silent_s: float | None = None
    """The rig stops sending anything at this time."""


@dataclass
class DbcRigSimulator:
    """A rig on ``bus`` that answers as the ``dbc`` rig would.

    Parameters
    ----------
    bus : can.BusABC
        Its bus (shut down by :meth:`stop`).
    limits_deg : dict
        ``finger -> joint -> (lo, hi)`` limits [deg] of the joints it drives
        (:func:`~ocp_hand.actuation.rig_limits`), in the finger's joint order.
    start_deg : dict, optional
        Start positions, ``finger -> array`` in that order (default: the lower limits
        clipped to 0 where allowed).
    max_rate_deg_s, time_constant_s, order : servo parameters (see ServoJoint).
    faults : RigFaults
        What goes wrong, and when (timed from the first setpoint received).
    tick_s : float
        Servo step and feedback period [s].
    """

    bus: can.BusABC
    limits_deg: Mapping[str, Mapping[str, tuple[float, float]]]
    start_deg: Mapping[str, np.ndarray] | None = None
    max_rate_deg_s: float = 400.0
    time_constant_s: float = 0.01
    order: int = 1
    faults: RigFaults = field(default_factory=RigFaults)
    tick_s: float = 0.01
    history: list[tuple[float, dict[str, np.ndarray]]] = field(default_factory=list)
    """``(time.time(), positions)`` after every servo step."""

    def __post_init__(self) -> None:
        msgs = _messages()
        self.joints = {
            f: [
                ServoJoint(
                    lo,
                    hi,
                    self.max_rate_deg_s,
                    time_constant_s=self.time_constant_s,
                    order=self.order,
                    position_deg=float(self.start_deg[f][k])
                    if self.start_deg
                    else min(max(0.0, lo), hi),
                )
                for k, (lo, hi) in enumerate(lims.values())
            ]
            for f, lims in self.limits_deg.items()
        }
        self.joint_names = {f: tuple(lims) for f, lims in self.limits_deg.items()}
        self._sp_ids = {
            jf.message.frame_id: (f, jf)
            for f, js in self.joint_names.items()
            for jf in joint_frames("Setpoint", f, js)
        }
        self._fb_list = [
            (f, FrameEncoder(jf.message, "CRC", 7), jf)
            for f, js in self.joint_names.items()
            for jf in joint_frames("Feedback", f, js)
        ]
        self._status = msgs["Rig_Status"]
        self._estop_id = msgs["EStop"].frame_id
        self.targets = {f: np.array([j.position_deg for j in js]) for f, js in self.joints.items()}
        self.state = "ready"
        self.fault_bits = 0
        self.setpoints_received = 0
        self.bad_setpoints = 0
        self._counters: dict[str, int] = {}
        self._last_setpoint = float("-inf")
        self._first_setpoint: float | None = None
        self._following_since: dict[tuple[str, int], float] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.notifier = can.Notifier(self.bus, [self._on_frame], timeout=0.05)
        self._thread = threading.Thread(target=self._run, name="rig-sim", daemon=True)
        self._t0 = time.monotonic()
        self._thread.start()

    def _on_frame(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame:
            return
        data = bytes(msg.data)
        if msg.arbitration_id == self._estop_id and len(data) == 8 and crc_ok(data, 7):
            with self._lock:
                self.state = "estop"
            return
        sp = self._sp_ids.get(msg.arbitration_id)
        if sp is None:
            return
        f, jf = sp
        if len(data) != 8 or not crc_ok(data, 7):
            with self._lock:
                self.bad_setpoints += 1
                self.fault_bits |= FAULT_SETPOINT
            return
        v = decode_values(jf.message, data)
        c = int(v["Counter"])
        prev = self._counters.get(jf.message.name)
        self._counters[jf.message.name] = c
        with self._lock:
            if prev is not None and c != (prev + 1) % 16:
                self.bad_setpoints += 1  # a lost or repeated setpoint: used, and counted
            self.setpoints_received += 1
            self._last_setpoint = time.monotonic()
            if self._first_setpoint is None:
                self._first_setpoint = self._last_setpoint
            if self.state in ("ready", "holding", "tracking"):
                if int(v["Mode"]) != HOLD:
                    self.state = "tracking"
                servos = self.joints[f]
                for s, k in zip(jf.signals, jf.slots, strict=True):
                    if k is None:
                        continue  # a joint this rig does not drive
                    target, servo = float(v[s]), servos[k]
                    if not servo.lower_deg - 1e-6 <= target <= servo.upper_deg + 1e-6:
                        self.fault_bits |= FAULT_LIMIT
                    self.targets[f][k] = min(max(target, servo.lower_deg), servo.upper_deg)

    def _run(self) -> None:
        k = 0
        next_t = time.monotonic()
        while not self._stop.is_set():
            next_t += self.tick_s
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            now = time.monotonic()
            t = now - self._first_setpoint if self._first_setpoint is not None else -1.0
            fx = self.faults
            with self._lock:
                if (
                    fx.drive_fault_s is not None
                    and 0 <= fx.drive_fault_s <= t
                    and self.state != "estop"
                ):
                    self.state, self.fault_bits = "fault", self.fault_bits | FAULT_DRIVE
                if fx.joint_stops is not None and 0 <= fx.joint_stops[2] <= t:
                    f, j, _ = fx.joint_stops
                    self.joints[f][self.joint_names[f].index(j)].following = False
                if self.state == "tracking" and now - self._last_setpoint > SETPOINT_TIMEOUT_S:
                    self.state = "holding"
                moving = self.state in ("tracking", "holding", "ready")
                positions = {}
                for f, js in self.joints.items():
                    for i, joint in enumerate(js):
                        if moving:
                            joint.step(float(self.targets[f][i]), self.tick_s)
                        else:
                            joint.velocity_deg_s = 0.0
                        err = abs(joint.position_deg - float(self.targets[f][i]))
                        key = (f, i)
                        if err > FOLLOWING_ERROR_DEG:
                            since = self._following_since.setdefault(key, now)
                            if now - since > FOLLOWING_TIME_S:
                                self.fault_bits |= FAULT_FOLLOWING
                                self.state = "fault"
                        else:
                            self._following_since.pop(key, None)
                    positions[f] = np.array([j.position_deg for j in js])
                state, bits = self.state, self.fault_bits
            self.history.append((time.time(), positions))
            if fx.silent_s is not None and 0 <= fx.silent_s <= t:
                k += 1
                continue
            try:
                for f, encoder, jf in self._fb_list:
                    pos, servos = positions[f], self.joints[f]
                    values: dict[str, float] = {"Counter": k % 16}
                    bad = 0
                    for i, (s, slot) in enumerate(zip(jf.signals, jf.slots, strict=True)):
                        if slot is None:
                            continue
                        values[s] = float(pos[slot])
                        bad |= 0 if servos[slot].following else 1 << i
                    values["Faults"] = bad
                    self.bus.send(encoder.encode(values))
                if k % 10 == 0:
                    values = {
                        "State": STATES.index(state),
                        "Faults": bits,
                        "Counter": (k // 10) % 16,
                    }
                    self.bus.send(encode_frame(self._status, values, "CRC", 7))
            except can.CanError:
                pass  # a bus going away while stopping
            k += 1

    def stop(self) -> None:
        """Stop the servo loop and listening, and shut the bus down."""
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.notifier.stop(timeout=1.0)
        self.bus.shutdown()


def send_estop(bus: can.BusABC, reason: int = 1) -> None:
    """Send an ``EStop`` frame (reason 1 operator, 2 host fault, 3 glove lost, 4 rig fault)."""
    bus.send(encode_frame(_messages()["EStop"], {"Reason": reason, "Counter": 0}, "CRC", 7))
