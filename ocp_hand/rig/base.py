"""What every rig back-end offers the live loop, and what it reports back."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .safety import Setpoints


class RigSimulator(Protocol):
    """What every simulated rig offers (:func:`~ocp_hand.rig.make_simulator`)."""

    history: list[tuple[float, dict[str, np.ndarray]]]
    """``(time.time(), finger -> joint positions [deg])`` at each of its ticks."""

    def stop(self) -> None:
        """Stop answering and shut its bus down."""


HOLD, TRACK, RAMP = 0, 1, 2
"""Setpoint modes (the ``Mode`` signal of ``Rig_Setpoint_<Finger>``)."""


@dataclass
class RigState:
    """What the rig said last (updated from its bus thread; read under :attr:`lock`)."""

    state: str = "unknown"
    faults: int = 0
    fault_reason: str = ""
    """Why the stream must stop (a fault, an emergency stop, a silent rig), empty while fine."""
    estop: bool = False
    positions_deg: dict[str, np.ndarray] = field(default_factory=dict)
    last_heard_s: float = float("-inf")
    """``time.monotonic()`` of the last valid frame from the rig."""
    bad_frames: int = 0
    """Rig frames that failed their CRC or counter check (ignored)."""
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def fail(self, reason: str) -> None:
        """Record the first reason the stream must stop."""
        with self.lock:
            if not self.fault_reason:
                self.fault_reason = reason


class RigBackend:
    """A rig on a CAN bus, driven by joint setpoints (see :mod:`ocp_hand.rig.dbc` and
    :mod:`ocp_hand.rig.cia402`).

    Subclasses implement :meth:`start`, :meth:`send` and :meth:`stop`; :attr:`state` is
    kept current from the bus, by a bus thread of the back-end's own or by :meth:`poll`
    on the caller's thread.
    """

    name = "rig"
    silent_after_s = 0.3
    """The rig counts as silent (a fault) after this long without a valid frame [s]."""

    def __init__(self) -> None:
        self.state = RigState()
        self.sent = 0

    def start(self, timeout_s: float = 2.0) -> Setpoints:
        """Bring the rig to where it takes setpoints; its measured positions.

        Raises
        ------
        InputError
            The rig does not answer, reports a fault, or does not reach its operating state
            (no setpoint has been sent then).
        """
        raise NotImplementedError

    def send(self, setpoints: Setpoints, mode: int = TRACK) -> None:
        """Hand one set of joint setpoints [deg] to the bus."""
        raise NotImplementedError

    def stop(self) -> None:
        """Stop streaming (the rig holds) and release the bus."""
        raise NotImplementedError

    def poll(self) -> None:
        """Read what the rig has sent since the last call, on the caller's thread (a
        back-end with a bus thread of its own has nothing to do here)."""

    def check(self) -> str:
        """Why the stream must stop now (fault, emergency stop, silent rig), or ``""``;
        what the rig has sent is read first (:meth:`poll`)."""
        self.poll()
        st = self.state
        if not st.fault_reason and time.monotonic() - st.last_heard_s > self.silent_after_s:
            st.fail(f"rig silent for more than {self.silent_after_s * 1000:.0f} ms")
        return st.fault_reason
