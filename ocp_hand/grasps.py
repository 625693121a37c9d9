"""Synthetic grasps: the documented generators of the shipped key-frame files.

``data/paper_grasp_keyframes.csv`` and ``data/full_hand_power_grasp_keyframes.csv``
are made by :func:`paper_grasp` and :func:`power_grasp` (``ocp-hand make-keyframes``).
Each joint follows a minimum-jerk closing (Flash and Hogan 1985)::

    q(t) = q_open + (q_closed - q_open) * s(tau),  s = 10 tau^3 - 15 tau^4 + 6 tau^5,

with ``tau = (t - t_start) / duration`` clamped to [0, 1].
"""

from __future__ import annotations

import numpy as np

from .keyframes import FingerKeyFrames, KeyFrames

PAPER_CLOSED_DEG: dict[str, float] = {"mcp": 54.0, "pip": 85.5, "dip": 72.0}
"""Closed pose of the paper grasp [deg]: 90 % of the paper's upper bounds."""

POWER_CLOSED_DEG: dict[str, dict[str, float]] = {
    "thumb": {"mcp": 40.0, "pip": 0.0, "dip": 55.0},
    "index": {"mcp": 55.0, "pip": 80.0, "dip": 50.0},
    "middle": {"mcp": 57.0, "pip": 85.0, "dip": 55.0},
    "ring": {"mcp": 58.0, "pip": 88.0, "dip": 58.0},
    "little": {"mcp": 59.0, "pip": 90.0, "dip": 60.0},
}
"""Closed pose of the power grasp per finger [deg] (within the paper's bounds)."""

POWER_DELAY_S: dict[str, float] = {
    "thumb": 0.0,
    "index": 0.02,
    "middle": 0.04,
    "ring": 0.06,
    "little": 0.08,
}
"""Onset delay of each finger in the power grasp [s] (fingers close ulnar-last)."""


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``s(tau)``, 0 at tau <= 0 and 1 at tau >= 1."""
    tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def _closing(
    finger: str,
    times: np.ndarray,
    closed: dict[str, float],
    start_s: float,
    duration_s: float,
    cmc_deg: float,
) -> FingerKeyFrames:
    s = minimum_jerk((times - start_s) / duration_s)
    angles = np.column_stack(
        [np.full_like(times, cmc_deg)] + [closed[j] * s for j in ("mcp", "pip", "dip")]
    )
    return FingerKeyFrames(finger, times.copy(), angles, None, tuple(range(times.size)))


def paper_grasp(step_s: float = 0.08, duration_s: float = 1.0) -> KeyFrames:
    """The paper's experiment: one index finger closing in 1 s, key frames every 80 ms.

    Key frames at ``0, 0.08, ..., 0.96`` s (13 frames); cmc at 45 deg.
    """
    times = np.round(np.arange(0.0, duration_s - 1e-9, step_s), 9)
    kf = _closing("index", times, PAPER_CLOSED_DEG, 0.0, duration_s, 45.0)
    return KeyFrames({"index": kf}, "paper_grasp (minimum-jerk closing)")


def power_grasp(step_s: float = 0.08, duration_s: float = 1.0) -> KeyFrames:
    """All five fingers closing into a power grasp, staggered onsets, key frames every 80 ms."""
    times = np.round(np.arange(0.0, duration_s - 1e-9, step_s), 9)
    fingers = {
        f: _closing(f, times, POWER_CLOSED_DEG[f], POWER_DELAY_S[f], duration_s - 0.12, 45.0)
        for f in POWER_CLOSED_DEG
    }
    return KeyFrames(fingers, "power_grasp (minimum-jerk, staggered)")


GENERATORS = {"paper": paper_grasp, "power": power_grasp}
"""Named generators for ``ocp-hand make-keyframes``."""
