"""Library baselines for the frame-wise IK: nlopt algorithms and IPOPT (through CasADi).

nlopt gets the same objective and gradient as the hand-written methods, the
joint bounds as box bounds, ``stopval = tol_mm^2 / 2`` (stop once the fingertip
is within tolerance), ``xtol_rel = 1e-14`` and an evaluation cap. Its result
codes map onto the common statuses: ``SUCCESS``/``STOPVAL_REACHED`` ->
converged; ``FTOL``/``XTOL_REACHED`` -> converged if the fingertip is within
tolerance, else unreachable or saddle (see ``ocp_hand.ik.diagnose.classify_stationary``);
``MAXEVAL``/``MAXTIME`` ->
max_iter; exceptions (``RoundoffLimited``, ``ForcedStop``, failure) -> the best
point seen, converged if within tolerance, else failed.
"""

from __future__ import annotations

import time
from functools import lru_cache
from typing import Any

import casadi as ca
import nlopt
import numpy as np

from .._casadi import IPOPT_LOCK, Symbolic
from ..result import CONVERGED, FAILED, MAX_ITER
from .diagnose import classify_stationary
from .problem import IKProblem
from .result import IKResult

NLOPT_ALGORITHMS: dict[str, int] = {
    "nlopt-slsqp": nlopt.LD_SLSQP,
    "nlopt-lbfgs": nlopt.LD_LBFGS,
    "nlopt-tnewton": nlopt.LD_TNEWTON_PRECOND_RESTART,
    "nlopt-var2": nlopt.LD_VAR2,
    "nlopt-mma": nlopt.LD_MMA,
    "nlopt-bobyqa": nlopt.LN_BOBYQA,
    "nlopt-cobyla": nlopt.LN_COBYLA,
}
"""nlopt algorithms registered as IK methods (see ``ocp_hand.ik``): name -> algorithm."""
NLOPT_ERRORS: tuple[type[Exception], ...] = tuple(
    e for e in (getattr(nlopt, "exception", None),) if isinstance(e, type)
)
"""nlopt's own exception base (2.8 and newer raise ``nlopt.runtime_error``, a SWIG class
outside Python's hierarchy, for a generic "nlopt failure"); caught like RuntimeError."""


def nlopt_solve(
    name: str, prob: IKProblem, x0: np.ndarray, *, max_iter: int = 2000, tol_mm: float = 1e-7
) -> IKResult:
    """Solve with the nlopt algorithm registered as ``name``.

    ``max_iter`` caps objective evaluations (nlopt counts evaluations, not iterations).
    """
    algorithm = NLOPT_ALGORITHMS[name]
    t_start = time.perf_counter()
    prob.reset_counters()
    best: dict[str, Any] = {"f": np.inf, "x": prob.project(np.asarray(x0, dtype=float))}

    def objective(x: np.ndarray, grad: np.ndarray) -> float:
        if grad.size > 0:
            f, g = prob.fg(x)
            grad[:] = g
        else:
            f = prob.f(x)
        if f < best["f"]:
            best["f"], best["x"] = f, x.copy()
        return f

    opt = nlopt.opt(algorithm, prob.n)
    opt.set_lower_bounds(prob.lb)
    opt.set_upper_bounds(prob.ub)
    opt.set_min_objective(objective)
    if prob.regularise == 0.0:
        opt.set_stopval(0.5 * tol_mm**2)
    opt.set_xtol_rel(1e-14)
    opt.set_ftol_abs(1e-30)
    opt.set_maxeval(max_iter)
    if algorithm in (nlopt.LN_BOBYQA, nlopt.LN_COBYLA):
        opt.set_initial_step(0.05)
    code: int | str
    try:
        x = opt.optimize(best["x"])
        code = opt.last_optimize_result()
    except (
        nlopt.RoundoffLimited,
        nlopt.ForcedStop,
        RuntimeError,
        ValueError,
        *NLOPT_ERRORS,
    ) as exc:
        x, code = best["x"], type(exc).__name__
    if best["f"] < prob.f(x):
        x = best["x"]
    res = prob.residual_mm(x)
    within = res <= tol_mm or prob.regularise > 0.0
    message = f"nlopt {opt.get_algorithm_name()}: result {code}; fingertip error {res:.3g} mm"
    if code in (nlopt.SUCCESS, nlopt.STOPVAL_REACHED, nlopt.FTOL_REACHED, nlopt.XTOL_REACHED):
        status = CONVERGED
        if not within:
            status, why = classify_stationary(prob, x)
            message = f"nlopt result {code}: {why}"
    elif code in (nlopt.MAXEVAL_REACHED, nlopt.MAXTIME_REACHED):
        status = CONVERGED if res <= tol_mm else MAX_ITER
    else:
        status = CONVERGED if res <= tol_mm else FAILED
    return IKResult(
        method=name,
        status=status,
        message=message,
        iterations=opt.get_numevals(),
        nfev=prob.nfev,
        ngev=prob.ngev,
        nhev=0,
        wall_time_s=time.perf_counter() - t_start,
        residual_mm=res,
        extra={"nlopt_result": str(code)},
        x=x,
        q=prob.q_of(x),
    )


