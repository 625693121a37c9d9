"""The whole-grasp trajectory optimisation: key frames, bounds, warm starts, diagnostics."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import FULL_HAND, PAPER, closed_form_points

from ocp_hand import methods
from ocp_hand.cli import main
from ocp_hand.errors import InputError
from ocp_hand.keyframes import FingerKeyFrames, KeyFrames, read_keyframes
from ocp_hand.ocp import OcpCache, node_grid, solve_ocp
from ocp_hand.options import OcpOptions
from ocp_hand.problem import load_problem
from ocp_hand.synth import glove_noise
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
def test_cli_ocp_valid_trajectory(tmp_path, problem_path, sample_at):
    out = tmp_path / "o.csv"
    argv = ["solve", str(problem_path), "--method", "ocp", "--sample-at", sample_at, "-o", str(out)]
    assert main(argv) == 0
    problem = load_problem(problem_path)
    _check_csv(out, problem, read_keyframes(problem.keyframes_path), sample_at == "keyframes")


def test_cli_ocp_cyberglove(tmp_path, cyberglove_dir):
    from ocp_hand.sources import load_keyframes

    problem_path = PAPER.parent / "cyberglove_reach_to_grasp.toml"
    problem = load_problem(problem_path)
    keyframes = load_keyframes(problem)
    for sample_at in ("grid", "keyframes"):
        out = tmp_path / f"cg_{sample_at}.csv"
        argv = [
            "solve",
            str(problem_path),
            "--method",
            "ocp",
            "--sample-at",
            sample_at,
            "-o",
            str(out),
        ]
        assert main(argv) == 0
        _check_csv(out, problem, keyframes, sample_at == "keyframes")


@pytest.mark.parametrize("method", OCP_METHODS)
@pytest.mark.parametrize("problem_path", [PAPER, FULL_HAND])
def test_every_ocp_variant_meets_keyframes_and_bounds(method, problem_path):
    problem = load_problem(problem_path)
    keyframes = read_keyframes(problem.keyframes_path)
    traj = methods.solve(problem, keyframes, method, sample_at="keyframes")
    for ft in traj.fingers.values():
        assert np.nanmax(ft.residual_mm) <= 1e-6
    assert traj.max_bound_violation_deg() == 0.0
    assert traj.result.details["max_bound_violation_deg_nodes"] == 0.0
    assert traj.result.success and traj.result.keyframe_error_mm <= 1e-6


def test_keyframes_off_the_grid_are_nodes(paper_problem, paper_keyframes):
    grid = np.arange(24) / 24.0
    nodes, key_index = node_grid(grid, {"index": paper_keyframes["index"].time_s})
    kt = paper_keyframes["index"].time_s
    np.testing.assert_array_equal(nodes[key_index["index"]], kt)  # exact times, not rounded
    # 0.08 s is not on the 24 fps grid, and yet the solution passes through it exactly
    assert np.min(np.abs(grid - 0.08)) > 1e-3
    traj = methods.solve(
        paper_problem, paper_keyframes, "ocp", times={"index": np.array([0.08, 0.40, 0.88])}
    )
    fg = paper_problem.hand["index"]
    expected = fg.tip(paper_keyframes["index"].angles_rad(fg.fixed_deg)[[1, 5, 11]])
    got = fg.tip(traj.fingers["index"].q_rad)
    assert np.max(np.linalg.norm(got - expected, axis=1)) <= 1e-6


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


def test_warm_resolve_equals_cold(paper_problem, paper_keyframes):
    grid = np.arange(24) / 24.0
    opts = OcpOptions()
    cache = OcpCache()  # this test's own: nothing shared with other callers
    solve_ocp(paper_problem, paper_keyframes, opts, grid, cache=cache)
    assert len(cache) == 1 and cache.built_last
    changed = glove_noise(paper_keyframes, paper_problem.hand, np.random.default_rng(3))
    warm, _, ocp = solve_ocp(paper_problem, changed, opts, grid, warm=True, cache=cache)
    assert warm.stats["warm"] and not cache.built_last  # same shape: re-solved, not rebuilt
    ocp.forget_warm_start()
    cold, _, _ = solve_ocp(paper_problem, changed, opts, grid, warm=False, cache=cache)
    assert not cold.stats["warm"]
    np.testing.assert_allclose(warm.q["index"], cold.q["index"], atol=1e-6)
    assert abs(warm.stats["objective"] - cold.stats["objective"]) <= 1e-8 * max(
        1.0, abs(cold.stats["objective"])
    )


def test_solvers_agree(paper_problem, paper_keyframes):
    grid = np.arange(24) / 24.0
    a, _, _ = solve_ocp(paper_problem, paper_keyframes, OcpOptions(solver="sqpmethod"), grid)
    b, _, _ = solve_ocp(paper_problem, paper_keyframes, OcpOptions(solver="ipopt"), grid)
    np.testing.assert_allclose(a.q["index"], b.q["index"], atol=1e-5)


def test_sampling_is_the_exact_cubic(paper_problem, paper_keyframes):
    """Between nodes the solution is the triple integrator's cubic: check by integration."""
    grid = np.arange(24) / 24.0
    sol, _, _ = solve_ocp(paper_problem, paper_keyframes, OcpOptions(), grid)
    k = 5
    t0, t1 = sol.nodes[k], sol.nodes[k + 1]
    h = t1 - t0
    q, v, a, u = (sol.q["index"][k], sol.v["index"][k], sol.a["index"][k], sol.u["index"][k])
    np.testing.assert_allclose(
        q + h * v + h**2 / 2 * a + h**3 / 6 * u, sol.q["index"][k + 1], atol=1e-9
    )
    mid = sol.sample("index", np.array([0.5 * (t0 + t1)]))[0]
    np.testing.assert_allclose(mid, q + h / 2 * v + h**2 / 8 * a + h**3 / 48 * u, atol=1e-12)


