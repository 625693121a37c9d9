"""Demo mode: glove simulator, live loop and rig simulator on virtual buses, one process.

So that a new user sees the whole chain work without hardware, and so that the tests can
measure how well the rig follows: the rig simulator's joint positions against the glove
motion played ``delay`` earlier.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from ..actuation import actuated_joints, rig_limits
from ..errors import InputError
from ..glove.keyframes import glove_sources
from ..glove.layout import GloveLayout
from ..glove.simulate import Faults, GloveSimulator, Motion, send_paced
from ..problem import Problem
from ..rig import RigSimulator, make_rig, make_simulator
from ..rig.dbc import RigFaults, send_estop
from .loop import LiveConfig, LiveLoop, LiveStats

DRAIN_S = 0.01
"""From the glove's last frame to the demo's end [s]: the frames on their way are read,
and the glove is not yet stale (three cycle times)."""
GLOVE_CHANNEL = "ocp-hand-demo-glove"
RIG_CHANNEL = "ocp-hand-demo-rig"


@dataclass
class DemoResult:
    """What a demo run did and how well the rig followed."""

    stats: LiveStats
    injected: dict[str, Any]
    follow_rms_deg: float
    """RMS over every joint and rig sample of rig position minus the glove motion
    ``delay`` earlier [deg], while tracking."""
    follow_max_deg: float
    rig_history: list[tuple[float, dict[str, np.ndarray]]] = field(repr=False, default_factory=list)
    glove_counts: dict[str, Any] = field(default_factory=dict)
    follow: Callable[[tuple[str, ...] | None, tuple[float, float] | None], tuple[float, float]] = (
        field(repr=False, default=lambda fingers, span: (float("nan"), float("nan")))
    )
    """``follow(fingers, (from_s, to_s))``: RMS and largest error as :attr:`follow_rms_deg`
    over those fingers (None: all) and that span of glove time [s] (None: all)."""


def check_demo(problem: Problem, motion: Motion, rig_faults: RigFaults | None = None) -> None:
    """What :func:`run_demo` checks first, for a caller to check before its own work.

    Raises
    ------
    InputError
        ``motion`` lacks a finger of the problem, or ``rig_faults`` names a finger or joint
        the rig does not drive.
    """
    missing = [f for f in problem.hand.names if f not in motion.fingers]
    if missing:
        raise InputError(
            f"{motion.source}: no glove motion for finger {missing[0]!r} of the problem "
            f"(it moves {', '.join(motion.fingers) or 'no finger'})"
        )
    if rig_faults is not None and rig_faults.joint_stops is not None:
        finger, joint, _ = rig_faults.joint_stops
        if finger not in problem.hand.names:
            raise InputError(
                f"--demo-joint-stops: finger {finger!r} is not in the problem "
                f"({', '.join(problem.hand.names)})"
            )
        driven = actuated_joints(problem.hand, problem.rig_actuated)[finger]
        if joint not in driven:
            raise InputError(
                f"--demo-joint-stops: the rig drives {', '.join(driven)} of the {finger}, "
                f"not {joint!r}"
            )


def run_demo(
    problem: Problem,
    layout: GloveLayout,
    motion: Motion,
    config: LiveConfig,
    faults: Faults | None = None,
    rig_faults: RigFaults | None = None,
    estop_at_s: float | None = None,
    tag: str = "",
    rig_name: str = "dbc",
    eds: str | None = None,
) -> DemoResult:
    """Play ``motion`` as a glove, run the live loop, drive a simulated rig (``dbc``, or
    ``canopen``: CiA 402 drives on ``canopen.LocalNode``). The glove goes on streaming its
    last reading after the motion ends, as a real glove on a still hand does, until the
    loop stops.

    Raises
    ------
    InputError
        ``motion`` lacks a finger of the problem, or ``rig_faults`` names one.
    """
    check_demo(problem, motion, rig_faults)
    gch, rch = GLOVE_CHANNEL + tag, RIG_CHANNEL + tag
    glove_rx = can.Bus(interface="virtual", channel=gch)
    glove_tx = can.Bus(interface="virtual", channel=gch)
    # the person starts in the rig's pose: the rig starts where the glove's motion does (a
    # joint the glove does not measure at 0, clipped to its bounds)
    joints = actuated_joints(problem.hand, problem.rig_actuated)
    measured = _measured_by(problem)
    limits = rig_limits({f.name: f.bounds_deg for f in problem.hand.fingers}, joints)
    start = {
        f: np.array(
            [
                min(
                    max(motion.angles_deg[(f, measured[f][j])][0] if j in measured[f] else 0.0, lo),
                    hi,
                )
                for j, (lo, hi) in limits[f].items()
            ]
        )
        for f in problem.hand.names
    }
    rig_sim = make_simulator(
        rig_name,
        can.Bus(interface="virtual", channel=rch),
        limits,
        start_deg=start,
        faults=rig_faults,
        eds=eds,
    )
    rig = make_rig(rig_name, can.Bus(interface="virtual", channel=rch), joints, eds=eds)
    length = motion.n / motion.rate_hz
    # without a duration the demo ends once the glove has streamed the motion, the delay and
    # half a second of its last pose, and every frame it sent was read (DRAIN_S later)
    natural = length + config.delay + 0.5
    played = motion.held_to(natural if config.duration_s is None else config.duration_s + 1.0)
    sim = GloveSimulator(layout, played, faults or Faults())
    try:
        loop = LiveLoop(problem, layout, glove_rx, rig, config)
    except BaseException:
        rig.stop()
        rig_sim.stop()
        glove_rx.shutdown()
        glove_tx.shutdown()
        raise
    t_start: list[float] = []
    played_out = threading.Event()  # the loop has stopped: the glove stops streaming

    def play() -> None:
        if not loop.ready.wait(timeout=120.0):
            return
        time.sleep(0.2)
        t_start.append(time.time())
        send_paced(sim.frames(), glove_tx.send, realtime=True, stop=played_out)
        if config.duration_s is None and not played_out.is_set():
            time.sleep(DRAIN_S)
            loop.stop("duration")

    player = threading.Thread(target=play, name="demo-glove", daemon=True)
    estopper = None
    if estop_at_s is not None:
        estop_bus = can.Bus(interface="virtual", channel=rch)

        def estop() -> None:
            loop.ready.wait(timeout=120.0)
            time.sleep(0.2 + estop_at_s)
            send_estop(estop_bus, 1)

        estopper = threading.Thread(target=estop, daemon=True)
        estopper.start()
    player.start()
    try:
        stats = loop.run()
    finally:
        played_out.set()
        player.join(timeout=length + 5)
        rig_sim.stop()
        glove_rx.shutdown()
        glove_tx.shutdown()
        if estopper is not None:
            estopper.join()
            estop_bus.shutdown()
    t0 = t_start[0] if t_start else np.nan

    def follow(
        fingers: tuple[str, ...] | None, span: tuple[float, float] | None
    ) -> tuple[float, float]:
        return _follow_error(rig_sim, motion, loop, config, t0, fingers, span)

    rms, mx = follow(None, None)
    return DemoResult(
        stats,
        sim.injected.as_dict(),
        rms,
        mx,
        rig_sim.history,
        loop.decoder.counts.as_dict(),
        follow,
    )


def _follow_error(
    rig_sim: RigSimulator,
    motion: Motion,
    loop: LiveLoop,
    cfg: LiveConfig,
    t_glove0: float,
    fingers: tuple[str, ...] | None = None,
    span: tuple[float, float] | None = None,
) -> tuple[float, float]:
    hist = rig_sim.history
    if not hist:
        return float("nan"), float("nan")
    t = np.array([h[0] for h in hist])
    tg = np.arange(motion.n) / motion.rate_hz
    # the rig is expected to play glove time (wall - start of the glove) - delay; compare
    # once the window has its first two key frames and the glove has not ended
    played = t - t_glove0 - cfg.delay
    ok = (played >= 2 * cfg.period_s) & (played <= tg[-1])
    if span is not None:
        ok &= (played >= span[0]) & (played <= span[1])
    errs = []
    measured = _measured_by(loop.problem)
    for f in fingers or loop.fingers:
        pos = np.array([h[1][f] for h in hist])
        for k, j in enumerate(loop.rig_joints[f]):
            if j not in measured[f]:  # the solver's own choice: nothing to follow
                continue
            want = np.interp(played[ok], tg, motion.angles_deg[(f, measured[f][j])])
            errs.append(pos[ok, k] - want)
    e = np.concatenate(errs) if errs else np.zeros(0)
    if e.size == 0:
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(e**2))), float(np.abs(e).max())


def _measured_by(problem: Problem) -> dict[str, dict[str, str]]:
    """``finger -> joint -> the glove joint that measures it`` (joints the glove measures)."""
    return {
        f.name: {j: g for j, g in zip(f.joints, glove_sources(f), strict=True) if g is not None}
        for f in problem.hand.fingers
    }


__all__ = ["DemoResult", "check_demo", "run_demo"]
