"""The trajectory optimisation of the 3D hand: the fast solver against IPOPT on the one
formulation (the shipped problem and random grasps of every finger), fingertips in 3D,
bounds everywhere on the spline, warm = cold, the window = a cold solve; the planar
problems' answers as they were before the 3D hand (reference files made by the previous
version); the planar finger through the 3D model."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import FULL_HAND, PAPER, PROBLEMS
from helpers import assert_one_line, dense_violation_deg, ipopt_gap, run

from ocp_hand.anthropometry import FINGERS
from ocp_hand.errors import SolverError
from ocp_hand.keyframes import FingerKeyFrames, KeyFrames, read_keyframes
from ocp_hand.methods import solve
from ocp_hand.model import Hand, planar_as_3d
from ocp_hand.ocp import build
from ocp_hand.problem import load_problem
from ocp_hand.sources import load_keyframes
from ocp_hand.synth import random_grasp_3d

HAND_3D = PROBLEMS / "full_hand_3d_power_grasp.toml"
REFERENCE = Path(__file__).parent / "data" / "planar_reference"


@pytest.fixture(scope="module")
def hand3d():
    problem = load_problem(HAND_3D)
    return problem, load_keyframes(problem)


# ----------------------------------------------------------------------------- planar
SLOW_REFERENCES = ("linear+sd", "linear+newton", "linear+dfp", "ocp-ipopt")
"""Methods whose reference run takes a second or more (marked slow)."""


@pytest.mark.parametrize(
    "path",
    [
        pytest.param(
            p,
            id=p.stem,
            marks=[pytest.mark.slow] if p.stem.split("__")[1] in SLOW_REFERENCES else [],
        )
        for p in sorted(REFERENCE.glob("*.csv"))
    ],
)
def test_planar_problems_give_the_numbers_they_gave_before_the_3d_hand(
    path: Path, tmp_path: Path, capsys
) -> None:
    """Each file is the previous version's ``ocp-hand solve PROBLEM --method M -o F.csv``
    (commit 2623005, before the 3D hand); today's file has the same header and rows, and
    every number within 1e-9 (deg and mm; the files carry 12 significant digits)."""
    name, method = path.stem.split("__")
    out = tmp_path / "now.csv"
    status, err, _ = run(capsys, "solve", str(PROBLEMS / f"{name}.toml"), "--method", method,
                         "-o", str(out))  # fmt: skip
    assert status == 0, err
    before, now = path.read_text().splitlines(), out.read_text().splitlines()
    assert now[0] == before[0] and len(now) == len(before)
    old = np.array([[float(v) for i, v in enumerate(r.split(",")) if i != 1] for r in before[1:]])
    new = np.array([[float(v) for i, v in enumerate(r.split(",")) if i != 1] for r in now[1:]])
    assert [r.split(",")[1] for r in now[1:]] == [r.split(",")[1] for r in before[1:]]
    np.testing.assert_allclose(new, old, rtol=0, atol=1e-9)


@pytest.mark.parametrize("path", [PAPER, FULL_HAND], ids=lambda p: p.stem)
def test_a_planar_problem_through_the_3d_model_gives_the_planar_answer(path: Path) -> None:
    """Every finger as a 3D chain at the origin with the palm's axes and abduction fixed at
    0 (:func:`~ocp_hand.model.planar_as_3d`): the same trajectory (the fast solver on the
    3D formulation: the numpy path), z = 0 throughout."""
    problem = load_problem(path)
    kf = load_keyframes(problem)
    planar = build(problem, replace(problem.ocp, kernel="numpy")).solve(kf)
    hand = Hand(tuple(planar_as_3d(f) for f in problem.hand.fingers))
    fingers = {}
    for name, k in kf.fingers.items():
        a = np.insert(k.angles_deg, 1, 0.0, axis=1)
        fingers[name] = FingerKeyFrames(name, k.time_s, a, None, k.rows, hand[name].joints, True)
    kf3 = KeyFrames(fingers, kf.source)
    three = build(replace(problem, hand=hand), replace(problem.ocp, kernel="numpy")).solve(kf3)
    for name in problem.hand.names:
        t = np.linspace(kf[name].time_s[0], kf[name].time_s[-1], 300)
        q2, q3 = planar.sample(name, t), three.sample(name, t)
        np.testing.assert_allclose(np.delete(q3, 1, axis=1), q2, atol=1e-9)
        np.testing.assert_array_equal(q3[:, 1], 0.0)
        pts = hand[name].points(np.radians(q3))
        np.testing.assert_allclose(pts[:, :, 2], 0.0, atol=1e-12)


# ----------------------------------------------------------------------------- 3D
@pytest.mark.parametrize("kernel", ["numpy", pytest.param("numba", marks=pytest.mark.slow)])
@pytest.mark.parametrize("mode", ["both", "joint"])
def test_the_fast_solver_equals_ipopt_on_the_shipped_3d_problem(hand3d, mode, kernel) -> None:
    """The numpy path and the compiled kernel against IPOPT on the shipped 3D grasp."""
    problem, kf = hand3d
    opts = replace(problem.ocp, keyframe_mode=mode, kernel=kernel)
    sol = build(problem, opts).solve(kf)
    assert sol.fallbacks == 0
    assert all(f.solver == "fast" for f in sol.fingers.values())
    takes = kernel if mode == "both" else "numpy"  # the kernel takes mode both (ocp.chain)
    assert all(f.kernel == takes for f in sol.fingers.values())
    assert sol.keyframe_error_mm <= 1e-6
    assert dense_violation_deg(problem, sol, kf) <= 1e-9
    deg, rel = ipopt_gap(problem, kf, sol, opts)
    assert deg <= 1e-6
    assert rel <= 1e-8


def test_3d_fingertips_meet_the_key_frames_in_the_palm_frame(hand3d) -> None:
    """The solved trajectory's fingertip at each key frame is the FK of the key frame's
    angles in 3D (x, y and z), as the solve reports."""
    problem, kf = hand3d
    traj = solve(problem, kf, "ocp", sample_at="keyframes")
    for name, ft in traj.fingers.items():
        fg = problem.hand[name]
        np.testing.assert_allclose(ft.time_s, kf[name].time_s)
        want = fg.tip(kf[name].angles_rad(fg.fixed_deg))
        np.testing.assert_allclose(ft.points_mm[:, 0], want, atol=1e-6)
        assert ft.points_mm.shape[2] == 3
        assert traj.result.fingers[name].keyframe_error_mm <= 1e-6
    assert np.ptp(traj.fingers["thumb"].points_mm[:, 0, 2]) > 5.0  # it moves in z


@pytest.mark.parametrize("kernel", ["numpy", pytest.param("numba", marks=pytest.mark.slow)])
def test_warm_equals_cold_and_the_window_equals_a_cold_solve_in_3d(hand3d, kernel) -> None:
    from ocp_hand.ocp import SlidingWindow

    problem, kf = hand3d
    problem = replace(problem, ocp=replace(problem.ocp, kernel=kernel))
    solver = build(problem)
    cold = solver.solve(kf)
    warm = solver.solve(kf, warm_start=cold)
    t = np.linspace(0.0, 0.96, 200)
    for name in problem.hand.names:
        np.testing.assert_allclose(warm.sample(name, t), cold.sample(name, t), atol=1e-9)
    window = SlidingWindow(build(problem), 7)
    for k in range(len(kf["index"])):
        frame = {f: kf[f].angles_deg[k] for f in problem.hand.names}
        sol = window.push(float(kf["index"].time_s[k]), frame)
    assert sol is not None
    last = KeyFrames(
        {f: replace(kf[f], time_s=kf[f].time_s[-7:], angles_deg=kf[f].angles_deg[-7:], rows=())
         for f in problem.hand.names}
    )  # fmt: skip
    alone = build(problem).solve(last)
    t = np.linspace(last["index"].time_s[0], last["index"].time_s[-1], 100)
    for name in problem.hand.names:
        np.testing.assert_allclose(sol.sample(name, t), alone.sample(name, t), atol=1e-6)


RANDOM_3D = 20
"""Random grasps of each finger of the 3D hand in each chunk: two chunks a finger, 200 grasps
in all, in ten tests that the two workers share."""
RANDOM_3D_CHUNKS = 2


@pytest.mark.slow
@pytest.mark.parametrize("chunk", range(RANDOM_3D_CHUNKS))
@pytest.mark.parametrize("finger", FINGERS)
def test_fast_equals_ipopt_on_random_3d_grasps(hand3d, finger: str, chunk: int) -> None:
    """40 random grasps of each finger of the 3D hand (200 in all, 20 a test): active
    bounds, pinned key frames, the modes ``both`` and ``joint``, sometimes the coupling and
    a rate bound; the numpy path and the compiled kernel, each against one IPOPT solve of
    the grasp on the same formulation, started cold.

    Every answer, whichever solver gives it, meets its key frames to 1e-6 mm and its bounds
    on a dense resampling to 1e-9 deg. The issue's agreement: every grasp answered by the
    fast solver without falling back, within 1e-6 deg of IPOPT and at most 1e-8 relative
    above its objective; a failure says how far, by path. Measured on all 200: the kernel's
    worst 2.0e-7 deg and 4.4e-11 relative, the numpy path's 1.8e-10 deg and 6.8e-13."""
    problem, _ = hand3d
    sub = replace(problem, hand=Hand((problem.hand[finger],)))
    rng = np.random.default_rng(3000 + FINGERS.index(finger))
    for _ in range(chunk * RANDOM_3D):  # the chunks before this one's grasps
        random_grasp_3d(rng, sub, finger)
    count = {k: {"unanswered": 0, "fallbacks": 0, "apart": 0, "above": 0} for k in KERNELS}
    worst = dict.fromkeys(KERNELS, (0.0, 0.0))
    for _ in range(RANDOM_3D):
        kf, opts = random_grasp_3d(rng, sub, finger)
        for kernel in KERNELS:
            c, opts = count[kernel], replace(opts, kernel=kernel)
            try:
                sol = build(sub, opts).solve(kf)
            except SolverError:
                c["unanswered"] += 1
                continue
            assert sol.keyframe_error_mm <= 1e-6
            assert dense_violation_deg(sub, sol, kf) <= 1e-9
            c["fallbacks"] += sol.fallbacks
            gap = ipopt_gap(sub, kf, sol, opts) if sol.fallbacks == 0 else None
            if gap is None:
                continue
            deg, rel = gap
            c["apart"] += deg > 1e-6
            c["above"] += rel > 1e-8
            worst[kernel] = (max(worst[kernel][0], deg), max(worst[kernel][1], rel))
    short = [
        f"{kernel}: {c['unanswered']} of {RANDOM_3D} grasps unanswered, {c['fallbacks']} fell "
        f"back to IPOPT, {c['apart']} more than 1e-6 deg from IPOPT and {c['above']} more "
        f"than 1e-8 above it (worst {worst[kernel][0]:.2g} deg, {worst[kernel][1]:.2g} relative)"
        for kernel, c in count.items()
        if any(c.values())
    ]
    assert not short, f"{finger}, chunk {chunk}: " + "; ".join(short)


