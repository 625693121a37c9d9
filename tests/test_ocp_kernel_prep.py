"""The compiled kernel's per-solve preparation (:func:`ocp_hand.ocp.kernel.solve_glove`) against
the numpy code it mirrors: conditioning, PCHIP slopes (and scipy's), the objective's
linear term, and the warm start of re-solves and sliding windows."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import FULL_HAND, PROBLEMS
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import PchipInterpolator
from scipy.optimize import linprog

from ocp_hand.keyframes import FingerKeyFrames, KeyFrames, read_keyframes
from ocp_hand.model import tips_and_jacobians
from ocp_hand.ocp import build, compiled
from ocp_hand.ocp.conditioning import condition, held_keyframes
from ocp_hand.ocp.formulation import FingerFormulation, FingerStatic, pchip_slopes
from ocp_hand.ocp.start import start_point
from ocp_hand.ocp.tolerances import SINGULAR_RATIO
from ocp_hand.problem import load_problem
from ocp_hand.synth import glove_noise, random_grasp


def _prep():
    from ocp_hand.ocp import kernel

    return kernel


@settings(max_examples=200, deadline=None)
@given(
    k=st.integers(2, 14),
    seed=st.integers(0, 2**32 - 1),
    flat=st.booleans(),
    rounded=st.booleans(),
)
def test_compiled_pchip_slopes_are_numpys_and_scipys(k, seed, flat, rounded):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.01, 1.0, k))
    y = rng.normal(size=(k, 3))
    if flat:
        y[rng.integers(0, k, 3)] = y[0]
    if rounded:
        y = np.round(y, 1)
    out = np.empty_like(y)
    _prep().pchip_slopes(x, y, out)
    np.testing.assert_allclose(out, pchip_slopes(x, y), rtol=1e-13, atol=1e-13)
    ref = PchipInterpolator(x, y, axis=0).derivative()(x)
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.slow
def test_compiled_conditioning_and_linear_term_are_numpys(paper_problem, seed):
    """Fingertips, pinned key frames, slopes, linear term and constant: as the numpy
    formulation computes them, on random grasps (stretched, pinned key frames included, and
    key frames held in place by two bounds)."""
    rng = np.random.default_rng(seed)
    prep = _prep()
    fg = paper_problem.hand["index"]
    held = 0
    for _ in range(30):
        kf, opts = random_grasp(rng, paper_problem, modes=("both",))
        opts = replace(opts, couple_dip_pip=None)
        static = FingerStatic.of(fg, opts)
        keys = condition(fg, kf, static.couple, static.free)
        form = FingerFormulation(fg, keys, opts, static)
        q = kf["index"].angles_rad(fg.fixed_deg)
        tips, pinned = np.empty((len(q), 2)), np.empty(len(q), dtype=bool)
        prep.condition_keys(
            q, static.lengths, static.free_index, SINGULAR_RATIO, static.lo, static.hi, tips, pinned
        )
        np.testing.assert_allclose(tips, keys.tip_mm, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(pinned, keys.pinned)
        jac = tips_and_jacobians(q, fg.lengths_mm)[1]
        held += int(held_keyframes(fg, q, jac, None, static.free).sum())
        shape = compiled.ShapeCache().get(form.nj, form.terms, form.shape_key)
        assert shape is not None
        slopes = np.empty_like(form.q_glove)
        prep.pchip_slopes(form.ts, np.ascontiguousarray(form.q_glove), slopes)
        g = np.empty(form.n)
        c = prep.linear_term(form.q_glove, slopes, shape.cross_band, shape.gram_band, g)
        np.testing.assert_allclose(slopes, form.slopes, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(g, form.g, rtol=1e-12, atol=1e-12 * np.abs(form.g).max())
        assert c == pytest.approx(form.c, rel=1e-12)
    assert held > 0  # the held branch ran


def _held_by_lp(jac: np.ndarray, side: np.ndarray) -> bool:
    """Whether no direction ``d`` (|d_j| <= 1) keeps the fingertip (``jac d = 0``) and moves
    no joint on a bound outward (``side_j d_j <= 0``): scipy's LP, each joint's direction
    maximised and minimised."""
    nj = jac.shape[1]
    a_ub = np.diag(side.astype(float))[side != 0]
    for j in range(nj):
        for sense in (1.0, -1.0):
            c = np.zeros(nj)
            c[j] = -sense
            r = linprog(
                c,
                A_ub=a_ub if a_ub.size else None,
                b_ub=np.zeros(len(a_ub)) if a_ub.size else None,
                A_eq=jac,
                b_eq=np.zeros(2),
                bounds=[(-1, 1)] * nj,
                method="highs",
            )
            assert r.status == 0
            if -r.fun > 1e-7:
                return False
    return True


@pytest.mark.parametrize("couple", [None, 2 / 3])
@pytest.mark.slow
def test_held_key_frames_are_the_ones_no_direction_leaves(paper_problem, couple):
    """A key frame is held (pinned by the conditioning) exactly when it has angles on bounds
    and no direction keeps its fingertip and moves no joint on a bound outward: against
    scipy's LP on random regular poses with one, two or three angles on bounds; the
    compiled conditioning pins the same key frames as numpy's."""
    fg = paper_problem.hand["index"]
    opts = replace(paper_problem.ocp, couple_dip_pip=couple)
    static = FingerStatic.of(fg, opts)
    free = list(static.free)
    lo, hi = static.lo, static.hi
    rng = np.random.default_rng(7)
    q = np.zeros((300, 4))
    q[:, 0] = np.radians(45.0)
    q[:, free] = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo), (300, len(free)))
    on = rng.random((300, len(free))) < 0.5
    q[:, free] = np.where(on, np.where(rng.random((300, len(free))) < 0.5, lo, hi), q[:, free])
    if couple is not None:
        q[:, 3] = couple * q[:, 2]
    jac = tips_and_jacobians(q, fg.lengths_mm)[1]
    got = held_keyframes(fg, q, jac, static.couple, static.free)
    jf = jac.copy()
    if couple is not None:
        jf[:, :, 2] += couple * jf[:, :, 3]
    jf = jf[:, :, free]
    side = np.where(on, np.where(np.isclose(q[:, free], hi), 1, -1), 0)
    sv = np.linalg.svd(jf, compute_uv=False)
    regular = sv[:, -1] >= SINGULAR_RATIO * sv[:, 0]  # degenerate ones are pinned anyway
    want = np.array([side[k].any() and _held_by_lp(jf[k], side[k]) for k in range(300)])
    np.testing.assert_array_equal(got[regular], want[regular])
    assert 0 < got[regular].sum() < regular.sum()
    t = np.arange(300) * 0.08
    keys = condition(
        fg,
        KeyFrames({"index": FingerKeyFrames("index", t, np.degrees(q))}),
        static.couple,
        static.free,
    )
    assert not (got & ~keys.pinned).any()  # the conditioning pins every held key frame
    if couple is None:
        tips, pinned = np.empty((300, 2)), np.empty(300, dtype=bool)
        _prep().condition_keys(
            q, static.lengths, static.free_index, SINGULAR_RATIO, lo, hi, tips, pinned
        )
        np.testing.assert_array_equal(pinned, keys.pinned)


