"""Synthetic grasps and glove noise: the documented generators of the shipped key frames.

``data/paper_grasp_keyframes.csv``, ``data/full_hand_power_grasp_keyframes.csv`` and
``data/full_hand_3d_power_grasp_keyframes.csv`` are made by :func:`paper_grasp`,
:func:`power_grasp` and :func:`power_grasp_3d` (``ocp-hand make-keyframes``).
Each joint follows a minimum-jerk closing (Flash and Hogan 1985)::

    q(t) = q_open + (q_closed - q_open) * s(tau),  s = 10 tau^3 - 15 tau^4 + 6 tau^5,

with ``tau = (t - t_start) / duration`` clamped to [0, 1].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .keyframes import FingerKeyFrames, KeyFrames, joints_3d
from .model import DEFAULT_CMC_DEG, JOINTS, Hand
from .options import OcpOptions
from .problem import Problem, parse_problem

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
    kf = _closing("index", times, PAPER_CLOSED_DEG, 0.0, duration_s, DEFAULT_CMC_DEG)
    return KeyFrames({"index": kf}, "paper_grasp (minimum-jerk closing)")


def power_grasp(step_s: float = 0.08, duration_s: float = 1.0) -> KeyFrames:
    """All five fingers closing into a power grasp, staggered onsets, key frames every 80 ms."""
    times = np.round(np.arange(0.0, duration_s - 1e-9, step_s), 9)
    fingers = {
        f: _closing(
            f, times, POWER_CLOSED_DEG[f], POWER_DELAY_S[f], duration_s - 0.12, DEFAULT_CMC_DEG
        )
        for f in POWER_CLOSED_DEG
    }
    return KeyFrames(fingers, "power_grasp (minimum-jerk, staggered)")


POWER_3D_OPEN_DEG: dict[str, dict[str, float]] = {
    "thumb": {"cmc": 0.0, "cmc_abd": 10.0, "mcp": 5.0, "ip": 5.0},
    "index": {"cmc": 0.0, "mcp_abd": 8.0, "mcp": 5.0, "pip": 5.0, "dip": 5.0},
    "middle": {"cmc": 0.0, "mcp_abd": 0.0, "mcp": 5.0, "pip": 5.0, "dip": 5.0},
    "ring": {"cmc": 2.0, "mcp_abd": 6.0, "mcp": 5.0, "pip": 5.0, "dip": 5.0},
    "little": {"cmc": 2.0, "mcp_abd": 12.0, "mcp": 5.0, "pip": 5.0, "dip": 5.0},
}
"""Open pose of the 3D power grasp [deg]: fingers spread, a little flexed, the palm arch a
little off its lower bound."""

POWER_3D_CLOSED_DEG: dict[str, dict[str, float]] = {
    "thumb": {"cmc": 15.0, "cmc_abd": 0.0, "mcp": 10.0, "ip": 70.0},
    "index": {"cmc": 0.0, "mcp_abd": -2.0, "mcp": 60.0, "pip": 70.0, "dip": 40.0},
    "middle": {"cmc": 0.0, "mcp_abd": 0.0, "mcp": 65.0, "pip": 75.0, "dip": 45.0},
    "ring": {"cmc": 5.0, "mcp_abd": -3.0, "mcp": 70.0, "pip": 75.0, "dip": 45.0},
    "little": {"cmc": 10.0, "mcp_abd": -5.0, "mcp": 75.0, "pip": 70.0, "dip": 40.0},
}
"""Closed pose of the 3D power grasp [deg]: fingers together around a handle, the thumb
wrapped over the index finger's middle phalanx (its IP flexed), the palm arched (ring and
little ``cmc``)."""


def power_grasp_3d(step_s: float = 0.08, duration_s: float = 1.0) -> KeyFrames:
    """The five fingers of the 3D hand closing from a spread open hand into a power grasp
    (abduction closing, thumb opposing, palm arching), staggered onsets as
    :func:`power_grasp`, key frames every 80 ms."""
    times = np.round(np.arange(0.0, duration_s - 1e-9, step_s), 9)
    fingers = {}
    for f, closed in POWER_3D_CLOSED_DEG.items():
        opened = POWER_3D_OPEN_DEG[f]
        s = minimum_jerk((times - POWER_DELAY_S[f]) / (duration_s - 0.12))
        joints = joints_3d(f)
        angles = np.column_stack([opened[j] + (closed[j] - opened[j]) * s for j in joints])
        fingers[f] = FingerKeyFrames(
            f, times.copy(), angles, None, tuple(range(times.size)), joints, True
        )
    return KeyFrames(fingers, "power_grasp_3d (minimum-jerk, staggered)")


def random_grasp_3d(
    rng: np.random.Generator,
    problem: Problem,
    finger: str,
    modes: Sequence[str] = ("both", "both", "both", "joint"),
) -> tuple[KeyFrames, OcpOptions]:
    """A random grasp of one finger of the 3D hand, as :func:`random_grasp` makes for the
    planar one: a minimum-jerk closing from an open pose (often every joint on its lower
    bound: pinned) to a closed one (often on upper bounds), glove noise, uneven key-frame
    times; a random key-frame mode, sometimes the DIP/PIP coupling (the long fingers),
    sometimes an active rate bound."""
    fg = problem.hand[finger]
    k = int(rng.integers(5, 10))
    t = np.round(np.cumsum(np.r_[0.0, rng.uniform(0.05, 0.11, k - 1)]), 6)
    lo, hi = np.degrees(fg.lower_rad), np.degrees(fg.upper_rad)
    n = fg.n_joints
    closed = np.where(rng.random(n) < 0.3, hi, lo + rng.uniform(0.5, 1.0, n) * (hi - lo))
    opened = lo.copy() if rng.random() < 0.5 else lo + rng.uniform(0.0, 0.2, n) * (hi - lo)
    onset = rng.uniform(0.0, 0.3) * t[-1]
    s = minimum_jerk((t - onset) / (rng.uniform(0.6, 1.0) * t[-1]))
    ang = np.clip(opened + np.outer(s, closed - opened) + rng.normal(0.0, 0.5, (k, n)), lo, hi)
    couple = 2 / 3 if fg.pip_dip is not None and rng.random() < 0.15 else None
    if couple and fg.pip_dip is not None:
        p, d = fg.pip_dip
        ang[:, d] = np.clip(couple * ang[:, p], lo[d], hi[d])
    vmax = None
    if rng.random() < 0.15:
        need = np.abs(np.diff(ang, axis=0) / np.diff(t)[:, None]).max()
        vmax = float(2.0 * need)
    kf = KeyFrames(
        {finger: FingerKeyFrames(finger, t, ang, None, (), fg.joints, True)},
        f"random 3D grasp of the {finger}",
    )
    mode = str(rng.choice(modes))
    return kf, OcpOptions(keyframe_mode=mode, couple_dip_pip=couple, max_velocity_deg_s=vmax)


PINCH_3D_CLOSED_DEG: dict[str, dict[str, float]] = {
    "thumb": {"cmc": -15.0, "cmc_abd": 5.0, "mcp": 50.0, "ip": 10.0},
    "index": {"cmc": 0.0, "mcp_abd": 0.0, "mcp": 40.0, "pip": 30.0, "dip": 10.0},
    "middle": {"cmc": 0.0, "mcp_abd": 0.0, "mcp": 30.0, "pip": 45.0, "dip": 25.0},
    "ring": {"cmc": 3.0, "mcp_abd": -2.0, "mcp": 30.0, "pip": 50.0, "dip": 25.0},
    "little": {"cmc": 5.0, "mcp_abd": -5.0, "mcp": 30.0, "pip": 50.0, "dip": 25.0},
}
"""Closed pose of the 3D precision pinch [deg]: the thumb's and the index finger's pads
facing each other 52 mm apart (tip to tip), the other fingers curled out of the way."""


def pinch_3d(step_s: float = 0.08, duration_s: float = 1.0) -> KeyFrames:
    """The 3D hand's precision pinch: from the spread open hand of :func:`power_grasp_3d`
    to :data:`PINCH_3D_CLOSED_DEG`, every finger together (minimum jerk), key frames every
    80 ms."""
    times = np.round(np.arange(0.0, duration_s - 1e-9, step_s), 9)
    s = minimum_jerk(times / (duration_s - 0.12))
    fingers = {}
    for f, closed in PINCH_3D_CLOSED_DEG.items():
        opened = POWER_3D_OPEN_DEG[f]
        joints = joints_3d(f)
        angles = np.column_stack([opened[j] + (closed[j] - opened[j]) * s for j in joints])
        fingers[f] = FingerKeyFrames(
            f, times.copy(), angles, None, tuple(range(times.size)), joints, True
        )
    return KeyFrames(fingers, "pinch_3d (minimum-jerk)")


GENERATORS = {
    "paper": paper_grasp,
    "power": power_grasp,
    "power3d": power_grasp_3d,
    "pinch3d": pinch_3d,
}
"""Named generators for ``ocp-hand make-keyframes``."""


def glove_noise(
    keyframes: KeyFrames, hand: Hand, rng: np.random.Generator, sd_deg: float = 0.5
) -> KeyFrames:
    """Key frames with Gaussian glove noise [deg], clipped to the bounds: on mcp, pip, dip
    of the planar finger; on every joint of a 3D finger that is not fixed."""
    fingers = {}
    for name, kf in keyframes.fingers.items():
        if kf.angles_deg is None:
            fingers[name] = kf
            continue
        a = kf.angles_deg.copy()
        fg = hand[name]
        if kf.three_d:
            a += rng.normal(0.0, sd_deg, a.shape)
            a = np.clip(a, np.degrees(fg.lower_rad), np.degrees(fg.upper_rad))
            fingers[name] = replace(kf, angles_deg=a)
            continue
        a[:, 1:] += rng.normal(0.0, sd_deg, a[:, 1:].shape)
        for j, joint in enumerate(JOINTS):
            lo, hi = fg.bounds_deg[joint]
            a[:, j] = np.clip(a[:, j], lo, hi)
        fingers[name] = replace(kf, angles_deg=a)
    return replace(keyframes, fingers=fingers, source=f"{keyframes.source} + noise")


def grasp_stream(
    keyframes: KeyFrames, hand: Hand, rng: np.random.Generator, seconds: float
) -> KeyFrames:
    """A grasp's key frames closing, opening, closing ... for ``seconds``, each pass with
    its own glove noise (:func:`glove_noise`), at the grasp's own key-frame spacing (its
    first step): a long clip whose joints reach their bounds every pass."""
    step = float(np.diff(keyframes[keyframes.names[0]].time_s)[0])
    parts: dict[str, list[np.ndarray]] = {f: [] for f in keyframes.names}
    span = keyframes.span_s[1] - keyframes.span_s[0]
    for c in range(max(1, int(seconds / span))):
        noisy = glove_noise(keyframes, hand, rng)
        for f in keyframes.names:
            a = noisy[f].angles_deg
            assert a is not None
            parts[f].append((a if c % 2 == 0 else a[::-1])[:-1])  # the turn once
    fingers = {}
    for f, p in parts.items():
        a = np.vstack(p)
        fingers[f] = replace(keyframes[f], time_s=np.arange(len(a)) * step, angles_deg=a, rows=())
    return KeyFrames(fingers, f"{keyframes.source}, back and forth for {seconds:g} s")


_PAPER_BOUNDS_AND_OUTPUT = """
[bounds_deg]
cmc = [45.0, 45.0]
mcp = [0.0, 60.0]
pip = [0.0, 95.0]
dip = [0.0, 80.0]
[output]
fps = 24.0
"""

_PAPER_TOML = (
    """
