"""Planar finger and hand model of the seed paper.

Each finger is a planar chain of four rigid links, proximal to distal
``metacarpal`` (paper L4), ``proximal`` (L3), ``middle`` (L2), ``distal`` (L1),
with joints ``cmc`` (th4, the metacarpal's angle), ``mcp`` (th3), ``pip`` (th2)
and ``dip`` (th1). Angles are measured from the Y axis, flexion positive, and
accumulate along the chain. The forward kinematics is the paper's closed form
(section 2.3), origin at the base of the metacarpal::

    X_A = L1 sin(th1+th2+th3+th4) + L2 sin(th2+th3+th4) + L3 sin(th3+th4) + L4 sin th4
    Y_A = L1 cos(th1+th2+th3+th4) + L2 cos(th2+th3+th4) + L3 cos(th3+th4) + L4 cos th4

It is written once, as a CasADi expression (:func:`fk_expression`); every
numeric evaluation goes through the :class:`casadi.Function` built from it,
mapped over frames. The paper's printed 4x4 matrix product does not multiply
out to this closed form (see :func:`paper_matrix_product_tip`); the closed form
is the one the paper's results use, and the one used here.

Angles are radians inside this module's functions unless a name says ``_deg``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import casadi as ca
import numpy as np

from ._casadi import Symbolic
from .anthropometry import (
    DEFAULT_FINGER_LENGTH_MM,
    DEFAULT_HAND_LENGTH_MM,
    FINGERS,
    LINKS,
    buchholz_lengths,
    paper_lengths,
)
from .errors import InputError, unknown_name

JOINTS: tuple[str, ...] = ("cmc", "mcp", "pip", "dip")
"""Joint names, proximal to distal (the paper's th4, th3, th2, th1)."""

POINTS: tuple[str, ...] = ("tip", "dip", "pip", "mcp")
"""Point names, distal to proximal (the paper's A, B, C, D)."""

DEFAULT_CMC_DEG = 45.0
"""The metacarpal angle [deg] when nothing else gives one (the paper's th4)."""

PAPER_BOUNDS_DEG: dict[str, tuple[float, float]] = {
    "cmc": (DEFAULT_CMC_DEG, DEFAULT_CMC_DEG),
    "mcp": (0.0, 60.0),
    "pip": (0.0, 95.0),
    "dip": (0.0, 80.0),
}
"""The paper's bounds [deg]: 0<=th1<=80, 0<=th2<=95, 0<=th3<=60, th4=45."""

DEFAULT_DIP_PIP_RATIO = 2.0 / 3.0
"""The usual DIP/PIP coupling ratio k (dip = k * pip) when the coupling is switched on."""

REACH_TOLERANCE = 1e-5
"""Fingertip targets up to this fraction of the finger's length [1] past its reach are
taken as rounding (a stretched finger written with 3 or 6 decimals) and projected
onto the reach."""


def coupling_ratio(value: bool | float | None) -> float | None:
    """The DIP/PIP ratio an option value means: ``True`` the default k, a number k, else None.

    Raises
    ------
    InputError
        For a negative or non-finite ratio.
    """
    if value is None or value is False:
        return None
    if value is True:
        return DEFAULT_DIP_PIP_RATIO
    k = float(value)
    if not (np.isfinite(k) and k >= 0):
        raise InputError(f"couple_dip_pip must be true, false or a ratio >= 0, got {value!r}")
    return k


def fk_expression(q: Symbolic, lengths: Symbolic) -> Symbolic:
    """Forward kinematics of one finger as a CasADi expression.

    Parameters
    ----------
    q : casadi.SX or casadi.MX, shape (4,)
        Joint angles (cmc, mcp, pip, dip) [rad].
    lengths : casadi.SX or casadi.MX, shape (4,)
        Link lengths (metacarpal, proximal, middle, distal) [mm].

    Returns
    -------
    casadi expression, shape (8,)
        ``(tip_x, tip_y, dip_x, dip_y, pip_x, pip_y, mcp_x, mcp_y)`` [mm].
    """
    a4 = q[0]
    a3 = a4 + q[1]
    a2 = a3 + q[2]
    a1 = a2 + q[3]
    mcp_x, mcp_y = lengths[0] * ca.sin(a4), lengths[0] * ca.cos(a4)
    pip_x, pip_y = mcp_x + lengths[1] * ca.sin(a3), mcp_y + lengths[1] * ca.cos(a3)
    dip_x, dip_y = pip_x + lengths[2] * ca.sin(a2), pip_y + lengths[2] * ca.cos(a2)
    tip_x, tip_y = dip_x + lengths[3] * ca.sin(a1), dip_y + lengths[3] * ca.cos(a1)
    return ca.vertcat(tip_x, tip_y, dip_x, dip_y, pip_x, pip_y, mcp_x, mcp_y)


@lru_cache(maxsize=1)
def fk_function() -> ca.Function:
    """The forward kinematics as a :class:`casadi.Function` ``fk(q, lengths) -> points``."""
    q = ca.SX.sym("q", 4)
    lengths = ca.SX.sym("lengths", 4)
    return ca.Function(
        "fk", [q, lengths], [fk_expression(q, lengths)], ["q", "lengths"], ["points"]
    )


def forward_kinematics(q: np.ndarray, lengths_mm: Sequence[float]) -> np.ndarray:
    """Positions of tip, dip, pip and mcp for many frames: the closed form of
    :func:`fk_expression` (angles accumulate from cmc, each link adds its vector),
    vectorised in numpy (the tests check it against the expression).

    Parameters
    ----------
    q : ndarray, shape (n, 4) or (4,)
        Joint angles (cmc, mcp, pip, dip) [rad], one row per frame.
    lengths_mm : sequence of 4 float
        Link lengths (metacarpal, proximal, middle, distal) [mm].

    Returns
    -------
    ndarray, shape (n, 4, 2) or (4, 2)
        ``points[i, j] = (x, y)`` [mm] of point ``POINTS[j]`` at frame ``i``.
    """
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q2 = np.atleast_2d(q)
    if q2.shape[0] == 0:
        return np.zeros((0, 4, 2))
    links = _link_vectors(q2, lengths_mm)
    pts = np.cumsum(links, axis=1)[:, ::-1]  # mcp, pip, dip, tip -> tip, dip, pip, mcp
    return pts[0] if single else np.ascontiguousarray(pts)


def _link_vectors(q: np.ndarray, lengths_mm: Sequence[float]) -> np.ndarray:
    """``(n, 4, 2)``: each link's (x, y) vector [mm] (angles accumulate from cmc)."""
    a = np.cumsum(q, axis=1)
    lengths = np.asarray(lengths_mm, dtype=float)
    return np.stack([lengths * np.sin(a), lengths * np.cos(a)], axis=-1)


def tips_and_jacobians(q: np.ndarray, lengths_mm: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Fingertips and their Jacobians for many frames: the closed form of
    :func:`fk_expression` (angles accumulate from cmc), vectorised in numpy for the
    per-solve conditioning of key frames (the tests check it against the expression).

    Parameters
    ----------
    q : ndarray, shape (n, 4)
        Joint angles (cmc, mcp, pip, dip) [rad].
    lengths_mm : sequence of 4 float
        Link lengths [mm].

    Returns
    -------
    tips : ndarray, shape (n, 2)
        ``(tip_x, tip_y)`` [mm].
    jacobians : ndarray, shape (n, 2, 4)
        ``d tip / d q`` [mm/rad].
    """
    links = _link_vectors(np.asarray(q, dtype=float), lengths_mm)
    lx, ly = links[..., 0], links[..., 1]
    tips = links.sum(axis=1)
    # joint i turns the links from i outward
    jx = np.cumsum(ly[:, ::-1], axis=1)[:, ::-1]
    jy = -np.cumsum(lx[:, ::-1], axis=1)[:, ::-1]
    return tips, np.stack([jx, jy], axis=1)


def paper_matrix_product_tip(th_rad: Sequence[float], lengths_mm: Sequence[float]) -> np.ndarray:
    """The fingertip as the paper's printed 4x4 matrix product gives it.

    Kept only to document that it differs from the paper's closed form; nothing
    else uses it.

    Parameters
    ----------
    th_rad : sequence of 4 float
        (th1, th2, th3, th4) [rad] in the paper's numbering (dip, pip, mcp, cmc).
    lengths_mm : sequence of 4 float
        (L1, L2, L3, L4) [mm] in the paper's numbering (distal ... metacarpal).

    Returns
    -------
    ndarray, shape (2,)
        (X_A, Y_A) [mm] from the product.
    """
    th1, th2, th3, th4 = th_rad
    l1, l2, l3, l4 = lengths_mm

    def mat(th: float, length: float) -> np.ndarray:
        c, s = np.cos(th), np.sin(th)
        return np.array([[c, s, 0, length * c], [-s, c, 0, length * s], [0, 0, 1, 0], [0, 0, 0, 1]])

    v = np.array([l1 * np.cos(th1), l1 * np.sin(th1), 0.0, 1.0])
    p = mat(th4, l4) @ mat(th3, l3) @ mat(th2, l2) @ v
    return p[:2]


@dataclass(frozen=True)
class Finger:
    """One planar finger.

    Attributes
    ----------
    name : str
        One of ``thumb, index, middle, ring, little``.
    lengths_mm : tuple of 4 float
        Link lengths (metacarpal, proximal, middle, distal) [mm].
    bounds_deg : dict
        ``joint -> (low, high)`` [deg] for every joint in :data:`JOINTS`.
    fixed_deg : dict
        ``joint -> value`` [deg] for joints held fixed (e.g. ``{"cmc": 45}``).
    """

    name: str
    lengths_mm: tuple[float, float, float, float]
    bounds_deg: Mapping[str, tuple[float, float]] = field(
        default_factory=lambda: dict(PAPER_BOUNDS_DEG)
    )
    fixed_deg: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.name not in FINGERS:
            raise unknown_name("finger", self.name, FINGERS)
        if len(self.lengths_mm) != 4 or any(not np.isfinite(v) or v < 0 for v in self.lengths_mm):
            raise InputError(f"{self.name}: link lengths must be 4 finite values >= 0 mm")
        for j in JOINTS:
            if j not in self.bounds_deg:
                raise InputError(f"{self.name}: no bounds for joint {j!r}")
            lo, hi = self.bounds_deg[j]
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
                raise InputError(f"{self.name}: bounds of {j!r} must be finite with low <= high")
        for j, v in self.fixed_deg.items():
            if j not in JOINTS:
                raise unknown_name("joint", j, JOINTS)
            lo, hi = self.bounds_deg[j]
            if not lo <= v <= hi:
                raise InputError(
                    f"{self.name}: fixed {j} = {v} deg is outside its bounds [{lo}, {hi}] deg"
                )

    @cached_property
    def _bounds_rad(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.radians([self.fixed_deg.get(j, self.bounds_deg[j][0]) for j in JOINTS])
        hi = np.radians([self.fixed_deg.get(j, self.bounds_deg[j][1]) for j in JOINTS])
        return lo, hi

    @property
    def lower_rad(self) -> np.ndarray:
        """Lower joint bounds [rad], fixed joints at their value, shape (4,) (a copy)."""
        return self._bounds_rad[0].copy()

    @property
    def upper_rad(self) -> np.ndarray:
        """Upper joint bounds [rad], fixed joints at their value, shape (4,) (a copy)."""
        return self._bounds_rad[1].copy()

    @property
    def cmc_deg(self) -> float:
        """The fixed cmc angle [deg], or :data:`DEFAULT_CMC_DEG` when cmc is not fixed."""
        return float(self.fixed_deg.get("cmc", DEFAULT_CMC_DEG))

    def coupling(self, couple: float | None) -> float | None:
        """The DIP/PIP ratio that applies: ``couple`` when both pip and dip are free, else None."""
        lo, hi = self.lower_rad, self.upper_rad
        if couple is None or not (hi[2] > lo[2] and hi[3] > lo[3]):
            return None
        return float(couple)

    def free_joints(
        self, couple: float | None = None, *, include_cmc: bool = True
    ) -> tuple[int, ...]:
        """Indices into :data:`JOINTS` of the unknowns of a solve.

        A joint is free when it is not fixed and its range is not empty; with the
        coupling (see :meth:`coupling`) dip is eliminated (dip = k pip). The
        frame-wise IK leaves cmc out (``include_cmc=False``): it is given.
        """
        lo, hi = self.lower_rad, self.upper_rad
        free = [i for i in range(4) if hi[i] > lo[i] and (include_cmc or i > 0)]
        if self.coupling(couple) is not None:
            free.remove(3)
        return tuple(free)

    def free_bounds_rad(
        self, couple: float | None = None, *, include_cmc: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bounds [rad] of :meth:`free_joints`; with the coupling, pip's bounds are narrowed
        so that ``k * pip`` stays inside dip's."""
        free = list(self.free_joints(couple, include_cmc=include_cmc))
        lo, hi = self.lower_rad[free].copy(), self.upper_rad[free].copy()
        k = self.coupling(couple)
        if k is not None and k > 0:
            j = free.index(2)
            lo[j] = max(lo[j], self.lower_rad[3] / k)
            hi[j] = min(hi[j], self.upper_rad[3] / k)
        return lo, hi

    def distal_reach_mm(self) -> float:
        """Reach of the chain beyond the mcp joint, proximal + middle + distal [mm]."""
        return float(sum(self.lengths_mm[1:]))

    def mcp_position_mm(self, cmc_rad: float | np.ndarray) -> np.ndarray:
        """Position of the mcp joint (point D) for cmc angles [rad], shape (..., 2) [mm]."""
        c = np.asarray(cmc_rad, dtype=float)
        return self.lengths_mm[0] * np.stack([np.sin(c), np.cos(c)], axis=-1)

    def beyond_reach_mm(self, tip_mm: np.ndarray, cmc_rad: float | np.ndarray) -> np.ndarray:
        """How far fingertip targets lie past the finger's reach [mm] (<= 0 when within).

        Parameters
        ----------
        tip_mm : ndarray, shape (n, 2) or (2,)
            Targets [mm].
        cmc_rad : float or ndarray, shape (n,)
            The cmc angle [rad] (fixes the mcp joint's position), one or one per target.
        """
        d = np.linalg.norm(np.asarray(tip_mm) - self.mcp_position_mm(cmc_rad), axis=-1)
        return d - self.distal_reach_mm()

    @property
    def reach_mm(self) -> float:
        """Sum of the link lengths [mm]."""
        return float(sum(self.lengths_mm))

    def points(self, q: np.ndarray) -> np.ndarray:
        """Joint positions for frames ``q`` [rad]; see :func:`forward_kinematics`."""
        return forward_kinematics(q, self.lengths_mm)

    def tip(self, q: np.ndarray) -> np.ndarray:
        """Fingertip positions [mm] for frames ``q`` [rad], shape (n, 2) or (2,)."""
        return self.points(q)[..., 0, :]


@dataclass(frozen=True)
class Hand:
    """A set of fingers, each an independent planar chain.

    Attributes
    ----------
    fingers : tuple of Finger
        In :data:`FINGERS` order.
    """

    fingers: tuple[Finger, ...]

    def __post_init__(self) -> None:
        names = [f.name for f in self.fingers]
        if len(set(names)) != len(names):
            raise InputError(f"hand lists a finger twice: {names}")
        if not names:
            raise InputError("hand has no fingers")

    @property
    def names(self) -> tuple[str, ...]:
        """Finger names in order."""
        return tuple(f.name for f in self.fingers)

    def __getitem__(self, name: str) -> Finger:
        for f in self.fingers:
            if f.name == name:
                return f
        raise unknown_name("finger", name, self.names)


def make_finger(
    name: str,
    *,
    lengths: str | Sequence[float] = "paper",
    total_mm: float = DEFAULT_FINGER_LENGTH_MM,
    hand_length_mm: float = DEFAULT_HAND_LENGTH_MM,
    bounds_deg: Mapping[str, tuple[float, float]] | None = None,
    fixed_deg: Mapping[str, float] | None = None,
) -> Finger:
    """Build a finger from a length model.

    Parameters
    ----------
    name : str
        Finger name.
    lengths : {"paper", "anthropometric"} or sequence of 4 float
        ``"paper"``: 2:3:5:8 scaled to ``total_mm``; ``"anthropometric"``:
        Buchholz et al. 1992 from ``hand_length_mm``; or explicit
        (metacarpal, proximal, middle, distal) [mm].
    total_mm : float
        Total finger length for the paper ratio [mm].
    hand_length_mm : float
        Hand length for the anthropometric model [mm].
    bounds_deg : dict, optional
        Joint bounds [deg]; the paper's by default.
    fixed_deg : dict, optional
        Fixed joints [deg]. A finger with a zero-length middle link (the
        anthropometric thumb) gets ``pip`` fixed at 0 deg.
    """
    if isinstance(lengths, str):
        if lengths == "paper":
            lens = paper_lengths(total_mm)
        elif lengths == "anthropometric":
            lens = buchholz_lengths(name, hand_length_mm)
        else:
            raise unknown_name("length model", lengths, ("paper", "anthropometric"))
    else:
        if len(lengths) != 4:
            raise InputError(f"{name}: expected 4 link lengths [mm], got {len(lengths)}")
        lens = (float(lengths[0]), float(lengths[1]), float(lengths[2]), float(lengths[3]))
    bounds = dict(PAPER_BOUNDS_DEG if bounds_deg is None else bounds_deg)
    fixed = dict(fixed_deg or {})
    if lens[2] == 0.0:  # no middle phalanx (the thumb): the pip joint is fixed at 0
        fixed.setdefault("pip", 0.0)
        lo, hi = bounds["pip"]
        bounds["pip"] = (min(lo, 0.0), max(hi, 0.0))
    return Finger(name, lens, bounds, fixed)


__all__ = [
    "DEFAULT_CMC_DEG",
    "DEFAULT_DIP_PIP_RATIO",
    "JOINTS",
    "LINKS",
    "PAPER_BOUNDS_DEG",
    "POINTS",
    "REACH_TOLERANCE",
    "Finger",
    "Hand",
    "coupling_ratio",
    "fk_expression",
    "fk_function",
    "forward_kinematics",
    "make_finger",
    "paper_matrix_product_tip",
    "tips_and_jacobians",
]
