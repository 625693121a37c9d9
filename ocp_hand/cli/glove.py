"""The ``ocp-hand glove`` commands: record, keyframes, calibrate, simulate.

Only the argument parser lives here; the commands (:mod:`ocp_hand.cli.glove_commands`)
are imported when one runs, so that python-can and cantools cost nothing to the other
commands' start-up.
"""

from __future__ import annotations

import argparse
from typing import Any

from .lazy import lazy
from .numbers import PROBABILITY, SECONDS, number

GLOVE_RATE = number(">0", "<=1000", unit="Hz")
"""The glove's sample rate: up to 1 kHz (six frames a sample; a 1 Mbit/s bus carries about
8,000 frames a second)."""

COMMANDS = "ocp_hand.cli.glove_commands"


def _layout_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--dbc", help="a lab's own glove DBC (with --map); default: data/glove.dbc")
    p.add_argument("--map", help="the map of --dbc's messages and signals to fingers and joints")


def add_bus_args(p: argparse.ArgumentParser, prefix: str = "", required: bool = False) -> None:
    """``--[PREFIX]interface``, ``channel``, ``bitrate``, ``bus-option``: one python-can bus
    (``prefix`` ``glove-`` or ``rig-`` where a command has two)."""
    p.add_argument(
        f"--{prefix}interface",
        required=required,
        help="python-can interface (socketcan, pcan, kvaser, vector, virtual, udp_multicast, "
        "...); unset: python-can's config file or CAN_INTERFACE",
    )
    p.add_argument(
        f"--{prefix}channel", help="channel (can0, PCAN_USBBUS1, ...); unset: python-can's"
    )
    p.add_argument(
        f"--{prefix}bitrate",
        type=number(">0", integer=True, unit="bit/s"),
        help="bit rate [bit/s]; unset: python-can's",
    )
    p.add_argument(
        f"--{prefix}bus-option",
        action="append",
        metavar="KEY=VALUE",
        help="another keyword of can.Bus (e.g. port=43114 for udp_multicast); repeatable",
    )


def add_fault_args(p: argparse.ArgumentParser, who: str = "") -> None:
    """The glove simulator's fault options (``glove simulate``, ``live --demo``)."""
    for name, what in (
        ("drop", "dropped"),
        ("corrupt", "corrupted (one bit flipped)"),
        ("duplicate", "sent twice"),
        ("reorder", "sent after the next one"),
        ("error-frames", "followed by an error frame"),
    ):
        p.add_argument(
            f"--{name}",
            type=PROBABILITY,
            default=0.0,
            metavar="P",
            help=f"{who}P of a frame {what}",
        )
    p.add_argument("--outage", metavar="START_S:LENGTH_S", help=f"{who}send nothing then")
    p.add_argument(
        "--lose-finger",
        action="append",
        metavar="FINGER:START_S:LENGTH_S",
        help=f"{who}send none of FINGER's frames then (the others on time); repeatable",
    )
    p.add_argument(
        "--sensor-fault",
        action="append",
        metavar="FINGER:START_S:LENGTH_S",
        help=f"{who}send FINGER's frames stuck, its sensors flagged in the status; repeatable",
    )
    p.add_argument(
        "--seed",
        type=number(">=0", integer=True),
        default=0,
        help=f"{who}random seed of the faults (0)",
    )


def add_commands(sub: Any) -> None:
    """Add ``glove`` and its subcommands to the ``ocp-hand`` subparsers ``sub``."""
    g = sub.add_parser(
        "glove", help="the CAN-bus data glove: record, key frames, calibrate, simulate"
    )
    gsub = g.add_subparsers(dest="glove_command", required=True, metavar="GLOVE_COMMAND")

    r = gsub.add_parser("record", help="record every frame of a bus to a log (BLF, ASC, ...)")
    add_bus_args(r)
    r.add_argument("-o", "--output", required=True, help="log file: .blf, .asc, .log, .csv, .trc")
    r.add_argument("--duration", type=SECONDS, help="stop after this many seconds (else Ctrl-C)")
    r.add_argument("--quiet", action="store_true", help="no summary line")
    r.add_argument("--overwrite", action="store_true", help="replace an existing log")
    r.set_defaults(func=lazy(COMMANDS, "cmd_record"))

    k = gsub.add_parser("keyframes", help="key frames from a glove log or a live bus")
    k.add_argument("log", nargs="?", help="CAN log (.blf, .asc, .log, .csv, .trc); or --interface")
    add_bus_args(k)
    k.add_argument("--duration", type=SECONDS, help="seconds to listen on a live bus")
    k.add_argument("-o", "--output", required=True, help="key-frame file, .csv or .json")
    k.add_argument("--period", type=SECONDS, default=0.08, help="key-frame period [s] (0.08)")
    k.add_argument("--calibration", help="calibration file from `glove calibrate`")
    k.add_argument(
        "--hand",
        choices=("planar", "3d"),
        default="planar",
        help="planar: MCP, PIP, DIP; 3d: the 3D hand's joints with the glove's abduction",
    )
    k.add_argument("--summary-json", help="write the frame counts here as JSON")
    k.add_argument(
        "--repair",
        choices=("none", "synergy"),
        default="none",
        help="synergy: fill in a finger's missing key frames from the others (marked in "
        "column repaired); none: leave them out (default)",
    )
    k.add_argument("--model", help="synergy model (.npz, default: the shipped one)")
    _layout_args(k)
    k.set_defaults(func=lazy(COMMANDS, "cmd_keyframes"))

    c = gsub.add_parser("calibrate", help="fit per-joint gain and offset from known poses")
    c.add_argument("log", help="CAN log recorded while the poses were held")
    c.add_argument("--poses", required=True, help="POSES.toml: each pose's time span and angles")
    c.add_argument("-o", "--output", required=True, help="calibration file to write (.toml)")
    _layout_args(c)
    c.set_defaults(func=lazy(COMMANDS, "cmd_calibrate"))

    s = gsub.add_parser(
        "simulate", help="play key frames, a problem or a recording as glove frames"
    )
    s.add_argument(
        "source",
        help="key-frame file, problem .toml, or cyberglove:SUBJECT:OBJECT:REPETITION",
    )
    s.add_argument("-o", "--output", help="write a log (.blf, .asc, .log, .csv, .trc)")
    add_bus_args(s)
    s.add_argument("--rate", type=GLOVE_RATE, default=100.0, help="glove sample rate [Hz] (100)")
    s.add_argument("--duration", type=SECONDS, help="seconds to play (the last pose is held)")
    add_fault_args(s)
    s.add_argument(
        "--serial",
        type=number(">=0", "<=255", integer=True),
        default=1,
        help="the glove's serial number (1)",
    )
    s.add_argument("--fast", action="store_true", help="on a bus: do not pace in real time")
    s.add_argument(
        "--hand",
        choices=("planar", "3d"),
        default="planar",
        help="for cyberglove:...: planar (abduction 0) or 3d (its abduction channels too); a "
        "key-frame file or problem of the 3D hand plays its abduction either way",
    )
    s.add_argument(
        "--data",
        default="../shared/data/cyberglove-reach-to-grasp",
        help="CyberGlove data directory (for cyberglove:...)",
    )
    s.add_argument("--summary-json", help="write what was sent and injected here as JSON")
    _layout_args(s)
    s.set_defaults(func=lazy(COMMANDS, "cmd_simulate"))
