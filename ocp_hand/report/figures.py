"""The report's figures (matplotlib, Agg), each saved as PNG and SVG with a caption.

Each function draws one figure into ``out_dir`` and returns a :class:`Figure` (file stem,
title, caption) or None when the problem gives it nothing to show.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull

from ..keyframes import KeyFrames
from ..model import Finger
from ..objects.scene import GraspObject, surface_points
from ..problem import Problem
from ..trajectory import Trajectory


@dataclass(frozen=True)
class Figure:
    """One figure: ``stem.png`` and ``stem.svg`` in the report's folder."""

    stem: str
    title: str
    caption: str


def _plt() -> Any:
    import matplotlib  # plotting only when a report is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, out_dir: Path, stem: str) -> None:
    fig.tight_layout()
    fig.savefig(out_dir / f"{stem}.png", dpi=90)
    fig.savefig(out_dir / f"{stem}.svg")
    _plt().close(fig)


def _pipelines(runs: dict[str, Trajectory]) -> dict[str, Trajectory]:
    return {m: t for m, t in runs.items() if "+" in m}


def interpolation_points(
    problem: Problem, keyframes: KeyFrames, runs: dict[str, Trajectory], out_dir: Path
) -> Figure | None:
    """Key-frame fingertip points and each interpolation's in-between points (Fig. 3-5, 18)."""
    by_interp: dict[str, Trajectory] = {}
    for m, t in _pipelines(runs).items():
        by_interp.setdefault(m.split("+")[0], t)
    if not by_interp:
        return None
    plt = _plt()
    names = problem.hand.names
    fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 4.2), squeeze=False)
    for ax, f in zip(axes[0], names, strict=True):
        tips = keyframes[f].tips(problem.hand[f])
        for interp, t in by_interp.items():
            target = t.fingers[f].target_mm
            if target is not None:
                ax.plot(target[:, 0], target[:, 1], ".-", ms=4, lw=0.8, label=interp)
        ax.plot(tips[:, 0], tips[:, 1], "ko", ms=5, label="key frames")
        ax.set_title(f"{f}: fingertip targets [mm]")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_aspect("equal", adjustable="datalim")
    axes[0, 0].legend(fontsize=7)
    _save(fig, out_dir, "interpolation_points")
    return Figure(
        "interpolation_points",
        "Key frames and in-between fingertip points per interpolation",
        "The key-frame fingertip points (black) and the in-between points each interpolation "
        "makes at the output frames (the paper's Fig. 3-5 and 18): x at the output times, y "
        "from the interpolant of y(x). Where the curves lie on top of each other, the choice "
        "of interpolation does not matter.",
    )


def ik_points_and_angles(
    problem: Problem, runs: dict[str, Trajectory], out_dir: Path
) -> Figure | None:
    """B (DIP) and C (PIP) positions and the joint angles over the frames, per IK method
    (Fig. 6-17, 19-22): the first finger, the linear-interpolation pipelines first."""
    pipes = _pipelines(runs)
    if not pipes:
        return None
    f = problem.hand.names[0]
    plt = _plt()
    n = len(pipes)
    fig, axes = plt.subplots(n, 2, figsize=(11, 2.8 * n), squeeze=False)
    for row, (m, t) in zip(axes, sorted(pipes.items()), strict=True):
        ft = t.fingers[f]
        pts = ft.points_mm
        names = ft.finger.point_names
        row[0].plot(pts[:, 1, 0], pts[:, 1, 1], "o-", ms=3, lw=0.8, label=f"{names[1]}")
        row[0].plot(pts[:, 2, 0], pts[:, 2, 1], "s-", ms=3, lw=0.8, label=f"{names[2]}")
        row[0].set_title(f"{m}: {names[1]} and {names[2]} positions (x, y) [mm]")
        row[0].set_aspect("equal", adjustable="datalim")
        q = np.degrees(ft.q_rad)
        for j in ft.finger.free_joints(include_cmc=ft.finger.dim == 3):
            row[1].plot(ft.time_s, q[:, j], ".-", ms=3, lw=0.8, label=ft.finger.joints[j])
        row[1].set_title(f"{m}: joint angles [deg]")
        row[1].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=7)
    axes[0, 1].legend(fontsize=7)
    _save(fig, out_dir, "ik_points_angles")
    fg = problem.hand[f]
    b_name, c_name = fg.point_names[1], fg.point_names[2]
    free = [fg.joints[j] for j in fg.free_joints(include_cmc=fg.dim == 3)]
    return Figure(
        "ik_points_angles",
        f"B and C positions and joint angles per IK method ({f})",
        f"For each interpolation + IK pipeline, the positions of B (the {b_name} joint) and C "
        f"(the {c_name} joint) over the frames, x and y, and the free joint angles "
        f"({', '.join(free)}; the paper's Fig. 6-17 and 19-22). Zig-zags are the IK jumping "
        f"along the family of poses that reach the same fingertip point.",
    )