KERNELS = ("numpy", "numba")
"""The fast solver's two paths, each held to IPOPT on the same grasps."""


@pytest.mark.parametrize("kernel", KERNELS)
def test_an_abduction_the_fingertip_holds_on_its_bound_leaves_it_with_rate_zero(
    hand3d, kernel
) -> None:
    """The fifth random grasp of the index finger: its key frames' fingertips put the
    abduction on its lower bound at one key frame and on its upper at another. The
    fingertip alone fixes a 3D finger's abduction (``held_values``: at every fingertip key
    frame, and no flexion joint but at the pinned first one), so the spline meets those
    bounds only with its rate 0 at those knots (two, between segments): the settled answer
    has it so, and meets IPOPT's."""
    problem, _ = hand3d
    sub = replace(problem, hand=Hand((problem.hand["index"],)))
    rng = np.random.default_rng(3000 + FINGERS.index("index"))
    for _ in range(5):
        kf, opts = random_grasp_3d(rng, sub, "index")
    opts = replace(opts, kernel=kernel)
    sol = build(sub, opts).solve(kf)
    f = sol.fingers["index"]
    form = f.form
    held = form.held_values(f.z)
    assert held[:, 0].all()  # the abduction, at every knot
    assert held[0].all() and not held[1:, 1:].any()  # the pinned first key frame only
    zz = f.z.reshape(form.K, form.nj, 3)
    on = np.isclose(zz[:, 0, 0], form.lo[0], rtol=0, atol=1e-12) | np.isclose(
        zz[:, 0, 0], form.hi[0], rtol=0, atol=1e-12
    )
    inner = on[1:-1]  # a knot between two segments; the ends are met from one side
    assert inner.sum() == 2
    np.testing.assert_allclose(zz[1:-1, 0, 1][inner], 0.0, atol=1e-12)
    assert f.touches_settled and sol.fallbacks == 0
    deg, rel = ipopt_gap(sub, kf, sol, opts)
    assert deg <= 1e-6 and rel <= 1e-8


