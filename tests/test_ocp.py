"""The whole-grasp trajectory optimisation: the formulation, the fast solver against IPOPT on
the same formulation, bounds everywhere, warm starts, the sliding window, diagnostics."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import FULL_HAND, PAPER, closed_form_points
from helpers import assert_same, dense_violation_deg, ipopt_gap

from ocp_hand import methods
from ocp_hand.cli import main
from ocp_hand.errors import InputError, SolverError
from ocp_hand.keyframes import FingerKeyFrames, KeyFrames, read_keyframes
from ocp_hand.ocp import build
from ocp_hand.ocp import spline as sp
from ocp_hand.ocp.conditioning import condition
from ocp_hand.ocp.formulation import FingerFormulation, FingerStatic
from ocp_hand.ocp.objective import active_terms, angle_weight
from ocp_hand.options import OcpOptions
from ocp_hand.problem import load_problem
from ocp_hand.synth import glove_noise, random_grasp, wild_case
from ocp_hand.trajectory import CSV_COLUMNS

OCP_METHODS = methods.REGISTRY.names(family="ocp")


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _check_csv(path: Path, problem, keyframes, at_keyframes: bool) -> None:
    rows = _rows(path)
    assert tuple(rows[0]) == CSV_COLUMNS
    for name in problem.hand.names:
        fr = [r for r in rows if r["finger"] == name]
        fg = problem.hand[name]
        q = np.array([[float(r[f"{j}_deg"]) for j in ("cmc", "mcp", "pip", "dip")] for r in fr])
        pos = np.array([[float(r[c]) for c in CSV_COLUMNS[6:]] for r in fr])
        np.testing.assert_allclose(pos, closed_form_points(q, fg.lengths_mm), atol=1e-9)
        lo, hi = np.degrees(fg.lower_rad), np.degrees(fg.upper_rad)
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
        if at_keyframes:
            kf = keyframes[name]
            np.testing.assert_allclose([float(r["time_s"]) for r in fr], kf.time_s, atol=1e-9)
            target = closed_form_points(kf.angles_rad(fg.fixed_deg) * 180 / np.pi, fg.lengths_mm)
            assert np.max(np.linalg.norm(pos[:, :2] - target[:, :2], axis=1)) <= 1e-6


@pytest.mark.parametrize("problem_path", [PAPER, FULL_HAND])
@pytest.mark.parametrize("sample_at", ["grid", "keyframes"])
@pytest.mark.slow
def test_cli_ocp_valid_trajectory(tmp_path, problem_path, sample_at):
    out = tmp_path / "o.csv"
    argv = ["solve", str(problem_path), "--method", "ocp", "--sample-at", sample_at, "-o", str(out)]
    assert main(argv) == 0
    problem = load_problem(problem_path)
    _check_csv(out, problem, read_keyframes(problem.keyframes_path), sample_at == "keyframes")


@pytest.mark.slow
def test_cli_ocp_cyberglove(tmp_path, cyberglove_dir):
    from ocp_hand.sources import load_keyframes

    problem_path = PAPER.parent / "cyberglove_reach_to_grasp.toml"
    problem = load_problem(problem_path)
    keyframes = load_keyframes(problem)
    for sample_at in ("grid", "keyframes"):
        out = tmp_path / f"cg_{sample_at}.csv"
        argv = ["solve", str(problem_path), "--sample-at", sample_at, "-o", str(out)]
        assert main(argv) == 0
        _check_csv(out, problem, keyframes, sample_at == "keyframes")
    out = tmp_path / "cg_1000fps.csv"  # high rates are ordinary: the rate only sets sampling
    assert main(["solve", str(problem_path), "--fps", "1000", "-o", str(out)]) == 0
    assert len(_rows(out)) > 4 * 8000


IPOPT = replace(OcpOptions(), solver="ipopt")
SOLVED_WILD = 1
"""Of the four wild cases of ``test_wild_keyframes_are_solved_or_refused_never_wrong``, the
ones solved (measured: 1; IPOPT proves the other three infeasible)."""


@pytest.mark.parametrize(
    ("method", "problem_path"),
    # IPOPT on the five fingers is the shipped-problem comparison below
    [(m, p) for m in OCP_METHODS for p in (PAPER, FULL_HAND) if (m, p) != ("ocp-ipopt", FULL_HAND)],
)
@pytest.mark.slow
def test_every_ocp_variant_meets_keyframes_and_bounds(method, problem_path):
    problem = load_problem(problem_path)
    keyframes = read_keyframes(problem.keyframes_path)
    traj = methods.solve(problem, keyframes, method, sample_at="keyframes")
    for ft in traj.fingers.values():
        assert np.nanmax(ft.residual_mm) <= 1e-6
    assert traj.max_bound_violation_deg() == 0.0
    assert traj.result.details["max_bound_violation_deg"] <= 1e-9
    assert traj.result.success and traj.result.keyframe_error_mm <= 1e-6


def test_spline_rows_are_the_casadi_basis():
    basis = sp.hermite_basis()
    tau, h = np.array([0.0, 0.31, 0.9, 1.0]), np.array([0.8, 0.4, 1.2, 0.6])
    for order in range(sp.ORDERS):
        ref = np.array([np.asarray(basis(a, b))[:, order] for a, b in zip(tau, h, strict=True)])
        np.testing.assert_allclose(sp.rows(tau, h, order), ref, atol=1e-12)
    # the jerk Gram matrix is the exact integral of the squared jerk
    z = np.random.default_rng(1).normal(size=6)
    ts = np.linspace(0, 1, 20001)
    jerk = sp.rows(ts, np.full(ts.size, 0.8), 3) @ z
    np.testing.assert_allclose(
        z @ sp.gram(np.array([0.8]), 3)[0] @ z, np.trapezoid(jerk**2, ts * 0.8), rtol=1e-7
    )


def _squared_jerk(u: float, form: FingerFormulation, z: np.ndarray, ref, j: int) -> float:
    """Joint ``j``'s squared jerk at scaled time ``u``."""
    return float(form.sample(z, np.array([u * sp.TIME_SCALE_S]), 3)[0, j] ** 2)


