"""Lab rigs on CAN: back-ends by name, the setpoint limiter, servo models, rig simulators.

=============  ===================================================================
``dbc``        :mod:`.dbc`: the setpoint, feedback, status and emergency-stop messages
               of ``data/rig.dbc``
``canopen``    :mod:`.cia402`: CiA 402 drives through the ``canopen`` package (NMT,
               the drive state machine to Operation Enabled, cyclic synchronous
               position with target positions in RPDOs and SYNC, feedback in TPDOs)
=============  ===================================================================
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..registry import EXPERIMENTAL, RECOMMENDED, Registry
from .base import RigBackend

RigFactory = Callable[..., RigBackend]

RIGS: Registry[RigFactory] = Registry("rig back-end")
"""Rig back-ends by name: ``factory(bus, fingers, **options) -> RigBackend``."""
RIGS.add(
    "dbc",
    "setpoints, feedback, status and emergency stop of data/rig.dbc",
    RECOMMENDED,
    "ocp_hand.rig.dbc:DbcRig",
)

RIGS.add(
    "canopen",
    "CiA 402 drives (one node per joint) in cyclic synchronous position mode",
    EXPERIMENTAL,
    "ocp_hand.rig.cia402:Cia402Rig",
)


def make_rig(name: str, bus: Any, fingers: tuple[str, ...], **options: Any) -> RigBackend:
    """The rig back-end ``name`` on ``bus`` (an unknown name is an :class:`InputError`)."""
    return RIGS.get(name)(bus, fingers, **options)


__all__ = ["RIGS", "RigBackend", "make_rig"]