# ----------------------------------------------------------------------------- input
def _planar_file(tmp_path: Path) -> Path:
    p = tmp_path / "planar.csv"
    p.write_text("time_s,finger,mcp_deg,pip_deg,dip_deg\n0,index,0,0,0\n0.1,index,10,10,10\n")
    return p


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


HEADER_3D = "time_s,finger,cmc_deg,cmc_abd_deg,mcp_abd_deg,mcp_deg,pip_deg,dip_deg,ip_deg\n"


def test_planar_key_frames_for_the_3d_hand_are_refused(tmp_path, capsys) -> None:
    out = tmp_path / "out.csv"
    status, err, _ = run(
        capsys, "solve", str(HAND_3D), "--keyframes", str(_planar_file(tmp_path)), "-o", str(out)
    )
    assert_one_line(status, err, "the key frames are planar")
    assert not out.exists()


def test_3d_key_frames_for_a_planar_problem_are_refused(tmp_path, capsys) -> None:
    kf = _write(tmp_path, "k.csv", HEADER_3D + "0,index,,,0,0,0,0,\n0.1,index,,,5,10,10,10,\n")
    out = tmp_path / "out.csv"
    status, err, _ = run(capsys, "solve", str(PAPER), "--keyframes", str(kf), "-o", str(out))
    assert_one_line(status, err, "the key frames are for the 3D hand")
    assert not out.exists()


