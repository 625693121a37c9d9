"""The paper's three IK methods, written by hand: steepest descent, Newton, DFP.

They are the subject of the study, so they are textbook methods with one shared
line search and one bound treatment, and they record what happens:

* **Line search**: Armijo backtracking along the projected path
  ``x(a) = P(x + a d)``, accepting ``f(x(a)) <= f(x) + c1 g.(x(a) - x)``,
  ``c1 = 1e-4``, halving ``a`` up to 60 times. Newton and DFP try ``a = 1``
  first; steepest descent tries twice its last accepted step (its natural
  step has units of rad^2/mm^2, so 1 is meaningless), capped so the first
  trial moves at most 0.5 rad.
* **Bounds**: projection onto the box. Joints at a bound whose gradient pushes
  outward are held (the active set); Newton and DFP directions are computed on
  the other joints only (Bertsekas' projected Newton).
* **Newton** ``d = -H^-1 g`` with the exact Hessian. On the redundant problem H
  is singular or indefinite near the solution set. When ``H`` is singular
  (condition number > 1e12) or ``d`` is not a descent direction
  (``g.d >= 0``), the event is counted, and the method falls back to the
  steepest-descent direction for that iteration (``on_non_descent="gradient"``,
  the default) or stops with status ``non_descent`` (``"stop"``).
* **DFP** inverse-Hessian update ``H+ = H + s s^T/(s^T y) - H y y^T H/(y^T H y)``,
  skipped when ``s^T y <= 1e-12 |s||y|``; the first step uses ``H0 = I`` and
  ``H`` is then rescaled by ``s^T y / y^T y`` (Nocedal and Wright eq. 6.20).
  A non-descent DFP direction resets ``H`` to that scaled identity (counted).

Stopping: ``converged`` when the fingertip error is at most ``tol_mm`` (and, with
a regulariser, when the projected gradient vanishes); ``unreachable`` at a
stationary point that is a strict minimum short of the target, ``saddle`` at one
that is not (see :meth:`ocp_hand.ik.diagnose.classify_stationary`); ``max_iter`` at the cap;
``line_search_failed`` when no step decreases f.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..result import (
    CONVERGED,
    LINE_SEARCH_FAILED,
    MAX_ITER,
    NON_DESCENT,
)
from .diagnose import classify_stationary
from .problem import IKProblem
from .result import IKResult

C1 = 1e-4
BACKTRACKS = 60
SD_MAX_FIRST_STEP_RAD = 0.5


def armijo(
    prob: IKProblem, x: np.ndarray, fx: float, g: np.ndarray, d: np.ndarray, alpha0: float
) -> tuple[np.ndarray, float, float, bool]:
    """Projected Armijo backtracking.

    Returns
    -------
    x_new, f_new, alpha, ok
        The accepted point, its objective, the step length and whether a step
        was accepted (if not, ``x`` and ``fx`` come back unchanged).
    """
    a = alpha0
    for _ in range(BACKTRACKS):
        xn = prob.project(x + a * d)
        fn = prob.f(xn)
        if fn <= fx + C1 * float(g @ (xn - x)) and fn < fx:
            return xn, fn, a, True
        a *= 0.5
    return x, fx, a, False


def _active(prob: IKProblem, x: np.ndarray, g: np.ndarray) -> np.ndarray:
    eps = 1e-12
    return ((x <= prob.lb + eps) & (g > 0)) | ((x >= prob.ub - eps) & (g < 0))


def _stationary_tol(prob: IKProblem, res: float) -> float:
    return 1e-12 * prob.finger.reach_mm * max(res, 1.0)


Direction = Callable[
    [np.ndarray, float, np.ndarray, dict[str, Any]], tuple[np.ndarray, float] | None
]
"""``direction(x, f, g, state) -> (d, first step)`` or None to stop; ``state`` is the
method's working memory across iterations (counters, the DFP inverse Hessian)."""