def _draw_finger(ax: Any, finger: Finger, q_rad: np.ndarray, color: Any, alpha: float) -> None:
    pts = finger.points(q_rad[None, :])[0]  # tip, dip, pip, mcp
    chain = np.vstack([[0.0, 0.0], pts[3], pts[2], pts[1], pts[0]])
    ax.plot(chain[:, 0], chain[:, 1], "-o", color=color, alpha=alpha, ms=2.5, lw=1.5)


VIEWS_3D: tuple[tuple[str, int, int], ...] = (
    ("palm view (z across, y distal)", 2, 1),
    ("side view (x palmar, y distal)", 0, 1),
)
"""The 3D figures' two projections: (title, horizontal axis, vertical axis) of the palm
frame (0 x palmar, 1 y distal, 2 z toward the little finger)."""


def hand_3d(
    problem: Problem, runs: dict[str, Trajectory], method: str, out_dir: Path
) -> Figure | None:
    """The 3D hand's poses over the grasp from two views, with every fingertip's path."""
    t = runs.get(method)
    if t is None or problem.hand.dim != 3:
        return None
    plt = _plt()
    cmap = plt.get_cmap("viridis")
    fig, axes = plt.subplots(1, 2, figsize=(12, 6), squeeze=False)
    for ax, (title, a, b) in zip(axes[0], VIEWS_3D, strict=True):
        for f, ft in t.fingers.items():
            n = ft.time_s.size
            idx = sorted({*range(0, n, max(1, n // 6)), n - 1})
            pts = ft.points_mm  # (n, P, 3), tip first
            for c, i in enumerate(idx):
                chain = pts[i, ::-1]  # base to tip
                ax.plot(chain[:, a], chain[:, b], "-o", color=cmap(c / max(1, len(idx) - 1)),
                        ms=2, lw=1.2, alpha=0.85)  # fmt: skip
            ax.plot(pts[:, 0, a], pts[:, 0, b], "k:", lw=0.8)
            ax.annotate(f, pts[-1, 0, [a, b]], fontsize=7)
        bases = np.array([ft.points_mm[0, -1] for ft in t.fingers.values()])
        mcps = np.array(
            [ft.points_mm[0, ft.finger.point_names.index("mcp")] for ft in t.fingers.values()]
        )
        palm = np.vstack([bases, mcps[::-1], bases[:1]])
        ax.fill(palm[:, a], palm[:, b], color="0.85", alpha=0.5, lw=0)
        end_s = max(float(ft.time_s[-1]) for ft in t.fingers.values())
        for obj in problem.objects:
            outline = object_outline(obj, a, b, end_s)  # a moving one where the grasp ends
            ax.fill(outline[:, 0], outline[:, 1], color="tab:orange", alpha=0.3, lw=0)
            ax.annotate(obj.name, outline.mean(axis=0), fontsize=8, color="tab:orange")
            if obj.path is not None:
                centres = obj.path.at(np.linspace(0.0, end_s, 50))[1]
                ax.plot(centres[:, a], centres[:, b], "--", color="tab:orange", lw=0.8)
        ax.set_title(title)
        ax.set_xlabel("xyz"[a] + " [mm]")
        ax.set_ylabel("xyz"[b] + " [mm]")
        ax.set_aspect("equal", adjustable="datalim")
    _save(fig, out_dir, "hand_3d")
    return Figure(
        "hand_3d",
        f"The hand in 3D over the grasp ({method})",
        f"Every finger's bones at evenly spaced frames of the {method} trajectory, dark to "
        "light in time, in the palm frame from two views (looking at the palm, and from the "
        "radial side); dotted, each fingertip's path; grey, the palm between the finger bases "
        "and the MCP joints at the first frame"
        + (
            "; orange, the objects' outlines (a moving one where the grasp ends, its centre's "
            "path dashed)."
            if problem.objects
            else "."
        ),
    )


def object_outline(obj: GraspObject, a: int, b: int, t_s: float | None = None) -> np.ndarray:
    """The outline (m, 2) [mm] of an object (at time ``t_s``: a moving one) seen along the
    palm-frame axis that is neither ``a`` nor ``b``: the convex hull of its surface (a fine
    mesh of the shape) projected."""
    pts = surface_points(obj, t_s)[:, [a, b]]
    hull = ConvexHull(pts)
    return pts[np.r_[hull.vertices, hull.vertices[:1]]]


def grasp_sequence(
    problem: Problem, runs: dict[str, Trajectory], method: str, out_dir: Path
) -> Figure | None:
    """The poses of the whole grasp as a sequence, every finger, one method."""
    t = runs.get(method)
    if t is None or problem.hand.dim != 2:  # the 3D hand: hand_3d
        return None
    plt = _plt()
    names = problem.hand.names
    fig, axes = plt.subplots(1, len(names), figsize=(3.6 * len(names), 4), squeeze=False)
    cmap = plt.get_cmap("viridis")
    for ax, f in zip(axes[0], names, strict=True):
        ft = t.fingers[f]
        k = max(1, ft.time_s.size // 8)
        idx = list(range(0, ft.time_s.size, k))
        if idx[-1] != ft.time_s.size - 1:
            idx.append(ft.time_s.size - 1)
        for n, i in enumerate(idx):
            _draw_finger(ax, ft.finger, ft.q_rad[i], cmap(n / max(1, len(idx) - 1)), 0.9)
        ax.set_title(f"{f}: {ft.time_s[idx[0]]:.2f}-{ft.time_s[idx[-1]]:.2f} s")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [mm]")
    _save(fig, out_dir, "grasp_sequence")
    return Figure(
        "grasp_sequence",
        f"The grasp as a sequence of poses ({method})",
        f"Every finger's links (metacarpal, proximal, middle, distal) at evenly spaced frames "
        f"of the {method} trajectory, dark to light in time (the paper's final grasp picture).",
    )


def ground_truth(
    problem: Problem,
    runs: dict[str, Trajectory],
    truth_t: np.ndarray | None,
    truth_deg: dict[str, np.ndarray] | None,
    out_dir: Path,
) -> Figure | None:
    """Joint angles of every method against the recorded ones (a CyberGlove problem)."""
    if truth_t is None or truth_deg is None:
        return None
    plt = _plt()
    f = problem.hand.names[0]
    fg = problem.hand[f]
    # the planar recording's columns are mcp, pip, dip; the 3D one's every joint
    cols = [1, 2, 3] if fg.dim == 2 else list(fg.free_joints())
    fig, axes = plt.subplots(1, len(cols), figsize=(5 * len(cols), 3.8), squeeze=False)
    for c, (j, ax) in enumerate(zip(cols, axes[0], strict=True)):
        recorded = truth_deg[f][:, c] if fg.dim == 2 else truth_deg[f][:, j]
        ax.plot(truth_t, recorded, "k-", lw=2.5, alpha=0.35, label="recorded")
        for m, t in runs.items():
            ft = t.fingers[f]
            ax.plot(ft.time_s, np.degrees(ft.q_rad[:, j]), lw=0.9, label=m)
        ax.set_title(f"{f} {fg.joints[j]} [deg]")
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=7)
    _save(fig, out_dir, "ground_truth")
    return Figure(
        "ground_truth",
        f"Joint angles against the recording ({f})",
        "Each method's joint angles (from the key frames every 80 ms only) against every "
        "recorded sample of the glove (grey): the samples between key frames are the ground "
        "truth the joint errors in the table are measured on.",
    )


def solve_time(runs: dict[str, Trajectory], out_dir: Path) -> Figure | None:
    """Solve time and iterations per method."""
    if not runs:
        return None
    plt = _plt()
    names = list(runs)
    wall = [max(runs[m].result.timings.wall_s, 1e-6) * 1e3 for m in names]
    its = [max(runs[m].result.iterations, 0) for m in names]
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.35 * len(names) + 1.5), squeeze=False)
    axes[0, 0].barh(names, wall)
    axes[0, 0].set_xscale("log")
    axes[0, 0].set_xlabel("solve time [ms]")
    axes[0, 1].barh(names, [max(i, 0.5) for i in its])
    axes[0, 1].set_xscale("log")
    axes[0, 1].set_xlabel("iterations")
    for ax in axes[0]:
        ax.invert_yaxis()
    _save(fig, out_dir, "solve_time")
    return Figure(
        "solve_time",
        "Solve time and iterations per method",
        "Wall time of each method on the whole problem (log scale) and its iterations summed "
        "over frames and fingers (the joint-space methods have none).",
    )


def family_of_poses(finger: Finger, tip_mm: np.ndarray, samples: int = 721) -> np.ndarray:
    """The poses (cmc fixed, mcp free) whose fingertip is ``tip_mm``, within the bounds:
    rows (mcp, pip, dip) [deg]; for each mcp the DIP-PIP pair closes the two-link chain
    from the PIP joint (both elbow solutions)."""
    lengths = finger.lengths_mm  # metacarpal, proximal, middle, distal
    cmc = np.radians(finger.cmc_deg)
    lo, hi = np.degrees(finger.lower_rad), np.degrees(finger.upper_rad)
    out = []
    for mcp in np.linspace(lo[1], hi[1], samples):
        a = cmc + np.radians(mcp)
        d = np.array([lengths[0] * np.sin(cmc), lengths[0] * np.cos(cmc)])
        c = d + lengths[1] * np.array([np.sin(a), np.cos(a)])
        r = tip_mm - c
        dist = np.hypot(*r)
        l2, l1 = lengths[2], lengths[3]
        cos_dip = (dist**2 - l2**2 - l1**2) / (2 * l2 * l1)
        if abs(cos_dip) > 1:
            continue
        for dip in (np.arccos(cos_dip), -np.arccos(cos_dip)):
            # direction of the middle link: angle of r minus the triangle's angle
            phi = np.arctan2(r[0], r[1]) - np.arctan2(l1 * np.sin(dip), l2 + l1 * np.cos(dip))
            pip = phi - a
            q = np.array([mcp, *np.degrees([(pip + np.pi) % (2 * np.pi) - np.pi, dip])])
            if np.all(q >= lo[1:] - 1e-9) and np.all(q <= hi[1:] + 1e-9):
                out.append(q)
    return np.array(out).reshape(-1, 3)


FAMILY_TIP_TOL_MM = 1e-9
"""A pose of :func:`family_of_poses_3d` reaches its fingertip point this closely."""


def family_of_poses_3d(
    finger: Finger, tip_mm: np.ndarray, along: str = "mcp", samples: int = 961
) -> tuple[tuple[str, ...], np.ndarray]:
    """Poses of a 3D finger with four free joints (a long finger with its palm arch fixed:
    ``mcp_abd``, ``mcp``, ``pip``, ``dip``) that put its fingertip on ``tip_mm`` [mm] within
    its bounds: a one-parameter family, swept along joint ``along`` (a grid over its
    bounds), the three others found by Newton's method on the three fingertip equations
    from starts spread over their bounds; poses found twice are kept once.

    Returns
    -------
    joints : tuple of str
        The free joints, in the finger's order (the columns of ``poses``).
    poses : ndarray, shape (m, 4)
        The poses [deg], sorted by ``along``.
    """
    lo, hi = finger.lower_rad, finger.upper_rad
    free = [i for i in range(finger.n_joints) if hi[i] > lo[i]]
    names = tuple(finger.joints[i] for i in free)
    if len(free) != finger.task_dim + 1 or along not in names:
        raise ValueError(f"{finger.name}: a one-parameter family needs four free joints")
    sweep = free[names.index(along)]
    solve = [i for i in free if i != sweep]
    base = 0.5 * (lo + hi)
    out: list[np.ndarray] = []
    starts = [lo[solve] + f * (hi[solve] - lo[solve]) for f in (0.2, 0.5, 0.8)]
    for value in np.linspace(lo[sweep], hi[sweep], samples):
        for start in starts:
            q = base.copy()
            q[sweep], q[solve] = value, start
            for _ in range(40):
                tip, jac = finger.task_tips_and_jacobians(q[None, :])
                r = finger.task_targets(tip_mm[None, :])[0] - tip[0]
                if np.linalg.norm(r) <= FAMILY_TIP_TOL_MM:
                    break
                try:
                    q[solve] += np.linalg.solve(jac[0][:, solve], r)
                except np.linalg.LinAlgError:
                    break
            tip, _ = finger.task_tips_and_jacobians(q[None, :])
            ok = np.linalg.norm(finger.task_targets(tip_mm[None, :])[0] - tip[0])
            inside = np.all(q[free] >= lo[free] - 1e-9) and np.all(q[free] <= hi[free] + 1e-9)
            if ok <= FAMILY_TIP_TOL_MM and inside:
                pose = np.degrees(q[free])
                if not any(np.abs(pose - o).max() < 1e-6 for o in out[-6:]):
                    out.append(pose)
    poses = np.array(out).reshape(-1, len(free))
    return names, poses[np.argsort(poses[:, names.index(along)], kind="stable")]


def redundancy_3d(
    problem: Problem, runs: dict[str, Trajectory], out_dir: Path, tol_mm: float = 0.05
) -> tuple[Figure | None, dict[str, Any]]:
    """The 3D hand's redundancy: for the index finger (four free joints, three fingertip
    coordinates) every pose reaching its fingertip target at the middle frame, and where
    each method whose fingertip is on that point landed."""
    ref = next((t for m, t in runs.items() if m.startswith("linear+")), None)
    if ref is None or "index" not in problem.hand.names:
        return None, {}
    finger = problem.hand["index"]
    ft = ref.fingers["index"]
    if ft.target_mm is None:
        return None, {}
    k = ft.time_s.size // 2
    target = ft.target_mm[k]
    try:
        names, fam = family_of_poses_3d(finger, target)
    except ValueError:
        return None, {}
    if fam.size == 0:
        return None, {}
    cols = [finger.joints.index(j) for j in names]
    landed: dict[str, list[float]] = {}
    for m, tr in runs.items():
        g = tr.fingers["index"]
        i = int(np.argmin(np.abs(g.time_s - ft.time_s[k])))
        if np.linalg.norm(g.points_mm[i, 0] - target) <= tol_mm:
            landed[m] = np.degrees(g.q_rad[i, cols]).tolist()
    plt = _plt()
    others = [j for j in names if j != "mcp"]
    fig, axes = plt.subplots(1, len(others), figsize=(14, 4), squeeze=False)
    x = names.index("mcp")
    for ax, name in zip(axes[0], others, strict=True):
        c = names.index(name)
        ax.plot(fam[:, x], fam[:, c], "k.", ms=1.5, alpha=0.5, label="all poses reaching it")
        for m, q in landed.items():
            ax.plot(q[x], q[c], "o", ms=7, label=m)
        ax.set_xlabel("mcp [deg]")
        ax.set_ylabel(f"{name} [deg]")
        ax.ticklabel_format(axis="y", useOffset=False)
        values = [*fam[:, c], *(q[c] for q in landed.values())]
        mid, half = 0.5 * (max(values) + min(values)), 0.5 * (max(values) - min(values))
        ax.set_ylim(mid - max(half, 1.0) * 1.1, mid + max(half, 1.0) * 1.1)  # at least 2 deg
    axes[0, 0].legend(fontsize=7)
    _save(fig, out_dir, "redundancy")
    mcp_landed = [q[x] for q in landed.values()]
    info = {
        "finger": "index",
        "time_s": float(ft.time_s[k]),
        "tip_mm": target.tolist(),
        "joints": list(names),
        "mcp_range_deg": [float(fam[:, x].min()), float(fam[:, x].max())],
        "landed": landed,
    }
    spread = (
        f" The methods on it landed {max(mcp_landed) - min(mcp_landed):.1f} deg of MCP apart."
        if len(mcp_landed) > 1
        else ""
    )
    return (
        Figure(
            "redundancy",
            "The redundancy in 3D: every pose of the index finger that reaches one point",
            f"Four free joints (abduction, MCP, PIP, DIP), three fingertip coordinates: at t = "
            f"{ft.time_s[k]:.3f} s the index fingertip target ({target[0]:.1f}, "
            f"{target[1]:.1f}, {target[2]:.1f}) mm in the palm frame is reached by a "
            f"one-parameter family of poses within the bounds (MCP from {fam[:, x].min():.1f} "
            f"to {fam[:, x].max():.1f} deg; each panel one of the other joints against MCP). "
            f"Dots: where each method whose fingertip is on that point landed.{spread} "
            f"Frame-wise IK picks a pose by where its iteration starts; the trajectory "
            f"optimisation by smoothness and the glove's angles.",
        ),
        info,
    )


def redundancy(
    problem: Problem, runs: dict[str, Trajectory], out_dir: Path, tol_mm: float = 0.05
) -> tuple[Figure | None, dict[str, Any]]:
    """The one-parameter family of poses reaching one fingertip point, and where each method
    landed on it; the point is the linear-interpolation target at the middle frame (the 3D
    hand: :func:`redundancy_3d`)."""
    if problem.hand.dim == 3:
        return redundancy_3d(problem, runs, out_dir, tol_mm)
    ref = next((t for m, t in runs.items() if m.startswith("linear+")), None)
    if ref is None:
        return None, {}
    f = problem.hand.names[0]
    ft = ref.fingers[f]
    k = ft.time_s.size // 2
    if ft.target_mm is None:
        return None, {}
    target = ft.target_mm[k]
    fam = family_of_poses(ft.finger, target)
    if fam.size == 0:
        return None, {}
    landed: dict[str, list[float]] = {}
    for m, t in runs.items():
        g = t.fingers[f]
        i = int(np.argmin(np.abs(g.time_s - ft.time_s[k])))
        if np.linalg.norm(g.points_mm[i, 0] - target) <= tol_mm:
            landed[m] = np.degrees(g.q_rad[i, 1:]).tolist()
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), squeeze=False)
    for ax, j, name in ((axes[0, 0], 1, "pip"), (axes[0, 1], 2, "dip")):
        ax.plot(fam[:, 0], fam[:, j], "k.", ms=1.5, alpha=0.5, label="all poses reaching it")
        for m, q in landed.items():
            ax.plot(q[0], q[j], "o", ms=7, label=m)
        ax.set_xlabel("mcp [deg]")
        ax.set_ylabel(f"{name} [deg]")
    axes[0, 0].legend(fontsize=7)
    _save(fig, out_dir, "redundancy")
    info = {
        "finger": f,
        "time_s": float(ft.time_s[k]),
        "tip_mm": target.tolist(),
        "mcp_range_deg": [float(fam[:, 0].min()), float(fam[:, 0].max())],
        "landed": landed,
    }
    return (
        Figure(
            "redundancy",
            "The redundancy: every pose that reaches one fingertip point",
            f"Three angles, two fingertip coordinates: at t = {ft.time_s[k]:.3f} s the "
            f"{f} fingertip target ({target[0]:.1f}, {target[1]:.1f}) mm is reached by a "
            f"one-parameter family of poses within the bounds (mcp from "
            f"{fam[:, 0].min():.1f} to {fam[:, 0].max():.1f} deg). Dots: where each method "
            f"whose fingertip is on that point landed. Nothing in the frame-wise IK chooses "
            f"among them; the trajectory optimisation chooses by smoothness and the glove's "
            f"angles.",
        ),
        info,
    )


def figures_for(
    problem: Problem,
    keyframes: KeyFrames,
    runs: dict[str, Trajectory],
    out_dir: Path,
    truth: tuple[np.ndarray, dict[str, np.ndarray]] | None = None,
    sequence_method: str | None = None,
) -> tuple[list[Figure], dict[str, Any]]:
    """Every figure the runs give (and the redundancy figure's numbers)."""
    method = sequence_method or next((m for m in ("ocp", *runs) if m in runs), next(iter(runs), ""))
    figs: Sequence[Figure | None] = [
        interpolation_points(problem, keyframes, runs, out_dir),
        ik_points_and_angles(problem, runs, out_dir),
        grasp_sequence(problem, runs, method, out_dir),
        hand_3d(problem, runs, method, out_dir),
        ground_truth(
            problem, runs, truth[0] if truth else None, truth[1] if truth else None, out_dir
        ),
        solve_time(runs, out_dir),
    ]
    red, info = redundancy(problem, runs, out_dir)
    return [f for f in [*figs, red] if f is not None], info
