"""The one result record every optimiser returns (IK frames, the trajectory optimisation)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

CONVERGED = "converged"
"""Reached the tolerance."""
MAX_ITER = "max_iter"
"""Stopped at the iteration or evaluation cap."""
LINE_SEARCH_FAILED = "line_search_failed"
"""The line search found no acceptable step."""
NON_DESCENT = "non_descent"
"""The Newton (or quasi-Newton) direction was not a descent direction and the method stopped."""
UNREACHABLE = "unreachable"
"""The target is beyond the finger's reach, or reachable only outside the joint bounds;
the closest point found is returned."""
LOCAL_MINIMUM = "local_minimum"
"""A strict local minimum of the error short of a target that is reachable elsewhere."""
SADDLE = "saddle"
"""A stationary point that is not a strict minimum (a saddle, or a singular configuration
such as the fully stretched finger): the target may be reachable, the method is stuck."""
FAILED = "failed"
"""The solver reported failure."""

STATUSES = (
    CONVERGED,
    MAX_ITER,
    LINE_SEARCH_FAILED,
    NON_DESCENT,
    UNREACHABLE,
    LOCAL_MINIMUM,
    SADDLE,
    FAILED,
)


@dataclass
class SolverResult:
    """What every optimiser reports.

    Attributes
    ----------
    method : str
        Method name.
    status : str
        One of :data:`STATUSES`.
    message : str
        Human-readable detail (the solver's own words where it has them).
    success : bool
        True when ``status == "converged"``.
    iterations : int
        Iterations taken.
    nfev, ngev, nhev : int
        Objective, gradient and Hessian evaluations.
    wall_time_s : float
        Wall time [s].
    residual_mm : float
        Final fingertip error [mm] (largest over key frames for a trajectory).
    extra : dict
        Method-specific counters (e.g. non-descent Newton steps).
    """

    method: str
    status: str
    message: str = ""
    iterations: int = 0
    nfev: int = 0
    ngev: int = 0
    nhev: int = 0
    wall_time_s: float = 0.0
    residual_mm: float = float("nan")
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == CONVERGED

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of the record (with ``success``)."""
        d = asdict(self)
        d["success"] = self.success
        for k, v in list(d.items()):
            if isinstance(v, np.generic):
                d[k] = v.item()
        return d
