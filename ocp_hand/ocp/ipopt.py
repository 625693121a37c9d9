"""The general solver: CasADi ``nlpsol`` (IPOPT) on the same formulation.

The NLP is the formulation's own: the quadratic objective (its Hessian and linear
term as CasADi constants), the fingertip equalities through the one FK expression,
pinned key frames as fixed unknowns, and the bound rows at points. Bounds hold
everywhere by the same exchange as the fast solver: solve, search the splines for
violated points (:meth:`~ocp_hand.ocp.formulation.FingerFormulation.new_points`), add
them, solve again. It also takes what the fast solver does not: fingertip-path
tracking (``w_track``). It is the tests' oracle for the fast solver.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._casadi import IPOPT_LOCK
from .formulation import FingerFormulation, Rows
from .tolerances import (
    ACTIVE_TOL,
    CERTIFY_REL,
    CERTIFY_TIP_MM,
    DUAL_INF_TOL,
    IPOPT_ITERATIONS_PER_CAP,
    IPOPT_SETTLE_FROM,
    MAX_MOVES,
    MAX_ROUNDS,
    VIOLATION_ADD,
    VIOLATION_TOL,
)

STALL_STATUSES = ("Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")
"""IPOPT statuses taken as converged once the solution is checked feasible."""
PLATEAU_STOP = {
    "acceptable_tol": 1e-9,
    "acceptable_dual_inf_tol": DUAL_INF_TOL,
    "acceptable_constr_viol_tol": 1e-12,
    "acceptable_compl_inf_tol": 1e-10,
    "acceptable_iter": 5,
}
"""IPOPT's options for a round solved again after it ran out of iterations: it also stops
where five iterates in a row are feasible to 1e-12 and dual infeasible to
:data:`DUAL_INF_TOL` (its ``tol`` of 1e-12 on the scaled error can stay out of reach, and
the adaptive barrier then walks away from such a point: seen on the fingertip-tracking
objective with a cluster of bound rows, converged at iteration 50 and stuck at a dual
infeasibility of 3e-4 by iteration 2000). Not the first attempt: stopped there, earlier
rounds of other grasps leave points that later rounds cannot restore."""
CLUSTER_ROUNDS = 6
"""With ``exact_touches``: from this exchange round on, the active rows move onto their
touches before new points join (:func:`solve_finger`). Points converging on a touch leave a
cluster of rows, one more each round, and IPOPT stalls on one: measured, 2000 iterations on
the 15th row of one random grasp's cluster, after 20-30 on each before."""


@dataclass
class IpoptStats:
    """What one IPOPT solve did."""

    iterations: int = 0
    rounds: int = 0
    converged: bool = False
    near: bool = False
    """Not converged (the exchange ran out of rounds), but the last answer within
    :data:`~ocp_hand.ocp.tolerances.IPOPT_SETTLE_FROM` of its bounds: a start for settling
    its touches (``OcpSolver._by_ipopt``)."""
    message: str = ""
    solve_s: float = 0.0
    build_s: float = 0.0
    wall_s: float = 0.0


