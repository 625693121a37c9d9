"""The frame-wise IK problem: one finger, one fingertip target, joint bounds.

Unknowns are the finger's free joints among (mcp, pip, dip); fixed joints
(the paper's cmc at 45 deg) stay at their value. The objective is the paper's
squared fingertip error, halved, plus an optional regulariser toward a
reference (the previous frame)::

    f(x) = 1/2 |tip(q(x)) - target|^2 + 1/2 lambda |x - x_ref|^2     [mm^2]

With the coupling ``dip = k * pip`` (k = 2/3 by default when enabled) the dip
joint is no longer an unknown.

Three angles for two fingertip coordinates make the problem redundant: the
solutions form a one-parameter family, and on it the Hessian of the first term
is ``J^T J`` (rank 2 of 3), singular. Newton's method then has no unique
direction and can take non-descent steps; the regulariser or the coupling
remove the redundancy.

Gradients and Hessians come from CasADi's automatic differentiation of the one
forward-kinematics expression (:func:`ocp_hand.model.fk_expression`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import casadi as ca
import numpy as np

from .._casadi import BufferedFunction
from ..model import Finger, fk_expression
from ..result import LOCAL_MINIMUM, SADDLE, UNREACHABLE

DEFAULT_COUPLING = 2.0 / 3.0
"""Default DIP/PIP coupling ratio k (dip = k * pip)."""


class _Compiled(NamedTuple):
    f: ca.Function  # (x, p) -> f
    fg: ca.Function  # (x, p) -> (f, g)
    fgh: ca.Function  # (x, p) -> (f, g, H)
    q: ca.Function  # x -> q (4)
    tip: ca.Function  # x -> tip (2)
    residual: ca.Function  # (x, p) -> |tip - target|
    free: tuple[int, ...]


@lru_cache(maxsize=128)
def _functions(
    lengths: tuple[float, ...], fixed: tuple[tuple[int, float], ...], couple: float | None
) -> _Compiled:
    fixed_map = dict(fixed)
    free = [i for i in (1, 2, 3) if i not in fixed_map and not (couple is not None and i == 3)]
    n = len(free)
    x = ca.SX.sym("x", n)
    p = ca.SX.sym("p", 2 + n + 1)  # target (2), x_ref (n), lambda
    q: list[ca.SX] = []
    for i in range(4):
        if i in free:
            q.append(x[free.index(i)])
        elif i in fixed_map:
            q.append(ca.SX(fixed_map[i]))
        else:  # coupled dip
            q.append(couple * q[2])  # type: ignore[operator]
    qv = ca.vertcat(*q)
    tip = fk_expression(qv, ca.DM(lengths))[0:2]
    e = tip - p[0:2]
    dx = x - p[2 : 2 + n]
    f = 0.5 * ca.dot(e, e) + 0.5 * p[2 + n] * ca.dot(dx, dx)
    g = ca.gradient(f, x)
    h = ca.hessian(f, x)[0]
    return _Compiled(
        ca.Function("ik_f", [x, p], [f]),
        ca.Function("ik_fg", [x, p], [f, g]),
        ca.Function("ik_fgh", [x, p], [f, g, h]),
        ca.Function("ik_q", [x], [qv]),
        ca.Function("ik_tip", [x], [tip]),
        ca.Function("ik_residual", [x, p], [ca.norm_2(e)]),
        tuple(free),
    )


class IKProblem:
    """One finger's IK objective with counters, for any optimiser.

    Parameters
    ----------
    finger : Finger
        Link lengths [mm], bounds and fixed joints.
    couple : float, optional
        DIP/PIP ratio k; ``None`` leaves dip free.
    regularise : float
        Weight lambda of the pull toward ``x_ref`` [mm^2 / rad^2].
    cmc_rad : float, optional
        The cmc angle [rad] when the finger does not fix it (IK solves
        mcp, pip, dip only).

    Attributes
    ----------
    lb, ub : ndarray
        Bounds of the unknowns [rad] (with coupling, pip's bounds also keep
        ``k * pip`` inside dip's bounds).
    nfev, ngev, nhev : int
        Evaluation counters (reset by :meth:`reset_counters`).
    """

    def __init__(
        self,
        finger: Finger,
        couple: float | None = None,
        regularise: float = 0.0,
        cmc_rad: float | None = None,
    ):
        self.finger = finger
        self.couple = couple
        self.regularise = float(regularise)
        fixed = []
        lo, hi = finger.lower_rad, finger.upper_rad
        cmc = float(lo[0]) if cmc_rad is None or lo[0] == hi[0] else float(cmc_rad)
        fixed.append((0, cmc))
        for i in range(1, 4):
            if lo[i] == hi[i]:
                fixed.append((i, float(lo[i])))
        self._fixed = dict(fixed)
        self.compiled = _functions(tuple(finger.lengths_mm), tuple(fixed), couple)
        c = self.compiled
        self._f, self._fg, self._fgh = (
            BufferedFunction(c.f),
            BufferedFunction(c.fg),
            BufferedFunction(c.fgh),
        )
        self._q, self._r = BufferedFunction(c.q), BufferedFunction(c.residual)
        free = c.free
        self.free = free
        self.lb = lo[list(free)].copy()
        self.ub = hi[list(free)].copy()
        if couple is not None and 2 in free and 3 not in self._fixed:
            if couple > 0:
                self.lb[free.index(2)] = max(self.lb[free.index(2)], lo[3] / couple)
                self.ub[free.index(2)] = min(self.ub[free.index(2)], hi[3] / couple)
        self._p = np.zeros(2 + len(free) + 1)
        self._p[-1] = self.regularise
        self.reset_counters()

    @property
    def n(self) -> int:
        """Number of unknowns."""
        return len(self.free)

    def reset_counters(self) -> None:
        """Zero the evaluation counters."""
        self.nfev = self.ngev = self.nhev = 0

    def set_target(self, target_mm: np.ndarray, x_ref: np.ndarray | None = None) -> None:
        """Set the fingertip target [mm] and the regulariser's reference [rad]."""
        self._p[0:2] = target_mm
        if x_ref is not None:
            self._p[2 : 2 + self.n] = x_ref

    @property
    def target(self) -> np.ndarray:
        """Current fingertip target [mm]."""
        return self._p[0:2].copy()

    def x_of(self, q: np.ndarray) -> np.ndarray:
        """Unknowns from full joint angles (cmc, mcp, pip, dip) [rad]."""
        return np.asarray(q, dtype=float)[list(self.free)]

    def q_of(self, x: np.ndarray) -> np.ndarray:
        """Full joint angles (cmc, mcp, pip, dip) [rad] from the unknowns."""
        return self._q(x)[0]

    def project(self, x: np.ndarray) -> np.ndarray:
        """Projection onto the box of the unknowns."""
        return np.clip(x, self.lb, self.ub)

    def f(self, x: np.ndarray) -> float:
        """Objective [mm^2]."""
        self.nfev += 1
        return float(self._f(x, self._p)[0][0])

    def fg(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Objective and gradient."""
        self.nfev += 1
        self.ngev += 1
        f, g = self._fg(x, self._p)
        return float(f[0]), g

    def fgh(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Objective, gradient and Hessian."""
        self.nfev += 1
        self.ngev += 1
        self.nhev += 1
        f, g, h = self._fgh(x, self._p)
        return float(f[0]), g, h

    def residual_mm(self, x: np.ndarray) -> float:
        """Fingertip distance to the target [mm] (not counted as an evaluation)."""
        return float(self._r(x, self._p)[0][0])

    def out_of_reach(self) -> bool:
        """True when the target is farther from the mcp joint than the chain from it can reach."""
        l4, l3, l2, l1 = self.finger.lengths_mm
        d_pos = l4 * np.array([np.sin(self.q_of(self.lb)[0]), np.cos(self.q_of(self.lb)[0])])
        return bool(np.linalg.norm(self._p[0:2] - d_pos) > l3 + l2 + l1 + 1e-9)

    def classify_stationary(self, x: np.ndarray) -> tuple[str, str]:
        """Status and message for a stationary point that does not reach the target.

        ``unreachable`` when the target is beyond reach, or when the closed form
        finds no in-bounds solution at all (reachable only outside the bounds);
        otherwise ``local_minimum`` when the reduced Hessian (joints not held at a
        bound) is positive definite, and ``saddle`` when it is not (a saddle or a
        singular configuration such as the stretched finger).
        """
        from .closed_form import reachable_in_bounds

        res = self.residual_mm(x)
        if self.out_of_reach():
            return UNREACHABLE, (
                f"target is beyond the finger's reach; closest point found is {res:.6g} mm away"
            )
        if not reachable_in_bounds(self):
            return UNREACHABLE, (
                f"target is reachable only outside the joint bounds; closest point found is "
                f"{res:.6g} mm away"
            )
        _, g, h = self._fgh(x, self._p)
        eps = 1e-9
        held = ((x <= self.lb + eps) & (g > 0)) | ((x >= self.ub - eps) & (g < 0))
        free = ~held
        hf = h[np.ix_(free, free)]
        if hf.size == 0:
            eig_min, eig_max = 1.0, 1.0
        else:
            ev = np.linalg.eigvalsh(0.5 * (hf + hf.T))
            eig_min, eig_max = float(ev[0]), float(abs(ev).max())
        if eig_min > 1e-8 * max(eig_max, 1.0):
            return LOCAL_MINIMUM, (
                f"stuck {res:.6g} mm from the target at a strict local minimum of the error; "
                "the target is reachable within the bounds from elsewhere"
            )
        return SADDLE, (
            f"stuck {res:.6g} mm from the target at a stationary point that is not a strict "
            f"minimum (smallest reduced Hessian eigenvalue {eig_min:.3g}: a saddle or a "
            "singular configuration)"
        )

    def projected_gradient_norm(self, x: np.ndarray, g: np.ndarray) -> float:
        """Norm of ``x - P(x - g)``: zero exactly at a stationary point of the box problem."""
        return float(np.linalg.norm(x - self.project(x - g)))

    @property
    def parameters(self) -> np.ndarray:
        """The parameter vector p = (target, x_ref, lambda)."""
        return self._p.copy()
