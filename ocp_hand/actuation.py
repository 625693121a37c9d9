"""Which joints a rig drives: the problem's, as the rig's configuration says (``[rig]``);
the rig back-ends (:mod:`ocp_hand.rig`) and the live loop take them from here.

A rig drives, per finger, the joints its configuration names (``actuated`` in the problem
file's ``[rig]`` table):

* ``"all"`` (the default): every joint of the finger the problem does not fix (nor bound
  to one value): the planar finger's MCP, PIP and DIP (:data:`PLANAR_RIG_JOINTS`; its cmc
  is the finger's given base angle), the 3D hand's abductions and thumb CMC too, and the
  palm arch when it is free;
* ``"flexion"``: those of them that flex (every joint but the abductions, ``*_abd``): a
  rig without abduction drives;
* a list of joint names: those of them each finger has (every name must be a joint of some
  finger of the problem).

The joints of each finger come in the finger's own order
(:attr:`~ocp_hand.model.Finger.joints`); setpoints and rig positions are arrays in that
order (:data:`RigJoints`).
"""

from __future__ import annotations

from collections.abc import Mapping

from .anthropometry import FINGERS
from .errors import InputError, unknown_name
from .model import Hand

RigJoints = Mapping[str, tuple[str, ...]]
"""``finger -> joints the rig drives``, each in the finger's joint order."""

ACTUATION_CHOICES = ("all", "flexion")
"""Names ``actuated`` may take besides a list of joints."""


def is_abduction(joint: str) -> bool:
    """Whether ``joint`` is an abduction (``mcp_abd``, ``cmc_abd``): it does not flex."""
    return joint.endswith("_abd")


def actuated_joints(
    hand: Hand, actuated: str | tuple[str, ...] = "all"
) -> dict[str, tuple[str, ...]]:
    """``finger -> joints the rig drives`` (see the module docstring).

    Raises
    ------
    InputError
        An unknown choice, a joint no finger of ``hand`` has, or a finger left with no
        joint to drive.
    """
    if isinstance(actuated, str) and actuated not in ACTUATION_CHOICES:
        raise InputError(
            f"[rig] actuated = {actuated!r}: expected {' or '.join(map(repr, ACTUATION_CHOICES))}"
            " or a list of joints"
        )
    if not isinstance(actuated, str):
        known = {j for f in hand.fingers for j in f.joints}
        unknown = [j for j in actuated if j not in known]
        if unknown:
            raise InputError(
                f"[rig] actuated: no finger of the problem has joint {unknown[0]!r} "
                f"(joints: {', '.join(sorted(known))})"
            )
    out: dict[str, tuple[str, ...]] = {}
    for f in hand.fingers:
        # the planar finger's cmc is its given base angle (PLANAR_RIG_JOINTS: never driven)
        free = tuple(f.joints[i] for i in f.free_joints(include_cmc=f.dim == 3))
        if actuated == "all":
            chosen = free
        elif actuated == "flexion":
            chosen = tuple(j for j in free if not is_abduction(j))
        else:
            chosen = tuple(j for j in free if j in actuated)
        if not chosen:
            raise InputError(f"[rig] actuated: the rig would drive no joint of the {f.name}")
        out[f.name] = chosen
    return out


PLANAR_RIG_JOINTS: tuple[str, ...] = ("mcp", "pip", "dip")
"""The joints a rig drives of each planar finger (its cmc is the finger's given base angle)."""


def rig_limits(
    bounds_deg: Mapping[str, Mapping[str, tuple[float, float]]],
    joints: RigJoints | None = None,
) -> dict[str, dict[str, tuple[float, float]]]:
    """``finger -> joint -> (lo, hi)`` [deg] of the driven joints, from ``finger -> joint ->
    (lo, hi)`` bounds (a problem's :attr:`~ocp_hand.model.Finger.bounds_deg`); ``joints``
    by default :data:`PLANAR_RIG_JOINTS` of every finger.

    Raises
    ------
    InputError
        An unknown finger, or a driven joint without bounds.
    """
    out = {}
    for f, bounds in bounds_deg.items():
        if f not in FINGERS:
            raise unknown_name("finger", f, FINGERS)
        driven = PLANAR_RIG_JOINTS if joints is None else joints.get(f, ())
        missing = [j for j in driven if j not in bounds]
        if missing:
            raise InputError(f"rig: no bounds for {f}.{missing[0]}")
        out[f] = {j: (float(bounds[j][0]), float(bounds[j][1])) for j in driven}
    return out


__all__ = [
    "ACTUATION_CHOICES",
    "PLANAR_RIG_JOINTS",
    "RigJoints",
    "actuated_joints",
    "is_abduction",
    "rig_limits",
]
