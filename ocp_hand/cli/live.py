"""The ``ocp-hand live`` and ``ocp-hand rig simulate`` commands (parsers only; the commands,
in :mod:`ocp_hand.cli.live_commands`, are imported when one runs)."""

from __future__ import annotations

import argparse
from typing import Any

from ..live.realtime import DEFAULT_PRIORITY
from ..rig import RIGS
from .glove import add_bus_args, add_fault_args
from .lazy import lazy
from .numbers import AT_SECONDS, COUNT, NON_NEGATIVE, SECONDS, number

SETPOINT_RATE = number(">0", "<=1000", unit="Hz")
"""The live loop's setpoint rate: up to 1 kHz."""

COMMANDS = "ocp_hand.cli.live_commands"


def _rig_faults(p: argparse.ArgumentParser, prefix: str = "") -> None:
    p.add_argument(
        f"--{prefix}joint-stops",
        metavar="FINGER.JOINT@S",
        help="that joint stops following at S s (a following-error fault)",
    )
    p.add_argument(f"--{prefix}drive-fault-at", type=AT_SECONDS, metavar="S", help="a drive fault")
    p.add_argument(f"--{prefix}silent-at", type=AT_SECONDS, metavar="S", help="the rig goes silent")


def _latency(text: str) -> int | None:
    """``--cpu-latency``: microseconds, or ``none`` for no request."""
    if text.strip().lower() == "none":
        return None
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number of us or 'none': {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 [us] or 'none', got {text!r}")
    return value


def add_commands(sub: Any) -> None:
    """Add ``live`` and ``rig`` to the ``ocp-hand`` subparsers ``sub``."""
    lv = sub.add_parser("live", help="glove on CAN -> receding-horizon OCP -> rig on CAN")
    lv.add_argument("problem", help="problem .toml (hand, bounds, [ocp] options)")
    add_bus_args(lv, "glove-")
    lv.add_argument("--rig", default="dbc", help=f"rig back-end: {' or '.join(RIGS.names())}")
    add_bus_args(lv, "rig-")
    lv.add_argument("--eds", help="canopen: the EDS file of the joint drives")
    lv.add_argument("--node-ids", help="canopen: node IDs, finger.joint=ID,... (default 1..)")
    lv.add_argument("--rate", type=SETPOINT_RATE, default=100.0, help="setpoint rate [Hz] (100)")
    lv.add_argument("--period", type=SECONDS, default=0.08, help="key-frame period [s] (0.08)")
    lv.add_argument("--every-frame", action="store_true", help="every glove sample a key frame")
    lv.add_argument(
        "--window", type=number(">=2", integer=True), default=7, help="key frames in the window (7)"
    )
    lv.add_argument(
        "--delay", type=NON_NEGATIVE, help="rig delay behind the glove [s] (period+deadline)"
    )
    lv.add_argument("--deadline", type=SECONDS, help="solve deadline [s] (the period)")
    lv.add_argument(
        "--send-early",
        type=NON_NEGATIVE,
        default=0.0015,
        metavar="S",
        help="a setpoint with a new solution may go this long before its tick [s] (0.0015)",
    )
    lv.add_argument(
        "--send-late",
        type=NON_NEGATIVE,
        default=0.002,
        metavar="S",
        help="a tick may wait this long for a key frame being solved [s] (0.002)",
    )
    lv.add_argument(
        "--send-late-max",
        type=NON_NEGATIVE,
        default=0.004,
        metavar="S",
        help="... and at most this long when its solve is slow (the tail) [s] (0.004)",
    )
    lv.add_argument(
        "--solver-in",
        choices=("thread", "process"),
        default="thread",
        help="where the solver runs: a thread of the live process (default) or its own",
    )
    lv.add_argument(
        "--solver-threads",
        type=COUNT,
        default=None,
        metavar="N",
        help="threads the solver puts the fingers on (default: 2 where the machine has "
        "two cores, else 1)",
    )
    lv.add_argument(
        "--rt-priority",
        type=number(">=0", "<=99", integer=True),
        default=DEFAULT_PRIORITY,
        metavar="N",
        help=f"SCHED_FIFO priority of the loop's threads, when permitted; 0: none "
        f"({DEFAULT_PRIORITY})",
    )
    lv.add_argument(
        "--cpu-latency",
        type=_latency,
        default=0,
        metavar="US|none",
        help="hold a CPU wake-up latency request [us] while live, when permitted (0)",
    )
    lv.add_argument(
        "--max-rate",
        type=number(">0", unit="deg/s"),
        default=300.0,
        help="setpoint rate limit [deg/s]",
    )
    lv.add_argument(
        "--hold", type=NON_NEGATIVE, default=0.5, help="stale glove: hold [s], then ramp"
    )
    lv.add_argument(
        "--on-finger-loss",
        choices=("synergy", "hold"),
        default="synergy",
        help="a finger lost while the others arrive: synergy fills it in from them "
        "(default), hold holds its last key frame",
    )
    lv.add_argument("--synergy-model", help="synergy model (.npz, default: the shipped one)")
    lv.add_argument("--record", help="record the glove bus to this log while live")
    lv.add_argument("--duration", type=SECONDS, help="stop after this many seconds")
    lv.add_argument("--stats-json", help="write the counters and latencies here")
    lv.add_argument("--dbc", help="a lab's own glove DBC (with --map)")
    lv.add_argument("--map", help="the map of --dbc")
    lv.add_argument("--calibration", help="glove calibration from `glove calibrate`")
    lv.add_argument("--demo", action="store_true", help="glove and rig simulated, one process")
    lv.add_argument(
        "--demo-source",
        help="demo: key-frame file, problem, or cyberglove:S:O:R (default: the problem's)",
    )
    lv.add_argument(
        "--data",
        default="../shared/data/cyberglove-reach-to-grasp",
        help="CyberGlove data directory (for cyberglove:...)",
    )
    lv.add_argument("--demo-estop-at", type=AT_SECONDS, metavar="S", help="demo: an emergency stop")
    add_fault_args(lv, "demo glove: ")
    _rig_faults(lv, "demo-")
    lv.set_defaults(func=lazy(COMMANDS, "cmd_live"))

    c = sub.add_parser(
        "compile",
        help="compile the solver kernel ahead of its first use (once after an install; "
        "live and batch do it when they start)",
    )
    c.add_argument("--quiet", action="store_true", help="only the result line")
    c.set_defaults(func=lazy(COMMANDS, "cmd_compile"))

    rig = sub.add_parser("rig", help="rig tools: a rig simulator")
    rsub = rig.add_subparsers(dest="rig_command", required=True, metavar="RIG_COMMAND")
    rs = rsub.add_parser("simulate", help="a simulated rig that answers on a bus")
    rs.add_argument("--rig", default="dbc", help=f"rig back-end: {' or '.join(RIGS.names())}")
    add_bus_args(rs, required=True)
    rs.add_argument("--problem", help="problem .toml whose bounds are the joint limits")
    rs.add_argument("--eds", help="canopen: the EDS file of the joint drives")
    rs.add_argument("--duration", type=SECONDS, help="stop after this many seconds (else Ctrl-C)")
    rs.add_argument(
        "--max-rate",
        type=number(">0", unit="deg/s"),
        default=400.0,
        help="servo speed limit [deg/s]",
    )
    rs.add_argument("--time-constant", type=SECONDS, default=0.01, help="servo time constant [s]")
    rs.add_argument("--order", type=int, choices=(1, 2), default=1, help="servo response order")
    _rig_faults(rs)
    rs.set_defaults(func=lazy(COMMANDS, "cmd_rig_simulate"))
