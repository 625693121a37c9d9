"""The ``ocp-hand glove`` commands (parsers in :mod:`ocp_hand.cli.glove`)."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from types import FrameType

import can

from .._io import AtomicFile, OutputLock, atomic_write_text, json_text, output_target, read_text
from ..canbus.bus import BusConfig, LiveSource, open_bus, parse_bus_options
from ..canbus.logs import WRITE_SUFFIXES, check_log_suffix, read_log
from ..canbus.record import LogRecorder
from ..errors import InputError
from ..glove.calibration import fit_calibration, parse_poses, read_calibration, write_calibration
from ..glove.decode import Decoder
from ..glove.keyframes import decode_all, joint_series, series_to_keyframes
from ..glove.layout import GloveLayout, load_layout
from ..glove.simulate import (
    Faults,
    GloveSimulator,
    Motion,
    motion_from_keyframes,
    motion_from_samples,
    motion_from_samples_3d,
    send_paced,
)
from ..keyframes import read_keyframes, write_keyframes
from ..problem import load_problem
from ..sources import load_keyframes
from ..sources.cyberglove import CHANNELS_3D, find_repetition
from ..synergy import load_for_keyframes
from ..synergy.repair import repair_keyframes

# python-can's drivers log set-up chatter as warnings (a missing uptime library, ...); the
# command's own one-line errors say what matters
logging.getLogger("can").setLevel(logging.ERROR)


def _layout(args: argparse.Namespace) -> GloveLayout:
    return load_layout(args.dbc, args.map)


def bus_config(args: argparse.Namespace, prefix: str = "") -> BusConfig:
    """The bus of ``--[PREFIX]interface`` and the rest (see ``cli.glove.add_bus_args``)."""
    key = prefix.replace("-", "_")
    return BusConfig(
        getattr(args, f"{key}interface"),
        getattr(args, f"{key}channel"),
        getattr(args, f"{key}bitrate"),
        extra=parse_bus_options(getattr(args, f"{key}bus_option"), f"--{prefix}bus-option"),
    )


def stop_on_signals() -> None:
    """SIGTERM and SIGINT stop a command the way Ctrl-C does (flush, finish the file, ramp
    the rig to its safe pose), also in a shell's background job (where SIGINT starts
    ignored)."""

    def handler(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _write_json(path: str | None, doc: dict[str, object]) -> None:
    if path:
        atomic_write_text(path, json_text(doc, indent=2))


def _check_new_log(path: str) -> None:
    suffix = check_log_suffix(path)
    if suffix not in WRITE_SUFFIXES:
        raise InputError(f"{path}: cannot write {suffix} logs (use {', '.join(WRITE_SUFFIXES)})")
    output_target(path)  # a directory, a device or a FIFO is refused; its directory exists


def cmd_record(args: argparse.Namespace) -> int:
    """Record every frame of a bus until ``--duration`` or Ctrl-C / SIGTERM."""
    _check_new_log(args.output)
    if Path(args.output).exists() and not args.overwrite:
        raise InputError(
            f"{args.output}: exists; a recording is written as it arrives, so it would be "
            f"lost: give another name, or --overwrite"
        )
    config = bus_config(args)
    # one recorder a file: a second (--overwrite or not) is refused while one records
    with OutputLock(args.output, "ocp-hand glove record"):
        bus = open_bus(config)  # fail on a bad interface before a file is made
        try:
            recorder = LogRecorder(args.output)
        except BaseException:
            bus.shutdown()
            raise
        source = LiveSource(config, [recorder], bus=bus)
        stop_on_signals()
        t0 = time.monotonic()
        try:
            source.listen(args.duration)
        finally:
            recorder.stop()
    if not args.quiet:
        gaps = f", bus reopened {source.reopens} times" if source.reopens else ""
        print(
            f"recorded {recorder.frames} frames in {time.monotonic() - t0:.1f} s from "
            f"{config.describe()}{gaps} -> {args.output}"
        )
    return 0


def _live_messages(config: BusConfig, duration_s: float) -> list[can.Message]:
    got: list[can.Message] = []
    stop_on_signals()
    LiveSource(config, [got.append]).listen(duration_s)
    return got


def cmd_keyframes(args: argparse.Namespace) -> int:
    """Key frames from a glove log (or a live bus), with the frame counts."""
    layout = _layout(args)
    cal = read_calibration(args.calibration) if args.calibration else None
    if args.log is not None and args.interface is not None:
        raise InputError("glove keyframes: give a LOG or --interface, not both")
    if args.log is not None:
        messages: list[can.Message] | Iterator[can.Message] = read_log(args.log)
        where = args.log
    elif args.interface is not None or args.channel is not None:
        if args.duration is None or not args.duration > 0:
            raise InputError("glove keyframes: a live bus needs --duration SECONDS (> 0)")
        config = bus_config(args)
        messages = _live_messages(config, args.duration)
        where = config.describe()
    else:
        raise InputError("glove keyframes: give a LOG, or --interface/--channel and --duration")
    decoded = decode_all(messages, Decoder(layout, cal))
    counts = decoded.counts
    summary: dict[str, object] = {"source": where, "layout": layout.name, **counts.as_dict()}
    kf = series_to_keyframes(
        joint_series(decoded),
        args.period,
        decoded.sample_rate_hz,
        where,
        three_d=args.hand == "3d",
    )
    report = None
    if args.repair == "synergy":
        model, model_name = load_for_keyframes(args.model, kf)
        kf, report = repair_keyframes(kf, model, model_name)
        summary["repair"] = report.as_dict()
    elif args.model is not None:
        raise InputError("glove keyframes: --model needs --repair synergy")
    n_key = {f: len(k) for f, k in kf.fingers.items()}
    summary["keyframes"] = n_key
    summary["notes"] = list(kf.notes)
    comment = (
        f"Key frames every {args.period * 1000:g} ms from the glove log {where}\n"
        f"(layout {layout.name}{', calibration ' + args.calibration if cal else ''}); "
        f"made by `ocp-hand glove keyframes`.\n{counts.line()}"
        + ("" if report is None else f"\n{report.line()}, {report.model} (column repaired)")
    )
    write_keyframes(kf, args.output, comment)
    _write_json(args.summary_json, summary)
    print(counts.line())
    for note in kf.notes:
        print(f"note: {note}", file=sys.stderr)
    if report is not None:
        print(report.line())
    print(
        f"{sum(n_key.values())} key frames ({', '.join(f'{f} {n}' for f, n in n_key.items())}) "
        f"-> {args.output}"
    )
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Fit gain and offset per joint from the poses held in a log."""
    if Path(args.output).suffix.lower() != ".toml":
        raise InputError(f"{args.output}: a calibration is written as TOML: name it .toml")
    output_target(args.output)
    layout = _layout(args)
    poses_text = read_text(args.poses, "poses file")
    poses = parse_poses(poses_text, args.poses, layout.fingers)
    decoded = decode_all(read_log(args.log), Decoder(layout))
    series = joint_series(decoded)
    if not series:
        raise InputError(f"{args.log}: no glove samples decoded ({decoded.counts.line()})")
    cal = fit_calibration(series, poses, layout, decoded.serial)
    write_calibration(
        cal,
        args.output,
        f"Glove calibration made by `ocp-hand glove calibrate {args.log} --poses {args.poses}`:\n"
        f"anatomical angle = gain * reading + offset, per joint.",
    )
    for (f, j), c in sorted(cal.joints.items()):
        print(f"{f} {j}: gain {c.gain:.5f}, offset {c.offset:+.3f} deg, rms {c.rms_deg:.3f} deg")
    for note in cal.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"{len(cal.joints)} joints calibrated from {len(poses)} poses -> {args.output}")
    return 0


