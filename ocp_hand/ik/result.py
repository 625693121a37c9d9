"""The IK result: the common record plus the solution."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..result import SolverResult


@dataclass
class IKResult(SolverResult):
    """:class:`~ocp_hand.result.SolverResult` plus the solution.

    Attributes
    ----------
    x : ndarray
        Unknowns at the end [rad].
    q : ndarray, shape (4,)
        Full joint angles (cmc, mcp, pip, dip) [rad].
    """

    x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def as_dict(self) -> dict[str, Any]:
        d = super().as_dict()
        d.pop("x", None)
        d.pop("q", None)
        d["q_deg"] = np.degrees(self.q).tolist()
        return d