def _descend(
    name: str,
    prob: IKProblem,
    x0: np.ndarray,
    direction: Direction,
    *,
    max_iter: int,
    tol_mm: float,
) -> IKResult:
    t_start = time.perf_counter()
    prob.reset_counters()
    x = prob.project(np.asarray(x0, dtype=float))
    state: dict[str, Any] = {"non_descent": 0, "singular": 0, "resets": 0, "alpha": None}
    status, message = MAX_ITER, f"stopped at the cap of {max_iter} iterations"
    it = 0
    fx, g = prob.fg(x)
    plain = prob.regularise == 0.0  # then f = res^2 / 2 and the residual comes free
    for it in range(max_iter + 1):
        res = float(np.sqrt(2.0 * fx)) if plain else prob.residual_mm(x)
        pg = prob.projected_gradient_norm(x, g)
        if prob.regularise == 0.0 and res <= tol_mm:
            status, message = CONVERGED, f"fingertip error {res:.3g} mm <= {tol_mm:g} mm"
            break
        if pg <= _stationary_tol(prob, res):
            if prob.regularise > 0.0:
                status, message = (
                    CONVERGED,
                    f"projected gradient {pg:.3g} at fingertip {res:.3g} mm",
                )
            else:
                status, message = classify_stationary(prob, x)
            break
        if it == max_iter:
            break
        state["g"] = g
        step = direction(x, fx, g, state)
        if step is None:
            status = NON_DESCENT
            message = "Newton direction is not a descent direction; stopped (on_non_descent=stop)"
            break
        d, alpha0 = step
        xn, fn, alpha, ok = armijo(prob, x, fx, g, d, alpha0)
        if not ok and name != "sd":
            # a failed quasi-Newton/Newton step: one steepest-descent try before giving up
            state["line_search_fallbacks"] = state.get("line_search_fallbacks", 0) + 1
            xn, fn, alpha, ok = armijo(prob, x, fx, g, -g, _sd_first(prob, g, state))
        if not ok:
            if pg <= 1e-7 * prob.finger.reach_mm * max(res, 1.0) and prob.regularise > 0.0:
                status = CONVERGED
                message = f"stationary to working precision at fingertip error {res:.3g} mm"
            elif pg <= 1e-7 * prob.finger.reach_mm * max(res, 1.0):
                status, message = classify_stationary(prob, x)  # to working precision
            else:
                status = LINE_SEARCH_FAILED
                message = f"line search found no decrease at fingertip error {res:.3g} mm"
            break
        state["alpha"] = alpha
        gn = prob.fg(xn)[1]
        state["s"], state["y"] = xn - x, gn - g
        x, fx, g = xn, fn, gn
    return IKResult(
        method=name,
        status=status,
        message=message,
        iterations=it,
        nfev=prob.nfev,
        ngev=prob.ngev,
        nhev=prob.nhev,
        wall_time_s=time.perf_counter() - t_start,
        residual_mm=prob.residual_mm(x),
        extra={
            "non_descent_steps": state["non_descent"],
            "singular_hessian_steps": state["singular"],
            "hessian_resets": state["resets"],
            "line_search_fallback_steps": state.get("line_search_fallbacks", 0),
            "ill_conditioned_hessian_steps": state.get("ill_conditioned", 0),
        },
        x=x,
        q=prob.q_of(x),
    )


def _sd_first(prob: IKProblem, g: np.ndarray, state: dict[str, Any]) -> float:
    gn = float(np.linalg.norm(g))
    cap = SD_MAX_FIRST_STEP_RAD / gn if gn > 0 else 1.0
    a = state.get("alpha")
    return cap if a is None else min(2.0 * a, cap)


