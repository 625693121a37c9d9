"""The ``dbc`` rig: setpoints, feedback, status and emergency stop as in its own DBC,
``rig.dbc`` (also at ``data/rig.dbc``).

Host -> rig: ``Rig_Setpoint_<Finger>`` (MCP, PIP, DIP [deg], Mode hold/track/ramp, a
rolling counter, CRC-8) per finger at the setpoint rate. Rig -> host:
``Rig_Feedback_<Finger>`` (measured positions, fault bits) every 10 ms and ``Rig_Status``
(state, fault bits) every 100 ms; anyone may send ``EStop``. Every frame carries a
counter and a CRC; a frame that fails either is ignored (and counted).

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

from ..anthropometry import FINGERS
from ..canbus.codec import FrameEncoder, crc_ok, decode_values, encode_frame, load_dbc
from ..errors import InputError
from .base import HOLD, TRACK, RigBackend
from .safety import Setpoints
from .servo import RIG_JOINTS, ServoJoint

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


class DbcRig(RigBackend):
    """The host side of the ``dbc`` rig.

    Parameters
    ----------
    bus : can.BusABC
        The rig's bus (opened by the caller, shut down by :meth:`stop`).
    fingers : tuple of str
        Fingers to drive.
    """

    name = "dbc"

    def __init__(self, bus: can.BusABC, fingers: tuple[str, ...]):
        super().__init__()
        self.bus = bus
        self.fingers = fingers
        msgs = _messages()
        self._setpoint = {
            f: FrameEncoder(msgs[f"Rig_Setpoint_{_finger_title(f)}"], "CRC", 7) for f in fingers
        }
        self._feedback = {
            msgs[f"Rig_Feedback_{_finger_title(f)}"].frame_id: (
                f,
                msgs[f"Rig_Feedback_{_finger_title(f)}"],
            )
            for f in fingers
        }
        self._status = msgs["Rig_Status"]
        self._estop = msgs["EStop"]
        self._counter = dict.fromkeys(fingers, 0)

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
            f, m = fb
            v = decode_values(m, data)
            with st.lock:
                st.positions_deg[f] = np.array([float(v[j.upper()]) for j in RIG_JOINTS])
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
        """One ``Rig_Setpoint`` frame per finger."""
        for f, v in setpoints.items():
            c = self._counter[f]
            self._counter[f] = (c + 1) % 16
            mcp, pip, dip = np.asarray(v, dtype=float).tolist()
            values = {"MCP": mcp, "PIP": pip, "DIP": dip, "Counter": c, "Mode": mode}
            self.bus.send(self._setpoint[f].encode(values))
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
        ``finger -> ((lo, hi) per joint)`` joint limits [deg].
    start_deg : dict, optional
        Start positions (default: the lower limits clipped to 0 where allowed).
    max_rate_deg_s, time_constant_s, order : servo parameters (see ServoJoint).
    faults : RigFaults
        What goes wrong, and when (timed from the first setpoint received).
    tick_s : float
        Servo step and feedback period [s].
    """

    bus: can.BusABC
    limits_deg: Mapping[str, tuple[tuple[float, float], ...]]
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
                for k, (lo, hi) in enumerate(lims)
            ]
            for f, lims in self.limits_deg.items()
        }
        self._sp_ids = {
            msgs[f"Rig_Setpoint_{_finger_title(f)}"].frame_id: (
                f,
                msgs[f"Rig_Setpoint_{_finger_title(f)}"],
            )
            for f in self.joints
        }
        self._fb = {f: msgs[f"Rig_Feedback_{_finger_title(f)}"] for f in self.joints}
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
        f, m = sp
        if len(data) != 8 or not crc_ok(data, 7):
            with self._lock:
                self.bad_setpoints += 1
                self.fault_bits |= FAULT_SETPOINT
            return
        v = decode_values(m, data)
        c = int(v["Counter"])
        prev = self._counters.get(f)
        self._counters[f] = c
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
                target = np.array([float(v[j.upper()]) for j in RIG_JOINTS])
                lims = np.array([[j.lower_deg, j.upper_deg] for j in self.joints[f]])
                if np.any(target < lims[:, 0] - 1e-6) or np.any(target > lims[:, 1] + 1e-6):
                    self.fault_bits |= FAULT_LIMIT
                self.targets[f] = np.clip(target, lims[:, 0], lims[:, 1])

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
                    self.joints[f][RIG_JOINTS.index(j)].following = False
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
                for f, pos in positions.items():
                    values = {"MCP": pos[0], "PIP": pos[1], "DIP": pos[2], "Counter": k % 16}
                    following = [not j.following for j in self.joints[f]]
                    values["Faults"] = sum(1 << i for i, bad in enumerate(following) if bad)
                    self.bus.send(encode_frame(self._fb[f], values, "CRC", 7))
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


def rig_limits(
    problem_fingers: Mapping[str, Mapping[str, tuple[float, float]]],
) -> dict[str, tuple[tuple[float, float], ...]]:
    """``finger -> ((lo, hi) for mcp, pip, dip)`` from a problem's bounds [deg]."""
    out = {}
    for f, bounds in problem_fingers.items():
        if f not in FINGERS:
            raise InputError(f"unknown finger {f!r}")
        out[f] = tuple((float(bounds[j][0]), float(bounds[j][1])) for j in RIG_JOINTS)
    return out
