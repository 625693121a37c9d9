"""The ``canopen`` rig: one CiA 402 drive per joint, through the ``canopen`` package.

Host side (:class:`Cia402Rig`), for each joint's node (object dictionary from the EDS the
user gives; the project's is ``data/cia402_joint.eds``):

1. the EDS must have the objects used here (:data:`REQUIRED`), else a one-line error
   before anything is sent;
2. NMT pre-operational; modes of operation (0x6060) := 8, cyclic synchronous position,
   checked in 0x6061; the drive state machine through the controlword (0x6040): fault
   reset if in fault, shutdown, switch on, enable operation, each checked in the
   statusword (0x6041) until Operation Enabled;
3. NMT start (operational); then every cycle the target positions (0x607A) in RPDO1 of
   every drive, and one SYNC: the drives take their targets on the SYNC and answer with
   TPDO1 (statusword, position actual value 0x6064). A statusword with the fault bit, an
   EMCY, or a drive that stops answering the SYNCs is a rig fault.

Positions are counts of :data:`COUNTS_PER_DEG` (0.01 deg).

The state machine's words are canopen's (``State402``), the sequence is this module's:
canopen's ``BaseNode402`` does not serve this rig. Run against the simulator below
(canopen 2.4): with TPDO1 mapped as the rig maps it (statusword and position, sent on
SYNC), ``node.state = "OPERATION ENABLED"`` in pre-operational raises "Timeout waiting
for updated statusword" after 0.2 s, because it waits for a TPDO that a drive sends only
when operational and synchronised, and this rig sends no SYNC before every drive is
enabled with its target on its actual position. Without the PDO maps it reaches the
state over SDO, but logs a warning on every statusword read (49 for one drive), its
``op_mode`` setter needs object 0x6502 and logs, instead of raising, a mode the drive
refuses or a timeout (so a drive left outside CSP would go on unnoticed), and its
timeouts are class constants and its errors name no node. Here each step is checked and
a failure is one line naming the joint and the node.

Simulator side (:class:`Cia402RigSimulator`): a ``canopen.LocalNode`` per joint serving
the EDS, with a small CiA 402 model: the state machine driven by controlword writes,
the mode, a servo (:class:`~ocp_hand.rig.servo.ServoJoint`) stepped on each SYNC, TPDO1
sent on each SYNC, and faults on request (a joint that stops following, a drive fault
with an EMCY, a node that goes silent).
"""

from __future__ import annotations

import os
import struct
import threading
import time
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import can
import canopen
import numpy as np
from canopen.profiles.p402 import State402

from ..actuation import RigJoints
from ..errors import InputError
from .base import TRACK, RigBackend
from .dbc import RigFaults
from .safety import Setpoints
from .servo import ServoJoint

COUNTS_PER_DEG = 100
"""Position counts per degree (0.01 deg a count)."""
CSP = 8
"""Modes of operation: cyclic synchronous position."""
REQUIRED: dict[int, str] = {
    0x6040: "controlword",
    0x6041: "statusword",
    0x6060: "modes of operation",
    0x6061: "modes of operation display",
    0x6064: "position actual value",
    0x607A: "target position",
    0x1400: "RPDO1 communication",
    0x1600: "RPDO1 mapping",
    0x1800: "TPDO1 communication",
    0x1A00: "TPDO1 mapping",
}
"""Objects the EDS must hold."""
# the statusword's states and the controlword's commands, as canopen's CiA 402 profile
# names them (canopen.profiles.p402.State402)
STATE_MASK = State402.SW_MASK["OPERATION ENABLED"][0]
"""Statusword bits that tell the enabled states apart (0x006F)."""
SWITCH_ON_DISABLED = State402.SW_MASK["SWITCH ON DISABLED"][1]
READY = State402.SW_MASK["READY TO SWITCH ON"][1]
SWITCHED_ON = State402.SW_MASK["SWITCHED ON"][1]
OPERATION_ENABLED = State402.SW_MASK["OPERATION ENABLED"][1]
FAULT_STATE = State402.SW_MASK["FAULT"][1]
FAULT_BIT = FAULT_STATE
"""Statusword bit 3, fault."""
SHUTDOWN = State402.CW_SHUTDOWN
SWITCH_ON = State402.CW_SWITCH_ON
ENABLE = State402.CW_OPERATION_ENABLED
FAULT_RESET = State402.CW_SWITCH_ON_DISABLED
"""Controlword bit 7, fault reset (canopen's command toward Switch On Disabled)."""
DISABLE_VOLTAGE = State402.CW_DISABLE_VOLTAGE