def _squared_distance(u: float, form: FingerFormulation, z: np.ndarray, ref, j: int) -> float:
    """Joint ``j``'s squared distance to the reference ``ref`` at scaled time ``u``."""
    return float((form.sample(z, np.array([u * sp.TIME_SCALE_S]))[0, j] - ref(u)[j]) ** 2)


@pytest.mark.parametrize("k", [3, 9, 40])
@pytest.mark.parametrize("weights", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.3, 1e4)])
@pytest.mark.slow
def test_objective_is_its_integrals(paper_problem, k, weights):
    """The constant quadratic form is the objective it stands for, on uneven knots and a
    random z, term by term and together (``weights``: w_jerk, w_reg, w_angles): w_jerk *
    integral of the squared jerk + w_reg * integral of the squared distance to the glove
    angles' PCHIP + w_angles * the key frames' squared angle errors, by scipy's adaptive
    quadrature and PchipInterpolator (the form's regulariser terms are stored by bands)."""
    from scipy.integrate import quad
    from scipy.interpolate import PchipInterpolator

    rng = np.random.default_rng(k)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.04, 0.12, k - 1))])
    fg = paper_problem.hand.fingers[0]
    angles = np.degrees(rng.uniform(0.2, 1.0, (k, 4)))
    angles[:, 0] = fg.cmc_deg
    kf = KeyFrames({fg.name: FingerKeyFrames(fg.name, t, angles)}, "random")
    opts = replace(paper_problem.ocp, w_jerk=weights[0], w_reg=weights[1], w_angles=weights[2])
    static = FingerStatic.of(fg, opts)
    form = FingerFormulation(fg, condition(fg, kf, static.couple, static.free), opts, static)
    z = form.cold_start() + 0.1 * rng.normal(size=form.n)
    active = dict(active_terms(opts))
    w_jerk, w_reg, w_angles = (active.get(n, 0.0) for n in ("jerk", "regulariser", "angles"))
    ref = PchipInterpolator(form.ts, form.q_glove, axis=0)
    total = w_angles * float(np.sum((z.reshape(form.K, form.nj, 3)[:, :, 0] - form.q_glove) ** 2))
    for s in range(form.K - 1):
        a, b = form.ts[s], form.ts[s + 1]  # scaled time
        for j in range(form.nj):
            args = (form, z, ref, j)
            jerk = quad(_squared_jerk, a, b, args=args, epsabs=0, epsrel=1e-12)[0]
            reg = quad(_squared_distance, a, b, args=args, epsabs=0, epsrel=1e-12)[0]
            total += w_jerk * jerk + w_reg * reg
    assert form.objective(z) == pytest.approx(total, rel=1e-9)