def test_a_thumb_row_with_finger_columns_is_refused(tmp_path, capsys) -> None:
    kf = _write(tmp_path, "k.csv", HEADER_3D + "0,thumb,0,10,,5,20,,5\n0.1,thumb,0,10,,5,,,5\n")
    out = tmp_path / "out.csv"
    status, err, _ = run(capsys, "solve", str(HAND_3D), "--keyframes", str(kf), "-o", str(out))
    assert_one_line(status, err, "line 2, column pip_deg: a thumb row gives pip_deg")
    assert not out.exists()


def test_an_abduction_beyond_its_bounds_is_refused(tmp_path, capsys) -> None:
    rows = "".join(
        f"{t},{f},{'0,10,,5,,,5' if f == 'thumb' else f',,{abd},10,10,10,'}\n"
        for t, abd in ((0, 0), (0.1, 40))
        for f in FINGERS
    )
    kf = _write(tmp_path, "k.csv", HEADER_3D + rows)
    out = tmp_path / "out.csv"
    status, err, _ = run(capsys, "solve", str(HAND_3D), "--keyframes", str(kf), "-o", str(out))
    assert_one_line(status, err, "mcp_abd_deg = 40 outside bounds")
    assert not out.exists()


def test_a_3d_target_within_rounding_of_the_reach_is_moved_and_solved(hand3d, tmp_path) -> None:
    """The open hand with every joint on its lower bound, its fingertips printed to 3
    decimals (outside the reachable set by up to 8.7e-4 mm): moved onto it and solved; one
    pushed 1 mm out is an error naming the distance."""
    problem, _ = hand3d
    lines = ["time_s,finger,tip_x_mm,tip_y_mm,tip_z_mm"]
    for f in problem.hand.names:
        fg = problem.hand[f]
        lo, hi = fg.lower_rad, fg.upper_rad
        for t, s in ((0.0, 0.0), (0.1, 0.5), (0.2, 1.0)):
            x, y, z = fg.tip(lo + s * 0.3 * (hi - lo))
            lines.append(f"{t},{f},{x:.3f},{y:.3f},{z:.3f}")
    path = _write(tmp_path, "tips.csv", "\n".join(lines) + "\n")
    kf = read_keyframes(path)
    traj = solve(problem, kf, "ocp", sample_at="keyframes")
    for f in problem.hand.names:
        assert traj.result.fingers[f].keyframe_error_mm <= 1e-6
        assert traj.fingers[f].bound_violation_deg() <= 1e-9
    assert sum("moved" in n for n in traj.result.notes) >= 5  # the open hands at least
    # the stretched middle finger (every joint at 0) reaches 189 mm along y: 1 mm past it
    x, y, z = problem.hand["middle"].tip(np.zeros(5))
    row = 1 + 3 * problem.hand.names.index("middle")
    lines[row] = f"0.0,middle,{x:.3f},{y + 1.0:.3f},{z:.3f}"
    far = _write(tmp_path, "far.csv", "\n".join(lines) + "\n")
    from ocp_hand.errors import InputError

    with pytest.raises(InputError, match=r"middle at t=0 s: fingertip target .* is 1 mm from"):
        solve(problem, read_keyframes(far), "ocp")