def motion_from_source(
    src: str, rate_hz: float, duration_s: float | None, data_dir: str, three_d: bool = False
) -> Motion:
    """The glove motion of SOURCE: a key-frame file, a problem, or cyberglove:S:O:R (with
    ``three_d`` its 3D channels, the abduction included; a key-frame file or problem of the
    3D hand gives its abduction as it is)."""
    if src.startswith("cyberglove:"):
        parts = src.split(":")
        if len(parts) != 4:
            raise InputError(f"{src!r}: expected cyberglove:SUBJECT:OBJECT:REPETITION")
        try:
            subject, rep_no = int(parts[1]), int(parts[3])
        except ValueError:
            raise InputError(f"{src!r}: SUBJECT and REPETITION must be whole numbers") from None
        rep = find_repetition(data_dir, subject, parts[2], rep_no)
        if three_d:
            angles = {f: rep.angles_3d(f) for f in CHANNELS_3D}
            motion = motion_from_samples_3d(rep.time_s, angles, rate_hz, f"cyberglove {rep.label}")
        else:
            motion = motion_from_samples(
                rep.time_s, rep.angles_deg, rate_hz, f"cyberglove {rep.label}"
            )
        if duration_s is not None:
            n = int(duration_s * rate_hz) + 1
            cut = {k: v[:n] for k, v in motion.angles_deg.items()}
            motion = Motion(motion.rate_hz, cut, motion.source)
        return motion
    if src.endswith(".toml"):
        kf = load_keyframes(load_problem(src))
    else:
        kf = read_keyframes(src)
    return motion_from_keyframes(kf, rate_hz, duration_s)


