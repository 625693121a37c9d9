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

from collections.abc import Callable, Mapping
from typing import Any

from ..actuation import RigJoints
from ..registry import EXPERIMENTAL, RECOMMENDED, Entry, Registry
from .base import RigBackend, RigSimulator

RigFactory = Callable[..., RigBackend]

RIGS: Registry[RigFactory] = Registry("rig back-end")
"""Rig back-ends by name: ``factory(bus, joints, **options) -> RigBackend`` (``joints``:
``finger -> joints to drive``, :func:`~ocp_hand.actuation.actuated_joints`). Each entry's
``meta`` names its simulator (``simulator``: ``"module:attr"``, called
``simulator(bus, limits_deg, start_deg=, faults=, max_rate_deg_s=, time_constant_s=,
**options)``), the options the back-end takes (``options``) and those its simulator takes
(``simulator_options``)."""
RIGS.add(
    "dbc",
    "setpoints, feedback, status and emergency stop of data/rig.dbc",
    RECOMMENDED,
    "ocp_hand.rig.dbc:DbcRig",
    simulator="ocp_hand.rig.dbc:DbcRigSimulator",
    options=(),
    simulator_options=("order",),
)

RIGS.add(
    "canopen",
    "CiA 402 drives (one node per joint) in cyclic synchronous position mode",
    EXPERIMENTAL,
    "ocp_hand.rig.cia402:Cia402Rig",
    simulator="ocp_hand.rig.cia402:Cia402RigSimulator",
    options=("eds", "node_ids"),
    simulator_options=("eds",),
)


def _taken(name: str, key: str, options: dict[str, Any]) -> dict[str, Any]:
    """The ``options`` that entry ``name`` takes (``meta[key]``), the unset ones left out."""
    takes = RIGS.entry(name).meta[key]
    return {k: v for k, v in options.items() if k in takes and v is not None}


def make_rig(name: str, bus: Any, joints: RigJoints, **options: Any) -> RigBackend:
    """The rig back-end ``name`` on ``bus`` driving ``joints`` (``finger -> joints``), with
    those of ``options`` it takes (an unknown name is an :class:`InputError`)."""
    return RIGS.get(name)(bus, joints, **_taken(name, "options", options))


def make_simulator(
    name: str,
    bus: Any,
    limits_deg: Mapping[str, Mapping[str, tuple[float, float]]],
    *,
    start_deg: Mapping[str, Any] | None = None,
    faults: Any = None,
    max_rate_deg_s: float = 400.0,
    time_constant_s: float = 0.01,
    **options: Any,
) -> RigSimulator:
    """The simulated rig of back-end ``name`` answering on ``bus`` (see :data:`RIGS`) with
    the joints of ``limits_deg`` (``finger -> joint -> (lo, hi)`` [deg],
    :func:`~ocp_hand.actuation.rig_limits`), with those of ``options`` it takes."""
    entry = RIGS.entry(name)
    factory: Callable[..., RigSimulator] = Entry(
        f"{name} simulator", "", RECOMMENDED, entry.meta["simulator"]
    ).load()
    given = {"start_deg": start_deg, "faults": faults}
    return factory(
        bus,
        limits_deg,
        max_rate_deg_s=max_rate_deg_s,
        time_constant_s=time_constant_s,
        **{k: v for k, v in given.items() if v is not None},
        **_taken(name, "simulator_options", options),
    )


__all__ = ["RIGS", "RigBackend", "RigSimulator", "make_rig", "make_simulator"]