def test_3d_key_frames_read_back_the_same(hand3d, tmp_path) -> None:
    from ocp_hand.keyframes import write_keyframes

    _, kf = hand3d
    for suffix in (".csv", ".json"):
        path = tmp_path / f"kf{suffix}"
        write_keyframes(kf, path)
        back = read_keyframes(path)
        assert back.three_d
        for name, f in kf.fingers.items():
            assert back[name].joints == f.joints
            np.testing.assert_allclose(back[name].angles_deg, f.angles_deg, atol=1e-6)


def test_the_3d_trajectory_csv_has_every_joint_and_point_in_3d(hand3d, tmp_path, capsys) -> None:
    out = tmp_path / "out.csv"
    status, err, _ = run(capsys, "solve", str(HAND_3D), "-o", str(out))
    assert status == 0, err
    header, *rows = out.read_text().splitlines()
    cols = header.split(",")
    for c in ("cmc_abd_deg", "mcp_abd_deg", "ip_deg", "tip_z_mm", "cmc_z_mm", "ip_x_mm"):
        assert c in cols
    thumb = [r.split(",") for r in rows if r.split(",")[1] == "thumb"]
    assert thumb and all(r[cols.index("pip_deg")] == "" for r in thumb)
    assert all(r[cols.index("ip_deg")] != "" for r in thumb)


@pytest.mark.slow
def test_the_report_of_the_3d_hand_draws_it_in_3d(tmp_path, capsys) -> None:
    """``ocp-hand report`` on the 3D problem with two of the paper's IK baselines: the hand
    from two views, every method's metrics, and the 3D redundancy (the index finger's
    family of poses through one fingertip point, where the IK methods landed on it); the
    planar pose sequence is left out, not drawn wrong."""
    out = tmp_path / "rep"
    methods = "ocp,joint-pchip,linear+newton,linear+nlopt-slsqp"
    status, err, _ = run(capsys, "report", str(HAND_3D), "--methods", methods,
                         "-o", str(out), "--quiet")  # fmt: skip
    assert status == 0, err
    assert (out / "hand_3d.png").stat().st_size > 10_000
    assert (out / "redundancy.png").stat().st_size > 10_000
    assert not (out / "grasp_sequence.png").exists()
    import json

    metrics = json.loads((out / "metrics.json").read_text())
    text = (out / "report.md").read_text()
    assert "hand_3d" in text and "The redundancy in 3D" in text
    assert set(metrics["methods"]) == set(methods.split(","))
    for name in ("ocp", "joint-pchip"):
        m = metrics["methods"][name]
        assert m["keyframe_tip_error_mm"] <= 1e-6 and m["bound_violation_deg"] <= 1e-9
    red = metrics["redundancy"]
    assert {"linear+newton", "linear+nlopt-slsqp"} <= set(red["landed"])  # on the point


def test_the_3d_family_of_poses_reaches_its_point_within_the_bounds(hand3d) -> None:
    """Every pose of :func:`family_of_poses_3d` puts the fingertip on the point (checked by
    the model's forward kinematics, to 1e-9 mm) inside the bounds, and the family passes
    by the pose the point was made from."""
    from ocp_hand.report.figures import family_of_poses_3d

    problem, _ = hand3d
    finger = problem.hand["index"]
    q0 = np.radians([0.0, 8.0, 35.0, 50.0, 30.0])  # cmc, mcp_abd, mcp, pip, dip
    target = finger.tip(q0[None, :])[0]
    names, fam = family_of_poses_3d(finger, target)
    assert names == ("mcp_abd", "mcp", "pip", "dip") and len(fam) > 20
    q = np.zeros((len(fam), 5))
    q[:, 1:] = np.radians(fam)
    np.testing.assert_allclose(finger.tip(q), np.tile(target, (len(fam), 1)), atol=1e-9)
    lo = np.array([finger.bounds_deg[j][0] for j in names])
    hi = np.array([finger.bounds_deg[j][1] for j in names])
    assert np.all(fam >= lo - 1e-9) and np.all(fam <= hi + 1e-9)
    assert np.abs(fam - np.degrees(q0[1:])).max(axis=1).min() < 1.0