def _nlp(**parts: Symbolic) -> Any:
    """An nlpsol problem dict (casadi's stubs do not admit MX values in it)."""
    return parts


@lru_cache(maxsize=64)
def _ipopt_solvers(
    prob_key: object,
    n: int,
    n_p: int,
    max_iter: int,
    tip: ca.Function,
    f_fun: ca.Function,
    dim: int = 2,
) -> tuple[ca.Function, ca.Function]:
    x = ca.MX.sym("x", n)
    p = ca.MX.sym("p", n_p)
    base: dict[str, Any] = {"print_time": False}
    ipopt: dict[str, Any] = {
        "print_level": 0,
        "sb": "yes",
        "max_iter": max_iter,
        "mu_strategy": "adaptive",
        "bound_relax_factor": 0.0,
    }
    # constrained form: tip on target, least change from the reference (resolves redundancy)
    dx = x - p[dim : dim + n]
    constrained = ca.nlpsol(
        "ik_ipopt_eq",
        "ipopt",
        _nlp(x=x, p=p, f=0.5 * ca.dot(dx, dx), g=tip(x) - p[0:dim]),
        {**base, "ipopt": {**ipopt, "tol": 1e-10, "constr_viol_tol": 1e-11}},
    )
    # least-squares form: the closest point when the target is out of reach
    least_squares = ca.nlpsol(
        "ik_ipopt_ls",
        "ipopt",
        _nlp(x=x, p=p, f=f_fun(x, p)),
        {**base, "ipopt": {**ipopt, "tol": 1e-12}},
    )
    return constrained, least_squares


def ipopt_solve(
    prob: IKProblem, x0: np.ndarray, *, max_iter: int = 200, tol_mm: float = 1e-7
) -> IKResult:
    """Solve one frame with IPOPT through CasADi (exact Hessian by AD, bounds as box).

    The same objective as the other methods, posed as IPOPT solves it well: without a
    regulariser, ``min 1/2 |x - x_ref|^2`` subject to ``tip(x) = target`` (the redundancy
    resolved toward the reference, by default the start point); when that is infeasible
    (the target is out of reach or outside the bounds), the least-squares form gives
    the closest point. With a regulariser, the least-squares form directly.
    """
    t_start = time.perf_counter()
    c = prob.compiled
    constrained, least_squares = _ipopt_solvers(
        c, prob.n, prob.parameters.size, max_iter, c.tip, c.f, prob.dim
    )
    x_start = prob.project(np.asarray(x0, dtype=float))
    p = prob.parameters
    if prob.regularise == 0.0:
        p[prob.dim : prob.dim + prob.n] = x_start
    iterations = 0
    ret = ""
    x = x_start
    counts = {"nfev": 0, "ngev": 0, "nhev": 0}
    for solver, extra in ((constrained, {"lbg": 0.0, "ubg": 0.0}), (least_squares, {})):
        if prob.regularise > 0.0 and solver is constrained:
            continue
        with IPOPT_LOCK:  # one IPOPT solve at a time in the process (MUMPS)
            sol = solver(x0=x_start, p=p, lbx=prob.lb, ubx=prob.ub, **extra)
            stats = solver.stats()
        iterations += int(stats.get("iter_count", 0))
        for key, name in (
            ("nfev", "n_call_nlp_f"),
            ("ngev", "n_call_nlp_grad_f"),
            ("nhev", "n_call_nlp_hess_l"),
        ):
            counts[key] += int(stats.get(name, 0))
        ret = str(stats.get("return_status", ""))
        x = prob.project(np.asarray(sol["x"], dtype=float).ravel())
        if prob.residual_mm(x) <= tol_mm:
            break
    res = prob.residual_mm(x)
    if res <= tol_mm or (prob.regularise > 0 and ret == "Solve_Succeeded"):
        status = CONVERGED
    elif ret == "Maximum_Iterations_Exceeded":
        status = MAX_ITER
    elif ret in (
        "Solve_Succeeded",
        "Solved_To_Acceptable_Level",
        "Search_Direction_Becomes_Too_Small",
    ):
        status, why = classify_stationary(prob, x)
    else:
        status = FAILED
    message = f"IPOPT: {ret}; fingertip error {res:.3g} mm"
    if status not in (CONVERGED, FAILED, MAX_ITER):
        message = f"IPOPT: {ret}: {why}"
    return IKResult(
        method="ipopt",
        status=status,
        message=message,
        iterations=iterations,
        **counts,
        wall_time_s=time.perf_counter() - t_start,
        residual_mm=res,
        extra={"ipopt_status": ret},
        x=x,
        q=prob.q_of(x),
    )