@pytest.mark.slow
def test_tip_mode_is_solved_or_refused_never_wrong(paper_problem):
    """Mode "tip" (no angle target): the fingers slide along the redundant family, the
    fingertip rows' curvature matters, and both solvers can fail from a cold start; what
    comes back is right, a failure is a SolverError."""
    rng = np.random.default_rng(11)
    solved = 0
    for _ in range(6):
        kf, opts = random_grasp(rng, paper_problem, modes=("tip",))
        try:
            sol = build(paper_problem, opts).solve(kf)
        except SolverError as exc:
            assert "no trajectory written" in str(exc)
            continue
        solved += 1
        assert sol.keyframe_error_mm <= 1e-6
        assert dense_violation_deg(paper_problem, sol, kf) <= 1e-9
    assert solved >= 4


@pytest.mark.parametrize("problem_path", [PAPER, FULL_HAND])
@pytest.mark.slow
def test_fast_equals_ipopt_on_the_shipped_problems(problem_path):
    problem = load_problem(problem_path)
    keyframes = read_keyframes(problem.keyframes_path)
    sol = build(problem).solve(keyframes)
    assert sol.result.success and sol.fallbacks == 0
    assert dense_violation_deg(problem, sol, keyframes) <= 1e-9
    assert assert_same(problem, keyframes, sol, problem.ocp)  # False: IPOPT failed


@pytest.mark.parametrize("block", range(4))
@pytest.mark.slow
def test_fast_equals_ipopt_on_random_keyframes(paper_problem, block):
    """200 random key-frame sets (4 blocks of 50): active bounds, pinned key frames, every
    key-frame mode, coupling and rate bounds; the default options (``exact_touches`` on),
    against IPOPT on the same formulation, started cold; the numpy path and the compiled
    kernel. On every grasp both answer, the objective is never above IPOPT's by more than
    1e-8 relative and the angles agree to 1e-6 deg. Measured over all 200: the kernel
    answers all 200, within 2.9e-7 deg of IPOPT and at most 4.1e-10 relative above it; the
    numpy path 199 (it falls back to IPOPT on one), within 2.5e-10 deg and 1.1e-10.

    Before the touches were settled by Newton's method on the local reduction
    (:func:`~ocp_hand.ocp.touches.settle`, for both solvers), 4 grasps were 1.5e-6 to 4.3e-6
    deg apart with objectives within 4e-11 relative: the kernel's moves of its rows onto
    the touches did not settle (two touches close together, a touch on a flat stretch),
    and IPOPT's exchange left each touch as a cluster of rows, each held to 1e-12 rad
    (``tests/test_ocp_touches.py``). Before this check found every stationary point of the
    splines, 3 answers broke a bound by up to 4e-9 deg, IPOPT failed on 8 (a cluster of
    rows next to a touch, :data:`~ocp_hand.ocp.ipopt.CLUSTER_ROUNDS`), and key frames held
    by two bounds (:func:`~ocp_hand.ocp.conditioning.held_keyframes`) made 4 more apart;
    without ``exact_touches`` as well, 32."""
    rng = np.random.default_rng(1000 + block)
    fallbacks = dict.fromkeys(KERNELS, 0)
    compared = dict.fromkeys(KERNELS, 0)
    for _ in range(50):
        kf, opts = random_grasp(rng, paper_problem)
        assert opts.exact_touches  # the default
        for kernel in KERNELS:  # both against one IPOPT solve of the grasp
            opts = replace(opts, kernel=kernel)
            sol = build(paper_problem, opts).solve(kf)
            assert sol.keyframe_error_mm <= 1e-6
            assert dense_violation_deg(paper_problem, sol, kf) <= 1e-9
            fallbacks[kernel] += sol.fallbacks
            gap = ipopt_gap(paper_problem, kf, sol, opts) if sol.fallbacks == 0 else None
            if gap is None:
                continue
            compared[kernel] += 1
            deg, rel = gap
            assert rel <= 1e-8, (kernel, deg, rel)
            assert deg <= 1e-6, (kernel, deg, rel)
    for kernel in KERNELS:
        assert fallbacks[kernel] <= 1, kernel  # the fast solver is the one that answers
        assert compared[kernel] >= 49, kernel


KERNELS = ("numpy", "numba")
"""The fast solver's two paths, each held to IPOPT on the same grasps."""


def _grasp(problem, block: int, index: int):
    rng = np.random.default_rng(1000 + block)
    for _ in range(index + 1):
        kf, opts = random_grasp(rng, problem)
    return kf, opts