def _check_start(prep, solver, keyframes, before) -> int:
    """The kernel's warm start against ``_start`` for every finger; rows carried."""
    carried = 0
    for name in solver.problem.hand.names:
        fg = solver.problem.hand[name]
        static = FingerStatic.of(fg, solver.options)
        p = before.fingers[name]
        form = FingerFormulation(
            fg, condition(fg, keyframes, static.couple, static.free), solver.options, static
        )
        z_ref, rows_ref = start_point(form, p)
        z = form.cold_start()
        lo, hi = static.limit_table[0]
        w_int, w_tau = prep.warm_start(
            z,
            form.keys.time_s,
            np.clip(form.q_glove, lo, hi),
            form.pinned,
            lo,
            hi,
            p.form.keys.time_s,
            p.z,
            np.clip(p.form.q_glove, lo, hi),
            np.ascontiguousarray(p.working.key[:, :4], dtype=np.int64),
            p.working.tau.astype(float),
        )
        np.testing.assert_array_equal(z, z_ref)
        np.testing.assert_array_equal(w_int, rows_ref.key[:, :4])
        np.testing.assert_array_equal(w_tau, rows_ref.tau)
        carried += len(rows_ref)
    return carried


@pytest.mark.slow
def test_compiled_warm_start_is_numpys():
    """Re-solves (same times) and a sliding window (shifted knots, rows carried and
    dropped): the kernel's start point and working set are
    :func:`ocp_hand.ocp.start.start_point`'s."""
    prep = _prep()
    problem = load_problem(FULL_HAND)
    kf = read_keyframes(problem.keyframes_path)
    rng = np.random.default_rng(7)
    solver = build(problem, replace(problem.ocp, kernel="numba"))
    prev = solver.solve(kf)
    carried = 0
    for _ in range(5):  # re-solves
        noisy = glove_noise(kf, problem.hand, rng)
        carried += _check_start(prep, solver, noisy, prev)
        prev = solver.solve(noisy, warm_start=prev)
    window = solver.window(6)
    pushes = 0
    for c in range(3):  # a stream: the grasp, back and forth, through a window of six
        s = glove_noise(kf, problem.hand, rng)
        n = len(kf["index"])
        for k in range(n):
            kk = k if c % 2 == 0 else n - 1 - k
            t = 1.2 * c + float(kf["index"].time_s[k])
            window.push(t, {f: s[f].angles_deg[kk] for f in problem.hand.names}, solve=False)
            if window.solution is not None:
                carried += _check_start(prep, solver, window.keyframes, window.solution)
                pushes += 1
            if len(window.keyframes["index"]) >= 2:
                window.solution = solver.solve(window.keyframes, warm_start=window.solution)
    assert pushes > 20 and carried > 0


