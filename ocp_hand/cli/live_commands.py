"""The ``ocp-hand live`` and ``ocp-hand rig simulate`` commands (parsers in
:mod:`ocp_hand.cli.live`)."""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from pathlib import Path

from .._io import atomic_write_text, json_text, output_target
from ..actuation import RigJoints, actuated_joints, rig_limits
from ..canbus.bus import LiveSource, open_bus
from ..canbus.record import LogRecorder
from ..errors import InputError
from ..glove.calibration import read_calibration
from ..glove.decode import Decoder
from ..glove.layout import load_layout
from ..live.demo import check_demo, run_demo
from ..live.loop import LiveConfig, LiveLoop, check_live
from ..ocp.warmup import kernel_cache_state, prepare_kernel, uses_kernel
from ..problem import Problem, load_problem
from ..rig import RIGS, make_rig, make_simulator
from ..rig.dbc import RigFaults
from .glove_commands import bus_config, faults_from_args, motion_from_source, stop_on_signals

# canopen logs an EDS's missing optional sections as warnings, and each SDO abort to a
# node that does not answer as an error (16 lines before our one); the one-line errors say
# what matters (python-can's logger is quietened by glove_commands, imported above)
logging.getLogger("canopen").setLevel(logging.CRITICAL)


def _rig_faults(
    stops: str | None, drive: float | None, silent: float | None, joints: RigJoints
) -> RigFaults:
    """The rig faults of ``--joint-stops``, ``--drive-fault-at``, ``--silent-at``; the
    stopped joint one of those the rig drives (``joints``: ``finger -> joints``)."""
    joint = None
    if stops:
        try:
            where, at = stops.split("@")
            finger, j = where.split(".")
            joint = (finger, j, float(at))
        except ValueError:
            raise InputError(f"--joint-stops {stops!r}: expected FINGER.JOINT@SECONDS") from None
        if finger not in joints:
            raise InputError(
                f"--joint-stops {stops!r}: finger {finger!r} is not one of the rig's "
                f"({', '.join(joints)})"
            )
        if j not in joints[finger]:
            raise InputError(
                f"--joint-stops {stops!r}: the rig drives {', '.join(joints[finger])} of the "
                f"{finger}, not {j!r}"
            )
    return RigFaults(joint, drive, silent)


def _config(args: argparse.Namespace) -> LiveConfig:
    threads = {} if args.solver_threads is None else {"solver_threads": args.solver_threads}
    return LiveConfig(
        **threads,
        period_s=args.period,
        every_frame=args.every_frame,
        window=args.window,
        rate_hz=args.rate,
        deadline_s=args.deadline,
        delay_s=args.delay,
        max_rate_deg_s=args.max_rate,
        hold_s=args.hold,
        duration_s=args.duration,
        solver_in=args.solver_in,
        early_s=args.send_early,
        late_s=args.send_late,
        late_max_s=args.send_late_max,
        rt_priority=args.rt_priority,
        cpu_latency_us=args.cpu_latency,
        on_finger_loss=args.on_finger_loss,
        synergy_model=args.synergy_model,
    )


def announce(message: str) -> None:
    """One line of progress on standard error."""
    print(f"ocp-hand: {message}", file=sys.stderr, flush=True)


def _prepare(problem: Problem) -> None:
    """When the live loop's solver runs the compiled kernel and numba's cache does not hold
    it (the first run after an install): compiled here, announced, before any deadline runs
    (with the cache current, the solver's own start-up loads it)."""
    if uses_kernel(problem.ocp) and kernel_cache_state()[0] is not True:
        prepare_kernel(announce)


EXIT_RIG = 4
"""Exit status of ``live`` when the rig stopped the stream (an emergency stop, a drive
fault, a following error, a rig gone silent); the stats are written first."""


