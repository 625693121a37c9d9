"""Frame-wise IK: every registered method, against the closed form, IPOPT and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares, minimize

from ocp_hand import ik
from ocp_hand.ik import IKProblem, solve_ik
from ocp_hand.ik.closed_form import closed_form
from ocp_hand.model import make_finger
from ocp_hand.result import CONVERGED, LOCAL_MINIMUM, SADDLE, STATUSES, UNREACHABLE

FINGER = make_finger("index", lengths="paper", total_mm=180.0, fixed_deg={"cmc": 45.0})
RNG = np.random.default_rng(7)
# interior targets: true angles 10 deg clear of every bound
TRUE_Q = [
    np.radians([45.0, RNG.uniform(10, 50), RNG.uniform(10, 85), RNG.uniform(10, 70)])
    for _ in range(4)
]
METHODS = ik.names()
TOL_MM = 1e-7  # the pipelines' default; every method must claim convergence only below it


def _in_bounds(prob: IKProblem, x: np.ndarray) -> bool:
    return bool(np.all(x >= prob.lb - 1e-15) and np.all(x <= prob.ub + 1e-15))


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("case", range(len(TRUE_Q)))
def test_reachable_targets(method, case):
    q_true = TRUE_Q[case]
    prob = IKProblem(FINGER)
    target = FINGER.tip(q_true)
    x0 = prob.project(prob.x_of(q_true) + np.radians([8.0, -8.0, 8.0]))
    prob.set_target(target, x0)
    r = solve_ik(method, prob, x0, tol_mm=TOL_MM)
    assert r.status in STATUSES
    assert _in_bounds(prob, r.x)
    # every method reaches these interior targets from a near start (SD within 20000 iterations)
    assert r.status == CONVERGED, r.message
    assert r.residual_mm < 1e-6
    np.testing.assert_allclose(FINGER.tip(r.q), target, atol=1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_far_start_stays_in_bounds_and_is_honest(method):
    prob = IKProblem(FINGER)
    for q_true in TRUE_Q:
        prob.set_target(FINGER.tip(q_true), np.zeros(3))
        r = solve_ik(method, prob, np.zeros(3), tol_mm=TOL_MM)
        assert _in_bounds(prob, r.x)
        if r.status == CONVERGED:
            assert r.residual_mm <= TOL_MM
        else:
            assert r.residual_mm > TOL_MM and r.message


@pytest.mark.parametrize("case", range(len(TRUE_Q)))
def test_closed_form_and_ipopt_agree(case):
    q_true = TRUE_Q[case]
    prob = IKProblem(FINGER)
    target = FINGER.tip(q_true)
    x_true = prob.x_of(q_true)
    prob.set_target(target, x_true)
    # closed form with dip held at the true value recovers the true angles
    cf = closed_form(prob, x_true)
    np.testing.assert_allclose(cf.x, x_true, atol=1e-10)
    ip = solve_ik("ipopt", prob, x_true + np.radians([3.0, -3.0, 3.0]))
    assert np.linalg.norm(FINGER.tip(cf.q) - FINGER.tip(ip.q)) < 1e-8
    assert cf.residual_mm < 1e-9 and ip.residual_mm < 1e-9


@pytest.mark.parametrize("case", range(len(TRUE_Q)))
def test_coupled_closed_form_is_exact(case):
    q = TRUE_Q[case].copy()
    q[3] = np.clip(2.0 / 3.0 * q[2], 0, np.radians(80))
    prob = IKProblem(FINGER, couple=2.0 / 3.0)
    prob.set_target(FINGER.tip(q), prob.x_of(q))
    cf = closed_form(prob, prob.x_of(q) + 0.05)
    np.testing.assert_allclose(cf.q, q, atol=1e-9)


def _scipy_least_squares(prob: IKProblem, x0: np.ndarray) -> np.ndarray:
    def resid(x: np.ndarray) -> np.ndarray:
        return FINGER.tip(prob.q_of(x)) - prob.target

    return least_squares(resid, x0, bounds=(prob.lb, prob.ub), xtol=1e-15, ftol=1e-15, gtol=1e-15).x


@pytest.mark.parametrize("method", ["sd", "newton", "dfp"])
def test_paper_methods_match_scipy_on_unique_minimum(method):
    """With the coupling, the minimum is unique: the hand-written methods land on scipy's."""
    prob = IKProblem(FINGER, couple=2.0 / 3.0)
    for q in TRUE_Q:
        q = q.copy()
        q[3] = 2.0 / 3.0 * q[2]
        prob.set_target(FINGER.tip(q))
        x0 = prob.x_of(q) + np.radians([6.0, -6.0])
        ref = _scipy_least_squares(prob, x0)
        r = solve_ik(method, prob, x0, tol_mm=1e-9)
        assert r.status == CONVERGED
        np.testing.assert_allclose(r.x, ref, atol=1e-7)