name = "paper_single_finger"
description = "Paper experiment: index finger, 2:3:5:8 links (180 mm), cmc fixed at 45 deg, \
1 s grasp"
[hand]
fingers = ["index"]
lengths = "paper"
finger_length_mm = 180.0
fixed_deg = { cmc = 45.0 }
"""
    + _PAPER_BOUNDS_AND_OUTPUT
)

_POWER_TOML = (
    """
name = "full_hand_power_grasp"
description = "Five-finger power grasp, Buchholz 1992 lengths for a 189 mm hand, paper bounds"
[hand]
fingers = ["thumb", "index", "middle", "ring", "little"]
lengths = "anthropometric"
hand_length_mm = 189.0
fixed_deg = { cmc = 45.0 }
"""
    + _PAPER_BOUNDS_AND_OUTPUT
)

_HAND_3D_AND_OUTPUT = """
[hand]
fingers = ["thumb", "index", "middle", "ring", "little"]
model = "3d"
hand_length_mm = 189.0
[output]
fps = 120.0
"""

_POWER_3D_TOML = (
    """
name = "full_hand_3d_power_grasp"
description = "The 3D hand's power grasp: spread fingers closing, thumb opposing, palm arching"
"""
    + _HAND_3D_AND_OUTPUT
)

_HANDRAIL_TOML = (
    """
