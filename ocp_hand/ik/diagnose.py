"""Why a frame-wise IK solve stopped short: beyond reach, outside the bounds, a local
minimum or a saddle."""

from __future__ import annotations

import numpy as np

from ..result import LOCAL_MINIMUM, SADDLE, UNREACHABLE
from .closed_form import reachable_in_bounds
from .problem import IKProblem


def classify_stationary(prob: IKProblem, x: np.ndarray) -> tuple[str, str]:
    """Status and message for a stationary point that does not reach the target.

    ``unreachable`` when the target is beyond reach, or when the closed form
    finds no in-bounds solution at all (reachable only outside the bounds);
    otherwise ``local_minimum`` when the reduced Hessian (joints not held at a
    bound) is positive definite, and ``saddle`` when it is not (a saddle or a
    singular configuration such as the stretched finger).
    """
    res = prob.residual_mm(x)
    if prob.out_of_reach():
        return UNREACHABLE, (
            f"target is beyond the finger's reach; closest point found is {res:.6g} mm away"
        )
    if not reachable_in_bounds(prob):
        return UNREACHABLE, (
            f"target is reachable only outside the joint bounds; closest point found is "
            f"{res:.6g} mm away"
        )
    _, g, h = prob.fgh_uncounted(x)
    eps = 1e-9
    held = ((x <= prob.lb + eps) & (g > 0)) | ((x >= prob.ub - eps) & (g < 0))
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
