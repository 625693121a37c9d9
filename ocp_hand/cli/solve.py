"""``ocp-hand solve`` and ``ocp-hand methods``."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from ..errors import InputError, StrictError
from ..methods import REGISTRY, solve
from ..objects.correct import STRICT_DEPTH_MM
from ..options import parse_assignment
from ..problem import load_problem
from ..progress import StderrProgress, reporting
from ..registry import TAGS
from ..sizing import MAX_ROWS
from ..sources import load_keyframes
from ..timegrid import SAMPLE_AT
from ..trajectory import Trajectory, check_output_path, write_trajectory
from .numbers import COUNT, number


def _fmt_mm(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:.3g} mm"


def summary_line(traj: Trajectory, out: str) -> str:
    """The one-line summary ``solve`` prints: frames and their statuses, errors, time."""
    r = traj.result
    return (
        f"{traj.method} on {traj.problem}: {len(traj.fingers)} finger(s), {traj.rows} rows; "
        f"frames: {r.status_summary()}; key-frame tip error {_fmt_mm(r.keyframe_error_mm)}, "
        f"in-between {_fmt_mm(r.inbetween_error_mm)}; bound violation "
        f"{r.bound_violation_deg:.3g} deg; {r.timings.wall_s * 1e3:.1f} ms"
        + (
            f" (and {r.timings.startup_s * 1e3:.0f} ms loading the method's code)"
            if r.timings.startup_s >= 0.001
            else ""
        )
        + ("" if r.success else f"; {r.status.upper()}")
        + _objects_summary(r.details.get("objects"))
        + _repair_summary(r.details.get("repair"))
        + f" -> {out}"
    )


def _objects_summary(record: dict[str, Any] | None) -> str:
    """``; objects: ...`` of a problem with objects: the key frames moved, the answer's
    deepest penetration at its frames (and, with a staying contact, how far its pad leaves
    the surface)."""
    if not record:
        return ""
    deep = record.get("trajectory", {}).get("max_depth_mm", 0.0)
    stay = record.get("stay_max_mm")
    return (
        f"; objects: {record['inside']} key frame(s) moved out (deepest {record['deepest_mm']:.3g}"
        f" mm), {record['on_contact']} onto a contact; the trajectory's deepest {deep:.3g} mm"
        + ("" if stay is None else f"; held pads off the surface by {stay:.3g} mm at most")
    )


def _repair_summary(record: dict[str, Any] | None) -> str:
    """``; N key frames repaired (finger n, ...)`` when some were filled in."""
    if not record or not record["total"]:
        return ""
    per = ", ".join(f"{f} {n}" for f, n in record["repaired"].items())
    return f"; {record['total']} key frame(s) repaired ({per})"


def collect_options(args: argparse.Namespace) -> dict[str, Any]:
    """The method options of ``--option KEY=VALUE`` and the named flags (``--ik-start``)."""
    options: dict[str, Any] = {}
    for text in args.option or []:
        key, value = parse_assignment(text)
        options[key] = value
    if args.ik_start is not None:
        if "start" in options:
            raise InputError("--ik-start and --option start=... both given")
        options["start"] = args.ik_start
    return options


def cmd_solve(args: argparse.Namespace) -> int:
    """Solve a problem and write its trajectory."""
    out = check_output_path(args.output)
    problem = load_problem(args.problem)
    keyframes = load_keyframes(problem, args.keyframes)
    shown = StderrProgress()
    try:
        with reporting(shown):
            traj = solve(
                problem,
                keyframes,
                args.method,
                fps=args.fps,
                sample_at=args.sample_at,
                clip=args.clip,
                options=collect_options(args),
                max_rows=args.max_rows,
                strict_objects_mm=STRICT_DEPTH_MM if args.strict else None,
            )
    finally:
        shown.close()
    if args.strict and traj.result.warnings:
        raise StrictError(
            f"--strict: {len(traj.result.warnings)} quality warning(s) above; "
            f"nothing written to {out}"
        )
    write_trajectory(traj, out, extra={"keyframes": keyframes.source})
    print(summary_line(traj, str(out)))
    return 0


def cmd_methods(args: argparse.Namespace) -> int:
    """List the registered methods with their tags."""
    if args.family is not None and args.family not in REGISTRY.families():
        raise InputError(
            f"--family {args.family!r}: unknown family; known: {', '.join(REGISTRY.families())}"
        )
    if args.tag is not None and args.tag not in TAGS:
        raise InputError(f"--tag {args.tag!r}: unknown tag; known: {', '.join(TAGS)}")
    rows = [
        {"name": e.name, "tag": e.tag, "family": e.family, "description": e.description}
        for e in REGISTRY
        if (args.family is None or e.family == args.family)
        and (args.tag is None or e.tag == args.tag)
    ]
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    width = max((len(r["name"]) for r in rows), default=0)
    for r in rows:
        print(f"{r['name']:<{width}}  {r['tag']:<12} {r['family']:<5}  {r['description']}")
    return 0


def add_commands(sub: Any) -> None:
    """Add ``solve`` and ``methods`` to the ``ocp-hand`` subparsers ``sub``."""
    s = sub.add_parser("solve", help="solve a problem and write its trajectory")
    s.add_argument("problem", help="problem TOML file (see problems/)")
    s.add_argument("--keyframes", help="key-frame file (CSV or JSON), overriding the problem's")
    s.add_argument("--method", help="registered method (see `ocp-hand methods`)")
    s.add_argument("--fps", type=number(">0", unit="1/s"), help="output frame rate [1/s]")
    s.add_argument("--clip", action="store_true", help="clip out-of-bound key frames, warning")
    s.add_argument(
        "--ik-start",
        metavar="{warm,keyframe,mid,zero}",
        help="IK initial point (pipelines only; the same as --option start=...)",
    )
    s.add_argument(
        "-O",
        "--option",
        action="append",
        metavar="KEY=VALUE",
        help="a method option ([ik] or [ocp] key, TOML value), repeatable; "
        "one the method does not take is an error",
    )
    s.add_argument(
        "--sample-at",
        choices=SAMPLE_AT,
        default="grid",
        help="write frames on the output grid (default) or at the key-frame times",
    )
    s.add_argument(
        "--strict",
        action="store_true",
        help="exit 3, writing nothing, when a frame did not converge or a target is beyond "
        "reach; with objects, a key frame more than 1 mm inside one is an error (exit 2)",
    )
    s.add_argument(
        "--max-rows",
        type=COUNT,
        default=MAX_ROWS,
        metavar="N",
        help=f"refuse a request of more output rows, frames x fingers ({MAX_ROWS:,})",
    )
    s.add_argument("-o", "--output", required=True, help="output file, .csv or .json")
    s.set_defaults(func=cmd_solve)

    m = sub.add_parser("methods", help="list the registered methods and their tags")
    m.add_argument("--json", action="store_true", help="machine-readable list")
    m.add_argument("--family", help="only this family (joint, paper, ik, ocp)")
    m.add_argument("--tag", help=f"only this tag ({', '.join(TAGS)})")
    m.set_defaults(func=cmd_methods)
