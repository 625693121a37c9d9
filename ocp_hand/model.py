"""The hand: the seed paper's planar finger, and the 3D hand on a palm.

**Planar** (the paper's model, the default).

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

**3D** (:func:`make_finger_3d`). Palm frame: origin on the long axis of the third
metacarpal at the distal wrist crease, x palmar (out of the palm, the way the fingers
flex), y distal (along the third metacarpal toward the fingers), z = x cross y (toward the
little finger of a right hand). Each finger is a serial chain
(:class:`~ocp_hand.kinematics.Chain`) rooted on the palm at positions from
:mod:`ocp_hand.anthropometry`: the long fingers ``cmc`` (the metacarpal's flexion: the
palm arch for ring and little, fixed at 0 for index and middle unless asked),
``mcp_abd``, ``mcp``, ``pip``, ``dip`` on four bones; the thumb ``cmc`` (flexion, across
the palm), ``cmc_abd`` (palmar abduction, away from the palm), ``mcp``, ``ip`` on its
three bones (metacarpal, proximal, distal). Flexion is positive; a long finger's
abduction is positive away from the middle finger (the index toward the thumb, ring and
little away from it, the middle finger toward the thumb). Its forward kinematics is
written once as the chain's CasADi expression (:func:`ocp_hand.kinematics.chain_expression`).

The paper's planar finger is the 3D finger whose chain starts at the origin with the
palm's axes, with ``mcp_abd`` fixed at 0 (:func:`planar_as_3d`): the tests hold the two
equal.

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
    CMC_SPREAD,
    DEFAULT_FINGER_LENGTH_MM,
    DEFAULT_HAND_LENGTH_MM,
    FINGERS,
    HAND_BREADTH_RATIO,
    LINKS,
    PALM_POSITIONS,
    buchholz_lengths,
    paper_lengths,
)
from .errors import InputError, unknown_name
from .kinematics import (
    ABDUCTION_AXIS,
    FLEXION_AXIS,
    Chain,
    ChainJoint,
    chain_axes,
    chain_frames,
    chain_tip_expression,
    chain_tips_and_jacobians,
    rotation_from_axes,
)

JOINTS: tuple[str, ...] = ("cmc", "mcp", "pip", "dip")
"""Joint names, proximal to distal (the paper's th4, th3, th2, th1)."""

POINTS: tuple[str, ...] = ("tip", "dip", "pip", "mcp")
"""Point names, distal to proximal (the paper's A, B, C, D)."""

FINGER_JOINTS_3D: tuple[str, ...] = ("cmc", "mcp_abd", "mcp", "pip", "dip")
"""A long finger's joints in 3D, proximal to distal."""
THUMB_JOINTS_3D: tuple[str, ...] = ("cmc", "cmc_abd", "mcp", "ip")
"""The thumb's joints in 3D, proximal to distal."""

BOUNDS_3D_DEG: dict[str, dict[str, tuple[float, float]]] = {
    "thumb": {
        "cmc": (-20.0, 50.0),
        "cmc_abd": (-10.0, 70.0),
        "mcp": (-10.0, 60.0),
        "ip": (-20.0, 90.0),
    },
    "index": {
        "cmc": (0.0, 0.0),
        "mcp_abd": (-20.0, 25.0),
        "mcp": (-30.0, 90.0),
        "pip": (0.0, 110.0),
        "dip": (-10.0, 90.0),
    },
    "middle": {
        "cmc": (0.0, 0.0),
        "mcp_abd": (-15.0, 15.0),
        "mcp": (-30.0, 90.0),
        "pip": (0.0, 110.0),
        "dip": (-10.0, 90.0),
    },
    "ring": {
        "cmc": (0.0, 10.0),
        "mcp_abd": (-20.0, 20.0),
        "mcp": (-30.0, 90.0),
        "pip": (0.0, 110.0),
        "dip": (-10.0, 90.0),
    },
    "little": {
        "cmc": (0.0, 15.0),
        "mcp_abd": (-20.0, 35.0),
        "mcp": (-30.0, 90.0),
        "pip": (0.0, 110.0),
        "dip": (-10.0, 90.0),
    },
}
"""Default 3D joint bounds [deg]: clinical active ranges of motion (flexion MCP about 90,
PIP 100-110, DIP 80-90 deg, with some MCP hyperextension; thumb palmar abduction up to
about 70 deg; American Academy of Orthopaedic Surgeons, "Joint motion: method of measuring
and recording", 1965), the palm arch (ring and little ``cmc``) up to 10 and 15 deg."""

ABDUCTION_SIGN: dict[str, float] = {"index": -1.0, "middle": -1.0, "ring": 1.0, "little": 1.0}
"""Direction of positive abduction about the MCP's x axis: away from the middle finger
(-1 toward the thumb, the palm's -z)."""

THUMB_REST_DIRECTION = (0.35, 0.75, -0.55)
"""The thumb metacarpal's direction at rest (every thumb joint at 0) in the palm frame:
distal, radial and a little palmar."""
THUMB_FLEXION_HINT = (0.7, 0.0, 0.7)
"""The way the rested thumb flexes (its local x) before it is made orthogonal to its
metacarpal: toward the palm's ulnar side and palmar, so that its pad faces the fingers."""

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


def tip_expression_of(geometry: Chain | tuple[float, ...], q: Symbolic) -> Symbolic:
    """The fingertip [mm] as a CasADi expression of the joints ``q`` [rad] for a finger's
    :attr:`Finger.geometry`: (x, y) of :func:`fk_expression` for planar link lengths, (x, y,
    z) of :func:`ocp_hand.kinematics.chain_tip_expression` for a chain."""
    if isinstance(geometry, Chain):
        return chain_tip_expression(geometry, q)
    return fk_expression(q, ca.DM(list(geometry)))[0:2]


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
    chain : Chain or None
        The 3D chain on the palm; None for the paper's planar finger.
    """

    name: str
    lengths_mm: tuple[float, ...]
    bounds_deg: Mapping[str, tuple[float, float]] = field(
        default_factory=lambda: dict(PAPER_BOUNDS_DEG)
    )
    fixed_deg: Mapping[str, float] = field(default_factory=dict)
    chain: Chain | None = None

    def __post_init__(self) -> None:
        if self.name not in FINGERS:
            raise unknown_name("finger", self.name, FINGERS)
        n_links = 4 if self.chain is None else len(self.lengths_mm)
        if (
            len(self.lengths_mm) != n_links
            or not n_links
            or any(not np.isfinite(v) or v < 0 for v in self.lengths_mm)
        ):
            raise InputError(f"{self.name}: link lengths must be {n_links} finite values >= 0 mm")
        for j in self.joints:
            if j not in self.bounds_deg:
                raise InputError(f"{self.name}: no bounds for joint {j!r}")
            lo, hi = self.bounds_deg[j]
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
                raise InputError(f"{self.name}: bounds of {j!r} must be finite with low <= high")
        for j, v in self.fixed_deg.items():
            if j not in self.joints:
                raise unknown_name(f"{self.name} joint", j, self.joints)
            lo, hi = self.bounds_deg[j]
            if not lo <= v <= hi:
                raise InputError(
                    f"{self.name}: fixed {j} = {v} deg is outside its bounds [{lo}, {hi}] deg"
                )

    @property
    def joints(self) -> tuple[str, ...]:
        """Joint names, proximal to distal: :data:`JOINTS` for the planar finger."""
        return JOINTS if self.chain is None else self.chain.joint_names

    @property
    def point_names(self) -> tuple[str, ...]:
        """Point names, distal to proximal, ``tip`` first: :data:`POINTS` when planar."""
        return POINTS if self.chain is None else self.chain.point_names

    @property
    def dim(self) -> int:
        """Dimension of positions: 2 (planar, x and y) or 3."""
        return 2 if self.chain is None else 3

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def pip_dip(self) -> tuple[int, int] | None:
        """Indices of pip and dip, the coupled pair, or None (the 3D thumb)."""
        j = self.joints
        return (j.index("pip"), j.index("dip")) if "pip" in j and "dip" in j else None

    @cached_property
    def _bounds_rad(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.radians([self.fixed_deg.get(j, self.bounds_deg[j][0]) for j in self.joints])
        hi = np.radians([self.fixed_deg.get(j, self.bounds_deg[j][1]) for j in self.joints])
        return lo, hi

    @property
    def lower_rad(self) -> np.ndarray:
        """Lower joint bounds [rad], fixed joints at their value, shape (4,) (a copy)."""
        return self._bounds_rad[0].copy()

    @property
    def upper_rad(self) -> np.ndarray:
        """Upper joint bounds [rad], fixed joints at their value, shape (4,) (a copy)."""
        return self._bounds_rad[1].copy()

    @cached_property
    def rest_deg(self) -> dict[str, float]:
        """The 3D finger's value [deg] of each joint where key frames leave it empty (a joint
        the glove does not measure: the thumb's CMC flexion, the palm arch): its fixed
        value, else 0 clipped into its bounds (the palm frame's neutral pose). Empty for the
        planar finger, whose missing cmc is an error unless fixed."""
        if self.chain is None:
            return {}
        return {
            j: float(self.fixed_deg.get(j, min(max(0.0, lo), hi)))
            for j, (lo, hi) in ((j, self.bounds_deg[j]) for j in self.joints)
        }

    @property
    def cmc_deg(self) -> float:
        """The fixed cmc angle [deg], or :data:`DEFAULT_CMC_DEG` when cmc is not fixed."""
        return float(self.fixed_deg.get("cmc", DEFAULT_CMC_DEG))

    def coupling(self, couple: float | None) -> float | None:
        """The DIP/PIP ratio that applies: ``couple`` when both pip and dip are free, else None."""
        lo, hi = self.lower_rad, self.upper_rad
        pair = self.pip_dip
        if couple is None or pair is None:
            return None
        p, d = pair
        if not (hi[p] > lo[p] and hi[d] > lo[d]):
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
        free = [i for i in range(self.n_joints) if hi[i] > lo[i] and (include_cmc or i > 0)]
        pair = self.pip_dip
        if self.coupling(couple) is not None and pair is not None:
            free.remove(pair[1])
        return tuple(free)

    def free_bounds_rad(
        self, couple: float | None = None, *, include_cmc: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bounds [rad] of :meth:`free_joints`; with the coupling, pip's bounds are narrowed
        so that ``k * pip`` stays inside dip's."""
        free = list(self.free_joints(couple, include_cmc=include_cmc))
        lo, hi = self.lower_rad[free].copy(), self.upper_rad[free].copy()
        k = self.coupling(couple)
        pair = self.pip_dip
        if k is not None and k > 0 and pair is not None:
            j = free.index(pair[0])
            lo[j] = max(lo[j], self.lower_rad[pair[1]] / k)
            hi[j] = min(hi[j], self.upper_rad[pair[1]] / k)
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
        """Joint positions [mm] for frames ``q`` [rad], shape (n, P, dim) or (P, dim), in
        :attr:`point_names` order; see :func:`forward_kinematics` and
        :func:`ocp_hand.kinematics.chain_frames`."""
        if self.chain is None:
            return forward_kinematics(q, self.lengths_mm)
        q = np.asarray(q, dtype=float)
        if q.ndim == 2 and q.shape[0] == 0:
            return np.zeros((0, len(self.point_names), 3))
        pts = chain_frames(self.chain, q)[0]
        return pts[0] if q.ndim == 1 else pts

    def tip(self, q: np.ndarray) -> np.ndarray:
        """Fingertip positions [mm] for frames ``q`` [rad], shape (n, dim) or (dim,)."""
        return self.points(q)[..., 0, :]

    def tips_and_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fingertips (n, dim) [mm] and their Jacobians (n, dim, n_joints) [mm/rad] in every
        joint, for frames ``q`` (n, n_joints) [rad]."""
        if self.chain is None:
            return tips_and_jacobians(q, self.lengths_mm)
        return chain_tips_and_jacobians(self.chain, q)

    @cached_property
    def tip_basis(self) -> np.ndarray | None:
        """For a 3D finger whose free joints all turn about parallel axes (abduction and
        the thumb's second CMC axis fixed: a planar chain in 3D), an orthonormal basis (2, 3)
        of the plane its fingertip moves in; else None (the planar finger, whose
        coordinates are already the plane's, and the 3D finger that moves in 3D).

        The fingertip equality of such a finger has two independent rows, not three (the
        third, along the axes, holds by itself for a target on the plane), so the solvers
        state it in this basis (:meth:`task_tips_and_jacobians`)."""
        if self.chain is None:
            return None
        lo, hi = self.lower_rad, self.upper_rad
        free = np.flatnonzero(hi > lo)
        if free.size == 0:
            return None
        rng = np.random.default_rng(0)
        q = lo + rng.random((4, lo.size)) * (hi - lo)
        axes = chain_axes(self.chain, q)[:, free]  # (4, n_free, 3) at four poses
        normal = axes[0, 0]
        if not np.allclose(np.cross(axes, normal), 0.0, atol=1e-12):
            return None
        if np.allclose(np.abs(normal), (0.0, 0.0, 1.0), atol=1e-15):
            return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        u = np.cross(normal, (1.0, 0.0, 0.0) if abs(normal[0]) < 0.9 else (0.0, 1.0, 0.0))
        u /= np.linalg.norm(u)
        return np.vstack([u, np.cross(normal, u)])

    @property
    def task_dim(self) -> int:
        """Rows of the fingertip equality: 2 (planar, or a 3D finger in a plane), else 3."""
        return 2 if self.chain is None or self.tip_basis is not None else 3

    def task_tips_and_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`tips_and_jacobians` in the coordinates of the fingertip equality: the
        plane's (:attr:`tip_basis`) for a 3D finger in a plane, else the positions'."""
        tips, jac = self.tips_and_jacobians(q)
        basis = self.tip_basis
        if basis is None:
            return tips, jac
        return tips @ basis.T, np.einsum("ad,ndj->naj", basis, jac)

    def task_targets(self, tips_mm: np.ndarray) -> np.ndarray:
        """Fingertip positions (n, dim) [mm] in the equality's coordinates (n, task_dim)."""
        basis = self.tip_basis
        return tips_mm if basis is None else np.asarray(tips_mm) @ basis.T

    def task_tip_expression(self, q: Symbolic) -> Symbolic:
        """:meth:`tip_expression` in the equality's coordinates."""
        tip = self.tip_expression(q)
        basis = self.tip_basis
        return tip if basis is None else ca.mtimes(ca.DM(basis), tip)

    @property
    def geometry(self) -> Chain | tuple[float, ...]:
        """What fixes the finger's kinematics, hashable: its chain, or the planar lengths."""
        return tuple(self.lengths_mm) if self.chain is None else self.chain

    def tip_expression(self, q: Symbolic) -> Symbolic:
        """The fingertip (dim,) [mm] as a CasADi expression of every joint ``q`` [rad]: the one
        FK expression (:func:`fk_expression` or the chain's)."""
        return tip_expression_of(self.geometry, q)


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
        if len({f.dim for f in self.fingers}) > 1:
            raise InputError("hand mixes planar and 3D fingers")

    @property
    def dim(self) -> int:
        """2 for the planar hand, 3 for the 3D hand."""
        return self.fingers[0].dim

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every joint name of any finger, in first-seen order (the columns of tables)."""
        return tuple(dict.fromkeys(j for f in self.fingers for j in f.joints))

    @property
    def point_names(self) -> tuple[str, ...]:
        """Every point name of any finger, in first-seen order."""
        names = dict.fromkeys(p for f in self.fingers for p in f.point_names)
        return tuple(names)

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


def _bone_lengths_3d(name: str, hand_length_mm: float) -> tuple[float, ...]:
    """Buchholz et al. 1992 bone lengths [mm]: the thumb's three, a finger's four."""
    lens = buchholz_lengths(name, hand_length_mm)
    return (lens[0], lens[1], lens[3]) if name == "thumb" else lens


def _y(length: float) -> tuple[float, float, float]:
    return (0.0, float(length), 0.0)


def make_finger_3d(
    name: str,
    *,
    hand_length_mm: float = DEFAULT_HAND_LENGTH_MM,
    hand_breadth_mm: float | None = None,
    lengths_mm: Sequence[float] | None = None,
    bounds_deg: Mapping[str, tuple[float, float]] | None = None,
    fixed_deg: Mapping[str, float] | None = None,
    palm_arch: bool = True,
) -> Finger:
    """One finger of the 3D hand on the palm (see the module docstring for the frame).

    Parameters
    ----------
    name : str
        Finger name.
    hand_length_mm, hand_breadth_mm : float
        Hand length (wrist crease to middle fingertip) and breadth (across the MCPs) [mm];
        the breadth is :data:`~ocp_hand.anthropometry.HAND_BREADTH_RATIO` of the length when
        not given.
    lengths_mm : sequence of float, optional
        Bone lengths [mm] (the thumb's metacarpal, proximal, distal; a finger's four), else
        Buchholz et al. 1992 from the hand length.
    bounds_deg : dict, optional
        Bounds [deg] that override :data:`BOUNDS_3D_DEG` joint by joint.
    fixed_deg : dict, optional
        Fixed joints [deg].
    palm_arch : bool
        Whether ring and little have their metacarpal flexion (``cmc``) free within its
        bounds; else it is fixed at 0.
    """
    if name not in FINGERS:
        raise unknown_name("finger", name, FINGERS)
    if not hand_length_mm > 0:
        raise InputError(f"hand length must be positive, got {hand_length_mm} mm")
    breadth = HAND_BREADTH_RATIO * hand_length_mm if hand_breadth_mm is None else hand_breadth_mm
    if not breadth > 0:
        raise InputError(f"hand breadth must be positive, got {breadth} mm")
    lens = _bone_lengths_3d(name, hand_length_mm) if lengths_mm is None else tuple(lengths_mm)
    n_bones = 3 if name == "thumb" else 4
    if len(lens) != n_bones:
        raise InputError(f"{name}: expected {n_bones} bone lengths [mm] in 3D, got {len(lens)}")
    fx, fy, fz = PALM_POSITIONS[name]
    at = np.array([fx * breadth, fy * hand_length_mm, fz * breadth])
    if name == "thumb":
        rotation = rotation_from_axes(np.array(THUMB_REST_DIRECTION), np.array(THUMB_FLEXION_HINT))
        # palmar abduction (away from the palm, +x of the palm) is positive
        abd_sign = 1.0 if np.asarray(rotation).reshape(3, 3)[0, 2] > 0 else -1.0
        joints: tuple[ChainJoint, ...] = (
            ChainJoint("cmc", FLEXION_AXIS, -1.0, (0.0, 0.0, 0.0), "cmc"),
            ChainJoint("cmc_abd", ABDUCTION_AXIS, abd_sign, (0.0, 0.0, 0.0), None),
            ChainJoint("mcp", FLEXION_AXIS, -1.0, _y(lens[0]), "mcp"),
            ChainJoint("ip", FLEXION_AXIS, -1.0, _y(lens[1]), "ip"),
        )
        chain = Chain((float(at[0]), float(at[1]), float(at[2])), rotation, joints, _y(lens[2]))
    else:
        base = np.array([0.0, 0.0, CMC_SPREAD[name] * breadth])
        span = at - base
        base[1] = at[1] - np.sqrt(max(lens[0] ** 2 - span[2] ** 2, 1e-9))
        rotation = rotation_from_axes(at - base, np.array([1.0, 0.0, 0.0]))
        joints = (
            ChainJoint("cmc", FLEXION_AXIS, -1.0, (0.0, 0.0, 0.0), "cmc"),
            ChainJoint("mcp_abd", ABDUCTION_AXIS, ABDUCTION_SIGN[name], _y(lens[0]), "mcp"),
            ChainJoint("mcp", FLEXION_AXIS, -1.0, (0.0, 0.0, 0.0), None),
            ChainJoint("pip", FLEXION_AXIS, -1.0, _y(lens[1]), "pip"),
            ChainJoint("dip", FLEXION_AXIS, -1.0, _y(lens[2]), "dip"),
        )
        chain = Chain(
            (float(base[0]), float(base[1]), float(base[2])), rotation, joints, _y(lens[3])
        )
    bounds = dict(BOUNDS_3D_DEG[name])
    for j, b in (bounds_deg or {}).items():
        if j not in bounds:
            raise unknown_name(f"{name} joint", j, tuple(bounds))
        bounds[j] = b
    fixed = dict(fixed_deg or {})
    if name in ("ring", "little") and not palm_arch:
        fixed.setdefault("cmc", 0.0)
        lo, hi = bounds["cmc"]
        bounds["cmc"] = (min(lo, 0.0), max(hi, 0.0))
    return Finger(name, tuple(float(v) for v in lens), bounds, fixed, chain)


def planar_as_3d(finger: Finger) -> Finger:
    """The planar ``finger`` as a 3D chain: base at the origin with the palm's axes,
    ``mcp_abd`` inserted at the mcp and fixed at 0 deg, the same lengths, bounds and fixed
    joints. Its x and y equal the planar finger's, and z is 0 (tested)."""
    if finger.chain is not None:
        raise InputError(f"{finger.name} is already a 3D finger")
    L = finger.lengths_mm
    joints = (
        ChainJoint("cmc", FLEXION_AXIS, -1.0, (0.0, 0.0, 0.0), "cmc"),
        ChainJoint("mcp_abd", ABDUCTION_AXIS, 1.0, _y(L[0]), "mcp"),
        ChainJoint("mcp", FLEXION_AXIS, -1.0, (0.0, 0.0, 0.0), None),
        ChainJoint("pip", FLEXION_AXIS, -1.0, _y(L[1]), "pip"),
        ChainJoint("dip", FLEXION_AXIS, -1.0, _y(L[2]), "dip"),
    )
    identity = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    chain = Chain((0.0, 0.0, 0.0), identity, joints, _y(L[3]))
    bounds = {**finger.bounds_deg, "mcp_abd": (0.0, 0.0)}
    fixed = {**finger.fixed_deg, "mcp_abd": 0.0}
    return Finger(finger.name, tuple(L), bounds, fixed, chain)


__all__ = [
    "BOUNDS_3D_DEG",
    "DEFAULT_CMC_DEG",
    "DEFAULT_DIP_PIP_RATIO",
    "FINGER_JOINTS_3D",
    "JOINTS",
    "LINKS",
    "PAPER_BOUNDS_DEG",
    "POINTS",
    "REACH_TOLERANCE",
    "THUMB_JOINTS_3D",
    "Finger",
    "Hand",
    "coupling_ratio",
    "fk_expression",
    "fk_function",
    "forward_kinematics",
    "make_finger",
    "make_finger_3d",
    "paper_matrix_product_tip",
    "planar_as_3d",
    "tip_expression_of",
    "tips_and_jacobians",
]