@pytest.mark.slow
def test_exact_touches_put_the_rows_on_the_touches(paper_problem):
    """A grasp whose PIP spline touches its upper bound inside a segment (block 0, grasp 7
    of the random set; without ``exact_touches`` the two solvers part there by 1.3e-5 deg):
    each interior bound row of the fast solution sits where its spline's derivative is 0,
    and the fast solver and IPOPT agree to the issue's tolerances (measured: 3e-12 deg)."""
    kf, opts = _grasp(paper_problem, 0, 7)
    opts = replace(opts, exact_touches=True, kernel="numpy")  # first the numpy path
    sol = build(paper_problem, opts).solve(kf)
    f = sol.fingers["index"]
    assert sol.fallbacks == 0 and f.kernel == "numpy"
    form, rows = f.form, f.working
    inner = (rows.key[:, 2] == 0) & (rows.tau > 0.0) & (rows.tau < 1.0)
    assert inner.sum() >= 1
    seg, joint = rows.key[inner, 0], rows.key[inner, 1]
    zv = f.z[form.segment_vars(seg, joint)]
    slope = np.einsum("ij,ij->i", sp.rows(rows.tau[inner], form.h[seg], 1), zv)
    assert np.abs(slope).max() <= 1e-9  # rad per scaled time: on the extremes
    assert assert_same(paper_problem, kf, sol, opts, rel=1e-8, deg=1e-6)
    # the compiled kernel, its rows moved after each QP of its SQP, settles at the same place
    via_kernel = build(paper_problem, replace(opts, kernel="numba")).solve(kf)
    assert via_kernel.fingers["index"].kernel == "numba"
    t = np.linspace(kf["index"].time_s[0], kf["index"].time_s[-1], 400)
    assert np.abs(via_kernel.sample("index", t) - sol.sample("index", t)).max() <= 1e-6


@pytest.mark.slow
def test_exact_touches_on_the_kernel_equal_the_numpy_path(paper_problem):
    """The first block (50) of the random grasps with ``exact_touches``: the compiled kernel
    (its rows moved onto the touches after each QP of its SQP) against the numpy path (rows
    moved inside the QP's exchange), each settled by Newton's method where its moves were
    not (:func:`~ocp_hand.ocp.touches.settle`), on every grasp where both settled their
    rows; the kernel answers every grasp it takes, settled or not. Measured on this block:
    all 50 settled by both, agreeing to 1.3e-7 deg (before Newton's method, 3 grasps were
    left unsettled by one of the two, the kernel's answers up to 2.1e-6 deg from the numpy
    path's there)."""
    rng = np.random.default_rng(1000)
    compared = unsettled = on_kernel = takes = 0
    for _ in range(50):
        kf, opts = random_grasp(rng, paper_problem)
        opts = replace(opts, exact_touches=True)
        try:
            a = build(paper_problem, replace(opts, kernel="numpy")).solve(kf)
            b = build(paper_problem, replace(opts, kernel="numba")).solve(kf)
        except SolverError:
            continue
        if a.fallbacks or b.fallbacks:
            continue
        plain = build(paper_problem, replace(opts, kernel="numba", exact_touches=False)).solve(kf)
        takes += plain.fingers["index"].kernel == "numba"  # the kernel takes these options
        on_kernel += b.fingers["index"].kernel == "numba"
        assert b.keyframe_error_mm <= 1e-6
        assert dense_violation_deg(paper_problem, b, kf) <= 1e-9
        if not (a.fingers["index"].touches_settled and b.fingers["index"].touches_settled):
            unsettled += 1
            continue
        compared += 1
        t = np.linspace(kf["index"].time_s[0], kf["index"].time_s[-1], 400)
        assert np.abs(a.sample("index", t) - b.sample("index", t)).max() <= 1e-6
        assert b.objective <= a.objective * (1 + 1e-8) + 1e-12
    assert compared >= 48 and unsettled <= 1, (compared, unsettled)
    assert on_kernel == takes, (takes, on_kernel)


