"""The ``ocp-hand`` command. Thin: it parses arguments and calls the library."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import methods as methods_mod
from .errors import OcpHandError


def _cmd_solve(args: argparse.Namespace) -> int:
    from .problem import load_keyframes, load_problem
    from .trajectory import write_trajectory

    out = Path(args.output)
    if out.suffix.lower() not in (".csv", ".json"):
        raise OcpHandError(f"{out}: unknown output format {out.suffix!r}; use .csv or .json")
    problem = load_problem(args.problem)
    keyframes = load_keyframes(problem, args.keyframes)
    options: dict[str, object] = {}
    if args.ik_start:
        options["start"] = args.ik_start
    traj = methods_mod.solve(
        problem,
        keyframes,
        args.method,
        fps=args.fps,
        sample_at=args.sample_at,
        clip=args.clip,
        options=options,
    )
    write_trajectory(traj, out, extra={"keyframes": keyframes.source})
    n = sum(len(ft.time_s) for ft in traj.fingers.values())
    res = [ft.residual_mm for ft in traj.fingers.values()]
    all_res = np.concatenate(res) if res else np.array([])
    finite = all_res[np.isfinite(all_res)]
    worst = f"{finite.max():.3g} mm" if finite.size else "n/a"
    print(
        f"{traj.method} on {problem.name}: {len(traj.fingers)} finger(s), {n} rows, "
        f"max tip error vs targets {worst}, "
        f"max bound violation {traj.max_bound_violation_deg():.3g} deg, "
        f"{traj.stats.get('wall_time_s', float('nan')) * 1e3:.1f} ms -> {out}"
    )
    return 0


def _cmd_methods(args: argparse.Namespace) -> int:
    rows = [
        {"name": m.name, "family": m.family, "description": m.description}
        for m in methods_mod.all_methods()
        if args.family is None or m.family == args.family
    ]
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        width = max(len(r["name"]) for r in rows) if rows else 0
        for r in rows:
            print(f"{r['name']:<{width}}  [{r['family']}] {r['description']}")
    return 0


def _cmd_make_keyframes(args: argparse.Namespace) -> int:
    from .grasps import GENERATORS
    from .keyframes import write_keyframes

    kf = GENERATORS[args.grasp]()
    comment = (
        f"Made by `ocp-hand make-keyframes {args.grasp}` (ocp_hand.grasps.{args.grasp}_grasp):\n"
        "minimum-jerk closing s = 10 tau^3 - 15 tau^4 + 6 tau^5 from the open hand (0 deg)\n"
        "to the closed pose in ocp_hand.grasps, key frames every 80 ms; cmc fixed at 45 deg."
    )
    write_keyframes(kf, args.output, comment)
    print(f"wrote {sum(len(k) for k in kf.fingers.values())} key-frame rows -> {args.output}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ocp-hand``."""
    p = argparse.ArgumentParser(
        prog="ocp-hand",
        description="Key frames of a human grasp to a smooth, valid joint trajectory.",
    )
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("solve", help="solve a problem and write its trajectory")
    s.add_argument("problem", help="problem TOML file (see problems/)")
    s.add_argument("--keyframes", help="key-frame file (CSV or JSON), overriding the problem's")
    s.add_argument("--method", help="registered method (see `ocp-hand methods`)")
    s.add_argument("--fps", type=float, help="output frame rate [1/s]")
    s.add_argument("--clip", action="store_true", help="clip out-of-bound key frames, warning")
    s.add_argument("--ik-start", help="IK initial point: warm, keyframe, mid, zero")
    s.add_argument(
        "--sample-at",
        choices=("grid", "keyframes"),
        default="grid",
        help="write frames on the output grid (default) or at the key-frame times",
    )
    s.add_argument("-o", "--output", required=True, help="output file, .csv or .json")
    s.set_defaults(func=_cmd_solve)

    m = sub.add_parser("methods", help="list the registered methods")
    m.add_argument("--json", action="store_true", help="machine-readable list")
    m.add_argument("--family", help="only this family (joint, paper, ik, ocp)")
    m.set_defaults(func=_cmd_methods)

    k = sub.add_parser("make-keyframes", help="write a shipped synthetic key-frame set")
    k.add_argument("grasp", choices=("paper", "power"))
    k.add_argument("-o", "--output", required=True)
    k.set_defaults(func=_cmd_make_keyframes)

    from . import cli_extra

    cli_extra.add_commands(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ocp-hand``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        try:
            status = int(args.func(args))
        except OcpHandError as exc:
            for w in caught:
                print(f"ocp-hand: warning: {w.message}", file=sys.stderr)
            print(f"ocp-hand: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print("ocp-hand: interrupted", file=sys.stderr)
            return 130
    for w in caught:
        if issubclass(w.category, UserWarning):
            print(f"ocp-hand: warning: {w.message}", file=sys.stderr)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