@pytest.mark.slow
def test_kernel_conditions_fingertip_key_frames_in_python(paper_problem):
    """Key frames given as fingertips (and coupled fingers) are conditioned in Python and
    then solved by the kernel: the same answer as the numpy path."""
    fg = paper_problem.hand["index"]
    t = np.arange(6) * 0.08
    q = np.radians(
        np.column_stack(
            [np.full(6, 45.0), np.linspace(5, 60, 6), np.linspace(5, 70, 6), np.linspace(5, 50, 6)]
        )
    )
    kf = KeyFrames({"index": FingerKeyFrames("index", t, tip_mm=fg.tip(q))})
    a = build(paper_problem, replace(paper_problem.ocp, kernel="numba")).solve(kf)
    b = build(paper_problem, replace(paper_problem.ocp, kernel="numpy")).solve(kf)
    assert a.fingers["index"].kernel == "numba"
    # the objective is nearly zero here, below its constant (7.7e4) by nine digits: it
    # agrees to the round-off of that cancellation
    c = b.fingers["index"].form.c
    assert abs(a.objective - b.objective) <= 1e-8 * abs(b.objective) + 1e-15 * abs(c)
    tt = np.linspace(0, t[-1], 300)
    np.testing.assert_allclose(a.sample("index", tt), b.sample("index", tt), atol=1e-6)


def _true_extreme(c: np.ndarray, side: int) -> float:
    """The largest ``side * p`` on [0, 1] of the polynomial ``c`` (low to high): at the ends
    and at the real roots of ``p'`` inside (numpy's companion-matrix roots)."""
    dc = np.polynomial.polynomial.polyder(c)
    r = np.polynomial.polynomial.polyroots(dc) if np.any(dc) else np.zeros(0)
    r = r.real[(np.abs(r.imag) <= 1e-9) & (r.real >= 0.0) & (r.real <= 1.0)]
    at = np.concatenate([[0.0, 1.0], r])
    return float((side * np.polynomial.polynomial.polyval(at, c)).max())


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    roots=st.lists(st.floats(-0.2, 1.2), min_size=2, max_size=2),
    simple=st.floats(-2.0, 3.0),
    scale=st.floats(1e-3, 10.0),
    tilt=st.floats(-1e-9, 1e-9),
    side=st.sampled_from([1, -1]),
)
@pytest.mark.slow
def test_worst_point_of_a_segment_is_the_true_extreme(roots, simple, scale, tilt, side):
    """The search for a segment's worst point (numpy's and the compiled twin) finds the true
    extreme of a quintic to round-off, also for the shapes that hug a bound: two double
    roots (a touch of the bound and a dip just past it, as next to a pinned knot), a
    simple one, a tilt of 1e-9. Oracle: the roots of the derivative (numpy's
    ``polyroots``)."""
    from ocp_hand.ocp.formulation import _GRID, _extremes

    r1, r2 = roots
    c = scale * np.polynomial.polynomial.polyfromroots([r1, r1, r2, r2, simple])
    c[1] += tilt
    want = _true_extreme(c, side)
    tol = 1e-12 * max(1.0, float(np.abs(c).sum()))
    _, val = _extremes(c[None], side, _GRID)
    assert side * val[0] >= want - tol
    bern = _prep().bernstein_tables()
    for floor in (-np.inf, want - 1e-6 * abs(want) - tol):  # every cell; the ones past it
        _, val_k = _prep()._worst_point(np.ascontiguousarray(c), 5, side, floor, bern)
        assert side * val_k >= want - tol


