"""A servo model per rig joint: first- or second-order response with rate, acceleration
(torque) and position limits, and faults on request."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class ServoJoint:
    """One joint's drive.

    Attributes
    ----------
    lower_deg, upper_deg : float
        Position limits [deg]; the joint never goes past them.
    max_rate_deg_s : float
        Largest speed [deg/s].
    max_accel_deg_s2 : float
        Largest acceleration [deg/s^2] (the torque limit over the inertia).
    time_constant_s : float
        First order: the position approaches the setpoint with this time constant [s].
        Second order: ``1 / natural frequency``, critically damped.
    order : int
        1 or 2.
    position_deg, velocity_deg_s : float
        State.
    following : bool
        False once the joint is told to stop following (a fault: it holds where it is).
    """

    lower_deg: float
    upper_deg: float
    max_rate_deg_s: float = 400.0
    max_accel_deg_s2: float = 20000.0
    time_constant_s: float = 0.01
    order: int = 1
    position_deg: float = 0.0
    velocity_deg_s: float = 0.0
    following: bool = True

    def step(self, target_deg: float, dt_s: float) -> float:
        """Advance ``dt_s`` [s] toward ``target_deg``; the new position [deg]."""
        if not self.following:
            self.velocity_deg_s = 0.0
            return self.position_deg
        target = min(max(target_deg, self.lower_deg), self.upper_deg)
        if self.order == 1:
            # exact first-order step, then the rate limit
            alpha = 1.0 - math.exp(-dt_s / self.time_constant_s)
            want_v = (target - self.position_deg) * alpha / dt_s
        else:
            w = 1.0 / self.time_constant_s
            accel = w * w * (target - self.position_deg) - 2.0 * w * self.velocity_deg_s
            a_max = self.max_accel_deg_s2
            want_v = self.velocity_deg_s + min(max(accel, -a_max), a_max) * dt_s
        v = min(max(want_v, -self.max_rate_deg_s), self.max_rate_deg_s)
        self.velocity_deg_s = v
        self.position_deg = min(max(self.position_deg + v * dt_s, self.lower_deg), self.upper_deg)
        return self.position_deg