def eds_path(name: str = "cia402_joint.eds") -> Path:
    """The project's EDS of a finger joint drive."""
    return Path(str(resources.files("ocp_hand.rig").joinpath(name)))


def load_od(eds: str | os.PathLike[str] | None, node_id: int) -> Any:
    """The object dictionary of ``eds`` for ``node_id``, checked for :data:`REQUIRED`."""
    path = Path(eds) if eds is not None else eds_path()
    if not path.is_file():
        raise InputError(f"{path}: no such EDS file")
    try:
        od = canopen.import_od(str(path), node_id)
    except Exception as exc:  # configparser and canopen raise many kinds on a bad file
        raise InputError(f"{path}: not a readable EDS: {str(exc).splitlines()[0]}") from None
    missing = [f"0x{i:04X} ({n})" for i, n in REQUIRED.items() if i not in od]
    if missing:
        raise InputError(f"{path}: EDS lacks {', '.join(missing)}, needed for CiA 402 CSP")
    return od


def assign_node_ids(joints: RigJoints, spec: str | None = None) -> dict[tuple[str, str], int]:
    """``(finger, joint) -> node ID`` of every driven joint (``joints``: ``finger ->
    joints``): 1, 2, 3 ... in finger and joint order, or from ``spec``
    (``index.mcp=5,index.pip=6,...``, the rest numbered after)."""
    out: dict[tuple[str, str], int] = {}
    if spec:
        for part in spec.split(","):
            try:
                key, value = part.split("=")
                f, j = key.strip().split(".")
                out[(f, j)] = int(value)
            except ValueError:
                raise InputError(f"--node-ids {part!r}: expected FINGER.JOINT=ID") from None
            if j not in joints.get(f, ()):
                raise InputError(
                    f"--node-ids {part!r}: the rig drives no joint {f}.{j} in this problem"
                )
    n = max(out.values(), default=0)
    for f, js in joints.items():
        for j in js:
            if (f, j) not in out:
                n += 1
                out[(f, j)] = n
    ids = list(out.values())
    if len(set(ids)) != len(ids) or not all(1 <= i <= 127 for i in ids):
        raise InputError("--node-ids: node IDs must be distinct and in 1..127")
    return out


