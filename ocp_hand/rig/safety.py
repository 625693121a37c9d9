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

from ..errors import InputError
from ..problem import Problem
from .servo import RIG_JOINTS

Setpoints = dict[str, np.ndarray]
"""``finger -> (3,)`` MCP, PIP, DIP [deg]."""


@dataclass
class SetpointLimiter:
    """Bounds and rate limits per finger joint.

    Parameters
    ----------
    lower_deg, upper_deg : dict
        ``finger -> (3,)`` bounds [deg].
    max_rate_deg_s : float
        Largest change of a setpoint per second [deg/s].
    """

    lower_deg: Mapping[str, np.ndarray]
    upper_deg: Mapping[str, np.ndarray]
    max_rate_deg_s: float
    last: Setpoints = field(default_factory=dict)
    clamped: int = 0
    """Setpoints moved onto a bound."""
    rate_limited: int = 0
    """Setpoints held back by the rate limit."""
    _bounds_of: tuple[str, ...] = field(default=(), init=False, repr=False)
    _stacked: tuple[np.ndarray, np.ndarray] = field(
        default=(np.zeros((0, 3)), np.zeros((0, 3))), init=False, repr=False
    )

    @classmethod
    def for_problem(cls, problem: Problem, max_rate_deg_s: float) -> SetpointLimiter:
        """The problem's joint bounds, for MCP, PIP, DIP of each of its fingers."""
        if not max_rate_deg_s > 0:
            raise InputError(f"rate limit must be > 0 deg/s, got {max_rate_deg_s:g}")
        lo, hi = {}, {}
        for f in problem.hand.fingers:
            lo[f.name] = np.array([f.bounds_deg[j][0] for j in RIG_JOINTS], dtype=float)
            hi[f.name] = np.array([f.bounds_deg[j][1] for j in RIG_JOINTS], dtype=float)
        return cls(lo, hi, float(max_rate_deg_s))

    def limit(self, wanted: Mapping[str, np.ndarray], dt_s: float) -> Setpoints:
        """The setpoints to send for ``wanted`` after ``dt_s`` [s] since the last ones
        (all fingers at once, as one array: this runs on every setpoint)."""
        names = tuple(wanted)
        lo, hi = self._bounds(names)
        w = np.array(list(wanted.values()), dtype=float)
        target = np.minimum(np.maximum(w, lo), hi)
        if (target != w).any():
            self.clamped += int(np.count_nonzero((target != w).any(axis=1)))
        last = self.last
        if last:
            step = self.max_rate_deg_s * dt_s
            if all(f in last for f in names):  # the usual case, without a row per finger
                prev = np.array([last[f] for f in names])
            else:  # fingers not sent yet start from their target
                prev = np.array([last.get(f, t) for f, t in zip(names, target, strict=True)])
            moved = np.minimum(np.maximum(target, prev - step), prev + step)
            if (moved != target).any():
                self.rate_limited += int(np.count_nonzero((moved != target).any(axis=1)))
            target = moved
        self.last = dict(zip(names, target.copy(), strict=True))  # its own copy
        return dict(zip(names, target, strict=True))

    def _bounds(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """The bounds of ``names`` as (n, 3) arrays (kept for the last finger order)."""
        if self._bounds_of != names:
            self._bounds_of = names
            self._stacked = (
                np.array([self.lower_deg[f] for f in names], dtype=float),
                np.array([self.upper_deg[f] for f in names], dtype=float),
            )
        return self._stacked

    def start_from(self, positions: Mapping[str, np.ndarray]) -> None:
        """Take the rig's measured positions as the last setpoints (so the first move is
        rate limited from where the rig is)."""
        self.last = {
            f: np.clip(np.asarray(v, dtype=float), self.lower_deg[f], self.upper_deg[f])
            for f, v in positions.items()
        }
