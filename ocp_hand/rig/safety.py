"""What may be sent to a rig: inside the joint bounds, within the rate limits, always.

:class:`SetpointLimiter` holds the last setpoint sent per joint; every new one is
clamped to the bounds, then moved at most ``max_rate * dt`` from the last. Both sets are
convex, so the result stays inside the bounds too. A ramp to a safe pose is the same
limiter with the safe pose as its target.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..actuation import RigJoints, actuated_joints, rig_limits
from ..errors import InputError
from ..problem import Problem

Setpoints = dict[str, np.ndarray]
"""``finger -> (n,)`` setpoints [deg] of the joints the rig drives of it, in the finger's
joint order (:mod:`~ocp_hand.actuation`)."""


@dataclass
class SetpointLimiter:
    """Bounds and rate limits per driven joint.

    Parameters
    ----------
    lower_deg, upper_deg : dict
        ``finger -> (n,)`` bounds [deg] of its driven joints.
    max_rate_deg_s : float
        Largest change of a setpoint per second [deg/s].
    """

    lower_deg: Mapping[str, np.ndarray]
    upper_deg: Mapping[str, np.ndarray]
    max_rate_deg_s: float
    last: Setpoints = field(default_factory=dict)
    clamped: int = 0
    """Fingers' setpoints moved onto a bound (one a finger and setpoint)."""
    rate_limited: int = 0
    """Fingers' setpoints held back by the rate limit (one a finger and setpoint)."""
    _bounds_of: tuple[str, ...] = field(default=(), init=False, repr=False)
    _stacked: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] = field(
        default=(np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)),
        init=False,
        repr=False,
    )

    @classmethod
    def for_problem(
        cls, problem: Problem, max_rate_deg_s: float, joints: RigJoints | None = None
    ) -> SetpointLimiter:
        """The problem's bounds of the joints the rig drives (``joints``; by default as its
        ``[rig]`` says: :func:`~ocp_hand.actuation.actuated_joints`)."""
        if not max_rate_deg_s > 0:
            raise InputError(f"rate limit must be > 0 deg/s, got {max_rate_deg_s:g}")
        if joints is None:
            joints = actuated_joints(problem.hand, problem.rig_actuated)
        limits = rig_limits({f.name: f.bounds_deg for f in problem.hand.fingers}, joints)
        lo = {f: np.array([b[0] for b in lim.values()]) for f, lim in limits.items()}
        hi = {f: np.array([b[1] for b in lim.values()]) for f, lim in limits.items()}
        return cls(lo, hi, float(max_rate_deg_s))

    def limit(self, wanted: Mapping[str, np.ndarray], dt_s: float) -> Setpoints:
        """The setpoints to send for ``wanted`` after ``dt_s`` [s] since the last ones
        (all fingers at once, as one vector: this runs on every setpoint)."""
        names = tuple(wanted)
        lo, hi, starts, splits = self._bounds(names)
        w = np.concatenate([np.asarray(v, dtype=float) for v in wanted.values()])
        target = np.minimum(np.maximum(w, lo), hi)
        changed = target != w
        if changed.any():
            self.clamped += int(np.count_nonzero(np.logical_or.reduceat(changed, starts)))
        last = self.last
        if last:
            step = self.max_rate_deg_s * dt_s
            if all(f in last for f in names):  # the usual case, without a row per finger
                prev = np.concatenate([last[f] for f in names])
            else:  # fingers not sent yet start from their target
                parts = np.split(target, splits)
                prev = np.concatenate([last.get(f, t) for f, t in zip(names, parts, strict=True)])
            moved = np.minimum(np.maximum(target, prev - step), prev + step)
            held = moved != target
            if held.any():
                self.rate_limited += int(np.count_nonzero(np.logical_or.reduceat(held, starts)))
            target = moved
        out = dict(zip(names, np.split(target, splits), strict=True))
        self.last = {f: v.copy() for f, v in out.items()}  # its own copies
        return out

    def _bounds(
        self, names: tuple[str, ...]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The bounds of ``names`` as one vector each, each finger's start in them, and the
        split points (kept for the last finger order)."""
        if self._bounds_of != names:
            self._bounds_of = names
            sizes = np.array([len(self.lower_deg[f]) for f in names], dtype=np.intp)
            ends = np.cumsum(sizes)
            self._stacked = (
                np.concatenate([np.asarray(self.lower_deg[f], dtype=float) for f in names]),
                np.concatenate([np.asarray(self.upper_deg[f], dtype=float) for f in names]),
                ends - sizes,
                ends[:-1],
            )
        return self._stacked

    def start_from(self, positions: Mapping[str, np.ndarray]) -> None:
        """Take the rig's measured positions as the last setpoints (so the first move is
        rate limited from where the rig is)."""
        self.last = {
            f: np.clip(np.asarray(v, dtype=float), self.lower_deg[f], self.upper_deg[f])
            for f, v in positions.items()
        }