class Cia402Rig(RigBackend):
    """The host side of the ``canopen`` rig (see the module docstring).

    Parameters
    ----------
    bus : can.BusABC
        The rig's bus (shut down by :meth:`stop`).
    joints : dict
        ``finger -> joints to drive`` (:func:`~ocp_hand.actuation.actuated_joints`), a
        drive each.
    eds : path, optional
        The drives' EDS (the project's by default).
    node_ids : str, optional
        ``finger.joint=ID,...`` (default: 1, 2, ... in order).
    sdo_timeout_s : float
        Timeout of each SDO transfer [s].
    """

    name = "canopen"

    def __init__(
        self,
        bus: can.BusABC,
        joints: RigJoints,
        eds: str | os.PathLike[str] | None = None,
        node_ids: str | None = None,
        sdo_timeout_s: float = 0.5,
    ):
        super().__init__()
        self.joints = dict(joints)
        self.fingers = tuple(joints)
        self.ids = assign_node_ids(joints, node_ids)
        ods = {key: load_od(eds, nid) for key, nid in self.ids.items()}  # checked before use
        self.network = canopen.Network(bus)
        self.network.connect()
        self.nodes: dict[tuple[str, str], Any] = {}
        self._positions: dict[tuple[str, str], float] = {}
        self._answered: dict[tuple[str, str], float] = {}
        for key, nid in self.ids.items():
            node = self.network.add_node(nid, ods[key])
            node.sdo.RESPONSE_TIMEOUT = sdo_timeout_s
            node.tpdo.read(from_od=True)
            node.rpdo.read(from_od=True)
            node.tpdo[1].add_callback(self._tpdo_callback(key))
            node.emcy.add_callback(self._emcy_callback(key))
            self.nodes[key] = node

    def _tpdo_callback(self, key: tuple[str, str]) -> Any:
        def on_tpdo(pdo: Any) -> None:
            status = int(pdo[0].raw)
            pos = float(pdo[1].raw) / COUNTS_PER_DEG
            st = self.state
            with st.lock:
                self._positions[key] = pos
                self._answered[key] = time.monotonic()
                if len(self._answered) == len(self.ids):  # the stalest drive counts
                    st.last_heard_s = min(self._answered.values())
                own = self.joints[key[0]]
                if all((key[0], j) in self._positions for j in own):
                    st.positions_deg[key[0]] = np.array([self._positions[(key[0], j)] for j in own])
            if status & FAULT_BIT:
                st.fail(f"drive {key[0]}.{key[1]} (node {self.ids[key]}) reports a fault")

        return on_tpdo

    def _emcy_callback(self, key: tuple[str, str]) -> Any:
        def on_emcy(err: Any) -> None:
            if getattr(err, "code", 0):
                self.state.fail(
                    f"drive {key[0]}.{key[1]} (node {self.ids[key]}) EMCY 0x{err.code:04X}"
                )

        return on_emcy

    def _sdo(self, key: tuple[str, str], what: str, fn: Any) -> Any:
        try:
            return fn()
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
            raise InputError(
                f"rig 'canopen': node {self.ids[key]} ({key[0]}.{key[1]}) {what}: "
                f"{str(exc).splitlines()[0]}; no setpoint was sent"
            ) from None

    def start(self, timeout_s: float = 2.0) -> Setpoints:
        """Bring every drive to Operation Enabled in CSP; their positions."""
        try:
            for key, node in self.nodes.items():
                self._enable(key, node, timeout_s)
            for node in self.nodes.values():
                node.nmt.state = "OPERATIONAL"
            # one SYNC for the first feedback
            t_end = time.monotonic() + timeout_s
            while time.monotonic() < t_end:
                self.network.sync.transmit()
                time.sleep(0.02)
                with self.state.lock:
                    if all(f in self.state.positions_deg for f in self.fingers):
                        break
            else:
                raise InputError(
                    "rig 'canopen': the drives did not answer the SYNC with TPDO1; "
                    "no setpoint was sent"
                )
        except BaseException:
            self.stop()
            raise
        with self.state.lock:
            self.state.state = "operation enabled"
            self.state.last_heard_s = time.monotonic()
            return {f: v.copy() for f, v in self.state.positions_deg.items()}

    def _enable(self, key: tuple[str, str], node: Any, timeout_s: float) -> None:
        sdo = node.sdo
        self._sdo(key, "does not answer SDO", lambda: sdo[0x6041].raw)
        self._sdo(key, "refused CSP mode", lambda: setattr(sdo[0x6060], "raw", CSP))
        mode = self._sdo(key, "mode display", lambda: sdo[0x6061].raw)
        if mode != CSP:
            raise InputError(
                f"rig 'canopen': node {self.ids[key]} shows mode {mode}, not {CSP} (CSP); "
                f"no setpoint was sent"
            )
        pos = self._sdo(key, "position", lambda: sdo[0x6064].raw)
        self._sdo(key, "target", lambda: setattr(sdo[0x607A], "raw", pos))
        for command, want in (
            (FAULT_RESET, None),
            (SHUTDOWN, READY),
            (SWITCH_ON, SWITCHED_ON),
            (ENABLE, OPERATION_ENABLED),
        ):
            status = self._sdo(key, "statusword", lambda: sdo[0x6041].raw)
            if command == FAULT_RESET and not status & FAULT_BIT:
                continue
            self._sdo(key, "controlword", lambda c=command: setattr(sdo[0x6040], "raw", c))
            if want is None:
                continue
            t_end = time.monotonic() + timeout_s
            while True:
                status = self._sdo(key, "statusword", lambda: sdo[0x6041].raw)
                if status & STATE_MASK == want:
                    break
                if time.monotonic() > t_end:
                    raise InputError(
                        f"rig 'canopen': node {self.ids[key]} ({key[0]}.{key[1]}) did not "
                        f"reach Operation Enabled (statusword 0x{status:04X}); no setpoint "
                        f"was sent"
                    )
                time.sleep(0.005)

    def send(self, setpoints: Setpoints, mode: int = TRACK) -> None:
        """Target positions in every drive's RPDO1, then one SYNC."""
        for f, v in setpoints.items():
            for j, joint in enumerate(self.joints[f]):
                rpdo = self.nodes[(f, joint)].rpdo[1]
                rpdo[0].raw = round(float(v[j]) * COUNTS_PER_DEG)
                rpdo.transmit()
        self.network.sync.transmit()
        self.sent += 1

    def stop(self) -> None:
        """Disable the drives (best effort), then leave the bus."""
        for node in self.nodes.values():
            try:
                node.sdo.download(0x6040, 0, struct.pack("<H", DISABLE_VOLTAGE))
            except Exception:  # a drive that is gone: nothing more to tell it
                pass
        self.network.disconnect()