def test_rate_bounds_and_coupling(paper_problem, paper_keyframes):
    grid = np.arange(24) / 24.0
    sol, _, _ = solve_ocp(
        paper_problem, paper_keyframes, OcpOptions(max_velocity_deg_s=400.0), grid
    )
    assert np.degrees(np.abs(sol.v["index"])).max() <= 400.0 + 1e-6
    sol, _, _ = solve_ocp(paper_problem, paper_keyframes, OcpOptions(couple_dip_pip=2 / 3), grid)
    np.testing.assert_allclose(sol.q["index"][:, 3], 2 / 3 * sol.q["index"][:, 2], atol=1e-12)


def test_check_points_hold_bounds_between_nodes(paper_problem, paper_keyframes):
    """With coarse nodes, the output frames between them still respect the bounds."""
    prob = replace(paper_problem, fps=120.0)
    traj = methods.solve(prob, paper_keyframes, "ocp", options={"node_fps": 24.0})
    assert traj.max_bound_violation_deg() <= 1e-6
    assert traj.result.details["nodes"] < traj.fingers["index"].time_s.size


def test_bad_ocp_option(paper_problem, paper_keyframes):
    with pytest.raises(InputError, match="does not take it"):
        methods.solve(paper_problem, paper_keyframes, "ocp", options={"w_smooth": 1.0})
    with pytest.raises(InputError, match="must be >= 0"):
        methods.solve(paper_problem, paper_keyframes, "ocp", options={"w_jerk": -1.0})


def test_keyframe_modes_trade_off(paper_problem, paper_keyframes):
    """joint pins the glove's angles; both stays within a hair of them; tip is free to move
    along the redundant family (smoothness decides), all with exact fingertips."""
    grid = np.arange(24) / 24.0
    fg = paper_problem.hand["index"]
    measured = paper_keyframes["index"].angles_rad(fg.fixed_deg)
    dev = {}
    for mode in ("joint", "both", "tip"):
        opts = OcpOptions(keyframe_mode=mode, w_reg=0.0)
        sol, inputs, _ = solve_ocp(paper_problem, paper_keyframes, opts, grid)
        q_key = sol.q["index"][inputs.key_index["index"]]
        assert np.max(np.linalg.norm(fg.tip(q_key) - fg.tip(measured), axis=1)) <= 1e-6
        dev[mode] = float(np.degrees(np.abs(q_key - measured)).max())
    assert dev["joint"] <= 1e-9
    assert dev["both"] < 0.05
    assert dev["tip"] > dev["both"]
    assert OcpOptions(keyframe_mode="tip").weights[2] == 0.0
