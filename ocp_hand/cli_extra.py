"""Subcommands beyond solve/methods: bench, reports, data converters."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import BLOCKS, run_bench

    if args.list:
        for name, fn in BLOCKS.items():
            print(f"{name:16s} {(fn.__doc__ or '').strip().splitlines()[0]}")
        return 0
    if args.summary:
        from .bench import summary_markdown

        print(summary_markdown(Path(args.out)))
        return 0
    written = run_bench(args.blocks or None, Path(args.out), repeats=args.repeats)
    for name, path in written.items():
        print(f"{name}: {path}")
    return 0


def _cmd_cyberglove(args: argparse.Namespace) -> int:
    from .cyberglove import FINGER_COLUMNS, find_repetition, load_repetitions
    from .keyframes import write_keyframes

    if args.list:
        for rep in load_repetitions(args.data):
            print(f"{rep.label}: {rep.time_s.size} samples, {rep.time_s[-1] - rep.time_s[0]:.2f} s")
        return 0
    if args.output is None:
        from .errors import InputError

        raise InputError("keyframes-from-cyberglove: -o/--output is required (or --list)")
    rep = find_repetition(args.data, args.subject, args.object, args.repetition)
    fingers = tuple(args.fingers.split(",")) if args.fingers else tuple(FINGER_COLUMNS)
    kf = rep.keyframes(args.step, fingers, cmc_deg=args.cmc)
    comment = (
        f"Key frames from the CyberGlove reach-to-grasp data (West and Hogan, Zenodo "
        f"10.5281/zenodo.14532969), {rep.label}:\nthe recorded samples nearest to every "
        f"{args.step * 1000:g} ms; flexion-positive degrees; cmc set to {args.cmc:g} deg.\n"
        f"Made by `ocp-hand keyframes-from-cyberglove --subject {args.subject} --object "
        f"{args.object} --repetition {args.repetition}`."
    )
    write_keyframes(kf, args.output, comment)
    print(
        f"{rep.label}: {len(kf[fingers[0]])} key frames x {len(fingers)} fingers -> {args.output}"
    )
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .problem import load_problem
    from .report import write_report

    problem = load_problem(args.problem)
    methods = args.methods.split(",") if args.methods else list(problem.compare)
    if not methods:
        methods = [problem.default_method]
    out = Path(args.output or f"reports/{problem.name}.md")
    write_report(problem, methods, out)
    print(f"{problem.name}: {len(methods)} methods -> {out} (+ {out.with_suffix('.png').name})")
    return 0


def add_commands(sub: Any) -> None:
    """Add the extra subcommands to the ``ocp-hand`` subparsers ``sub``."""
    b = sub.add_parser("bench", help="run benchmarks, JSON into reports/bench/")
    b.add_argument("blocks", nargs="*", help="blocks to run (default: all; --list shows them)")
    b.add_argument("--out", default="reports/bench", help="output directory")
    b.add_argument("--repeats", type=int, default=3, help="timed repeats per measurement")
    b.add_argument("--list", action="store_true", help="list the blocks")
    b.add_argument(
        "--summary", action="store_true", help="print Markdown tables of the JSON already in --out"
    )
    b.set_defaults(func=_cmd_bench)

    c = sub.add_parser(
        "keyframes-from-cyberglove",
        help="key frames every 80 ms from a CyberGlove reach-to-grasp repetition",
    )
    c.add_argument(
        "--data",
        default="../shared/data/cyberglove-reach-to-grasp",
        help="directory with the .mat files",
    )
    c.add_argument("--subject", type=int, default=1, help="subject 1-7")
    c.add_argument(
        "--object",
        default="scissors",
        help="scissors, zip_tie, screwdriver, wire_harness_tied, wire_harness_untied",
    )
    c.add_argument("--repetition", type=int, default=1, help="repetition number, from 1")
    c.add_argument("--step", type=float, default=0.08, help="key-frame spacing [s]")
    c.add_argument("--fingers", help="comma-separated (default: index,middle,ring,little)")
    c.add_argument("--cmc", type=float, default=45.0, help="cmc angle to write [deg]")
    c.add_argument("--list", action="store_true", help="list the repetitions")
    c.add_argument("-o", "--output", help="key-frame file, .csv or .json")
    c.set_defaults(func=_cmd_cyberglove)

    r = sub.add_parser("report", help="method-comparison report (Markdown + PNG)")
    r.add_argument("problem", help="problem TOML file")
    r.add_argument("--methods", help="comma-separated methods (default: the problem's compare)")
    r.add_argument("-o", "--output", help="Markdown file (default: reports/<problem>.md)")
    r.set_defaults(func=_cmd_report)