@pytest.mark.parametrize("block", range(4))
@pytest.mark.slow
def test_exact_touches_never_cost_more(paper_problem, block):
    """A law: a cluster of rows around a touch holds the spline at several points where one
    touch is all the bound asks, so the rows moved onto the touches can only lower the
    objective, to the solvers' tolerance (measured over the 199 random grasps both solve,
    numpy path: at most 1.6e-10 relative above, never more), and the result still meets
    the key frames and the bounds everywhere. Where the rows do not settle in
    ``MAX_MOVES`` moves, both paths answer with no more than the solve without the moves
    (rows held near, not on, their touches cost up to 2e-6 relative more, measured)."""
    rng = np.random.default_rng(1000 + block)
    checked = 0
    for _ in range(50):
        kf, opts = random_grasp(rng, paper_problem)
        plain = build(paper_problem, replace(opts, kernel="numpy", exact_touches=False)).solve(kf)
        exact = build(paper_problem, replace(opts, exact_touches=True)).solve(kf)
        assert exact.keyframe_error_mm <= 1e-6
        assert dense_violation_deg(paper_problem, exact, kf) <= 1e-9
        if plain.fallbacks or exact.fallbacks:
            continue
        o_plain, o_exact = plain.fingers["index"].objective, exact.fingers["index"].objective
        assert o_exact <= o_plain + 1e-9 * abs(o_plain)
        checked += 1
    assert checked >= 45


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
@pytest.mark.parametrize("k", [2, 3, 7])
@pytest.mark.slow
def test_a_still_hand_is_solved_by_the_fast_solver(paper_problem, kernel, k):
    """Key frames of a hand that does not move (the first window of a live session): with
    two of them the objective leaves directions it hardly sees (a quadratic in time through
    both knots has no jerk) and the steps along them stay at round-off; the fast solver
    settles there (``FLAT_STEP_TOL``) instead of running to its iteration cap and IPOPT."""
    pose = np.array([45.0, 24.23, 14.4, 1.29])
    kf = KeyFrames({"index": FingerKeyFrames("index", np.arange(k) * 0.08, np.tile(pose, (k, 1)))})
    opts = replace(paper_problem.ocp, kernel=kernel)
    solver = build(paper_problem, opts)
    solver.solve(kf)  # the kernel runs from a solver object's second solve
    sol = solver.solve(kf)
    assert sol.fallbacks == 0, sol.result.message
    assert sol.fingers["index"].iterations <= 5
    # staying put costs nothing: the objective is 0 up to the round-off of its terms (its
    # constant alone is about 1e4 here), and so is IPOPT's
    oracle = build(paper_problem, replace(opts, solver="ipopt")).solve(kf)
    assert abs(sol.fingers["index"].objective) <= 1e-9
    assert abs(oracle.fingers["index"].objective) <= 1e-9
    t = np.linspace(0.0, (k - 1) * 0.08, 50)
    np.testing.assert_allclose(sol.sample("index", t), np.tile(pose, (50, 1)), atol=1e-6)
    np.testing.assert_allclose(sol.sample("index", t), oracle.sample("index", t), atol=1e-6)


@pytest.mark.slow
def test_wild_keyframes_are_solved_or_refused_never_wrong(paper_problem):
    """Angles jumping across the range every 0.1 s: the linearised fingertip rows and the
    bounds can conflict (the SQP has no feasibility restoration), and IPOPT takes over; a
    case neither solves is a SolverError. Whatever is returned is right."""
    rng = np.random.default_rng(7)
    solved = 0
    for _ in range(4):
        kf, opts = wild_case(rng, paper_problem)
        try:
            sol = build(paper_problem, opts).solve(kf)
        except SolverError as exc:
            assert "no trajectory written" in str(exc)
            continue
        solved += 1
        assert sol.keyframe_error_mm <= 1e-6
        assert dense_violation_deg(paper_problem, sol, kf) <= 1e-9
    assert solved >= SOLVED_WILD


@pytest.mark.slow
def test_bounds_hold_between_frames_everywhere(paper_problem, paper_keyframes):
    """Key frames on the bounds: the spline between them stays inside, on a dense resampling."""
    kf = paper_keyframes
    a = kf["index"].angles_deg.copy()
    a[4:7, 1] = 60.0  # mcp at its upper bound for three key frames
    a[8:, 3] = 80.0  # dip at its upper bound to the end
    kf = replace(kf, fingers={"index": replace(kf["index"], angles_deg=a)})
    sol = build(paper_problem).solve(kf)
    assert dense_violation_deg(paper_problem, sol, kf) <= 1e-9
    assert sol.bound_violation_deg <= 1e-9


@pytest.mark.slow
def test_keyframes_off_the_grid_are_knots(paper_problem, paper_keyframes):
    grid = np.arange(24) / 24.0
    assert np.min(np.abs(grid - 0.08)) > 1e-3  # 0.08 s is not on the 24 fps grid
    traj = methods.solve(
        paper_problem, paper_keyframes, "ocp", times={"index": np.array([0.08, 0.40, 0.88])}
    )
    fg = paper_problem.hand["index"]
    expected = fg.tip(paper_keyframes["index"].angles_rad(fg.fixed_deg)[[1, 5, 11]])
    got = fg.tip(traj.fingers["index"].q_rad)
    assert np.max(np.linalg.norm(got - expected, axis=1)) <= 1e-6


