"""The fast solver's compiled kernel (numba) against its numpy path and IPOPT: the same
answers on the shipped problems and random grasps, warm equals cold, the sliding window,
the ``kernel`` option, and the kernel run uncompiled equals the compiled one."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import FULL_HAND, PAPER, ROOT
from helpers import assert_same, dense_violation_deg

from ocp_hand.errors import OcpHandWarning, SolverError
from ocp_hand.keyframes import FingerKeyFrames, KeyFrames, read_keyframes, write_keyframes
from ocp_hand.ocp import build, compiled, windows
from ocp_hand.ocp import spline as sp
from ocp_hand.problem import load_problem
from ocp_hand.synth import glove_noise, grasp_stream, random_grasp

NUMBA = {"kernel": "numba"}
NUMPY = {"kernel": "numpy"}


def _pair(problem, keyframes, opts):
    """The same solve by the compiled kernel and by the numpy path."""
    a = build(problem, replace(opts, **NUMBA)).solve(keyframes)
    b = build(problem, replace(opts, **NUMPY)).solve(keyframes)
    return a, b


def _max_deg(a, b, problem, keyframes) -> float:
    worst = 0.0
    for name in problem.hand.names:
        t = np.linspace(keyframes[name].time_s[0], keyframes[name].time_s[-1], 400)
        worst = max(worst, float(np.abs(a.sample(name, t) - b.sample(name, t)).max()))
    return worst


def _assert_kernel_is_numpy(problem, keyframes, opts):
    """The kernel answers (no fallback, key frames and bounds held) as the numpy path does
    (objective 1e-8 relative, angles 1e-6 deg)."""
    a, b = _pair(problem, keyframes, opts)
    assert all(f.kernel == "numba" for f in a.fingers.values())
    assert all(f.kernel == "numpy" for f in b.fingers.values())
    assert a.fallbacks == 0 and a.keyframe_error_mm <= 1e-6
    assert dense_violation_deg(problem, a, keyframes) <= 1e-9
    assert abs(a.objective - b.objective) <= 1e-8 * abs(b.objective)
    assert _max_deg(a, b, problem, keyframes) <= 1e-6
    return a


@pytest.mark.parametrize("problem_path", [PAPER, FULL_HAND])
@pytest.mark.slow
def test_kernel_equals_numpy_and_ipopt_on_the_shipped_problems(problem_path):
    problem = load_problem(problem_path)
    keyframes = read_keyframes(problem.keyframes_path)
    a = _assert_kernel_is_numpy(problem, keyframes, problem.ocp)
    assert assert_same(problem, keyframes, a, replace(problem.ocp, **NUMBA))  # False: IPOPT failed


@pytest.mark.parametrize("block", range(4))
@pytest.mark.slow
def test_kernel_equals_numpy_on_random_grasps(paper_problem, block):
    """200 random grasps in mode ``both`` (4 blocks of 50: active bounds, pinned key frames,
    coupling, rate bounds): the kernel answers, and as the numpy path does."""
    rng = np.random.default_rng(2000 + block)
    kernel_failed = compared = 0
    for _ in range(50):
        kf, opts = random_grasp(rng, paper_problem, modes=("both",))
        a = build(paper_problem, replace(opts, **NUMBA)).solve(kf)
        assert a.keyframe_error_mm <= 1e-6
        assert dense_violation_deg(paper_problem, a, kf) <= 1e-9
        if a.fallbacks:
            kernel_failed += 1
            continue
        try:
            b = build(paper_problem, replace(opts, **NUMPY, solver="fast")).solve(kf)
        except SolverError:  # the numpy path fails where the kernel did not: nothing to compare
            continue
        # a knot touching its bound makes the bound points cluster; the two paths then
        # stop at different point sets: measured up to 1.5e-6 relative on 1 of 200
        assert abs(a.objective - b.objective) <= 2e-6 * abs(b.objective)
        assert _max_deg(a, b, paper_problem, kf) <= 1e-4
        compared += 1
    assert kernel_failed <= 1
    assert compared >= 45


@pytest.mark.slow
def test_kernel_warm_equals_cold_and_the_window(paper_problem, paper_keyframes):
    solver = build(paper_problem, replace(paper_problem.ocp, **NUMBA))
    first = solver.solve(paper_keyframes)
    changed = glove_noise(paper_keyframes, paper_problem.hand, np.random.default_rng(3))
    warm = solver.solve(changed, warm_start=first)
    cold = build(paper_problem, replace(paper_problem.ocp, **NUMPY)).solve(changed)
    assert warm.fingers["index"].kernel == "numba"
    t = np.linspace(0, 0.96, 500)
    np.testing.assert_allclose(warm.sample("index", t), cold.sample("index", t), atol=1e-6)
    assert abs(warm.objective - cold.objective) <= 1e-8 * abs(cold.objective)
    win = solver.window(6)
    kf = paper_keyframes["index"]
    for k in range(len(kf)):
        sol = win.push(float(kf.time_s[k]), {"index": kf.angles_deg[k]})
        if sol is None:
            continue
        ref = build(paper_problem, replace(paper_problem.ocp, **NUMPY)).solve(win.keyframes)
        tw = np.linspace(win.keyframes["index"].time_s[0], win.keyframes["index"].time_s[-1], 200)
        np.testing.assert_allclose(sol.sample("index", tw), ref.sample("index", tw), atol=1e-6)
        # two key frames: H is too ill-conditioned for the kernel, the numpy path answers
        assert sol.fingers["index"].kernel == ("numba" if k >= 2 else "numpy")


@pytest.mark.slow
def test_kernel_option(paper_problem, paper_keyframes, monkeypatch):
    """``auto``: numpy on a solver object's first solve unless the process has loaded
    numba (one-shot commands do not import it), the kernel from the second; ``numpy``
    never; ``numba`` without numba: an error."""
    import sys

    auto = build(paper_problem)
    pytest.importorskip("numba")  # the process has loaded numba
    assert auto.solve(paper_keyframes).fingers["index"].kernel == "numba"
    with monkeypatch.context() as m:
        m.delitem(sys.modules, "numba")
        assert build(paper_problem).solve(paper_keyframes).fingers["index"].kernel == "numpy"
    second = auto.solve(paper_keyframes)
    assert second.fingers["index"].kernel == "numba"
    assert second.result.extra["compiled_kernel"] == 1
    assert "fast (numba)" in second.result.message
    only = build(paper_problem, replace(paper_problem.ocp, **NUMPY))
    for _ in range(2):
        assert only.solve(paper_keyframes).fingers["index"].kernel == "numpy"
    tip = build(paper_problem, replace(paper_problem.ocp, keyframe_mode="tip", **NUMBA))
    assert tip.solve(paper_keyframes).fingers["index"].kernel == "numpy"  # not its mode


UNCOMPILED = """
import json, sys
from dataclasses import replace
from ocp_hand.keyframes import FingerKeyFrames, KeyFrames, read_keyframes, write_keyframes
from ocp_hand.ocp import build
from ocp_hand.problem import load_problem
from ocp_hand.ocp import kernel
if sys.argv[2] == "stagewise":
    kernel.MAX_KNOTS = 1