@pytest.mark.parametrize("method", ["sd", "newton", "dfp"])
def test_paper_methods_match_scipy_with_regulariser(method):
    """With a regulariser the redundant problem has a unique minimum: compare with L-BFGS-B."""
    lam = 50.0
    prob = IKProblem(FINGER, regularise=lam)
    q = TRUE_Q[0]
    x_ref = prob.x_of(q) + np.radians([5.0, 5.0, -5.0])
    prob.set_target(FINGER.tip(q), x_ref)
    ref = minimize(
        lambda x: prob.fg(x),
        x_ref,
        jac=True,
        method="L-BFGS-B",
        bounds=list(zip(prob.lb, prob.ub, strict=True)),
        options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 10000},
    ).x
    r = solve_ik(method, prob, x_ref)
    assert r.status == CONVERGED, r.message
    np.testing.assert_allclose(r.x, ref, atol=1e-5)
    assert prob.f(r.x) <= prob.f(ref) + 1e-9


@pytest.mark.parametrize("method", METHODS)
def test_beyond_reach(method):
    prob = IKProblem(FINGER)
    target = np.array([400.0, 0.0])
    prob.set_target(target, np.zeros(3))
    r = solve_ik(method, prob, np.radians([10.0, 10.0, 10.0]))
    assert r.status == UNREACHABLE, r.message
    assert "beyond" in r.message
    assert _in_bounds(prob, r.x)
    # the closest point is the stretched finger pointing at the target (where bounds allow)
    assert r.residual_mm >= np.linalg.norm(target) - FINGER.reach_mm - 1e-9


@pytest.mark.parametrize("method", ["sd", "newton", "dfp", "nlopt-slsqp", "nlopt-lbfgs", "ipopt"])
def test_reachable_only_outside_bounds(method):
    """A hyperextended pose is inside the reach but needs negative angles: closest point back."""
    target = FINGER.tip(np.radians([45.0, -20.0, -20.0, -20.0]))
    prob = IKProblem(FINGER)
    prob.set_target(target, np.zeros(3))
    r = solve_ik(method, prob, np.radians([5.0, 5.0, 5.0]))
    assert r.status in (UNREACHABLE, "max_iter"), r.message
    assert _in_bounds(prob, r.x)
    assert r.residual_mm > 1.0
    ref = _scipy_least_squares(prob, np.radians([5.0, 5.0, 5.0]))
    assert r.residual_mm <= np.linalg.norm(FINGER.tip(prob.q_of(ref)) - target) + 1e-3


def test_newton_hessian_is_singular_on_the_solution_set_and_coupling_fixes_it():
    """J^T J has rank 2 of 3 at an exact solution; with dip = 2/3 pip it has full rank 2,
    and the regulariser adds lambda*I."""
    q = TRUE_Q[1].copy()
    prob = IKProblem(FINGER)
    prob.set_target(FINGER.tip(q))
    ev = np.linalg.eigvalsh(prob.fgh(prob.x_of(q))[2])
    assert abs(ev[0]) < 1e-9 * ev[-1]  # singular on the solution set
    q[3] = 2.0 / 3.0 * q[2]
    coupled = IKProblem(FINGER, couple=2.0 / 3.0)
    coupled.set_target(FINGER.tip(q))
    ev_c = np.linalg.eigvalsh(coupled.fgh(coupled.x_of(q))[2])
    assert ev_c[0] > 1e-3 * ev_c[-1]  # well conditioned
    reg = IKProblem(FINGER, regularise=100.0)
    reg.set_target(FINGER.tip(TRUE_Q[1]), reg.x_of(TRUE_Q[1]))
    assert np.linalg.eigvalsh(reg.fgh(reg.x_of(TRUE_Q[1]))[2])[0] >= 100.0 - 1e-6


def test_newton_failure_mode_is_detected_and_recorded():
    """From the far (zero) start, Newton meets non-descent directions and is drawn to saddles
    of the redundant problem; both are detected and recorded, and with on_non_descent="stop"
    the method stops with status non_descent."""
    prob = IKProblem(FINGER)
    events, stops, stalls = 0, 0, 0
    for q in TRUE_Q:
        prob.set_target(FINGER.tip(q))
        x0 = np.full(3, 1e-3)
        r = solve_ik("newton", prob, x0)
        events += r.extra["non_descent_steps"]
        stalls += r.status in (SADDLE, LOCAL_MINIMUM)
        stops += solve_ik("newton", prob, x0, on_non_descent="stop").status == "non_descent"
        assert _in_bounds(prob, r.x)
    assert events > 0 and stops > 0 and stalls > 0
    # from a near start (the previous frame) the same targets converge
    for q in TRUE_Q:
        prob.set_target(FINGER.tip(q))
        assert solve_ik("newton", prob, prob.x_of(q) + np.radians(3.0)).status == CONVERGED


def test_unknown_ik_method_lists_known():
    with pytest.raises(KeyError, match="did you mean 'newton'"):
        ik.REGISTRY.get("newtn")