class _Drive:
    """One simulated CiA 402 drive on a LocalNode."""

    def __init__(self, node: Any, servo: ServoJoint):
        self.node = node
        self.servo = servo
        self.status = SWITCH_ON_DISABLED
        self.mode = 0
        self.target = servo.position_deg
        self.fault = False
        node.add_read_callback(self._read)
        node.add_write_callback(self._write)

    def _read(self, index: int, subindex: int, od: Any) -> int | None:
        if index == 0x6041:
            return self.status | (FAULT_STATE if self.fault else 0)
        if index == 0x6061:
            return self.mode
        if index == 0x6064:
            return round(self.servo.position_deg * COUNTS_PER_DEG)
        return None

    def _write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        if index == 0x6060:
            self.mode = struct.unpack("<b", data)[0]
        elif index == 0x607A:
            self.target = struct.unpack("<i", data)[0] / COUNTS_PER_DEG
        elif index == 0x6040:
            cw = struct.unpack("<H", data)[0]
            if cw & FAULT_RESET:
                self.fault = False
                self.status = SWITCH_ON_DISABLED
            elif self.fault:
                pass
            elif cw & 0x8F == SHUTDOWN:
                self.status = READY
            elif cw & 0x8F == SWITCH_ON and self.status in (READY, OPERATION_ENABLED):
                self.status = SWITCHED_ON
            elif cw & 0x8F == ENABLE and self.status in (SWITCHED_ON, OPERATION_ENABLED):
                self.status = OPERATION_ENABLED
            elif cw & 0x02 == 0:
                self.status = SWITCH_ON_DISABLED

    @property
    def enabled(self) -> bool:
        return self.status == OPERATION_ENABLED and self.mode == CSP and not self.fault