def _outage(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        a, b = text.split(":")
        return float(a), float(b)
    except ValueError:
        raise InputError(f"--outage {text!r}: expected START_S:LENGTH_S, e.g. 0.4:0.2") from None


def _finger_spans(flag: str, texts: list[str] | None) -> tuple[tuple[str, float, float], ...]:
    out = []
    for text in texts or []:
        try:
            finger, a, b = text.split(":")
            out.append((finger, float(a), float(b)))
        except ValueError:
            raise InputError(
                f"--{flag} {text!r}: expected FINGER:START_S:LENGTH_S, e.g. ring:1.0:0.48"
            ) from None
    return tuple(out)


def faults_from_args(args: argparse.Namespace) -> Faults:
    """The simulator's faults from ``--drop`` ... ``--seed``, ``--lose-finger`` and
    ``--sensor-fault`` (``cli.glove.add_fault_args``)."""
    return Faults(
        args.drop,
        args.corrupt,
        args.duplicate,
        args.reorder,
        args.error_frames,
        _outage(args.outage),
        args.seed,
        _finger_spans("lose-finger", args.lose_finger),
        _finger_spans("sensor-fault", args.sensor_fault),
    )


def cmd_simulate(args: argparse.Namespace) -> int:
    """Play a source as glove frames into a log or onto a bus, faults injected."""
    if (args.output is None) == (args.interface is None and args.channel is None):
        raise InputError("glove simulate: give -o LOG or --interface/--channel, one of them")
    layout = _layout(args)
    faults = faults_from_args(args)
    motion = motion_from_source(
        args.source, args.rate, args.duration, args.data, three_d=args.hand == "3d"
    )
    sim = GloveSimulator(layout, motion, faults, serial=args.serial)
    if args.output is not None:
        _check_new_log(args.output)
        with AtomicFile(args.output) as tmp:
            writer = can.Logger(tmp)
            try:
                for msg in sim.frames():
                    writer.on_message_received(msg)
            finally:
                writer.stop()
        where = str(args.output)
    else:
        bus = open_bus(bus_config(args))
        stop_on_signals()
        try:
            send_paced(sim.frames(), bus.send, realtime=not args.fast)
        except KeyboardInterrupt:
            pass
        finally:
            bus.shutdown()
        where = bus_config(args).describe()
    inj = sim.injected
    summary = {"source": motion.source, "output": where, "rate_hz": motion.rate_hz, **inj.as_dict()}
    _write_json(args.summary_json, summary)
    print(
        f"{motion.source}: {inj.samples} samples, {inj.sent} frames sent -> {where} "
        f"(dropped {inj.dropped}, corrupted {inj.corrupted}, duplicated {inj.duplicated}, "
        f"reordered {inj.reordered}, error frames {inj.error_frames}, "
        f"outage {inj.outage_frames + inj.outage_status_frames})"
    )
    return 0