def _nlp(
    form: FingerFormulation,
    points: Rows,
    track: tuple[np.ndarray, np.ndarray] | None,
    plateau: bool = False,
    extra: Any = None,
) -> tuple[ca.Function, np.ndarray, np.ndarray]:
    """The NLP of one exchange round; with ``plateau``, IPOPT also stops at a point that
    meets :data:`PLATEAU_STOP` for a few iterations in a row (see there); ``extra``, a
    callable ``(x, angles) -> (rows, lower, upper)``, adds rows of its own (the objects',
    :mod:`~ocp_hand.ocp.objects`)."""
    x = ca.SX.sym("z", form.n)
    H = ca.DM.triplet(
        form.H_rows.tolist(), form.H_cols.tolist(), form.H_vals.tolist(), form.n, form.n
    )
    f = 0.5 * ca.dot(x, ca.mtimes(H, x)) + ca.dot(ca.DM(form.g), x) + form.c
    g: list[Any] = []
    lbg: list[np.ndarray] = []
    ubg: list[np.ndarray] = []
    zz = ca.reshape(x, 3 * form.nj, form.K)  # column k: knot k
    tip_of = form.finger.task_tip_expression

    def angles(qfree: Any) -> Any:
        q: list[Any] = [ca.SX(v) for v in form.fixed_q]
        for j, i in enumerate(form.free):
            q[i] = qfree[j]
        if form.couple is not None and form.pair is not None:
            q[form.pair[1]] = form.couple * q[form.pair[0]]
        return ca.vertcat(*q)

    for k in form.tip_keys:
        qk = ca.vertcat(*[zz[3 * j, int(k)] for j in range(form.nj)])
        g.append(tip_of(angles(qk)) - ca.DM(form.tip_targets[k]))
        lbg.append(np.zeros(form.dim))
        ubg.append(np.zeros(form.dim))
    if len(points):
        nz = points.coef != 0.0
        rr = np.broadcast_to(np.arange(len(points))[:, None], points.idx.shape)[nz]
        key = rr * form.n + points.idx[nz]
        uniq, inv = np.unique(key, return_inverse=True)
        vals = np.bincount(inv, weights=points.coef[nz])
        A = ca.DM.triplet(
            (uniq // form.n).tolist(),
            (uniq % form.n).tolist(),
            vals.tolist(),
            len(points),
            form.n,
        )
        g.append(ca.mtimes(A, x))
        lbg.append(np.full(len(points), -np.inf))
        ubg.append(points.rhs)
    if extra is not None:
        g_extra, lb_extra, ub_extra = extra(x, angles)
        g += g_extra
        lbg += lb_extra
        ubg += ub_extra
    if track is not None:  # squared fingertip distance to the path, normalised by the reach
        t_s, path = track
        w_track = form.options.w_track
        q_t = form.sample_symbolic(x, t_s)
        for i in range(t_s.size):
            e = (tip_of(angles(q_t[i])) - ca.DM(form.finger.task_targets(path[i]))) / (
                form.finger.reach_mm
            )
            f = f + w_track * ca.dot(e, e) / max(t_s.size, 1)
    nlp = {"x": x, "f": f, "g": ca.vertcat(*g) if g else ca.SX(0, 1)}
    opts: dict[str, Any] = {
        "print_time": False,
        "ipopt": {
            "print_level": 0,
            "sb": "yes",
            "max_iter": IPOPT_ITERATIONS_PER_CAP * form.options.max_iter,
            "tol": 1e-12,
            "constr_viol_tol": 1e-12,
            "mu_strategy": "adaptive",
            "dual_inf_tol": DUAL_INF_TOL,
            "bound_relax_factor": 0.0,
            "honor_original_bounds": "yes",
            **(PLATEAU_STOP if plateau else {}),
        },
    }
    solver = ca.nlpsol("finger_ocp_ipopt", "ipopt", nlp, opts)
    return (
        solver,
        np.concatenate(lbg) if lbg else np.zeros(0),
        np.concatenate(ubg) if ubg else np.zeros(0),
    )


def variable_bounds(form: FingerFormulation) -> tuple[np.ndarray, np.ndarray]:
    """IPOPT's bounds on the unknowns: the pinned ones fixed at their values, the others
    free (the joint bounds are rows)."""
    lbx = np.full(form.n, -np.inf)
    ubx = np.full(form.n, np.inf)
    fixed = form.eq_fixed
    lbx[fixed.idx[:, 0]] = fixed.rhs
    ubx[fixed.idx[:, 0]] = fixed.rhs
    return lbx, ubx


def _certified(form: FingerFormulation, z: np.ndarray, z_relaxed: np.ndarray) -> bool:
    """Whether ``z`` is an answer of this round to :data:`CERTIFY_REL`: feasible (every bound
    everywhere, the key frames) and its objective within that of the round before's answer
    ``z_relaxed``, whose problem has fewer rows: a lower bound on this round's optimum."""
    if not np.all(np.isfinite(z)) or form.max_violation_scaled(z) > VIOLATION_TOL:
        return False
    if form.keyframe_errors_mm(z).max(initial=0.0) > CERTIFY_TIP_MM:
        return False
    low = form.objective(z_relaxed)
    return form.objective(z) <= low + CERTIFY_REL * max(abs(low), 1e-12)


def solve_finger(
    form: FingerFormulation,
    z0: np.ndarray,
    points: Rows | None = None,
    track: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, Rows, IpoptStats]:
    """IPOPT on one finger from ``z0``, with the exchange over bound points (and, with the
    ``exact_touches`` option, the active rows inside segments moved onto the touches and
    solved again until they stay, as the fast solver does; at most ``MAX_MOVES`` times).
    One finger at a time in the process (:data:`~ocp_hand._casadi.IPOPT_LOCK`).

    Parameters
    ----------
    form : FingerFormulation
        The finger's problem.
    z0 : ndarray
        Start point.
    points : Rows, optional
        Bound rows to start with (for example the fast solver's working set).
    track : (times [s], path (n, 2) [mm]), optional
        Fingertip path to track with weight ``w_track``.
    """
    with IPOPT_LOCK:
        return _solve_finger(form, z0, points, track)


def _solve_finger(
    form: FingerFormulation,
    z0: np.ndarray,
    points: Rows | None,
    track: tuple[np.ndarray, np.ndarray] | None,
) -> tuple[np.ndarray, Rows, IpoptStats]:
    t0 = time.perf_counter()
    stats = IpoptStats()
    pts = points if points is not None else Rows.empty()
    lbx, ubx = variable_bounds(form)
    z = np.clip(np.asarray(z0, dtype=float), lbx, ubx)
    history: dict[tuple[int, ...], tuple[float, float]] = {}
    moves = 0
    last_ok: tuple[np.ndarray, Rows, str, int] | None = None
    prev_ok: tuple[np.ndarray, Rows, str] | None = None
    for rnd in range(1, MAX_ROUNDS + 1):
        tb = time.perf_counter()
        solver, lbg, ubg = _nlp(form, pts, track)
        stats.build_s += time.perf_counter() - tb
        ts = time.perf_counter()
        sol = solver(x0=z, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        st = solver.stats()
        stats.iterations += int(st.get("iter_count", 0))
        if str(st.get("return_status", "")) == "Maximum_Iterations_Exceeded":
            solver, lbg, ubg = _nlp(form, pts, track, plateau=True)
            sol = solver(x0=z, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            st = solver.stats()
            stats.iterations += int(st.get("iter_count", 0))
        stats.solve_s += time.perf_counter() - ts
        stats.rounds = rnd
        z = np.asarray(sol["x"], dtype=float).ravel()
        status = str(st.get("return_status", ""))
        # a search direction too small to move is convergence when the point is feasible:
        # the key-frame error and the bound points are checked next, as for any solution
        if not st.get("success", False) and status not in STALL_STATUSES:
            stats.message = f"IPOPT: {status}"
            # IPOPT could not take in the last points: the round before stands when it
            # violates no bound, value, rate or acceleration, by more than the fast solver
            # accepts (6e-10 deg); measured, Restoration_Failed on the five-finger problem's
            # middle finger once the search for violated points found every dip (and a
            # rate bound that cannot be met must not pass for one: the round before its
            # rows broke it)
            if rnd > 1 and prev_ok is not None:
                z_prev, pts_prev, status_prev = prev_ok
                if form.max_violation_scaled(z_prev) <= VIOLATION_TOL:
                    z, pts = z_prev, pts_prev
                    stats.converged = True
                    stats.message = f"IPOPT: {status_prev} after {rnd - 1} round(s)"
                elif track is None and _certified(form, z, z_prev):
                    stats.converged = True
                    stats.message = (
                        f"IPOPT: {status} in round {rnd}, its last iterate feasible and "
                        f"within {CERTIFY_REL:g} of the round before's objective"
                    )
            break
        prev_ok = (z, pts, status)
        new = form.new_points(z, pts, VIOLATION_ADD)
        # from round CLUSTER_ROUNDS on, the active rows move onto their touches before new
        # points join, as once none is violated: by then the new points are the ones a
        # cluster of rows next to a touch leaves, and IPOPT stalls on a cluster
        late = rnd >= CLUSTER_ROUNDS
        exact = form.options.exact_touches and len(pts) and moves < MAX_MOVES
        if exact and (len(new) == 0 or late):
            if len(new) == 0:
                last_ok = (z, pts, status, rnd)
            on = np.abs(pts.apply(z) - pts.rhs) <= ACTIVE_TOL
            settled = form.settled_rows(z, pts.take(on), history)
            if settled is not None:
                moves += 1
                pts = pts.take(~on).concat(settled)
                continue
        if len(new) == 0:
            stats.converged = True
            stats.message = f"IPOPT: {status} after {rnd} round(s)"
            break
        pts = pts.concat(new)
    else:
        stats.message = f"bound points did not settle in {MAX_ROUNDS} rounds"
        stats.near = bool(np.all(np.isfinite(z))) and (
            form.max_violation_scaled(z) <= IPOPT_SETTLE_FROM
        )
    if not stats.converged and last_ok is not None:  # the moved rows did not settle
        z, pts, status, rnd = last_ok
        stats.converged = True
        stats.message = f"IPOPT: {status} after {rnd} round(s)"
    stats.wall_s = time.perf_counter() - t0
    return z, pts, stats