class Cia402RigSimulator:
    """Simulated CiA 402 drives answering on ``bus`` (see the module docstring).

    Parameters
    ----------
    bus : can.BusABC
        Its bus (shut down by :meth:`stop`).
    limits_deg : dict
        ``finger -> joint -> (lo, hi)`` limits [deg] of the driven joints, a drive each
        (:func:`~ocp_hand.actuation.rig_limits`).
    eds : path, optional
        The EDS the nodes serve (the project's by default).
    start_deg : dict, optional
        Start positions [deg], ``finger -> array`` in ``limits_deg``'s joint order.
    faults : RigFaults
        What goes wrong, and when [s from the start].
    node_spec : str, optional
        Node IDs as :func:`assign_node_ids` takes them.
    """

    def __init__(
        self,
        bus: can.BusABC,
        limits_deg: Mapping[str, Mapping[str, tuple[float, float]]],
        eds: str | os.PathLike[str] | None = None,
        start_deg: Mapping[str, np.ndarray] | None = None,
        faults: RigFaults | None = None,
        node_spec: str | None = None,
        max_rate_deg_s: float = 400.0,
        time_constant_s: float = 0.01,
    ):
        self.faults = faults or RigFaults()
        self.network = canopen.Network(bus)
        self.network.connect()
        self.joint_names = {f: tuple(lims) for f, lims in limits_deg.items()}
        self.ids = assign_node_ids(self.joint_names, node_spec)
        self.drives: dict[tuple[str, str], _Drive] = {}
        for (f, j), nid in self.ids.items():
            lo, hi = limits_deg[f][j]
            k = list(limits_deg[f]).index(j)
            p0 = float(start_deg[f][k]) if start_deg else min(max(0.0, lo), hi)
            node = canopen.LocalNode(nid, load_od(eds, nid))
            self.network.add_node(node)
            self.drives[(f, j)] = _Drive(
                node,
                ServoJoint(
                    lo, hi, max_rate_deg_s, time_constant_s=time_constant_s, position_deg=p0
                ),
            )
            self.network.subscribe(0x200 + nid, self._rpdo_callback((f, j)))
        self.network.subscribe(0x80, self._on_sync)
        self._t0: float | None = None
        self._last_sync: float | None = None
        self._lock = threading.Lock()
        self.history: list[tuple[float, dict[str, np.ndarray]]] = []
        self.syncs = 0

    def _rpdo_callback(self, key: tuple[str, str]) -> Any:
        def on_rpdo(can_id: int, data: bytearray, timestamp: float) -> None:
            drive = self.drives[key]
            if drive.node.nmt.state != "OPERATIONAL" or len(data) < 4:
                return
            with self._lock:
                drive.target = struct.unpack_from("<i", bytes(data))[0] / COUNTS_PER_DEG

        return on_rpdo

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        now = time.monotonic()
        if self._t0 is None and any(
            d.node.nmt.state == "OPERATIONAL" for d in self.drives.values()
        ):
            self._t0 = now  # faults are timed from the first SYNC of the stream
        t = now - self._t0 if self._t0 is not None else -1.0
        fx = self.faults
        with self._lock:
            dt = 0.01 if self._last_sync is None else min(max(now - self._last_sync, 1e-4), 0.1)
            self._last_sync = now
            self.syncs += 1
            if fx.joint_stops is not None and 0 <= fx.joint_stops[2] <= t:
                self.drives[(fx.joint_stops[0], fx.joint_stops[1])].servo.following = False
            newly_faulted = []
            if fx.drive_fault_s is not None and 0 <= fx.drive_fault_s <= t:
                for key, d in self.drives.items():
                    if not d.fault:
                        d.fault = True
                        newly_faulted.append(key)
                        break
            for d in self.drives.values():
                if d.enabled and d.node.nmt.state == "OPERATIONAL":
                    d.servo.step(d.target, dt)
            positions = {  # in each finger's joint order, whatever the node IDs
                f: np.array([self.drives[(f, j)].servo.position_deg for j in js])
                for f, js in self.joint_names.items()
            }
            self.history.append((time.time(), positions))
        for key in newly_faulted:
            self.drives[key].node.emcy.send(0x5441, 1)  # drive fault
        if fx.silent_s is not None and 0 <= fx.silent_s <= t:
            return
        for key, d in self.drives.items():
            if d.node.nmt.state != "OPERATIONAL":
                continue
            status = d.status | (FAULT_STATE if d.fault else 0)
            payload = struct.pack("<Hi", status, round(d.servo.position_deg * COUNTS_PER_DEG))
            self.network.send_message(0x180 + self.ids[key], payload)

    def stop(self) -> None:
        """Leave the bus."""
        self.network.disconnect()


__all__ = [
    "COUNTS_PER_DEG",
    "REQUIRED",
    "Cia402Rig",
    "Cia402RigSimulator",
    "assign_node_ids",
    "eds_path",
    "load_od",
]
