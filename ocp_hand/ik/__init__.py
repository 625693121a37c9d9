"""Frame-wise inverse kinematics: the paper's methods, library baselines, closed form.

Every method is ``solve(prob, x0, max_iter=..., tol_mm=...) -> IKResult`` and is
registered by name in :data:`REGISTRY` (imported on first use, so listing the
methods imports neither nlopt nor scipy); :func:`solve_ik` runs one by name.
See :mod:`ocp_hand.ik.problem` for the objective and the redundancy it has.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..registry import BASELINE, PAPER, RECOMMENDED, Registry
from .problem import IKProblem
from .result import IKResult

Solver = Callable[..., IKResult]

REGISTRY: Registry[Solver] = Registry("IK method")
"""IK methods by name; ``meta["max_iter"]`` is each one's default iteration cap."""

REGISTRY.add(
    "sd",
    "steepest descent, Armijo backtracking, projection (paper)",
    PAPER,
    "ocp_hand.ik.paper_methods:steepest_descent",
    max_iter=20000,
)
REGISTRY.add(
    "newton",
    "Newton d = -H^-1 g, exact Hessian, gradient fallback (paper)",
    PAPER,
    "ocp_hand.ik.paper_methods:newton",
    max_iter=500,
)
REGISTRY.add(
    "dfp",
    "DFP quasi-Newton, Armijo backtracking, projection (paper)",
    PAPER,
    "ocp_hand.ik.paper_methods:dfp",
    max_iter=2000,
)
NLOPT_DESCRIPTIONS: dict[str, str] = {
    "nlopt-slsqp": "SLSQP, sequential quadratic programming (TRAC-IK's choice)",
    "nlopt-lbfgs": "low-storage BFGS",
    "nlopt-tnewton": "preconditioned truncated Newton with restarts (Newton family)",
    "nlopt-var2": "shifted limited-memory variable metric, rank 2 (DFP family)",
    "nlopt-mma": "method of moving asymptotes",
    "nlopt-bobyqa": "BOBYQA, derivative-free quadratic model",
    "nlopt-cobyla": "COBYLA, derivative-free linear approximations",
}
"""The nlopt algorithms registered as IK methods (``library_methods.NLOPT_ALGORITHMS``
maps the same names to nlopt's constants)."""
for _name, _desc in NLOPT_DESCRIPTIONS.items():
    REGISTRY.add(
        _name,
        f"nlopt {_desc}",
        BASELINE,
        "ocp_hand.ik.library_methods:nlopt_solve",
        max_iter=5000,
        args=(_name,),
    )
REGISTRY.add(
    "ipopt",
    "IPOPT through CasADi, exact Hessian",
    BASELINE,
    "ocp_hand.ik.library_methods:ipopt_solve",
    max_iter=200,
)
REGISTRY.add(
    "closed",
    "closed form with dip held at its start value (or coupled); the accuracy oracle",
    RECOMMENDED,
    "ocp_hand.ik.closed_form:closed_form",
    max_iter=0,
)


def names() -> tuple[str, ...]:
    """Registered IK method names."""
    return REGISTRY.names()


def solve_ik(
    name: str,
    prob: IKProblem,
    x0: np.ndarray,
    *,
    max_iter: int | None = None,
    tol_mm: float = 1e-7,
    **options: Any,
) -> IKResult:
    """Run the IK method ``name`` on ``prob`` from ``x0`` [rad].

    Parameters
    ----------
    name : str
        Registered IK method.
    prob : IKProblem
        Finger, target and bounds.
    x0 : ndarray
        Start point (the free joints) [rad].
    max_iter : int, optional
        Iteration cap; the method's default if None.
    tol_mm : float
        Fingertip tolerance [mm].
    """
    entry = REGISTRY.entry(name)
    cap = int(entry.meta["max_iter"]) if max_iter is None else max_iter
    solver = entry.load()
    return solver(*entry.meta.get("args", ()), prob, x0, max_iter=cap, tol_mm=tol_mm, **options)


__all__ = ["REGISTRY", "IKProblem", "IKResult", "names", "solve_ik"]