p = load_problem(sys.argv[1])
s = build(p, replace(p.ocp, kernel="numba")).solve(read_keyframes(p.keyframes_path))
f = s.fingers["index"]
print(json.dumps({"kernel": f.kernel, "z": f.z.tolist(), "objective": f.objective}))
"""


@pytest.mark.parametrize("view", ["multiplier", "stagewise"])
@pytest.mark.slow
def test_kernel_uncompiled_equals_compiled(view):
    """The kernel's Python source, run by the interpreter (NUMBA_DISABLE_JIT), gives the
    compiled kernel's answer, in both views: what numba compiles is what the source says."""
    out = {}
    for disable in ("0", "1"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": disable}
        run = subprocess.run(
            [sys.executable, "-c", UNCOMPILED, str(PAPER), view],
            capture_output=True,
            text=True,
            env=env,
            check=True,
            timeout=600,
        )
        out[disable] = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["0"]["kernel"] == out["1"]["kernel"] == "numba"
    np.testing.assert_allclose(out["0"]["z"], out["1"]["z"], rtol=0, atol=1e-12)
    assert abs(out["0"]["objective"] - out["1"]["objective"]) <= 1e-12 * abs(out["1"]["objective"])


ONE_SHOT = """
import sys
from ocp_hand.cli import main
assert main(["solve", *sys.argv[1:]]) == 0
print("numba" in sys.modules, "ocp_hand.ocp.kernel" in sys.modules)
"""


def test_a_one_shot_solve_does_not_import_numba(tmp_path):
    """The CLI's whole-process time: a single ``solve`` runs the numpy path and never
    imports numba (0.35 s here), so the compiled kernel costs it nothing."""
    run = subprocess.run(
        [sys.executable, "-c", ONE_SHOT, str(PAPER), "-o", str(tmp_path / "out.csv")],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    assert run.stdout.splitlines()[-1].split() == ["False", "False"]


@pytest.mark.slow
def test_a_one_shot_solve_of_a_long_clip_runs_the_kernel(tmp_path):
    """Past 256 key frames a finger the kernel saves far more than numba's import: a
    single ``solve`` of a 30 s stream runs it (in windows) from its first solve."""
    problem = load_problem(FULL_HAND)
    write_keyframes(_grasp_stream(problem, 30.0, 7), tmp_path / "long.csv")
    out = tmp_path / "out.json"
    args = [str(FULL_HAND), "--keyframes", str(tmp_path / "long.csv"), "-o", str(out)]
    run = subprocess.run(
        [sys.executable, "-c", ONE_SHOT, *args],
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
    )
    assert run.stdout.splitlines()[-1].split() == ["True", "True"]
    message = json.loads(out.read_text())["result"]["solver"]["message"]
    assert message.count("(numba)") == 5 and message.count("in 6 windows") == 5


def _stagewise(monkeypatch) -> None:
    from ocp_hand.ocp import kernel

    monkeypatch.setattr(kernel, "MAX_KNOTS", 1)  # every clip in the stagewise view


@pytest.mark.parametrize("block", range(2))
@pytest.mark.slow
def test_the_stagewise_view_equals_the_multiplier_view_and_numpy(paper_problem, block, monkeypatch):
    """100 random grasps (active bounds, pinned key frames, coupling, rate bounds) in the
    kernel's stagewise view (the long clips' path): the multiplier view's answer and the
    numpy path's."""
    rng = np.random.default_rng(4000 + block)
    grasps = [random_grasp(rng, paper_problem, modes=("both",)) for _ in range(50)]
    dense = [build(paper_problem, replace(o, **NUMBA)).solve(kf) for kf, o in grasps]
    _stagewise(monkeypatch)
    compared = 0
    for (kf, opts), a in zip(grasps, dense, strict=True):
        b = build(paper_problem, replace(opts, **NUMBA)).solve(kf)
        assert b.keyframe_error_mm <= 1e-6
        assert dense_violation_deg(paper_problem, b, kf) <= 1e-9
        if a.fallbacks or b.fallbacks:
            continue
        assert b.fingers["index"].kernel == "numba"
        # never worse; where a knot touches its bound the points cluster and the views
        # can stop at different point sets (seen: the multiplier view 6.4e-6 above the
        # stagewise one, which IPOPT confirmed), else the same answer
        assert b.objective - a.objective <= 2e-6 * abs(a.objective)
        if abs(a.objective - b.objective) <= 1e-8 * abs(a.objective):
            assert _max_deg(a, b, paper_problem, kf) <= 1e-4
            compared += 1
    assert compared >= 40


@pytest.mark.slow
def test_a_long_clip_is_solved_stagewise_as_the_numpy_path_solves_it():
    """Five fingers, 120 key frames each (the power grasp closed and opened ten times, with
    glove noise): the kernel's stagewise view answers, as the numpy path does."""
    problem = load_problem(FULL_HAND)
    kf = read_keyframes(problem.keyframes_path)
    rng = np.random.default_rng(9)
    n = len(kf["index"])
    fingers = {}
    for name in problem.hand.names:
        blocks = []
        for c in range(10):
            a = glove_noise(kf, problem.hand, rng)[name].angles_deg
            blocks.append(a if c % 2 == 0 else a[::-1])
        angles = np.vstack(blocks)
        fingers[name] = FingerKeyFrames(name, np.arange(angles.shape[0]) * 0.08, angles)
    long = KeyFrames(fingers, "ten grasps")
    assert len(long["index"]) == 10 * n > 100
    _assert_kernel_is_numpy(problem, long, problem.ocp)


@pytest.mark.slow
def test_the_longest_cyberglove_repetition_stagewise(cyberglove_dir):
    """Four fingers of the longest recorded repetition (150 key frames a finger): the
    kernel's stagewise view answers as the numpy path does."""
    from ocp_hand.sources.cyberglove import load_repetitions

    problem = load_problem(ROOT / "problems" / "cyberglove_reach_to_grasp.toml")
    rep = max(load_repetitions(cyberglove_dir), key=lambda r: r.time_s[-1] - r.time_s[0])
    kf = rep.keyframes(0.08, problem.hand.names, cmc_deg=problem.hand.fingers[0].cmc_deg)
    assert len(kf["index"]) > 100
    _assert_kernel_is_numpy(problem, kf, problem.ocp)


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
@pytest.mark.slow
def test_sampling_the_hand_at_once_equals_each_finger(paper_problem, kernel):
    """``sample_hand`` and ``sample`` (the compiled sampler for the kernel's solutions, the
    shared knot basis for the numpy path's) give each finger's numpy ``q_rad``, coupling,
    fixed joints and times outside the key frames included, on the shipped hand and 30
    random grasps."""
    full = load_problem(FULL_HAND)
    cases = [(full, read_keyframes(full.keyframes_path), full.ocp)]
    rng = np.random.default_rng(77)
    cases += [
        (paper_problem, *random_grasp(rng, paper_problem, modes=("both",))) for _ in range(30)
    ]
    coupled = 0
    for problem, kf, opts in cases:
        sol = build(problem, replace(opts, kernel=kernel)).solve(kf)
        coupled += opts.couple_dip_pip is not None
        name = problem.hand.names[0]
        t = np.linspace(kf[name].time_s[0] - 0.2, kf[name].time_s[-1] + 0.2, 97)
        hand = sol.sample_hand(t)
        assert set(hand) == set(problem.hand.names)
        for f in problem.hand.names:
            if not sol.fingers[f].fallback:
                assert sol.fingers[f].kernel == kernel
            np.testing.assert_allclose(hand[f], sol.sample(f, t), rtol=0, atol=1e-11)
            # and the numpy sampler, the reference for both
            ref = np.degrees(sol.fingers[f].q_rad(t))
            np.testing.assert_allclose(hand[f], ref, rtol=0, atol=1e-11)
    assert coupled > 0


def _solved_random_grasps(block: int, count: int = 20):
    """The numpy path's answers (the index finger's) to ``count`` random grasps of the
    tests' block ``block``, skipping any neither solver takes."""
    problem = load_problem(PAPER)
    rng = np.random.default_rng(1000 + block)
    for _ in range(count):
        kf, opts = random_grasp(rng, problem)
        try:
            sol = build(problem, replace(opts, **NUMPY)).solve(kf)
        except SolverError:  # a grasp neither solver takes: nothing to compare on
            continue
        yield sol.fingers["index"]


@pytest.mark.parametrize("block", range(2))
@pytest.mark.slow
def test_the_kernels_touch_peaks_equal_the_numpy_ones(block):
    """Newton's method on the splines' derivatives (values, rates and accelerations, either
    side) on random grasps' solutions, from points near the peaks (as the settling's rows
    are: found from random points, then started 1e-4 of a segment off): the compiled
    ``touch_peaks`` finds the numpy one's peaks (their values to 1e-12) and says the same
    of which are maxima within reach."""

    def peak_value(form, z, u, seg0, joint, order, side, tau0):
        """``q^(order)`` of each row's joint at ``u`` (scaled time)."""
        seg = np.clip(np.searchsorted(form.ts, u, side="right") - 1, 0, form.K - 2)
        tau = (u - form.ts[seg]) / form.h[seg]
        zz = z.reshape(form.K, form.nj, 3)
        zv = np.concatenate([zz[seg, joint], zz[seg + 1, joint]], axis=1)
        out = np.empty(u.size)
        for m in set(order.tolist()):
            sel = order == m
            out[sel] = np.einsum("ij,ij->i", sp.rows(tau[sel], form.h[seg[sel]], m), zv[sel])
        return out

    pick = np.random.default_rng(block)
    checked = 0
    for f in _solved_random_grasps(block):
        form, n = f.form, 200
        seg0 = pick.integers(0, form.K - 1, n)
        joint = pick.integers(0, form.nj, n)
        order = pick.integers(0, 3, n)
        side = pick.choice([-1, 1], n)
        tau0 = pick.uniform(0.0, 1.0, n)
        u, ok = form.touch_peaks(f.z, seg0, joint, order, side, tau0)
        if not ok.any():
            continue
        # from the peaks found, 1e-4 of a segment off
        seg = np.clip(np.searchsorted(form.ts, u, side="right") - 1, 0, form.K - 2)
        tau = np.clip((u - form.ts[seg]) / form.h[seg] + pick.choice([-1e-4, 1e-4], n), 0, 1)
        args = (seg[ok], joint[ok], order[ok], side[ok], tau[ok])
        u_np, ok_np = form.touch_peaks(f.z, *args)
        u_nb, ok_nb = compiled.touch_peaks(form, f.z, *args)
        assert np.array_equal(ok_np, ok_nb)
        # the same peaks: where one is flat (its curvature near 0) round-off moves the
        # place more than the value (measured up to 2e-9 scaled time), so the values
        assert np.abs(u_np - u_nb)[ok_np].max(initial=0.0) <= 1e-6
        v_np, v_nb = (peak_value(form, f.z, uu, *args) for uu in (u_np, u_nb))
        assert np.abs(v_np - v_nb)[ok_np].max(initial=0.0) <= 1e-12
        checked += int(ok_np.sum())
    assert checked >= 50, checked  # peaks compared: measured 92 and more


@pytest.mark.parametrize("block", range(2))
@pytest.mark.slow
def test_the_kernels_violation_search_equals_the_numpy_one(block):
    """The violation search (every joint, order and side whose Bernstein hull passes its
    bound, and its worst point) by the compiled kernel equals the numpy one on random
    grasps' solutions, with velocity bounds active on some and the splines pushed past
    their bounds by random perturbations: the same (segment, joint, order, side) keys,
    their violations to 1e-12 (both below 1e-14 counting as none)."""
    push = np.random.default_rng(block)
    checked = 0
    for f in _solved_random_grasps(block):
        for scale in (0.0, 1e-6, 1e-2):
            z = f.z + scale * push.normal(size=f.z.size)
            k_np, w_np = f.form.violations(z)
            k_nb, w_nb = compiled.violations(f.form, z)
            o_np, o_nb = np.lexsort(k_np.T[::-1]), np.lexsort(k_nb.T[::-1])
            assert np.array_equal(k_np[o_np], k_nb[o_nb])
            # violations; below 1e-14, round-off (a tie between a pinned knot, not
            # searched, and a point next to it, at 1e-19: either may be the worst)
            v_np, v_nb = (
                np.where(w[o, 1] > 1e-14, w[o, 1], 0.0) for w, o in ((w_np, o_np), (w_nb, o_nb))
            )
            np.testing.assert_allclose(v_nb, v_np, rtol=0, atol=1e-12)
            checked += int((v_np > 0).sum())
    assert checked >= 20, checked  # violated points compared


@pytest.mark.slow
def test_the_kernels_raw_answers_are_its_records():
    """The kernel's answers stay raw (:class:`~ocp_hand.ocp.compiled.KernelRun`) until their
    records are asked for: a five-finger window warm from raw answers gives exactly what a
    window whose records are made after every push gives, and a raw answer samples as its
    finished record does."""
    from ocp_hand.ocp.solution import FingerSolution

    problem = load_problem(FULL_HAND)
    opts = replace(problem.ocp, **NUMBA)
    raw_win = build(problem, opts).window(7)
    made_win = build(problem, opts).window(7)
    rng = np.random.default_rng(11)
    names = problem.hand.names
    pose = {f.name: np.array([f.cmc_deg, 20.0, 30.0, 20.0]) for f in problem.hand.fingers}
    raw_seen = 0
    for k in range(20):
        angles = {f: pose[f] + np.r_[0.0, rng.normal(0, 6, 3)] * (k % 5 != 0) for f in names}
        a = raw_win.push(0.08 * k, angles)
        b = made_win.push(0.08 * k, angles)
        if a is None:
            continue
        assert b is not None
        t = np.linspace(0.08 * max(k - 6, 0), 0.08 * k, 57)
        parts = {f: a.part(f) for f in names}
        raw_seen += sum(isinstance(p, compiled.KernelRun) for p in parts.values())
        hand = a.sample_hand(t)
        at = a.point_sampler([[1, 2, 3]] * len(names))  # what a live loop's setpoints sample
        for i in (0, 28, 56):
            np.testing.assert_array_equal(
                at(t[i]), np.concatenate([hand[f][i, 1:4] for f in names])
            )
        done = b.fingers  # the records made: the next push warms from them
        for f in names:
            assert isinstance(done[f], FingerSolution)
            assert not isinstance(b.part(f), compiled.KernelRun)
            np.testing.assert_array_equal(hand[f], b.sample(f, t))
            np.testing.assert_array_equal(hand[f], done[f].degrees(t))
    assert raw_seen >= 5 * 12  # the kernel answered from the third key frame on
    last = raw_win.solution
    assert last is not None and isinstance(last.part("index"), compiled.KernelRun)
    record = last.result  # made now, from the finished fingers
    assert record.extra["compiled_kernel"] == 5 and "fast (numba)" in record.message
    assert isinstance(last.part("index"), FingerSolution)
    assert last.fingers["index"].kernel == "numba" and last.fingers["index"].solver == "fast"


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
@pytest.mark.slow
def test_fingers_on_two_threads_give_the_same_answers(kernel):
    """The ``threads`` option: the five fingers solved two at a time answer exactly as one
    at a time, cold, warm and in a sliding window (fingers are independent problems)."""
    problem = load_problem(FULL_HAND)
    kf = read_keyframes(problem.keyframes_path)
    rng = np.random.default_rng(8)
    stream = [glove_noise(kf, problem.hand, rng) for _ in range(2)]
    answers = []
    for threads in (1, 2):
        solver = build(problem, replace(problem.ocp, kernel=kernel, threads=threads))
        cold = solver.solve(stream[0])
        warm = solver.solve(stream[1], warm_start=cold)
        win = solver.window(5)
        pushed = []
        for k in range(8):
            frame = {f: stream[k % 2][f].angles_deg[k] for f in problem.hand.names}
            sol = win.push(0.08 * k, frame)
            if sol is not None:
                pushed.append(sol)
        t = np.linspace(0.0, 0.96, 97)
        answers.append(
            [np.stack([s.sample(f, t) for f in problem.hand.names]) for s in (cold, warm)]
            + [np.stack([s.sample(f, t[t <= 0.56]) for f in problem.hand.names]) for s in pushed]
            + [np.array([s.objective for s in (cold, warm, *pushed)])]
        )
        assert cold.fallbacks == 0 and warm.fallbacks == 0
    assert len(answers[0]) == len(answers[1])
    for one, two in zip(*answers, strict=True):
        np.testing.assert_array_equal(one, two)


@pytest.mark.slow
def test_a_failure_on_a_thread_is_the_same_error():
    """A finger that fails on the solver's second thread (the index finger, the second of
    the hand's order: threads take every other finger; the others stand still, within the
    rate bound) fails the solve as on one thread: the same one-line error, naming it.
    (Before, IPOPT's fallback kept its first round, from before the rate bound's rows, as
    the answer when it could not meet them: 443 deg/s against a bound of 1, unsaid.)"""
    problem = load_problem(FULL_HAND)
    kf = read_keyframes(problem.keyframes_path)
    still = {
        f: FingerKeyFrames(f, kf[f].time_s, np.repeat(kf[f].angles_deg[:1], len(kf[f]), axis=0))
        for f in problem.hand.names
    }
    still["index"] = kf["index"]
    keyframes = KeyFrames(still, "index moving")
    messages = []
    for threads in (1, 2):
        opts = replace(problem.ocp, max_velocity_deg_s=1.0, threads=threads)
        with pytest.raises(SolverError) as err:
            build(problem, opts).solve(keyframes)
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    assert "max_velocity_deg_s = 1 cannot be met: index" in messages[0]


def _grasp_stream(problem, seconds: float, seed: int) -> KeyFrames:
    """The shipped power grasp closing and opening again for ``seconds``, with glove noise,
    a key frame every 80 ms: joints on their bounds every pass."""
    kf = read_keyframes(problem.keyframes_path)
    return grasp_stream(kf, problem.hand, np.random.default_rng(seed), seconds)


@pytest.mark.parametrize("n_knots", [2, 3, 63, 64, 65, 95, 96, 97, 128, 150, 257, 1000])
def test_windows_cover_the_clip_once(n_knots):
    """Every knot is owned by one window, the cores in order, each window its core with
    at most the margin more on each side, and no core shorter than half the rest."""
    ws = windows.windows(n_knots)
    owned = np.concatenate([np.arange(w.core_start, w.core_stop) for w in ws])
    np.testing.assert_array_equal(owned, np.arange(n_knots))
    for w in ws:
        assert 0 <= w.start <= w.core_start < w.core_stop <= w.stop <= n_knots
        assert w.core_start - w.start == min(windows.WINDOW_MARGIN, w.core_start)
        assert w.stop - w.core_stop == min(windows.WINDOW_MARGIN, n_knots - w.core_stop)
        assert w.core_stop - w.core_start >= min(n_knots, windows.WINDOW_CORE // 2)


@pytest.mark.slow
def test_a_long_stream_in_windows_is_its_whole_solve():
    """A 30 s five-finger stream (372 key frames a finger, bounds touched every cycle)
    solved in overlapping windows (the default beyond 256 key frames) is the whole clip's
    solve: angles within 1e-6 deg (measured 6.2e-7; the windows' and the whole solve's
    rows settle on the touches to the solvers' own tolerance, the seams agree to 1e-12
    rad), objectives within 1e-8 relative (measured 1.2e-9); key frames and bounds
    everywhere held; no warning (the seams met)."""
    problem = load_problem(FULL_HAND)
    kf = _grasp_stream(problem, 30.0, 5)
    assert len(kf["index"]) == 372
    with warnings.catch_warnings():
        warnings.simplefilter("error", OcpHandWarning)
        split = build(problem, replace(problem.ocp, **NUMBA)).solve(kf)
    whole = build(problem, replace(problem.ocp, long_clip_keyframes=0, **NUMBA)).solve(kf)
    t = np.linspace(0.0, kf.span_s[1], 20001)
    for f in problem.hand.names:
        a, b = split.fingers[f], whole.fingers[f]
        assert a.windows == 6 and b.windows == 1
        assert np.abs(split.sample(f, t) - whole.sample(f, t)).max() <= 1e-6
        assert abs(a.objective - b.objective) <= 1e-8 * abs(b.objective)
    assert split.fallbacks == 0 and split.keyframe_error_mm <= 1e-6
    assert dense_violation_deg(problem, split, kf) <= 1e-9
    assert "in 6 windows" in split.result.message


@pytest.mark.slow
def test_windows_by_the_numpy_path_and_a_seam_that_does_not_meet(monkeypatch):
    """The numpy path in windows (a 15 s stream, windows beyond 100 key frames) equals the
    kernel's whole solve to 1e-6 deg; with margins of 2 knots the windows disagree where
    they meet, which is said (a warning), and such a finger is solved whole: the same
    answer (a finger whose windows still meet to 1e-9 rad keeps them)."""
    problem = load_problem(FULL_HAND)
    kf = _grasp_stream(problem, 15.0, 6)
    whole = build(problem, replace(problem.ocp, long_clip_keyframes=0, **NUMBA)).solve(kf)
    t = np.linspace(0.0, kf.span_s[1], 5001)
    opts = replace(problem.ocp, long_clip_keyframes=100, **NUMPY)
    split = build(problem, opts).solve(kf)
    for f in problem.hand.names:
        assert split.fingers[f].windows == 3 and split.fingers[f].kernel == "numpy"
        assert np.abs(split.sample(f, t) - whole.sample(f, t)).max() <= 1e-6
    monkeypatch.setattr(windows, "WINDOW_MARGIN", 2)
    with pytest.warns(OcpHandWarning, match="solved whole instead"):
        again = build(problem, replace(opts, **NUMBA)).solve(kf)
    assert any(again.fingers[f].windows == 1 for f in problem.hand.names)
    for f in problem.hand.names:  # whole, or windows whose seams met to 1e-9 rad
        assert np.abs(again.sample(f, t) - whole.sample(f, t)).max() <= 1e-6


def test_the_kernel_cache_follows_every_module_it_imports_from(tmp_path, monkeypatch):
    """numba compiles the constants a kernel function reads from another module into it:
    every module outside the kernel package that a kernel file imports from is in the
    cache's stamp (``OUTSIDE_SOURCES``), and an edit of one changes the stamp (else a
    tolerance's edit would leave the old compile in the cache)."""
    import ast

    from ocp_hand.ocp.kernel import _jit

    found = set()
    for path in _jit.PACKAGE_DIR.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level >= 2:
                base = path.parent.parents[node.level - 2]
                target = base.joinpath(*(node.module or "").split("."))
                found.add(target / "__init__.py" if target.is_dir() else target.with_suffix(".py"))
    assert found, "the kernel imports nothing from outside (the walk found no import)"
    assert found <= set(_jit.OUTSIDE_SOURCES), sorted(map(str, found - set(_jit.OUTSIDE_SOURCES)))
    assert all(p.exists() for p in _jit.OUTSIDE_SOURCES)
    outside = tmp_path / "tolerances.py"
    outside.write_text("TOL = 1.0\n")
    monkeypatch.setattr(_jit, "OUTSIDE_SOURCES", (outside,))
    before = _jit.package_stamp()
    outside.write_text("TOL = 10.0\n")
    assert _jit.package_stamp() != before


CALLER = """
import sys
sys.path.insert(0, sys.argv[1])
from pkg.caller import twice
print(twice(1.0))
"""


@pytest.mark.slow
@pytest.mark.parametrize("jit", ["package", "numba"])
def test_the_kernel_cache_follows_every_file_of_the_package(tmp_path, jit):
    """A compiled caller in one file and its callee in another: after the callee's file
    changes, a new process gets the new callee through the kernel's cache (its stamp
    covers the package), where numba's own per-file stamp hands back the old compile."""
    from ocp_hand.ocp.kernel import _jit

    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "_jit.py").write_text(Path(_jit.__file__).read_text())
    decorate = (
        "from ._jit import _jit as jit\n"
        if jit == "package"
        else "import numba\njit = numba.njit(cache=True)\n"
    )
    (pkg / "callee.py").write_text(decorate + "@jit\ndef value(x):\n    return x + 1.0\n")
    (pkg / "caller.py").write_text(
        decorate + "from .callee import value\n@jit\ndef twice(x):\n    return 2.0 * value(x)\n"
    )

    def run() -> float:
        out = subprocess.run(
            [sys.executable, "-c", CALLER, str(tmp_path)],
            capture_output=True,
            text=True,
            check=True,
            timeout=300,
        )
        return float(out.stdout.split()[-1])

    assert run() == 4.0
    # the edit changes the file's size: Python's own bytecode cache checks a source's
    # modification time to the second and its size, and an edit of the same size within the
    # second of the first run (a fast machine) would hand back the old callee's bytecode
    (pkg / "callee.py").write_text(decorate + "@jit\ndef value(x):\n    return x + 2.00\n")
    if jit == "package":
        assert run() == 6.0
    else:  # the reason the kernel has its own cache stamp
        assert run() == 4.0
