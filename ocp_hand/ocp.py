"""The whole grasp as one trajectory optimisation in CasADi (build once, solve many).

Formulation
-----------
*Grid.* The nodes are the union of the output grid (any rate; 24 fps by default)
and every finger's key-frame times, so key frames that are not on the output grid
(80 ms key frames against 1/24 s frames) are nodes themselves and are honoured
exactly. Node spacing may be uneven.

*Optimal control problem.* For every finger, the free joints (the ones not fixed
and with a non-empty range) are states of a triple integrator with jerk as the
control, held constant on each interval ``[t_k, t_k+1]`` of length ``h_k``::

    q+ = q + h v + h^2/2 a + h^3/6 u,    v+ = v + h a + h^2/2 u,    a+ = a + h u.

The variables are ordered stage by stage (states ``x_k = (q, v, a)`` of all
fingers, then the control ``u_k``), and so are the constraints (the gap-closing
dynamics of stage k, then its path constraints): the layout that
structure-exploiting solvers (fatrop, HPIPM) read. IPOPT and sqpmethod see the
same sparse NLP. Between nodes each joint angle is the exact cubic of that
interval, so the solution can be sampled anywhere (the output grid, the key
frames, or a glove's own sample times) without interpolation error. Bounds hold
at every node and at every check point (output frames that are not nodes, see
``node_fps``); elsewhere between nodes the cubic can in principle pass a bound by
a sliver, which the Trajectory's ``bound_violation_deg`` reports at whatever
times are sampled (every output frame is a node or a check point).

Time is scaled by ``T = 0.1 s`` inside (states ``(q, T v, T^2 a)``, control
``T^3 u``) so that all unknowns are of order one.

*Key frames.* ``keyframe_mode``:

``tip``   fingertip equality ``tip(q(t_k)) = target_k`` at each key frame (the design's
          default constraint), the redundancy resolved by smoothness and the
          regulariser alone;
``joint`` the key frame's joint angles as equalities (``ocp-joint``): a glove measures
          angles, and then the fingertip constraints hold by construction;
``both``  fingertip equality plus the glove's angles as a weighted soft target
          ``w_angles |q(t_k) - q_glove|^2``, which resolves the redundancy toward what
          was measured (``ocp``, the default: see the README for the measurement).

A key frame whose fingertip Jacobian is (near) singular at its measured angles -
the open hand at 0 deg is the stretched finger, where the Jacobian has rank 1 -
makes the fingertip equality degenerate (no constraint qualification holds, and
interior-point iterations crawl). Such key frames are pinned to their measured
angles instead, which satisfy the same fingertip target exactly.

*Objective.* ``w_jerk * integral |jerk|^2 dt`` (exact for the piecewise-constant
jerk), plus ``w_track`` times the squared distance of the fingertip to the
paper's interpolated fingertip path at the non-key nodes (normalised by the
finger's reach), plus ``w_reg * integral |q - q_ref|^2 dt`` toward the joint-space
interpolation of the key frames (PCHIP by default), plus the soft angle target
above. All weights are parameters of the built problem, so changing them does
not rebuild it.

*Options*: DIP = k x PIP coupling (equalities on q, v and a at every node), fixed
joints, optional velocity and acceleration bounds.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from scipy.interpolate import PchipInterpolator

from . import interpolate
from .errors import InputError, SolverError
from .ik import IKProblem, solve_ik
from .ik.closed_form import closed_form
from .keyframes import KeyFrames, targets_at
from .model import Finger, Hand, fk_expression
from .options import OCP_SOLVERS, OcpOptions
from .problem import Problem
from .result import CONVERGED, FAILED, OPTIMISED, FrameResult, SolverResult
from .timegrid import output_times as output_grid
from .trajectory import FingerTrajectory, MethodRun

TIME_SCALE_S = 0.1
"""Internal time unit [s]."""

AUTO_SQP_MAX_VARIABLES = 1500
"""``auto`` uses sqpmethod up to this many variables and IPOPT above: qrqp's active-set
QP cost grows quickly with size (1.1 s per QP at 2000 variables and 2900 rows, against
IPOPT's 0.1 s for the whole solve); below it SQP is 3-5x faster than IPOPT."""
SINGULAR_RATIO = 1e-2
"""A key frame is degenerate when its fingertip Jacobian (w.r.t. the free joints) has
a condition number above 1 / SINGULAR_RATIO (within about 1.5 deg of the stretched
finger for the paper's index finger)."""
QP_SOLVER = "qrqp"
"""QP solver inside sqpmethod. Measured on the paper problem (casadi 3.8, one SQP solve):
qrqp 1.7 ms; qpOASES 190 ms; daqp, proxqp, osqp and HiGHS stalled or failed; HPIPM
(structure-exploiting) converged but took 16-28 ms through the casadi interface."""
STALL_STATUSES = ("Search_Direction_Becomes_Too_Small", "Solved_To_Acceptable_Level")
"""Solver statuses accepted as converged when the constraints hold to STALL_VIOLATION."""
STALL_VIOLATION = 1e-8
"""Largest constraint violation [rad or mm] accepted with a stall status."""
ROUNDOFF_RAD = 1e-12
"""Bound violations at nodes up to this [rad] are solver round-off and are projected away."""
KEYFRAME_TOL_MM = 1e-6
"""Largest key-frame fingertip error accepted from a solve [mm]."""


@lru_cache(maxsize=1)
def available_solvers() -> tuple[str, ...]:
    """The NLP solvers of :data:`~ocp_hand.options.OCP_SOLVERS` that this casadi build has."""
    have = tuple(s for s in OCP_SOLVERS[1:] if ca.has_nlpsol(s))
    return ("auto", *have) if {"ipopt", "sqpmethod"} <= set(have) else have


def node_grid(
    output_times: np.ndarray, key_times: Mapping[str, np.ndarray], tol: float = 1e-9
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Merge the output grid and every finger's key-frame times into one node grid.

    Returns
    -------
    nodes : ndarray
        Sorted node times [s] (times closer than ``tol`` merged; a key-frame time
        wins over a grid time, so key frames are honoured at their own time).
    key_index : dict
        ``finger -> node index`` of each of its key frames.
    """
    keys = np.unique(np.concatenate([np.asarray(v, dtype=float) for v in key_times.values()]))
    grid = np.asarray(output_times, dtype=float)
    idx = np.searchsorted(keys, grid)
    lo = np.abs(grid - keys[np.clip(idx - 1, 0, keys.size - 1)])
    hi = np.abs(grid - keys[np.clip(idx, 0, keys.size - 1)])
    near_key = np.minimum(lo, hi) <= tol
    merged = np.unique(np.concatenate([keys, grid[~near_key]]))
    # collapse keys closer than tol to each other
    keep = np.concatenate([[True], np.diff(merged) > tol])
    nodes = merged[keep]
    key_index = {
        f: np.array([int(np.argmin(np.abs(nodes - t))) for t in np.asarray(v)])
        for f, v in key_times.items()
    }
    return nodes, key_index


@dataclass
class _FingerLayout:
    finger: Finger
    free: tuple[int, ...]  # indices into JOINTS
    offset: int  # position of this finger's joints in the stacked joint vector
    key_nodes: np.ndarray
    fixed_q: np.ndarray  # full q (4) with fixed values; free entries overwritten
    couple: float | None = None  # dip = couple * pip (dip then not among the free joints)

    @property
    def n(self) -> int:
        return len(self.free)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds [rad] of the free joints (the finger's one definition)."""
        return self.finger.free_bounds_rad(self.couple)

    def full(self, z: Any, lib: Any = ca) -> list[Any]:
        """Full (cmc, mcp, pip, dip) from the free joints ``z`` (SX or numpy)."""
        q: list[Any] = [lib.SX(self.fixed_q[i]) if lib is ca else self.fixed_q[i] for i in range(4)]
        for j, i in enumerate(self.free):
            q[i] = z[j]
        if self.couple is not None:
            q[3] = self.couple * q[2]
        return q


@dataclass
class OcpSolution:
    """A solved grasp: node states and the jerk on each interval, in physical units.

    Attributes
    ----------
    nodes : ndarray, shape (N+1,)
        Node times [s].
    q, v, a : dict
        ``finger -> (N+1, 4)`` joint angles [rad], velocities [rad/s] and
        accelerations [rad/s^2] at the nodes (fixed joints constant, zero rates).
    u : dict
        ``finger -> (N, 4)`` jerk on each interval [rad/s^3].
    stats : dict
        Solver record (status, iterations, times, residuals).
    x, lam_g, lam_x : ndarray
        Raw primal and dual solution, for warm starts.
    """

    nodes: np.ndarray
    q: dict[str, np.ndarray]
    v: dict[str, np.ndarray]
    a: dict[str, np.ndarray]
    u: dict[str, np.ndarray]
    stats: dict[str, Any]
    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray

    def sample(self, finger: str, t: np.ndarray) -> np.ndarray:
        """Joint angles [rad], shape (len(t), 4), of ``finger`` at times ``t`` [s].

        Exact: each interval's angle is the cubic of the triple integrator.
        Times outside the node span are held at the end values.
        """
        t = np.clip(np.asarray(t, dtype=float), self.nodes[0], self.nodes[-1])
        k = np.clip(np.searchsorted(self.nodes, t, side="right") - 1, 0, self.nodes.size - 2)
        tau = (t - self.nodes[k])[:, None]
        q, v, a, u = self.q[finger], self.v[finger], self.a[finger], self.u[finger]
        return q[k] + v[k] * tau + a[k] * tau**2 / 2 + u[k] * tau**3 / 6


class GraspOCP:
    """The trajectory optimisation of one problem shape, built once, solved many times.

    The structure depends only on the hand, the node grid, the key-frame nodes and
    the structural options (solver, coupling, rate bounds, whether fingertip
    tracking is on). Key-frame targets, glove angles, the reference path and the
    weights are parameters; the key-frame mode and the pinning of degenerate key
    frames are carried by the bounds (``lbx = ubx`` pins joints, ``lbg = -inf,
    ubg = inf`` lifts a fingertip equality). So a change of key frames, weights or
    mode is a re-solve, never a rebuild.

    Parameters
    ----------
    hand : Hand
        Fingers (lengths, bounds, fixed joints).
    nodes : ndarray
        Node times [s] (see :func:`node_grid`).
    key_index : dict
        ``finger -> node indices of its key frames``.
    options : OcpOptions
        Options; only the structural ones matter here.
    check_times : ndarray, optional
        Times [s] between nodes (the output frames) where the joint bounds, and the
        fingertip tracking, are imposed on the interval's cubic.
    """

    def __init__(
        self,
        hand: Hand,
        nodes: np.ndarray,
        key_index: Mapping[str, np.ndarray],
        options: OcpOptions,
        check_times: np.ndarray | None = None,
    ):
        t_build = time.perf_counter()
        self.hand = hand
        self.nodes = np.asarray(nodes, dtype=float)
        self.check_times = np.zeros(0) if check_times is None else np.asarray(check_times, float)
        self.options = options
        self.layout: dict[str, _FingerLayout] = {}
        offset = 0
        for f in hand.fingers:
            couple = f.coupling(options.couple_dip_pip)
            free = f.free_joints(couple)
            lo, hi = f.lower_rad, f.upper_rad
            fixed_q = np.where(hi > lo, 0.0, lo)
            self.layout[f.name] = _FingerLayout(
                f, free, offset, np.asarray(key_index[f.name]), fixed_q, couple
            )
            offset += len(free)
        self.n = offset
        self._build()
        self._solvers: dict[str, ca.Function] = {}
        self._solver(self._primary())
        self.build_time_s = time.perf_counter() - t_build
        self._last: OcpSolution | None = None
        self._last_guess = np.zeros(0)

    def forget_warm_start(self) -> None:
        """Make the next :meth:`solve` cold even when ``warm=True``."""
        self._last = None

    def _primary(self) -> str:
        if self.options.solver == "auto":
            return "sqpmethod" if self._nw <= AUTO_SQP_MAX_VARIABLES else "ipopt"
        return self.options.solver

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        opts = self.options
        n, N = self.n, self.nodes.size - 1
        T = TIME_SCALE_S
        h = np.diff(self.nodes) / T  # scaled interval lengths
        nx = 3 * n
        X = [ca.MX.sym(f"x{k}", nx) for k in range(N + 1)]
        U = [ca.MX.sym(f"u{k}", n) for k in range(N)]
        p_parts: list[ca.MX] = []

        def par(name: str, size: int) -> ca.MX:
            sym = ca.MX.sym(name, size)
            p_parts.append(sym)
            return sym

        weights = par("weights", 4)
        w_jerk, w_track, w_angles, w_reg = weights[0], weights[1], weights[2], weights[3]
        q_ref = par("q_ref", n * (N + 1))
        tip_ref, key_tip, key_q = {}, {}, {}
        for name, lay in self.layout.items():
            tip_ref[name] = par(f"tip_ref_{name}", 2 * self.check_times.size)
            key_tip[name] = par(f"key_tip_{name}", 2 * lay.key_nodes.size)
            key_q[name] = par(f"key_q_{name}", lay.n * lay.key_nodes.size)
        P = ca.vertcat(*p_parts)

        tip_fun = {}
        for name, lay in self.layout.items():
            z = ca.SX.sym("z", lay.n)
            tip = fk_expression(ca.vertcat(*lay.full(z)), ca.DM(lay.finger.lengths_mm))[0:2]
            tip_fun[name] = ca.Function(f"tip_{name}", [z], [tip])

        xk = ca.SX.sym("xk", nx)
        uk = ca.SX.sym("uk", n)
        hk = ca.SX.sym("hk")
        qk, vk, ak = xk[0:n], xk[n : 2 * n], xk[2 * n :]
        F = ca.Function(
            "F",
            [xk, uk, hk],
            [
                ca.vertcat(
                    qk + hk * vk + hk**2 / 2 * ak + hk**3 / 6 * uk,
                    vk + hk * ak + hk**2 / 2 * uk,
                    ak + hk * uk,
                )
            ],
        )

        wnode = np.zeros(N + 1)  # trapezoid weights of the integral of |q - q_ref|^2
        wnode[:-1] += h / 2
        wnode[1:] += h / 2
        key_at_node: dict[int, list[tuple[str, int]]] = {}
        for name, lay in self.layout.items():
            for j, k in enumerate(lay.key_nodes):
                key_at_node.setdefault(int(k), []).append((name, j))

        check_interval = np.clip(
            np.searchsorted(self.nodes, self.check_times, side="right") - 1, 0, max(N - 1, 0)
        )
        tau_s = ca.SX.sym("tau")
        qk_at = ca.Function(
            "q_at", [xk, uk, tau_s], [qk + tau_s * vk + tau_s**2 / 2 * ak + tau_s**3 / 6 * uk]
        )
        self._check_rows: list[int] = []
        J: ca.MX = ca.MX(0)
        g: list[ca.MX] = []
        self._tip_rows: dict[str, list[int]] = {name: [] for name in self.layout}
        self._x_index: list[tuple[str, int]] = []
        w: list[ca.MX] = []
        row = 0
        for k in range(N + 1):
            w.append(X[k])
            self._x_index.append(("x", k))
            qn = X[k][0:n]
            dq = qn - q_ref[k * n : (k + 1) * n]
            J = J + w_reg * wnode[k] * ca.dot(dq, dq)
            keys_here = dict(key_at_node.get(k, []))
            if k < N:
                w.append(U[k])
                self._x_index.append(("u", k))
                J = J + w_jerk * h[k] * ca.dot(U[k], U[k])
                g.append(F(X[k], U[k], h[k]) - X[k + 1])  # gap closing first: stage-wise
                row += nx
                # check points inside the interval: bounds (and tracking) on its cubic
                for c in np.flatnonzero(check_interval == k):
                    tau = (self.check_times[c] - self.nodes[k]) / T
                    qc = qk_at(X[k], U[k], tau)
                    g.append(qc)
                    self._check_rows.append(row)
                    row += n
                    if opts.w_track > 0:
                        for name, lay in self.layout.items():
                            qf = qc[lay.offset : lay.offset + lay.n]
                            e = tip_fun[name](qf) - tip_ref[name][2 * c : 2 * c + 2]
                            J = J + w_track * ca.dot(e, e) / lay.finger.reach_mm**2
            for name, lay in self.layout.items():
                qf = qn[lay.offset : lay.offset + lay.n]
                if name in keys_here:
                    j = keys_here[name]
                    g.append(tip_fun[name](qf) - key_tip[name][2 * j : 2 * j + 2])
                    self._tip_rows[name].append(row)
                    row += 2
                    d = qf - key_q[name][j * lay.n : (j + 1) * lay.n]
                    J = J + w_angles * ca.dot(d, d)

        self._N, self._nx = N, nx
        wv, gv = ca.vertcat(*w), ca.vertcat(*g)
        self._nlp = {"x": wv, "p": P, "f": J, "g": gv}
        self._nw, self._ng = int(wv.numel()), int(gv.numel())
        self._eval_g = ca.Function("g", [wv, P], [gv])
        # base bounds
        qlo = np.concatenate([lay.bounds()[0] for lay in self.layout.values()])
        qhi = np.concatenate([lay.bounds()[1] for lay in self.layout.values()])
        self._qlo, self._qhi = qlo, qhi
        inf = np.full(n, np.inf)
        vb = (
            inf
            if opts.max_velocity_deg_s is None
            else np.full(n, np.radians(opts.max_velocity_deg_s) * T)
        )
        ab = (
            inf
            if opts.max_acceleration_deg_s2 is None
            else np.full(n, np.radians(opts.max_acceleration_deg_s2) * T**2)
        )
        lbx, ubx = [], []
        self._q_pos: dict[int, int] = {}
        pos = 0
        for kind, k in self._x_index:
            if kind == "x":
                self._q_pos[k] = pos
                lbx.append(np.concatenate([qlo, -vb, -ab]))
                ubx.append(np.concatenate([qhi, vb, ab]))
                pos += nx
            else:
                lbx.append(-inf)
                ubx.append(inf)
                pos += n
        self._lbx, self._ubx = np.concatenate(lbx), np.concatenate(ubx)

    def _solver(self, kind: str) -> ca.Function:
        if kind in self._solvers:
            return self._solvers[kind]
        opts = self.options
        base: dict[str, Any] = {"print_time": False, "expand": True}
        nlp: Any = self._nlp  # an MX problem dict; casadi's stubs admit SX only
        if kind == "ipopt":
            ip: dict[str, Any] = {
                "print_level": 0,
                "sb": "yes",
                "max_iter": opts.max_iter,
                "tol": 1e-8,
                "constr_viol_tol": 1e-10,
                "mu_strategy": "adaptive",
                "bound_relax_factor": 0.0,
                "honor_original_bounds": "yes",
            }
            solver = ca.nlpsol("grasp_ocp_ipopt", "ipopt", nlp, {**base, "ipopt": ip})
        else:
            qp_opts: dict[str, Any] = {"error_on_fail": False}
            if QP_SOLVER == "qrqp":
                qp_opts.update({"print_iter": False, "print_header": False})
            solver = ca.nlpsol(
                "grasp_ocp_sqp",
                "sqpmethod",
                nlp,
                {
                    **base,
                    "qpsol": QP_SOLVER,
                    "qpsol_options": qp_opts,
                    "print_iteration": False,
                    "print_header": False,
                    "print_status": False,
                    "max_iter": opts.max_iter,
                    "tol_pr": 1e-11,
                    "tol_du": 1e-6,
                    "error_on_fail": False,
                },
            )
        self._solvers[kind] = solver
        return solver

    # ------------------------------------------------------------------ solve
    def parameters(
        self,
        key_tips: Mapping[str, np.ndarray],
        key_angles: Mapping[str, np.ndarray],
        q_ref: np.ndarray,
        tip_ref: Mapping[str, np.ndarray],
        weights: Sequence[float],
    ) -> np.ndarray:
        """Stack the parameter vector.

        Parameters
        ----------
        key_tips : dict
            ``finger -> (n_key, 2)`` fingertip targets [mm].
        key_angles : dict
            ``finger -> (n_key, 4)`` key-frame angles [rad].
        q_ref : ndarray, shape (N+1, n)
            Reference angles of the free joints at the nodes [rad].
        tip_ref : dict
            ``finger -> (N+1, 2)`` tracking path [mm].
        weights : ndarray
            (w_jerk, w_track, w_angles, w_reg).
        """
        parts = [np.asarray(weights, dtype=float), np.asarray(q_ref, dtype=float).ravel()]
        for name, lay in self.layout.items():
            parts.append(np.asarray(tip_ref[name], dtype=float).ravel())
            parts.append(np.asarray(key_tips[name], dtype=float).ravel())
            parts.append(np.asarray(key_angles[name], dtype=float)[:, list(lay.free)].ravel())
        return np.concatenate(parts)

    def bounds(
        self, mode: str, key_angles: Mapping[str, np.ndarray], pinned: Mapping[str, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lbx, ubx, lbg, ubg) for a key-frame mode and a mask of pinned key frames.

        ``joint`` (and pinned key frames): the free joints at the key node are fixed to
        the key-frame angles and the fingertip rows are lifted; ``tip``/``both``: the
        fingertip rows are equalities.
        """
        lbx, ubx = self._lbx.copy(), self._ubx.copy()
        lbg = np.zeros(self._ng)
        ubg = np.zeros(self._ng)
        for r in self._check_rows:
            lbg[r : r + self.n] = self._qlo
            ubg[r : r + self.n] = self._qhi
        for name, lay in self.layout.items():
            qa = np.asarray(key_angles[name], dtype=float)[:, list(lay.free)]
            mask = np.asarray(pinned.get(name, np.zeros(lay.key_nodes.size, bool)), dtype=bool)
            for j, k in enumerate(lay.key_nodes):
                r = self._tip_rows[name][j]
                if mode == "joint" or mask[j]:
                    i0 = self._q_pos[int(k)] + lay.offset
                    lo, hi = lay.bounds()
                    lbx[i0 : i0 + lay.n] = np.clip(qa[j], lo, hi)
                    ubx[i0 : i0 + lay.n] = np.clip(qa[j], lo, hi)
                    lbg[r : r + 2], ubg[r : r + 2] = -np.inf, np.inf
        return lbx, ubx, lbg, ubg

    def initial_guess(
        self, q_nodes: np.ndarray, v_nodes: np.ndarray, a_nodes: np.ndarray
    ) -> np.ndarray:
        """Primal guess from node angles, rates and accelerations (physical units, free joints)."""
        T = TIME_SCALE_S
        h = np.diff(self.nodes) / T
        blocks = []
        for kind, k in self._x_index:
            if kind == "x":
                blocks.append(np.concatenate([q_nodes[k], v_nodes[k] * T, a_nodes[k] * T**2]))
            else:
                blocks.append((a_nodes[k + 1] - a_nodes[k]) * T**2 / h[k])
        return np.concatenate(blocks)

    def solve(
        self,
        p: np.ndarray,
        bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        guess: np.ndarray,
        warm: bool = False,
        solver: str | None = None,
    ) -> OcpSolution:
        """Solve once.

        Parameters
        ----------
        p : ndarray
            Parameters (see :meth:`parameters`).
        bounds : tuple
            (lbx, ubx, lbg, ubg) from :meth:`bounds`.
        guess : ndarray
            Cold-start primal guess (see :meth:`initial_guess`).
        warm : bool
            Start from the previous solution (primal and dual) when there is one.
        solver : str, optional
            Override the solver for this call (used by the ``auto`` fallback).
        """
        kind = solver or self._primary()
        fn = self._solver(kind)
        lbx, ubx, lbg, ubg = bounds
        args: dict[str, Any] = {"p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        is_warm = warm and self._last is not None
        if is_warm:
            assert self._last is not None
            # previous solution, shifted by how much the cold guess moved (a predictor)
            args["x0"] = self._last.x + (guess - self._last_guess)
            if kind != "ipopt":  # interior point does not profit from old multipliers
                args["lam_g0"] = self._last.lam_g
                args["lam_x0"] = self._last.lam_x
        else:
            args["x0"] = guess
        t0 = time.perf_counter()
        sol = fn(**args)
        wall = time.perf_counter() - t0
        st = fn.stats()
        x = np.asarray(sol["x"], dtype=float).ravel()
        out = self._unpack(x)
        gval = np.asarray(self._eval_g(x, p), dtype=float).ravel()
        viol = float(np.max(np.maximum(lbg - gval, 0) + np.maximum(gval - ubg, 0), initial=0.0))
        status = str(st.get("return_status", ""))
        # a search direction too small to move, at a feasible point, is convergence
        stalled_feasible = status in STALL_STATUSES and viol <= STALL_VIOLATION
        out.stats = {
            "solver": kind,
            "warm": is_warm,
            "success": bool(st.get("success", False)) or stalled_feasible,
            "return_status": status,
            "iterations": int(st.get("iter_count", 0)),
            "solve_time_s": wall,
            "build_time_s": self.build_time_s,
            "objective": float(sol["f"]),
            "max_constraint_violation": viol,
            "variables": self._nw,
            "constraints": self._ng,
            "nodes": int(self.nodes.size),
        }
        out.lam_g = np.asarray(sol["lam_g"], dtype=float).ravel()
        out.lam_x = np.asarray(sol["lam_x"], dtype=float).ravel()
        if out.stats["success"]:
            self._last = out
            self._last_guess = guess
        return out

    def _unpack(self, x: np.ndarray) -> OcpSolution:
        T = TIME_SCALE_S
        n, N = self.n, self._N
        xs = np.zeros((N + 1, 3 * n))
        us = np.zeros((N, n))
        pos = 0
        for kind, k in self._x_index:
            if kind == "x":
                xs[k] = x[pos : pos + 3 * n]
                pos += 3 * n
            else:
                us[k] = x[pos : pos + n]
                pos += n
        q, v, a, u = {}, {}, {}, {}
        for name, lay in self.layout.items():
            sl = slice(lay.offset, lay.offset + lay.n)
            qf = np.tile(lay.fixed_q, (N + 1, 1))
            vf = np.zeros((N + 1, 4))
            af = np.zeros((N + 1, 4))
            uf = np.zeros((N, 4))
            idx = list(lay.free)
            qf[:, idx] = xs[:, 0:n][:, sl]
            vf[:, idx] = xs[:, n : 2 * n][:, sl] / T
            af[:, idx] = xs[:, 2 * n :][:, sl] / T**2
            uf[:, idx] = us[:, sl] / T**3
            if lay.couple is not None:
                for arr in (qf, vf, af, uf):
                    arr[:, 3] = lay.couple * arr[:, 2]
            # the QP meets bounds to round-off (~1e-16 rad); project that away, nothing more
            lo, hi = lay.finger.lower_rad, lay.finger.upper_rad
            near = (qf >= lo - ROUNDOFF_RAD) & (qf <= hi + ROUNDOFF_RAD)
            qf = np.where(near, np.clip(qf, lo, hi), qf)
            q[name], v[name], a[name], u[name] = qf, vf, af, uf
        return OcpSolution(self.nodes, q, v, a, u, {}, x, np.zeros(0), np.zeros(0))


# ---------------------------------------------------------------------- pipeline
@dataclass
class OcpInputs:
    """Everything the OCP needs from a problem and its key frames, at the nodes."""

    nodes: np.ndarray
    check_times: np.ndarray
    key_index: dict[str, np.ndarray]
    key_tips: dict[str, np.ndarray]
    key_angles: dict[str, np.ndarray]
    q_ref: np.ndarray
    tip_ref: dict[str, np.ndarray]
    guess: tuple[np.ndarray, np.ndarray, np.ndarray]
    pinned: dict[str, np.ndarray] = field(default_factory=dict)
    """``finger -> mask`` of degenerate key frames, pinned to their angles."""


def _keyframe_angles(problem: Problem, keyframes: KeyFrames, name: str) -> np.ndarray:
    """Key-frame angles [rad]: the glove's, or IPOPT IK of fingertip-only key frames."""
    fg = problem.hand[name]
    kf = keyframes[name]
    if kf.angles_deg is not None:
        return kf.angles_rad(fg.fixed_deg)
    assert kf.tip_mm is not None
    prob = IKProblem(fg)
    q = np.zeros((len(kf), 4))
    x = 0.5 * (prob.lb + prob.ub)
    for k in range(len(kf)):
        prob.set_target(kf.tip_mm[k], x)
        r = solve_ik("ipopt", prob, x)
        if not r.success:
            raise InputError(
                f"{keyframes.source}: {name} key frame at t={kf.time_s[k]:g} s: fingertip target "
                f"({kf.tip_mm[k, 0]:.3f}, {kf.tip_mm[k, 1]:.3f}) mm is not reachable within the "
                f"joint bounds; the closest reachable point is {r.residual_mm:.3g} mm away"
            )
        q[k] = r.q
        x = r.x
    return q


def _coupled_keyframes(
    finger: Finger,
    couple: float,
    times: np.ndarray,
    tips: np.ndarray,
    q_key: np.ndarray,
    source: str,
) -> np.ndarray:
    """Key-frame angles on the coupled chain (dip = k pip) that reach the same fingertips.

    The closed form of the coupled chain, started from the measured angles; a key
    frame the coupled finger cannot reach within its bounds is an error.
    """
    prob = IKProblem(finger, couple=couple, cmc_rad=float(q_key[0, 0]))
    out = q_key.copy()
    for k in range(q_key.shape[0]):
        prob.set_target(tips[k], prob.x_of(q_key[k]))
        if abs(q_key[k, 3] - couple * q_key[k, 2]) <= 1e-12:  # already on the coupled chain
            continue
        r = closed_form(prob, prob.x_of(q_key[k]), tol_mm=1e-9)
        if not r.success:
            best = solve_ik("ipopt", prob, prob.x_of(q_key[k]), tol_mm=1e-9)
            if best.success:
                out[k] = best.q
                continue
            raise InputError(
                f"{source}: {finger.name} key frame at t={times[k]:g} s: fingertip target "
                f"({tips[k, 0]:.3f}, {tips[k, 1]:.3f}) mm is not reachable with dip = "
                f"{couple:g} x pip inside the bounds; closest reachable point "
                f"{min(best.residual_mm, r.residual_mm):.3g} mm away"
            )
        out[k] = r.q
    return out


def _rates(
    interp: str, t_key: np.ndarray, q_key: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = interpolate.interpolate_in_time(interp, t_key, q_key, t)
    if t_key.size >= 2:
        f = PchipInterpolator(t_key, q_key, axis=0)
        v = f.derivative(1)(t)
        a = f.derivative(2)(t)
    else:
        v = np.zeros_like(q)
        a = np.zeros_like(q)
    return q, v, a


def prepare(
    problem: Problem, keyframes: KeyFrames, options: OcpOptions, output_times: np.ndarray
) -> OcpInputs:
    """Nodes, parameters and the cold-start guess for a problem's key frames."""
    key_times = {f: keyframes[f].time_s for f in problem.hand.names}
    t0, t1 = min(v[0] for v in key_times.values()), max(v[-1] for v in key_times.values())
    grid = np.asarray(output_times, dtype=float)
    grid = grid[(grid >= t0 - 1e-9) & (grid <= t1 + 1e-9)]
    if grid.size > 1:
        out_fps = 1.0 / float(np.median(np.diff(grid)))
    else:
        out_fps = options.node_fps
    node_rate = min(options.node_fps, out_fps)
    coarse = output_grid(t0, t1, node_rate) if node_rate < out_fps * (1 - 1e-9) else grid
    nodes, key_index = node_grid(coarse, key_times)
    near = np.min(np.abs(grid[:, None] - nodes[None, :]), axis=1) <= 1e-9
    check_times = grid[~near]
    key_tips, key_angles, tip_ref, pinned = {}, {}, {}, {}
    q_ref_parts, q_g, v_g, a_g = [], [], [], []
    for name in problem.hand.names:
        fg = problem.hand[name]
        kf = keyframes[name]
        q_key = _keyframe_angles(problem, keyframes, name)
        tips = kf.tips(fg)
        couple = fg.coupling(options.couple_dip_pip)
        if couple is not None:
            q_key = _coupled_keyframes(fg, couple, kf.time_s, tips, q_key, keyframes.source)
        key_tips[name] = tips
        key_angles[name] = q_key
        free = list(fg.free_joints(couple))
        tc = np.clip(nodes, kf.time_s[0], kf.time_s[-1])
        q, v, a = _rates(options.interpolation, kf.time_s, q_key, tc)
        q = np.clip(q, fg.lower_rad, fg.upper_rad)
        q_ref_parts.append(q[:, free])
        q_g.append(q[:, free])
        v_g.append(v[:, free])
        a_g.append(a[:, free])
        tcheck = np.clip(check_times, kf.time_s[0], kf.time_s[-1])
        path, _ = interpolate.paper_inbetween(kf.time_s, tips, tcheck, options.interpolation)
        tip_ref[name] = path
        pinned[name] = _degenerate_keyframes(fg, q_key, free)
        # validate the targets: tip-only key frames were checked by IK above
    return OcpInputs(
        nodes=nodes,
        check_times=check_times,
        key_index=key_index,
        key_tips=key_tips,
        key_angles=key_angles,
        q_ref=np.hstack(q_ref_parts),
        tip_ref=tip_ref,
        guess=(np.hstack(q_g), np.hstack(v_g), np.hstack(a_g)),
        pinned=pinned,
    )


def _degenerate_keyframes(finger: Finger, q_key: np.ndarray, free: list[int]) -> np.ndarray:
    """Mask of key frames whose fingertip Jacobian (free joints) is near singular."""
    out = np.zeros(q_key.shape[0], dtype=bool)
    jac = _tip_jacobian(tuple(finger.lengths_mm))
    for k in range(q_key.shape[0]):
        jk = np.asarray(jac(q_key[k]))[:, free]
        sv = np.linalg.svd(jk, compute_uv=False)
        out[k] = sv.size < 2 or sv[1] < SINGULAR_RATIO * sv[0]
    return out


@lru_cache(maxsize=32)
def _tip_jacobian(lengths: tuple[float, ...]) -> ca.Function:
    q = ca.SX.sym("q", 4)
    tip = fk_expression(q, ca.DM(lengths))[0:2]
    return ca.Function("tip_jac", [q], [ca.jacobian(tip, q)])


class OcpCache:
    """Built OCPs by problem shape, so that a new key-frame set of the same shape re-solves.

    Each holder (the method registry's runner, a bench block, a test) owns one; nothing
    is shared by accident.

    Parameters
    ----------
    size : int
        Shapes kept; the cache is emptied when it would grow past this.
    """

    def __init__(self, size: int = 16):
        self.size = size
        self._built: dict[tuple[Any, ...], GraspOCP] = {}
        self.built_last = False
        """Whether the last :meth:`build` built a new OCP (False: reused one)."""

    def __len__(self) -> int:
        return len(self._built)

    def clear(self) -> None:
        """Forget every built OCP."""
        self._built.clear()

    def build(self, problem: Problem, inputs: OcpInputs, options: OcpOptions) -> GraspOCP:
        """The built OCP for this problem shape (same shape, same object)."""
        structural = replace(
            options,
            keyframe_mode="both",
            w_jerk=1.0,
            w_angles=1.0,
            w_reg=1.0,
            w_track=1.0 if options.w_track > 0 else 0.0,
        )
        key = (
            tuple(
                (f.name, tuple(f.lengths_mm), tuple(f.lower_rad), tuple(f.upper_rad))
                for f in problem.hand.fingers
            ),
            tuple(np.round(inputs.nodes, 12)),
            tuple(np.round(inputs.check_times, 12)),
            tuple((f, tuple(v)) for f, v in inputs.key_index.items()),
            structural,
        )
        self.built_last = key not in self._built
        if self.built_last:
            if len(self._built) >= self.size:
                self._built.clear()
            self._built[key] = GraspOCP(
                problem.hand, inputs.nodes, inputs.key_index, options, inputs.check_times
            )
        return self._built[key]


DEFAULT_CACHE = OcpCache()
"""The cache of the ``ocp*`` methods of the registry (one CLI process, one cache)."""


def keyframe_errors_mm(
    ocp_sol: OcpSolution, problem: Problem, inputs: OcpInputs
) -> dict[str, np.ndarray]:
    """Fingertip error at each key frame [mm], per finger."""
    out = {}
    for name in problem.hand.names:
        fg = problem.hand[name]
        qk = ocp_sol.q[name][inputs.key_index[name]]
        out[name] = np.linalg.norm(fg.tip(qk) - inputs.key_tips[name], axis=1)
    return out


def _acceptable(sol: OcpSolution, errs: Mapping[str, np.ndarray]) -> bool:
    worst = max(float(e.max()) for e in errs.values())
    return bool(sol.stats["success"]) and worst <= KEYFRAME_TOL_MM


def solve_ocp(
    problem: Problem,
    keyframes: KeyFrames,
    options: OcpOptions,
    output_times: np.ndarray,
    warm: bool = False,
    cache: OcpCache | None = None,
) -> tuple[OcpSolution, OcpInputs, GraspOCP]:
    """Prepare, build (or reuse) and solve; raises :class:`SolverError` on failure.

    With ``solver = "auto"`` the SQP (sqpmethod + qrqp) runs first and IPOPT, cold,
    takes over if it fails; ``stats["fallback"]`` records it.
    """
    if options.solver not in available_solvers():
        raise InputError(
            f"OCP solver {options.solver!r} is not in this casadi build; "
            f"available: {', '.join(available_solvers())}"
        )
    inputs = prepare(problem, keyframes, options, output_times)
    cache = cache if cache is not None else DEFAULT_CACHE
    ocp = cache.build(problem, inputs, options)
    built_now = cache.built_last
    p = ocp.parameters(
        inputs.key_tips, inputs.key_angles, inputs.q_ref, inputs.tip_ref, options.weights
    )
    bounds = ocp.bounds(options.keyframe_mode, inputs.key_angles, inputs.pinned)
    guess = ocp.initial_guess(*inputs.guess)
    sol = ocp.solve(p, bounds, guess, warm=warm)
    errs = keyframe_errors_mm(sol, problem, inputs)
    fallback = None
    if options.solver == "auto" and not _acceptable(sol, errs):
        fallback = f"{sol.stats['solver']}: {sol.stats['return_status']}"
        primary_time = sol.stats["solve_time_s"]
        sol = ocp.solve(p, bounds, guess, warm=False, solver="ipopt")
        sol.stats["solve_time_s"] += primary_time
        errs = keyframe_errors_mm(sol, problem, inputs)
    worst = max(float(e.max()) for e in errs.values())
    viol = 0.0
    for name in problem.hand.names:
        fg = problem.hand[name]
        q = sol.q[name]
        viol = max(
            viol, float(np.max(np.maximum(fg.lower_rad - q, 0) + np.maximum(q - fg.upper_rad, 0)))
        )
    record = SolverResult(
        method=f"ocp/{sol.stats['solver']}",
        status=CONVERGED if _acceptable(sol, errs) else FAILED,
        message=sol.stats["return_status"] + (f" (after {fallback})" if fallback else ""),
        iterations=sol.stats["iterations"],
        wall_time_s=sol.stats["solve_time_s"],
        residual_mm=worst,
    )
    sol.stats["record"] = record
    sol.stats["build_time_s"] = ocp.build_time_s if built_now else 0.0
    sol.stats["fallback"] = fallback
    sol.stats["keyframe_mode"] = options.keyframe_mode
    sol.stats["max_keyframe_error_mm"] = worst
    sol.stats["max_bound_violation_deg_nodes"] = float(np.degrees(viol))
    sol.stats["pinned_keyframes"] = {f: int(m.sum()) for f, m in inputs.pinned.items()}
    if not _acceptable(sol, errs):
        name = max(errs, key=lambda f: float(errs[f].max()))
        k = int(np.argmax(errs[name]))
        raise SolverError(
            f"OCP solve failed ({sol.stats['solver']}: {sol.stats['return_status']}, "
            f"{sol.stats['iterations']} iterations): largest key-frame fingertip error "
            f"{worst:.3g} mm ({name} at t={keyframes[name].time_s[k]:g} s); no trajectory written"
        )
    return sol, inputs, ocp


def run_ocp(
    problem: Problem,
    keyframes: KeyFrames,
    times: Mapping[str, np.ndarray],
    options: OcpOptions,
    grid: np.ndarray,
) -> MethodRun:
    """Method runner for the registry (``ocp``, ``ocp-joint``, ``ocp-tip``, ...)."""
    sol, inputs, _ = solve_ocp(problem, keyframes, options, grid)
    fingers = {}
    for fname in problem.hand.names:
        fg = problem.hand[fname]
        t = np.asarray(times[fname], dtype=float)
        frames = tuple(FrameResult(float(ti), OPTIMISED) for ti in t)
        fingers[fname] = FingerTrajectory(
            fg,
            t,
            sol.sample(fname, t),
            targets_at(keyframes[fname].time_s, inputs.key_tips[fname], t),
            frames,
        )
    st = sol.stats
    record: SolverResult = st["record"]
    details = {
        k: st[k]
        for k in (
            "solver",
            "return_status",
            "variables",
            "constraints",
            "nodes",
            "objective",
            "keyframe_mode",
            "pinned_keyframes",
            "max_bound_violation_deg_nodes",
        )
    }
    return MethodRun(
        fingers,
        solver=record,
        solve_time_s=st["solve_time_s"],
        build_time_s=st["build_time_s"],
        fallback=st["fallback"],
        details=details,
    )
