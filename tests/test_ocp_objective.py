"""The objective as named terms (:mod:`ocp_hand.ocp.objective`): a quadratic term added
by one class and its registration is in every solver's objective (the compiled kernel,
the numpy path and IPOPT), and is the integral it stands for."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import FULL_HAND, PAPER
from helpers import assert_same

from ocp_hand.keyframes import read_keyframes
from ocp_hand.ocp import build, objective
from ocp_hand.ocp import spline as sp
from ocp_hand.ocp.conditioning import condition
from ocp_hand.ocp.formulation import FingerFormulation, FingerStatic
from ocp_hand.options import OcpOptions
from ocp_hand.problem import load_problem

VELOCITY_WEIGHT = 100.0


class Velocity(objective.QuadraticTerm):
    """``w * integral (dq/dt)^2 dt`` in scaled time: the term a test adds."""

    name = "velocity"

    def weight(self, options: OcpOptions) -> float:
        return VELOCITY_WEIGHT

    def segment_block(self, h: np.ndarray) -> np.ndarray:
        return sp.gram(h, 1)


@pytest.fixture
def with_velocity(monkeypatch):
    """The velocity term registered for one test."""
    monkeypatch.setitem(objective.TERMS, Velocity.name, Velocity())


def test_the_default_terms():
    """The default objective: jerk and regulariser always, the angle target in mode
    ``both`` only; w_track is the one non-quadratic term."""
    assert [n for n, _ in objective.active_terms(OcpOptions())] == [
        "jerk",
        "regulariser",
        "angles",
    ]
    tip = OcpOptions(keyframe_mode="tip")
    assert objective.angle_weight(objective.active_terms(tip)) == 0.0
    assert objective.non_quadratic(OcpOptions(w_track=1.0)) == ("w_track",)


def test_a_registered_term_is_its_integral(with_velocity, paper_problem):
    """The added term's share of the quadratic form is ``w * integral v(t)^2 dt`` (scipy's
    adaptive quadrature of the spline's rate), on a random z."""
    from scipy.integrate import quad

    kf = read_keyframes(paper_problem.keyframes_path)
    fg = paper_problem.hand.fingers[0]
    opts = paper_problem.ocp
    static = FingerStatic.of(fg, opts)
    keys = condition(fg, kf, static.couple, static.free)
    form = FingerFormulation(fg, keys, opts, static)
    assert Velocity.name in dict(form.terms)
    without = FingerFormulation(fg, keys, opts, replace(static, terms=form.terms[:-1]))
    z = form.cold_start() + 0.1 * np.random.default_rng(0).normal(size=form.n)

    def rate_squared(u: float, j: int) -> float:
        t = np.array([u * sp.TIME_SCALE_S])
        return float(form.sample(z, t, order=1)[0, j]) ** 2  # per scaled time

    integral = sum(
        quad(rate_squared, form.ts[s], form.ts[s + 1], args=(j,), epsabs=0, epsrel=1e-12)[0]
        for s in range(form.K - 1)
        for j in range(form.nj)
    )
    added = form.objective(z) - without.objective(z)
    assert added == pytest.approx(VELOCITY_WEIGHT * integral, rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("path", [PAPER, FULL_HAND], ids=["paper", "full_hand"])
@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_a_registered_term_reaches_every_solver(with_velocity, path, kernel):
    """With the velocity term registered, the fast solver (compiled kernel or numpy path)
    and IPOPT give the same answer (1e-6 deg, objective within 1e-8), and it differs from
    the answer without the term."""
    problem = load_problem(path)
    kf = read_keyframes(problem.keyframes_path)
    opts = replace(problem.ocp, kernel=kernel)
    solver = build(problem, opts)
    solver.solve(kf)  # the kernel runs from the second solve
    sol = solver.solve(kf)
    assert all(f.kernel == kernel for f in sol.fingers.values())
    assert assert_same(problem, kf, sol, opts)
    objective.TERMS.pop(Velocity.name)
    plain = build(problem, opts).solve(kf)
    moved = 0.0
    for name in problem.hand.names:
        t = np.linspace(kf[name].time_s[0], kf[name].time_s[-1], 200)
        moved = max(moved, np.abs(plain.sample(name, t) - sol.sample(name, t)).max())
    assert moved > 1e-2  # [deg]