name = "handrail_power_grasp_3d"
description = "The 3D hand's power grasp of a 33 mm handrail: key frames that pierce it, moved out"
"""
    + _HAND_3D_AND_OUTPUT
    + """
[[objects]]
name = "handrail"
shape = "cylinder"
radius_mm = 16.5
length_mm = 160.0
position_mm = [42.0, 63.0, 10.0]
rotation_deg = [20.0, 0.0, 0.0]
[[contacts]]
finger = "index"
from_s = 0.8
[[contacts]]
finger = "middle"
from_s = 0.8
[[contacts]]
finger = "ring"
from_s = 0.8
[[contacts]]
finger = "little"
from_s = 0.8
"""
)

BUILTIN_PROBLEMS: dict[str, tuple[str, str]] = {
    "paper_single_finger": (_PAPER_TOML, "paper"),
    "full_hand_power_grasp": (_POWER_TOML, "power"),
    "full_hand_3d_power_grasp": (_POWER_3D_TOML, "power3d"),
    "handrail_power_grasp_3d": (_HANDRAIL_TOML, "power3d"),
}
"""The synthetic shipped problems, built in (hand, output, objects and contacts as in
``problems/``; key frames from the generators), for the bench when no problems directory
is at hand and for the kernel's warm-up (:mod:`ocp_hand.ocp.warmup`; an installed package
has no ``problems/``). A test checks they equal the files."""


def builtin_problem(name: str) -> tuple[Problem, KeyFrames]:
    """A built-in synthetic problem and its key frames (see :data:`BUILTIN_PROBLEMS`)."""
    text, grasp = BUILTIN_PROBLEMS[name]
    return parse_problem(text, f"<built-in {name}>"), GENERATORS[grasp]()


def random_grasp(
    rng: np.random.Generator,
    problem: Problem,
    modes: Sequence[str] = ("both", "both", "both", "joint"),
) -> tuple[KeyFrames, OcpOptions]:
    """A random grasp on the paper finger (``problem``'s index finger), as a glove records
    one, and random OCP options: a minimum-jerk closing
    from an open pose (often the stretched hand at 0 deg: pinned) to a closed one (often
    on an upper bound), a random onset and duration, glove noise, uneven key-frame times;
    a random key-frame mode, sometimes the coupling, sometimes an active rate bound."""
    fg = problem.hand["index"]
    k = int(rng.integers(5, 10))
    t = np.round(np.cumsum(np.r_[0.0, rng.uniform(0.05, 0.11, k - 1)]), 6)
    lo, hi = np.degrees(fg.lower_rad[1:]), np.degrees(fg.upper_rad[1:])
    closed = np.where(rng.random(3) < 0.3, hi, rng.uniform(0.5, 1.0, 3) * hi)
    opened = np.zeros(3) if rng.random() < 0.5 else rng.uniform(0.0, 0.2, 3) * hi
    onset = rng.uniform(0.0, 0.3) * t[-1]
    s = minimum_jerk((t - onset) / (rng.uniform(0.6, 1.0) * t[-1]))
    ang = opened + np.outer(s, closed - opened) + rng.normal(0.0, 0.5, (k, 3))
    ang = np.clip(ang, lo, hi)
    couple = 2 / 3 if rng.random() < 0.15 else None
    if couple:
        ang[:, 2] = np.clip(couple * ang[:, 1], lo[2], hi[2])
    vmax = None
    if rng.random() < 0.15:
        need = np.abs(np.diff(ang, axis=0) / np.diff(t)[:, None]).max()
        vmax = float(2.0 * need)  # a smoothstep between key frames peaks at 15/8 the chord
    kf = KeyFrames({"index": FingerKeyFrames("index", t, np.column_stack([np.full(k, 45.0), ang]))})
    mode = str(rng.choice(modes))
    return kf, OcpOptions(keyframe_mode=mode, couple_dip_pip=couple, max_velocity_deg_s=vmax)


def wild_case(rng: np.random.Generator, problem: Problem) -> tuple[KeyFrames, OcpOptions]:
    """Key frames no hand makes: angles jumping across the whole range every 0.1 s."""
    fg = problem.hand["index"]
    k = int(rng.integers(4, 8))
    t = np.round(np.cumsum(np.r_[0.0, rng.uniform(0.05, 0.12, k - 1)]), 6)
    lo, hi = np.degrees(fg.lower_rad[1:]), np.degrees(fg.upper_rad[1:])
    ang = np.where(rng.random((k, 3)) < 0.3, hi, rng.uniform(lo, hi, (k, 3)))
    kf = KeyFrames({"index": FingerKeyFrames("index", t, np.column_stack([np.full(k, 45.0), ang]))})
    return kf, OcpOptions(keyframe_mode=str(rng.choice(["both", "tip"])))
