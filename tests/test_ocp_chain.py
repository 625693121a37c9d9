"""The OCP's solver registry and fallback chain (:mod:`ocp_hand.ocp.chain`): what each
solver declares it takes is what the solver object walks, the chain is reported in the
result, and a failing step hands over to the next."""

from __future__ import annotations

from dataclasses import replace

import pytest

from ocp_hand.errors import SolverError
from ocp_hand.ocp import build
from ocp_hand.ocp.chain import FAMILIES, SOLVERS, fallback_chain
from ocp_hand.options import OcpOptions

MODES = ("joint", "tip", "both")


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("use_kernel", [True, False])
def test_the_chain_is_the_family_that_takes_the_problem(family, mode, use_kernel):
    """A chain holds the family's solvers in order that declare they take the problem,
    the kernel only when the solve uses it; never empty."""
    opts = OcpOptions(solver=family, keyframe_mode=mode)
    chain = fallback_chain(opts, use_kernel)
    expected = [
        n for n in FAMILIES[family] if SOLVERS[n].takes(opts) and (n != "kernel" or use_kernel)
    ]
    assert list(chain) == (expected or ["ipopt"])
    assert ("kernel" in chain) == (use_kernel and mode == "both" and family != "ipopt")


@pytest.mark.parametrize("family", ["auto", "fast"])
def test_a_non_quadratic_term_goes_to_the_solver_that_takes_it(family):
    """With fingertip tracking (``w_track``, not quadratic) only IPOPT takes the problem."""
    opts = OcpOptions(solver=family, w_track=1.0)
    assert [n for n, e in SOLVERS.items() if e.takes(opts)] == ["ipopt"]
    assert fallback_chain(opts, True) == ("ipopt",)


@pytest.mark.slow
@pytest.mark.parametrize("mode", MODES)
def test_the_result_reports_the_chain_walked(paper_problem, paper_keyframes, mode):
    """The record names the chain and each finger the step that answered: the kernel from
    the second solve in mode ``both``, the numpy path otherwise."""
    solver = build(paper_problem, replace(paper_problem.ocp, keyframe_mode=mode, kernel="auto"))
    first = solver.solve(paper_keyframes)
    second = solver.solve(paper_keyframes)
    opts = solver.options
    # the first solve uses the kernel only where this process has loaded numba already
    assert first.result.extra["fallback_chain"] in (
        list(fallback_chain(opts, False)),
        list(fallback_chain(opts, True)),
    )
    chain = second.result.extra["fallback_chain"]
    assert chain == list(fallback_chain(opts, True))
    answered = second.fingers["index"]
    assert answered.solver == "fast"
    assert answered.kernel == ("numba" if chain[0] == "kernel" else "numpy")


@pytest.mark.slow
def test_a_failing_step_hands_over_to_the_next(paper_problem, paper_keyframes):
    """One SQP iteration is not enough for the fast solver: in family ``auto`` IPOPT
    answers (counted, the reason kept); in family ``fast`` the chain ends there and the
    solve fails with the fast solver's reason."""
    auto = replace(paper_problem.ocp, solver="auto", kernel="numpy", max_iter=1)
    sol = build(paper_problem, auto).solve(paper_keyframes)
    assert sol.result.extra["fallback_chain"] == ["numpy", "ipopt"]
    assert sol.fallbacks == 1
    f = sol.fingers["index"]
    assert f.solver == "ipopt" and f.fallback
    with pytest.raises(SolverError, match="OCP fast solver, index"):
        build(paper_problem, replace(auto, solver="fast")).solve(paper_keyframes)