def cmd_live(args: argparse.Namespace) -> int:
    """Stream setpoints to a rig from a glove (or, with ``--demo``, both simulated)."""
    started = time.time()
    if args.stats_json:
        output_target(args.stats_json)  # a directory or a device is refused before the run
    problem = load_problem(args.problem)
    layout = load_layout(args.dbc, args.map)
    config = _config(args)
    RIGS.entry(args.rig)  # an unknown back-end is an error before any bus is opened
    check_live(problem, layout, config)
    if args.demo:
        if args.record:  # the demo's glove is simulated in-process: nothing would be recorded
            raise InputError(
                "live --demo: --record records a real glove bus; the demo's glove frames are "
                "simulated (record a simulated glove with `ocp-hand glove record`)"
            )
        motion = motion_from_source(
            args.demo_source or args.problem,
            layout.sample_rate_hz,
            None,
            args.data,
            three_d=problem.hand.dim == 3,
        )
        faults = faults_from_args(args)
        rig_faults = _rig_faults(
            args.demo_joint_stops,
            args.demo_drive_fault_at,
            args.demo_silent_at,
            actuated_joints(problem.hand, problem.rig_actuated),
        )
        check_demo(problem, motion, rig_faults)
        _prepare(problem)
        stop_on_signals()
        result = run_demo(
            problem,
            layout,
            motion,
            config,
            faults,
            rig_faults,
            args.demo_estop_at,
            rig_name=args.rig,
            eds=args.eds,
        )
        doc = result.stats.as_dict() | {
            "glove": result.glove_counts,
            "injected": result.injected,
            "follow_rms_deg": result.follow_rms_deg,
            "follow_max_deg": result.follow_max_deg,
            "delay_s": config.delay,
        }
        print(result.stats.line())
        followed = (
            f"within {result.follow_rms_deg:.2f} deg RMS (max {result.follow_max_deg:.2f} deg)"
            if math.isfinite(result.follow_rms_deg)
            else "(no stretch of tracking to compare)"
        )
        first = result.stats.first_setpoint_wall_s - started
        print(
            f"demo: {motion.source}; the rig followed the glove {config.delay * 1000:.0f} ms late "
            f"{followed}"
            + (f"; first setpoint {first:.1f} s after the command started" if first >= 0 else "")
            + (f"; stopped by {result.stats.stopped_by}" if result.stats.stopped_by else "")
        )
        stopped_by = result.stats.stopped_by
    else:
        if args.glove_interface is None and args.glove_channel is None:
            raise InputError("live: give --glove-interface/--glove-channel, or --demo")
        if args.rig_interface is None and args.rig_channel is None:
            raise InputError("live: give --rig-interface/--rig-channel, or --demo")
        if args.record and Path(args.record).exists():
            raise InputError(f"--record {args.record}: exists; give a new name for the recording")
        cal = read_calibration(args.calibration) if args.calibration else None
        decoder = Decoder(layout, cal)
        glove_config = bus_config(args, "glove-")
        glove_bus = open_bus(glove_config)
        try:
            rig_bus = open_bus(bus_config(args, "rig-"))
        except InputError:
            glove_bus.shutdown()
            raise
        recorder = LogRecorder(args.record) if args.record else None
        try:
            try:
                rig = make_rig(
                    args.rig,
                    rig_bus,
                    actuated_joints(problem.hand, problem.rig_actuated),
                    eds=args.eds,
                    node_ids=args.node_ids,
                )
            except BaseException:
                rig_bus.shutdown()
                raise
            try:
                _prepare(problem)  # after the buses and the rig (a bad one is said at once)
                source = LiveSource(glove_config, [], bus=glove_bus)  # reopened if it fails
                loop = LiveLoop(problem, layout, source, rig, config, recorder, decoder)
            except BaseException:
                rig.stop()
                raise
            stop_on_signals()
            stats = loop.run()
        finally:
            glove_bus.shutdown()
            if recorder is not None:
                recorder.stop()
        doc = stats.as_dict(decoder) | {"delay_s": config.delay}
        print(stats.line())
        stopped_by = stats.stopped_by
    if args.stats_json:
        atomic_write_text(args.stats_json, json_text(doc, indent=2))
    if stopped_by and stopped_by not in ("duration", "interrupt"):
        print(f"ocp-hand: live stopped: {stopped_by}", file=sys.stderr)
        return EXIT_RIG
    return 0


def cmd_compile(args: argparse.Namespace) -> int:
    """Compile the solver kernel now (or load it from numba's cache), and say where it is."""
    ready = prepare_kernel(None if args.quiet else announce)
    how = "compiled" if ready.compiled else "loaded from numba's cache"
    print(f"solver kernel {how} in {ready.seconds:.1f} s; cached in {ready.cache_dir}")
    return 0


def cmd_rig_simulate(args: argparse.Namespace) -> int:
    """A simulated rig answering on a bus until ``--duration`` or Ctrl-C."""
    RIGS.entry(args.rig)
    if args.problem:
        problem = load_problem(args.problem)
        limits = rig_limits(
            {f.name: f.bounds_deg for f in problem.hand.fingers},
            actuated_joints(problem.hand, problem.rig_actuated),
        )
    else:
        limits = rig_limits(
            {
                f: {"mcp": (-30, 90), "pip": (0, 110), "dip": (0, 90)}
                for f in ("thumb", "index", "middle", "ring", "little")
            }
        )
    faults = _rig_faults(
        args.joint_stops,
        args.drive_fault_at,
        args.silent_at,
        {f: tuple(js) for f, js in limits.items()},
    )
    bus = open_bus(bus_config(args))
    sim = make_simulator(
        args.rig,
        bus,
        limits,
        faults=faults,
        max_rate_deg_s=args.max_rate,
        time_constant_s=args.time_constant,
        eds=args.eds,
        order=args.order,
    )
    stop_on_signals()
    t0 = time.monotonic()
    try:
        while args.duration is None or time.monotonic() - t0 < args.duration:
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass
    finally:
        sim.stop()
    print(f"rig simulator ({args.rig}) stopped after {time.monotonic() - t0:.1f} s")
    return 0
