"""Frame-wise inverse kinematics: the paper's methods, library baselines, closed form.

Every method is ``solve(prob, x0, max_iter=..., tol_mm=...) -> IKResult`` and is
registered by name; :func:`solve_ik` runs one by name, :func:`names` lists them.
See :mod:`ocp_hand.ik.problem` for the objective and the redundancy it has.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import unknown_name
from .closed_form import closed_form
from .library_methods import NLOPT_ALGORITHMS, ipopt_solve, nlopt_solve
from .paper_methods import dfp, newton, steepest_descent
from .problem import DEFAULT_COUPLING, IKProblem
from .result import IKResult

Solver = Callable[..., IKResult]


@dataclass(frozen=True)
class IKMethod:
    """A registered IK method: name, description, solver, default iteration cap, family."""

    name: str
    description: str
    solver: Solver
    max_iter: int
    family: str


_REGISTRY: dict[str, IKMethod] = {}


def register(method: IKMethod) -> None:
    """Add an IK method to the registry."""
    _REGISTRY[method.name] = method


register(
    IKMethod(
        "sd",
        "steepest descent, Armijo backtracking, projection (paper)",
        steepest_descent,
        20000,
        "paper",
    )
)
register(
    IKMethod(
        "newton",
        "Newton d = -H^-1 g, exact Hessian, gradient fallback (paper)",
        newton,
        500,
        "paper",
    )
)
register(
    IKMethod("dfp", "DFP quasi-Newton, Armijo backtracking, projection (paper)", dfp, 2000, "paper")
)
for _name, (_alg, _desc) in NLOPT_ALGORITHMS.items():
    register(
        IKMethod(
            _name,
            f"nlopt {_desc}",
            lambda prob, x0, _n=_name, **kw: nlopt_solve(_n, prob, x0, **kw),
            5000,
            "ik",
        )
    )
register(IKMethod("ipopt", "IPOPT through CasADi, exact Hessian", ipopt_solve, 200, "ik"))
register(
    IKMethod(
        "closed", "closed form with dip held at its start value (or coupled)", closed_form, 0, "ik"
    )
)

START_POLICIES = ("warm", "keyframe", "mid", "zero")
"""Initial-point policies: previous frame, key frame before, mid-range of the bounds, zero."""


def names() -> tuple[str, ...]:
    """Registered IK method names."""
    return tuple(_REGISTRY)


def get(name: str) -> IKMethod:
    """The IK method registered as ``name``; an unknown name lists the known ones."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise unknown_name("IK method", name, tuple(_REGISTRY)) from None


def solve_ik(
    name: str,
    prob: IKProblem,
    x0: np.ndarray,
    *,
    max_iter: int | None = None,
    tol_mm: float = 1e-7,
    **options: Any,
) -> IKResult:
    """Run the IK method ``name`` on ``prob`` from ``x0`` [rad]."""
    m = get(name)
    cap = m.max_iter if max_iter is None else max_iter
    return m.solver(prob, x0, max_iter=cap, tol_mm=tol_mm, **options)


__all__ = [
    "DEFAULT_COUPLING",
    "START_POLICIES",
    "IKMethod",
    "IKProblem",
    "IKResult",
    "get",
    "names",
    "solve_ik",
]