@pytest.mark.slow
def test_non_equidistant_keyframes(paper_problem):
    times = np.array([0.0, 0.05, 0.17, 0.2, 0.41, 0.66, 0.7, 0.93])
    s = times / times[-1]
    closed = np.array([54.0, 85.0, 70.0])
    ang = np.column_stack([np.full(times.size, 45.0), np.outer(s**2 * (3 - 2 * s), closed)])
    kf = KeyFrames({"index": FingerKeyFrames("index", times, ang)}, "uneven")
    traj = methods.solve(paper_problem, kf, "ocp", sample_at="keyframes")
    assert np.nanmax(traj.fingers["index"].residual_mm) <= 1e-6
    grid = methods.solve(paper_problem, kf, "ocp")
    assert grid.max_bound_violation_deg() == 0.0
    assert grid.fingers["index"].time_s.size == int(0.93 * 24) + 1


def test_unreachable_keyframe_is_a_clear_error(tmp_path, capsys, paper_problem):
    fg = paper_problem.hand["index"]
    a, b = fg.tip(np.radians([[45, 10, 10, 10], [45, 30, 30, 30]]))
    path = tmp_path / "tips.csv"
    path.write_text(
        f"time_s,finger,tip_x_mm,tip_y_mm\n0,index,{a[0]},{a[1]}\n"
        f"0.08,index,400,0\n0.16,index,{b[0]},{b[1]}\n"
    )
    out = tmp_path / "o.csv"
    assert (
        main(["solve", str(PAPER), "--keyframes", str(path), "--method", "ocp", "-o", str(out)])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "line 3: index at t=0.08 s" in err[0] and "(400, 0) mm" in err[0]
    assert "248 mm beyond the finger's reach" in err[0]
    assert not out.exists()


@pytest.mark.slow
def test_keyframe_reachable_only_outside_bounds_is_a_clear_error(tmp_path, capsys):
    """Within reach, but only with hyperextension the bounds forbid: the OCP says so."""
    problem = load_problem(PAPER)
    fg = problem.hand["index"]
    a, b = fg.tip(np.radians([[45, 10, 10, 10], [45, 30, 30, 30]]))
    bent_back = fg.tip(np.radians([45, -40, -10, 0]))
    path = tmp_path / "tips.csv"
    path.write_text(
        f"time_s,finger,tip_x_mm,tip_y_mm\n0,index,{a[0]},{a[1]}\n"
        f"0.08,index,{bent_back[0]},{bent_back[1]}\n0.16,index,{b[0]},{b[1]}\n"
    )
    out = tmp_path / "o.csv"
    assert main(["solve", str(PAPER), "--keyframes", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "index key frame at t=0.08 s" in err[0] and "not reachable within the" in err[0]
    assert "closest reachable point" in err[0]
    assert not out.exists()


@pytest.mark.slow
def test_warm_resolve_equals_cold(paper_problem, paper_keyframes):
    solver = build(paper_problem)
    first = solver.solve(paper_keyframes)
    changed = glove_noise(paper_keyframes, paper_problem.hand, np.random.default_rng(3))
    warm = solver.solve(changed, warm_start=first)
    cold = solver.solve(changed)
    t = np.linspace(0, 0.96, 500)
    np.testing.assert_allclose(warm.sample("index", t), cold.sample("index", t), atol=1e-6)
    assert abs(warm.objective - cold.objective) <= 1e-8 * abs(cold.objective)
    assert warm.result.success and warm.result.method == "ocp/fast"


@pytest.mark.slow
def test_sliding_window_equals_the_full_solve_of_its_keyframes(paper_problem, paper_keyframes):
    """One key frame in, the oldest out, warm: each window equals a cold solve of the same
    key frames (to 1e-6 deg)."""
    solver = build(paper_problem)
    win = solver.window(6)
    kf = paper_keyframes["index"]
    sol = None
    for k in range(len(kf)):
        sol = win.push(float(kf.time_s[k]), {"index": kf.angles_deg[k]})
        if sol is None:
            continue
        cold = solver.solve(win.keyframes)
        t = np.linspace(win.keyframes["index"].time_s[0], win.keyframes["index"].time_s[-1], 200)
        np.testing.assert_allclose(sol.sample("index", t), cold.sample("index", t), atol=1e-6)
    assert len(win.keyframes["index"]) == 6
    by_numpy = build(paper_problem, replace(paper_problem.ocp, kernel="numpy"))
    for s in (sol, by_numpy.solve(paper_keyframes)):
        at = s.point_sampler()  # one time at a time, as the sampled splines
        np.testing.assert_allclose(at(0.5), s.sample("index", np.array([0.5]))[0], atol=1e-11)
        np.testing.assert_allclose(at(-1.0), s.sample("index", np.array([0.0]))[0], atol=1e-11)
    with pytest.raises(InputError, match="is not after"):
        win.push(0.5, {"index": kf.angles_deg[0]})


@pytest.mark.slow
def test_sampling_is_the_spline(paper_problem, paper_keyframes):
    """Anywhere in time: the value rows of the knots' unknowns, C2 across the knots."""
    sol = build(paper_problem).solve(paper_keyframes)
    f = sol.fingers["index"]
    form: FingerFormulation = f.form
    knots = paper_keyframes["index"].time_s
    eps = 1e-7
    for order in (0, 1, 2):
        left = form.sample(f.z, knots[1:-1] - eps, order)
        right = form.sample(f.z, knots[1:-1] + eps, order)
        assert np.abs(left - right).max() <= 1e-4 * (order + 1)
    q_key = form.sample(f.z, knots)
    np.testing.assert_allclose(q_key, f.z.reshape(form.K, form.nj, 3)[:, :, 0], atol=1e-12)


@pytest.mark.slow
def test_rate_bounds_and_coupling(paper_problem, paper_keyframes):
    sol = build(paper_problem, OcpOptions(max_velocity_deg_s=400.0)).solve(paper_keyframes)
    f = sol.fingers["index"]
    t = np.linspace(0, 0.96, 4001)
    v = np.degrees(f.form.sample(f.z, t, 1)) / sp.TIME_SCALE_S
    assert np.abs(v).max() <= 400.0 + 1e-6
    sol = build(paper_problem, OcpOptions(couple_dip_pip=2 / 3)).solve(paper_keyframes)
    q = sol.q_rad("index", t)
    np.testing.assert_allclose(q[:, 3], 2 / 3 * q[:, 2], atol=1e-12)


@pytest.mark.slow
def test_impossible_rate_bound_names_the_bound(paper_problem, paper_keyframes):
    with pytest.raises(SolverError, match="max_velocity_deg_s = 50 cannot be met: index"):
        build(paper_problem, OcpOptions(max_velocity_deg_s=50.0)).solve(paper_keyframes)


def test_tracking_goes_to_ipopt(paper_problem, paper_keyframes):
    traj = methods.solve(paper_problem, paper_keyframes, "ocp", options={"w_track": 1.0})
    assert traj.result.details["solvers"] == {"index": "ipopt"}
    assert traj.result.keyframe_error_mm <= 1e-6


def test_bad_ocp_option(paper_problem, paper_keyframes):
    with pytest.raises(InputError, match="does not take it"):
        methods.solve(paper_problem, paper_keyframes, "ocp", options={"w_smooth": 1.0})
    with pytest.raises(InputError, match="must be >= 0"):
        methods.solve(paper_problem, paper_keyframes, "ocp", options={"w_jerk": -1.0})


@pytest.mark.slow
def test_keyframe_modes_trade_off(paper_problem, paper_keyframes):
    """joint pins the glove's angles; both stays within a hair of them; tip is free to move
    along the redundant family (smoothness decides), all with exact fingertips."""
    fg = paper_problem.hand["index"]
    measured = paper_keyframes["index"].angles_rad(fg.fixed_deg)
    dev = {}
    for mode in ("joint", "both", "tip"):
        sol = build(paper_problem, OcpOptions(keyframe_mode=mode, w_reg=0.0)).solve(paper_keyframes)
        q_key = sol.q_rad("index", paper_keyframes["index"].time_s)
        assert np.max(np.linalg.norm(fg.tip(q_key) - fg.tip(measured), axis=1)) <= 1e-6
        dev[mode] = float(np.degrees(np.abs(q_key - measured)).max())
    assert dev["joint"] <= 1e-9
    assert dev["both"] < 0.05
    assert dev["tip"] > dev["both"]
    assert angle_weight(active_terms(OcpOptions(keyframe_mode="tip"))) == 0.0


def test_pchip_slopes_are_scipys():
    """The regulariser's reference: scipy's PCHIP slopes at the knots, flat pieces, sign
    changes and two-knot clips included."""
    from scipy.interpolate import PchipInterpolator

    from ocp_hand.ocp.formulation import pchip_slopes

    rng = np.random.default_rng(11)
    for _ in range(500):
        k = int(rng.integers(2, 15))
        x = np.cumsum(rng.uniform(0.01, 1.0, k))
        y = rng.normal(size=(k, 3))
        if rng.random() < 0.3:
            y[rng.integers(0, k, 3)] = y[0]
        if rng.random() < 0.3:
            y = np.round(y, 1)
        ref = PchipInterpolator(x, y, axis=0).derivative()(x)
        np.testing.assert_allclose(pchip_slopes(x, y), ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("couple", [None, 2 / 3])
def test_formulation_fingertip_jacobians_are_the_casadi_expression(paper_problem, couple):
    """The fingertip rows' closed form (free joints, fixed cmc, dip = k pip) against the
    CasADi expression's mapped function, at random knots."""
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(300):
        kf, opts = random_grasp(rng, paper_problem, modes=("both",))
        if opts.couple_dip_pip != couple or checked == 10:
            continue
        fg = paper_problem.hand["index"]
        static = FingerStatic.of(fg, opts)
        form = FingerFormulation(fg, condition(fg, kf, static.couple, static.free), opts, static)
        if not form.tip_keys.size:
            continue
        z = form.cold_start() + rng.normal(0.0, 0.05, form.n)
        tips, jac = form.tips_and_jacobians(z)
        qk = z.reshape(form.K, form.nj, 3)[form.tip_keys, :, 0]
        ref_t, ref_j, _ = form._tipjac(qk.T, np.zeros((2, qk.shape[0])))
        np.testing.assert_allclose(tips, np.asarray(ref_t).T, rtol=0, atol=1e-10)
        ref_j = np.asarray(ref_j).T.reshape(-1, form.nj, 2).transpose(0, 2, 1)
        np.testing.assert_allclose(jac, ref_j, rtol=0, atol=1e-10)
        checked += 1
    assert checked == 10


@pytest.mark.slow
def test_an_ipopt_round_that_cannot_finish_keeps_a_certified_iterate():
    """The five-finger grasp with glove noise (the ``ocp_full_hand`` bench's first set, its
    times stretched by 1e-6), ``exact_touches`` off, IPOPT alone: the exchange's 13th round
    ends in ``Restoration_Failed`` on the middle finger, at an iterate that breaks no bound
    by more than 4.5e-12 rad while the round before still broke one by 2.8e-11. That iterate
    is kept because it is feasible and costs no more than the round before's answer (a lower
    bound: fewer rows); the answer agrees with the fast solver's."""
    from ocp_hand.ocp import ipopt

    problem = load_problem(FULL_HAND)
    problem = replace(problem, fps=120.0, ocp=replace(problem.ocp, exact_touches=False))
    rng = np.random.default_rng(0)
    noisy = glove_noise(read_keyframes(problem.keyframes_path), problem.hand, rng)
    kf = KeyFrames(
        {n: replace(f, time_s=f.time_s * (1.0 + 1e-6)) for n, f in noisy.fingers.items()},
        noisy.source,
    )
    sol = build(problem, replace(problem.ocp, solver="ipopt")).solve(kf)
    fast = build(problem, replace(problem.ocp, solver="fast", kernel="numpy")).solve(kf)
    assert sol.keyframe_error_mm <= 1e-6
    assert dense_violation_deg(problem, sol, kf) <= 1e-9
    t = np.linspace(kf.span_s[0], kf.span_s[1], 400)
    gap = max(np.abs(sol.sample(f, t) - fast.sample(f, t)).max() for f in problem.hand.names)
    assert gap <= 1e-5, gap
    # the certificate itself: an iterate off the key frames is not kept
    form = sol.fingers["middle"].form
    z = sol.fingers["middle"].z
    assert ipopt._certified(form, z, z)
    broken = z.copy()
    broken[0] += 0.1  # a knot off its key frame
    assert not ipopt._certified(form, broken, z)


def test_ipopt_takes_one_finger_at_a_time_on_threads(monkeypatch):
    """IPOPT's linear solver (MUMPS) is not thread-safe: with the fingers on two threads
    the IPOPT solves take turns (``ocp_hand._casadi.IPOPT_LOCK``), and give the answers of
    one thread."""
    import itertools
    import threading

    from ocp_hand.ocp import ipopt

    problem = load_problem(FULL_HAND)
    kf = read_keyframes(problem.keyframes_path)
    one = build(problem, replace(problem.ocp, solver="ipopt")).solve(kf)
    spans: list[tuple[float, float, int]] = []
    inner = ipopt._solve_finger

    def timed(*args, **kwargs):
        import time

        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            spans.append((t0, time.perf_counter(), threading.get_ident()))

    monkeypatch.setattr(ipopt, "_solve_finger", timed)
    two = build(problem, replace(problem.ocp, solver="ipopt", threads=2)).solve(kf)
    assert len({s[2] for s in spans}) == 2  # both threads solved fingers
    spans.sort()
    assert all(a[1] <= b[0] for a, b in itertools.pairwise(spans))  # never at once
    t = np.linspace(kf["index"].time_s[0], kf["index"].time_s[-1], 50)
    for name in problem.hand.names:
        np.testing.assert_array_equal(one.sample(name, t), two.sample(name, t))
