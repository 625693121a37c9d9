"""Touches of the bounds settled by Newton's method on the local reduction
(:mod:`ocp_hand.ocp.touches`), against IPOPT on the reduced problem (the touches' times
as unknowns) and against finite differences of a spline's peak."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp_hand.model import fk_expression
from ocp_hand.ocp import build, ipopt, touches
from ocp_hand.ocp import spline as sp
from ocp_hand.ocp.formulation import FingerFormulation, Rows
from ocp_hand.ocp.tolerances import ACTIVE_TOL
from ocp_hand.synth import random_grasp

UNSETTLED = [(1, 2), (2, 13), (2, 34), (3, 12)]
"""Random grasps of ``test_ocp``'s 200 (block, index) whose touches the moves left unsettled
(two touches of two joints close together in one segment, a touch on a flat stretch)
and where IPOPT's exchange stopped 1.5e-6 to 2.8e-6 deg from the touches' optimum."""


def _grasp(problem, block: int, index: int):
    rng = np.random.default_rng(1000 + block)
    for _ in range(index + 1):
        kf, opts = random_grasp(rng, problem)
    return kf, opts


def _active(form: FingerFormulation, z: np.ndarray, rows: Rows) -> Rows:
    return rows.take(np.abs(rows.apply(z) - rows.rhs) <= ACTIVE_TOL)


def reduced_by_ipopt(form: FingerFormulation, z0: np.ndarray, rows: Rows) -> np.ndarray:
    """IPOPT on the locally reduced problem, from ``z0`` and its active ``rows``: each
    interior row's touch time is an unknown (within 0.05 of its segment of the start),
    with the bound at it, the derivative zero there and the spline peaking there; the rows
    at knots as they are. Independent of :mod:`ocp_hand.ocp.touches`: CasADi's exact
    Hessian, IPOPT's own active set."""
    inner = rows.inside_segments()
    knot, pts = rows.take(~inner), rows.take(inner)
    n = form.n
    # one unknown time per touch: rows of one (segment, joint, order, side) within 1e-3
    touches_: list[tuple[tuple[int, ...], float, float]] = []
    for i in np.lexsort((pts.tau, *pts.key[:, :4].T[::-1])):
        k = tuple(int(v) for v in pts.key[i, :4])
        if touches_ and touches_[-1][0] == k and abs(pts.tau[i] - touches_[-1][1]) < 1e-3:
            continue
        touches_.append((k, float(pts.tau[i]), float(pts.rhs[i])))
    x = ca.SX.sym("z", n)
    tau = ca.SX.sym("tau", len(touches_))
    H = ca.DM.triplet(form.H_rows.tolist(), form.H_cols.tolist(), form.H_vals.tolist(), n, n)
    f = 0.5 * ca.dot(x, ca.mtimes(H, x)) + ca.dot(ca.DM(form.g), x) + form.c
    zz = ca.reshape(x, 3 * form.nj, form.K)
    g: list = []
    lbg: list[float] = []
    ubg: list[float] = []
    for k in form.tip_keys:
        q = [ca.SX(v) for v in form.fixed_q]
        for j, i in enumerate(form.free):
            q[i] = zz[3 * j, int(k)]
        if form.couple is not None:
            q[3] = form.couple * q[2]
        lengths = ca.DM(list(form.finger.lengths_mm))
        g.append(fk_expression(ca.vertcat(*q), lengths)[0:2] - ca.DM(form.keys.tip_mm[k]))
        lbg += [0.0, 0.0]
        ubg += [0.0, 0.0]
    for r in range(len(knot)):
        g.append(ca.dot(ca.DM(knot.coef[r]), x[knot.idx[r].tolist()]))
        lbg.append(-np.inf)
        ubg.append(float(knot.rhs[r]))
    basis = sp.hermite_basis()
    lo_t, hi_t = [], []
    for c, ((seg, joint, order, side), t0, rhs) in enumerate(touches_):
        idx = form.segment_vars(np.array([seg]), np.array([joint]))[0].tolist()
        rows_at = basis(tau[c], float(form.h[seg]))
        d = [rows_at[:, order], rows_at[:, order + 1]]
        d.append(ca.jacobian(d[1], tau[c]) / float(form.h[seg]))
        value, slope, bend = (ca.dot(w, x[idx]) for w in d)
        g += [side * value, slope, side * bend]
        lbg += [-np.inf, 0.0, -np.inf]
        ubg += [rhs, 0.0, 0.0]
        lo_t.append(max(t0 - 0.05, 0.0))
        hi_t.append(min(t0 + 0.05, 1.0))
    nlp = {"x": ca.vertcat(x, tau), "f": f, "g": ca.vertcat(*g)}
    opts = {"print_level": 0, "sb": "yes", "tol": 1e-14, "constr_viol_tol": 1e-14}
    opts |= {"dual_inf_tol": 1e-12, "bound_relax_factor": 0.0, "max_iter": 500}
    solver = ca.nlpsol("reduced", "ipopt", nlp, {"print_time": False, "ipopt": opts})
    lbx = np.r_[np.full(n, -np.inf), lo_t]
    ubx = np.r_[np.full(n, np.inf), hi_t]
    fixed = form.eq_fixed
    lbx[fixed.idx[:, 0]] = fixed.rhs
    ubx[fixed.idx[:, 0]] = fixed.rhs
    t_start = [t for _, t, _ in touches_]
    sol = solver(x0=np.r_[z0, t_start], lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    assert solver.stats()["success"] or solver.stats()["return_status"] in ipopt.STALL_STATUSES
    return np.asarray(sol["x"], dtype=float).ravel()[:n]


@pytest.mark.parametrize(("block", "index"), UNSETTLED)
@pytest.mark.slow
def test_settled_touches_are_ipopts_on_the_reduced_problem(paper_problem, block, index):
    """From IPOPT's exchange answer (its clusters of rows), the touches settled by Newton's
    method and IPOPT on the reduced problem reach one answer (measured: within 2e-12 deg);
    the solver object's answers, fast and IPOPT, are that answer; the exchange's own was
    1.5e-6 deg and more away from it."""
    kf, opts = _grasp(paper_problem, block, index)
    solver = build(paper_problem, replace(opts, solver="ipopt"))
    form = solver.solve(kf).fingers["index"].form
    z_x, rows, stats = ipopt.solve_finger(form, form.cold_start(rates=False))
    assert stats.converged
    active = _active(form, z_x, rows)
    done = touches.settle(form, z_x, active)
    assert done is not None
    oracle = reduced_by_ipopt(form, z_x, active)
    t = np.linspace(kf["index"].time_s[0], kf["index"].time_s[-1], 400)

    def apart(z: np.ndarray) -> float:
        return float(np.degrees(np.abs(form.sample(z, t) - form.sample(oracle, t)).max()))

    assert apart(done.z) <= 1e-9
    assert apart(z_x) > 1e-6  # what the touches mend
    rel = (form.objective(done.z) - form.objective(oracle)) / form.objective(oracle)
    assert abs(rel) <= 1e-10  # round-off: the objective sums terms 4e4 its size
    for chosen in (opts, replace(opts, solver="ipopt")):
        answer = build(paper_problem, chosen).solve(kf).fingers["index"]
        assert answer.touches_settled
        assert apart(answer.z) <= 1e-9, chosen.solver


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.slow
def test_a_touch_bends_as_its_peak(paper_problem, seed):
    """The law the Newton steps rest on: the peak ``c(z) = max_u q(z, u)`` of a spline near
    a touch has the point row at the peak as its gradient and ``r r' / |q''|`` (``r`` the
    rate's row there) as its Hessian: second differences of the peak found anew agree."""
    kf, opts = _grasp(paper_problem, *UNSETTLED[seed % len(UNSETTLED)])
    sol = build(paper_problem, opts).solve(kf).fingers["index"]
    form, z, rows = sol.form, sol.z, sol.working
    inner = rows.take(rows.inside_segments())
    row = inner.take(np.array([seed % len(inner)]))
    seg, joint, order, side = (row.key[:, c] for c in range(4))
    rng = np.random.default_rng(seed)
    idx = row.idx[0]
    d = np.zeros(form.n)
    d[idx] = rng.normal(size=6)

    def peak(zv: np.ndarray) -> float:
        u, ok = form.touch_peaks(zv, seg, joint, order, side, row.tau)
        assert ok.all()
        s = int(np.clip(np.searchsorted(form.ts, u[0], side="right") - 1, 0, form.K - 2))
        at = form.point_rows(
            np.array([s]), joint, order, side, np.array([(u[0] - form.ts[s]) / form.h[s]])
        )
        return float(at.apply(zv)[0])

    eps = 1e-5  # second differences off by eps^2 c''''/12: 5e-4 relative at 1e-4
    second = (peak(z + eps * d) - 2 * peak(z) + peak(z - eps * d)) / eps**2
    rows_at = sp.rows(row.tau, form.h[seg], int(order[0]) + 1)[0]
    bend = float(sp.rows(row.tau, form.h[seg], int(order[0]) + 2)[0] @ z[idx])
    assert side[0] * bend < 0.0  # a peak
    law = float(rows_at @ d[idx]) ** 2 / abs(bend)
    assert second == pytest.approx(law, rel=1e-4, abs=1e-8)


@pytest.mark.parametrize(("block", "index"), [(1, 2), (2, 34)])
@pytest.mark.slow
def test_tracking_is_not_settled_away(paper_problem, block, index):
    """With fingertip-path tracking (``w_track``, IPOPT) the touches are not settled: the
    settling's objective has no tracking term, and from the tracked answer it lands on the
    untracked one (measured: 1e-13 deg from it), undoing the tracking (3e-5 and 4e-5 deg
    on these grasps, whose key frames hold the fingertip in mode ``both``)."""
    kf, opts = _grasp(paper_problem, block, index)
    t = np.linspace(kf["index"].time_s[0], kf["index"].time_s[-1], 400)
    grid = np.arange(kf["index"].time_s[0], kf["index"].time_s[-1], 1 / 24)
    tracked = build(paper_problem, replace(opts, w_track=1.0)).solve(kf, track_times=grid)
    plain = build(paper_problem, opts).solve(kf)
    assert tracked.fingers["index"].solver == "ipopt"
    assert np.abs(tracked.sample("index", t) - plain.sample("index", t)).max() > 1e-5


@settings(max_examples=300, deadline=None)
@given(
    vectors=st.lists(st.lists(st.integers(-3, 3), min_size=3, max_size=3), min_size=0, max_size=4),
    target=st.lists(st.integers(-3, 3), min_size=3, max_size=3),
)
def test_a_non_negative_combination_is_found_where_linprog_finds_one(vectors, target) -> None:
    """``_in_cone`` (which joints on bounds hold another, by Farkas' lemma) against
    scipy's linear programming on ``A lam = target, lam >= 0``; integer vectors, so that
    membership is exact."""
    from scipy.optimize import linprog

    from ocp_hand.ocp.formulation import _in_cone

    vecs = [np.array(v, dtype=float) for v in vectors]
    t = np.array(target, dtype=float)
    if vecs:
        lp = linprog(np.zeros(len(vecs)), A_eq=np.column_stack(vecs), b_eq=t, bounds=(0, None))
        want = lp.status == 0
    else:
        want = not t.any()
    assert _in_cone(t, vecs) == want