def test_worst_point_finds_the_dip_next_to_a_pinned_knot():
    """The segment of a random grasp (block 0, grasp 42) where five Newton steps a start
    missed a dip of 6.9e-11 rad below the bound, 0.014 of a segment past a pinned knot."""
    from ocp_hand.ocp.formulation import _GRID, _extremes

    c = np.array(
        [-1.73e-18, 6.71e-18, 1.25726991e-05, -1.89172691e-03, 6.95079660e-02, -2.38210329e-02]
    )
    want = -_true_extreme(c, -1)
    assert want < -6e-11
    tau, val = _extremes(c[None], -1, _GRID)
    assert val[0] == pytest.approx(want, rel=1e-6) and 0.013 < tau[0] < 0.015
    _, val_k = _prep()._worst_point(c, 5, -1, 0.0, _prep().bernstein_tables())
    assert val_k == pytest.approx(want, rel=1e-6)


@pytest.mark.parametrize("finger", ["thumb", "index", "ring"])
@pytest.mark.slow
def test_compiled_3d_conditioning_is_pythons(finger):
    """The kernel's conditioning of a 3D finger's glove angles (fingertips in the equality's
    coordinates, pinned key frames) as :func:`~ocp_hand.ocp.conditioning.condition` makes
    them, on random 3D grasps with key frames on their bounds (the ring with its palm arch:
    five free joints, whose held test is the LP's when enough angles sit on bounds, and the
    kernel then is not asked)."""
    from ocp_hand.ocp.compiled import _finger_args, conditioned_in_kernel
    from ocp_hand.ocp.kernel.args import FingerArgs
    from ocp_hand.synth import random_grasp_3d

    problem = load_problem(PROBLEMS / "full_hand_3d_power_grasp.toml")
    fg = problem.hand[finger]
    prep = _prep()
    rng = np.random.default_rng(11)
    checked = pinned_seen = 0
    for _ in range(40):
        kf, opts = random_grasp_3d(rng, problem, finger, modes=("both",))
        opts = replace(opts, couple_dip_pip=None)
        static = FingerStatic.of(fg, opts)
        if not conditioned_in_kernel(fg, kf[finger], static):
            continue
        keys = condition(fg, kf, static.couple, static.free)
        q = kf[finger].angles_rad(fg.fixed_deg)
        tips = np.empty((len(q), fg.task_dim))
        pinned = np.empty(len(q), dtype=bool)
        args = FingerArgs(*_finger_args(static)[0])
        prep.condition_keys_3d(q, args, SINGULAR_RATIO, static.lo, static.hi, tips, pinned)
        np.testing.assert_allclose(tips, fg.task_targets(keys.tip_mm), rtol=0, atol=1e-10)
        np.testing.assert_array_equal(pinned, keys.pinned)
        checked += 1
        pinned_seen += int(pinned.sum())
    assert checked >= 20 and pinned_seen > 0


@settings(max_examples=300, deadline=None)
@given(
    d=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
    rank=st.integers(0, 3),
    repeated=st.booleans(),
    scale=st.floats(1e-6, 1e6),
)
def test_jacobis_extreme_eigenvalues_are_lapacks(d, seed, rank, repeated, scale):
    """The conditioning's smallest and largest eigenvalue of ``J J'`` (D <= 3) by Jacobi
    rotations (:func:`~ocp_hand.ocp.kernel.linalg.sym_extremes`) against LAPACK's, to a
    few units in the last place of the largest; on Gram matrices of every rank, with
    repeated eigenvalues (where a closed form loses digits) and of any scale."""
    from ocp_hand.ocp.kernel.linalg import sym_extremes

    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(d, d)))
    w = scale * rng.uniform(0.1, 1.0, d)
    if repeated:
        w[:] = w[0]
    w[: max(0, d - rank)] = 0.0
    g = (q * w) @ q.T
    g = 0.5 * (g + g.T)
    ref = np.linalg.eigvalsh(g)
    lo, hi = sym_extremes(g.copy(), d)
    tol = 8 * np.finfo(float).eps * max(abs(ref).max(), 1e-300)
    assert abs(lo - ref[0]) <= tol
    assert abs(hi - ref[-1]) <= tol