def steepest_descent(
    prob: IKProblem, x0: np.ndarray, *, max_iter: int = 20000, tol_mm: float = 1e-7
) -> IKResult:
    """Projected steepest descent ``d = -g`` with Armijo backtracking.

    Parameters
    ----------
    prob : IKProblem
        Objective and bounds.
    x0 : ndarray
        Initial point [rad].
    max_iter : int
        Iteration cap.
    tol_mm : float
        Fingertip tolerance [mm].
    """

    def direction(
        x: np.ndarray, fx: float, g: np.ndarray, state: dict[str, Any]
    ) -> tuple[np.ndarray, float] | None:
        d = -g.copy()
        d[_active(prob, x, g)] = 0.0
        return d, _sd_first(prob, g, state)

    return _descend("sd", prob, x0, direction, max_iter=max_iter, tol_mm=tol_mm)


def newton(
    prob: IKProblem,
    x0: np.ndarray,
    *,
    max_iter: int = 500,
    tol_mm: float = 1e-7,
    on_non_descent: str = "gradient",
) -> IKResult:
    """Projected Newton ``d = -H^-1 g`` on the free joints (see the module docstring).

    Parameters
    ----------
    on_non_descent : {"gradient", "stop"}
        What to do when the Newton direction is not a descent direction or
        the Hessian is singular.
    """

    def direction(
        x: np.ndarray, fx: float, g: np.ndarray, state: dict[str, Any]
    ) -> tuple[np.ndarray, float] | None:
        _, _, h = prob.fgh(x)
        act = _active(prob, x, g)
        free = ~act
        d = np.zeros_like(x)
        hf = h[np.ix_(free, free)]
        gf = g[free]
        cond = np.linalg.cond(hf) if hf.size else np.inf
        singular = cond > 1e12
        if cond > 1e8:
            state["ill_conditioned"] = state.get("ill_conditioned", 0) + 1
        if not singular:
            d[free] = -np.linalg.solve(hf, gf)
        descent = not singular and float(gf @ d[free]) < -1e-14 * np.linalg.norm(
            gf
        ) * np.linalg.norm(d)
        if singular:
            state["singular"] += 1
        if not descent:
            state["non_descent"] += 1
            if on_non_descent == "stop":
                return None
            d = -g.copy()
            d[act] = 0.0
            return d, _sd_first(prob, g, state)
        return d, 1.0

    return _descend("newton", prob, x0, direction, max_iter=max_iter, tol_mm=tol_mm)


def dfp(prob: IKProblem, x0: np.ndarray, *, max_iter: int = 2000, tol_mm: float = 1e-7) -> IKResult:
    """Projected DFP quasi-Newton (see the module docstring)."""

    def direction(
        x: np.ndarray, fx: float, g: np.ndarray, state: dict[str, Any]
    ) -> tuple[np.ndarray, float] | None:
        hinv: np.ndarray | None = state.get("H")
        s: Any = state.get("s")
        y: Any = state.get("y")
        if hinv is None:
            hinv = np.eye(x.size)
        elif s is not None:
            sy = float(s @ y)
            if sy > 1e-12 * np.linalg.norm(s) * np.linalg.norm(y):
                if not state.get("scaled"):
                    hinv = (sy / float(y @ y)) * np.eye(x.size)
                    state["scaled"] = True
                    state["h0"] = sy / float(y @ y)
                hy = hinv @ y
                hinv = hinv + np.outer(s, s) / sy - np.outer(hy, hy) / float(y @ hy)
        state["s"] = None
        act = _active(prob, x, g)
        free = ~act
        d = np.zeros_like(x)
        d[free] = -hinv[np.ix_(free, free)] @ g[free]
        if not float(g @ d) < 0:
            state["non_descent"] += 1
            state["resets"] += 1
            hinv = state.get("h0", 1.0) * np.eye(x.size)
            d = np.zeros_like(x)
            d[free] = -hinv[np.ix_(free, free)] @ g[free]
        state["H"] = hinv
        alpha0 = 1.0 if state.get("scaled") else _sd_first(prob, g, state)
        return d, alpha0

    return _descend("dfp", prob, x0, direction, max_iter=max_iter, tol_mm=tol_mm)