def test_a_3d_trajectory_exports_and_reads_back(hand3d, tmp_path, capsys) -> None:
    """``solve -o`` CSV and JSON of the 3D hand read back by ``export`` with every finger's
    points in 3D (the player and the GIF show the hand on the palm); BVH of the 3D hand from
    the CSV, which has no skeleton, is refused in one line and nothing is written, and from
    the JSON, which has it, is written."""
    from ocp_hand.trajectory.motion import read_trajectory

    problem, kf = hand3d
    traj = solve(problem, kf, "ocp")
    for suffix in (".csv", ".json"):
        path = tmp_path / f"t{suffix}"
        status, err, _ = run(capsys, "solve", str(HAND_3D), "-o", str(path))
        assert status == 0, err
        back = read_trajectory(path)
        for f, ft in traj.fingers.items():
            assert back[f].points_mm is not None
            np.testing.assert_allclose(back[f].points_mm, ft.points_mm[:, ::-1], atol=1e-8)
            np.testing.assert_allclose(back[f].angles_deg, np.degrees(ft.q_rad), atol=1e-8)
        html = tmp_path / f"p{suffix}.html"
        status, err, _ = run(capsys, "export", str(path), "--format", "html", "-o", str(html))
        assert status == 0 and html.stat().st_size > 1000, err
    bvh = tmp_path / "t.bvh"
    status, err, _ = run(capsys, "export", str(tmp_path / "t.csv"), "--format", "bvh", "-o",
                         str(bvh))  # fmt: skip
    assert_one_line(status, err, "does not carry the 3D hand's skeleton")
    assert not bvh.exists()
    status, err, _ = run(capsys, "export", str(tmp_path / "t.json"), "--format", "bvh", "-o",
                         str(bvh))  # fmt: skip
    assert status == 0 and bvh.read_text().startswith("HIERARCHY\nROOT hand"), err


@pytest.mark.realtime
def test_the_live_demo_runs_the_3d_hand(capsys, tmp_path) -> None:
    """``ocp-hand live PROBLEM --demo`` with the 3D hand: the glove's abduction in, every
    driven joint out (``tests/test_live3d.py`` checks the frames and the bounds)."""
    stats = tmp_path / "stats.json"
    status, err, out = run(capsys, "live", str(HAND_3D), "--demo", "--stats-json", str(stats))
    assert status == 0, err
    doc = json.loads(stats.read_text())
    assert doc["solves"] >= 10 and doc["solve_failures"] == 0 and doc["rig_faults"] == []
    assert "the rig followed the glove" in out


@pytest.mark.slow
def test_a_long_3d_clip_is_solved_in_windows(hand3d) -> None:
    """30 s of the 3D power grasp closing and opening (past ``long_clip_keyframes``): solved
    in overlapping windows and stitched, it is the whole clip's solve (1e-6 deg, objectives
    1e-8 relative), on its key frames and inside its bounds."""
    from ocp_hand.synth import grasp_stream

    problem, kf = hand3d
    clip = grasp_stream(kf, problem.hand, np.random.default_rng(9), 30.0)
    assert clip.three_d and len(clip["index"]) > problem.ocp.long_clip_keyframes
    split = build(problem).solve(clip)
    whole = build(problem, replace(problem.ocp, long_clip_keyframes=0)).solve(clip)
    t = np.linspace(0.0, clip.span_s[1], 20001)
    for f in problem.hand.names:
        a, b = split.fingers[f], whole.fingers[f]
        assert a.windows > 1 and b.windows == 1
        assert np.abs(split.sample(f, t) - whole.sample(f, t)).max() <= 1e-6
        assert abs(a.objective - b.objective) <= 1e-8 * abs(b.objective)
    assert split.keyframe_error_mm <= 1e-6
    assert dense_violation_deg(problem, split, clip) <= 1e-9
