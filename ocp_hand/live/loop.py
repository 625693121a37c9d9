"""Live: glove frames in, a receding-horizon trajectory optimisation, joint setpoints out.

Three activities, each on its own thread:

* **reception** (``can.Notifier`` on the glove bus): every frame is recorded (when a
  recorder is given) and decoded (:class:`~ocp_hand.glove.decode.Decoder`: a frame
  that fails its CRC or counter checks never reaches the solver). A key frame is the
  glove sample whose number is a multiple of ``period * rate`` (every 80 ms by default;
  every sample with ``every_frame``) once all its joints have arrived; reception hands
  it to the solver at once (a push that never waits);
* **solving**, on a thread of the live process (or, with ``solver_in = "process"``, in a
  process of its own: :mod:`~ocp_hand.live.solver`): each key
  frame is pushed into the solver's sliding window (:class:`~ocp_hand.ocp.SlidingWindow`),
  which re-solves warm. A solve longer than the deadline is counted as a miss; until it
  ends the previous trajectory goes on. Its reply comes back on a thread of the worker's
  (the solver thread itself, or the one reading the worker process's pipe);
* **setpoints**, on the main thread, at a fixed rate from a schedule ``t0 + k / rate``
  that does not drift: the current trajectory at glove time ``now - delay``, through the
  :class:`~ocp_hand.rig.safety.SetpointLimiter` (bounds and rate limits, always), to the
  rig back-end. The rig's and the glove's checks for a tick are made ``early_s`` before
  it; a solution that arrives from then on sends the tick's setpoint at once, on the
  thread it arrived on (no thread wakes up in between).

**The delay.** The rig plays the person's motion ``delay_s`` late: the key frame that
closes a stretch of trajectory arrives up to one key-frame period after the motion, and
is solved within the deadline, so ``delay_s = period + deadline`` (0.08 + 0.08 s by
default) is the least that keeps the played time inside the solved window. It is a
parameter (``--delay``), and the loop measures what it achieves.

**Safety.** A stale glove (no valid frame of a finger for 3 cycle times, seen on two
setpoint cycles in a row) makes the rig hold: it plays no further than what was solved
from valid frames (at most ``delay`` ahead of the last one) and then holds that pose, with
``Mode`` hold; after ``hold_s`` of staleness it ramps to the safe pose (the open hand,
clipped to the bounds) within the rate limits; when the glove is back the rig resumes from
where it is, within the rate limits. An emergency stop or a rig fault stops the stream at
once (within one setpoint cycle) and is logged. Ctrl-C ramps to the safe pose, then returns.

**Phase.** The setpoints keep their rate, but their schedule's phase follows the
solutions: every :data:`ALIGN_SOLUTIONS` solutions (every :data:`ALIGN_FIRST` at first),
the ticks move to the phase with the least mean wait of the last :data:`ARRIVALS_KEPT`
solutions among those that leave all but one in a hundred (:data:`TICK_QUANTILE`) of them
arriving at least :data:`TICK_MARGIN_S` before a tick, not just after one
(:func:`tick_shift`). That takes up to a period off the latency, keeps the tail short (a
solution after its tick waits a period more), and follows a glove clock that drifts
against this one. A setpoint whose tick is due within ``early_s`` (1.5 ms) when a new
solution arrives goes out at once, early, instead of at its tick; and a tick that comes
while a key frame is being solved waits for its solution, which then goes out as soon as
it arrives. Only those setpoints (one in eight at the defaults) leave the schedule, by at
most ``early_s`` before and ``late_s`` (2 ms) after, inside the period jitter allowed; the
phase rule then judges the margin and the misses at ``late_s`` after the tick, the edge
that matters, or at the key frame's hand-over to the solver when that is later (a tick
holds only for a key frame the solver has: placed before the hand-over it sends the old
trajectory, and the solution waits a period; measured, two 20 s runs each, latency p50
0.95 and 1.05 ms with this, p90 1.5 and 1.8 ms, against runs with p90 7.3-8.7 ms when
a tenth of the solutions missed so). A solve slower than that (the tail) holds its tick up
to ``late_max_s`` (4 ms) rather than wait for the next tick.

**Timing.** The setpoint thread runs with Python's thread switch interval at 0.1 ms
(:data:`SWITCH_INTERVAL_S`: the other threads cannot hold it off for the default 5 ms)
and with the cyclic garbage collector off during the loop (``gc.freeze`` after set-up,
``gc.disable`` until the end); the rig's frames are read between setpoints, on the
thread that sends (:meth:`~ocp_hand.rig.base.RigBackend.poll`), so no bus thread takes
the interpreter lock from it while it sends. The solver runs on a thread (its compiled
kernel releases the interpreter lock while it solves, and CasADi does while IPOPT runs),
or in a process of its own on the other core; it warms its caches just before each key
frame is due (:data:`~ocp_hand.live.solver.PREWARM_LEAD_S`); no CPU pinning. With
``rt_priority`` the loop's threads run at that ``SCHED_FIFO`` priority, and with
``cpu_latency_us`` the loop holds a CPU latency request (:mod:`~ocp_hand.live.realtime`;
``ocp-hand live`` asks for both, and the stats say what was granted): measured with the
live bench's runner (20 s runs), latency p50 1.18-1.53 ms and p99 4.8-5.7 ms with both,
against 1.9-2.4 ms and 6.8-9.7 ms with neither. The stats split each key frame's latency
into its parts (``latency_parts``): reception to the worker, the solve (and its table), the
reply's way back, and the wait and work to the bus.
"""

from __future__ import annotations

import gc
import math
import sys
import threading
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from ..actuation import actuated_joints
from ..canbus.bus import BusConfig, LiveSource
from ..canbus.record import LogRecorder
from ..errors import InputError, unknown_name
from ..glove.decode import Decoder, Sample
from ..glove.keyframes import glove_sources
from ..glove.layout import GloveLayout
from ..model import Finger
from ..problem import Problem
from ..rig.base import HOLD, RAMP, TRACK, RigBackend
from ..rig.safety import SetpointLimiter, Setpoints
from ..synergy import load_checked
from ..synergy.model import CHANNELS, channel_of
from .realtime import Realtime, check_settings
from .repair import ON_FINGER_LOSS, FingerLossRepair
from .solver import (
    LIVE_THREADS,
    SOLVERS,
    SPIN_AFTER_S,
    Reply,
    SolvedWindow,
    SolverWorker,
)


@dataclass(frozen=True)
class LiveConfig:
    """Parameters of the live loop (times in s, rates in Hz and deg/s)."""

    period_s: float = 0.08
    """Key-frame period (a multiple of the glove's sample period)."""
    every_frame: bool = False
    """Every glove sample is a key frame."""
    window: int = 7
    """Key frames in the sliding window (7: 0.48 s at 80 ms). The setpoints play only its
    newest stretch (``delay`` behind its last key frame), which the window's length hardly
    moves: measured on 40 s of five-finger grasps (``full_hand_power_grasp`` closing and
    opening), the stretch played differs from the solve of the whole clip by at most
    0.045 deg for windows of 5, 7, 9 and 13 key frames, while a warm solve takes (p50)
    0.28, 0.33, 0.41 and 0.80 ms; on a CyberGlove repetition (``--demo``) the rig follows
    within 0.31 deg RMS with 7 and 0.35 deg with 13."""
    rate_hz: float = 100.0
    """Setpoint rate."""
    deadline_s: float | None = None
    """A solve longer than this is a miss (default: the key-frame period)."""
    delay_s: float | None = None
    """The rig's delay behind the person (default: period + deadline)."""
    max_rate_deg_s: float = 300.0
    """Largest setpoint speed of a joint."""
    hold_s: float = 0.5
    """A stale glove holds the rig this long, then it ramps to the safe pose."""
    stale_cycles: float = 3.0
    duration_s: float | None = None
    early_s: float = 0.0015
    """A setpoint whose tick is due within this time [s] goes out as soon as a new solution
    has arrived, instead of at the tick (0: every setpoint at its tick). The schedule
    stays ``t0 + k / rate``; only setpoints that carry a new solution go early, so the
    period jitter this spends is at most ``early_s``."""
    late_s: float = 0.002
    """A tick that comes while a key frame is being solved waits up to this time [s] for
    its solution (0: never). With ``early_s`` the window in which a solution goes out as
    soon as it arrives is ``early_s + late_s`` wide around each tick; the schedule stays,
    and a setpoint held so leaves it by at most ``late_s`` (one in eight at the defaults).
    Measured (``ocp-hand bench live``'s runner, 20 s runs, solver on a thread; the latency then
    counted from the frame's callback, not its bus time stamp), latency p50
    2.95, 3.33 and 2.52 ms without it, 1.82, 2.09 and 2.07 ms at 1.5 ms, 1.52 and 1.90 ms at
    2 ms; setpoint jitter p99 1.1-1.6 ms without it, 1.55 ms at 2 ms, up to 1.92 ms at 2.5."""
    late_max_s: float = 0.004
    """A tick held for a key frame being solved waits at most this long [s] (at least
    ``late_s``). The phase rule aims the solutions at ``late_s`` after a tick; a rare solve
    slower than that (the tail) still goes out with its tick, up to this late, rather than
    a period later with the next one. Measured (``ocp-hand bench live``, solver on a thread,
    with the real-time settings), the latency's p99 was 8.9 ms with holds of at most 2 ms,
    the round trip's only 3.1 ms: the tail was the few holds that ran out."""
    solver_in: str = "thread"
    """Where the solver runs: ``thread`` (of the live process) or ``process`` (its own).
    Measured here (``ocp-hand bench live``'s runner, 20 s runs, a noisy period), the thread
    saves the pipes: the reply's way back 0.01 against 0.33 ms (p50), the key frame's
    0.10 against 0.23 ms. With IPOPT on every solve (130-160 ms each), the setpoint jitter
    on a thread was p50 0.63, p90 1.56 ms, and in a process 0.76 and 1.37 ms: CasADi lets
    go of the interpreter lock while IPOPT runs, so a fallback does not stall the
    setpoints on a thread."""

    solver_threads: int = LIVE_THREADS
    """Threads the solver puts the fingers on (the OCP option ``threads``; default two
    where the machine has two cores, :data:`~ocp_hand.live.solver.LIVE_THREADS`)."""
    rt_priority: int = 0
    """``SCHED_FIFO`` priority of the loop's threads (1-99; 0: ordinary scheduling). The
    command line asks for :data:`~ocp_hand.live.realtime.DEFAULT_PRIORITY`. See
    :mod:`~ocp_hand.live.realtime`."""
    cpu_latency_us: int | None = None
    """The CPU wake-up latency to ask for while live [us] (0: idle CPUs poll; None: no
    request). The command line asks for 0. See :mod:`~ocp_hand.live.realtime`."""

    on_finger_loss: str = "synergy"
    """A finger lost while the others arrive (:mod:`~ocp_hand.live.repair`): ``synergy``
    fills it in from the others, ``hold`` holds its last measured key frame."""
    synergy_model: str | None = None
    """The synergy model's file (None: the shipped one, :mod:`ocp_hand.synergy`)."""

    def __post_init__(self) -> None:
        check_settings(self.rt_priority, self.cpu_latency_us)
        if self.on_finger_loss not in ON_FINGER_LOSS:
            raise unknown_name("--on-finger-loss", self.on_finger_loss, ON_FINGER_LOSS)
        if self.solver_in not in SOLVERS:
            raise InputError(
                f"live: solver_in must be one of {', '.join(SOLVERS)}, got {self.solver_in!r}"
            )
        if self.solver_threads < 1:
            raise InputError(
                f"live: solver_threads must be >= 1 (--solver-threads), got {self.solver_threads}"
            )
        for name in ("period_s", "rate_hz", "max_rate_deg_s"):
            if not getattr(self, name) > 0:
                raise InputError(f"live: {name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.early_s < 1.0 / self.rate_hz:
            raise InputError(
                f"live: early_s must be in [0, the setpoint period) (--send-early), "
                f"got {self.early_s:g}"
            )
        if not 0.0 <= self.late_s or not self.early_s + self.late_s < 0.5 / self.rate_hz:
            raise InputError(
                f"live: late_s must be >= 0 and early_s + late_s under half the setpoint "
                f"period (--send-late, --send-early), got {self.late_s:g} and {self.early_s:g}"
            )
        if not self.late_s <= self.late_max_s < 1.0 / self.rate_hz - self.early_s:
            raise InputError(
                f"live: late_max_s must be at least late_s and under the setpoint period less "
                f"early_s (--send-late-max, --send-late, --send-early), got {self.late_max_s:g}"
            )
        if self.window < 2:
            raise InputError(f"live: the window needs at least 2 key frames, got {self.window}")

    @property
    def deadline(self) -> float:
        """The solve deadline [s]."""
        return self.deadline_s if self.deadline_s is not None else self.period_s

    @property
    def delay(self) -> float:
        """The rig's delay behind the person [s]."""
        return self.delay_s if self.delay_s is not None else self.period_s + self.deadline


@dataclass
class LiveStats:
    """Counters and timings of one live run."""

    keyframes: int = 0
    incomplete_keyframes: int = 0
    """Key-frame samples that never completed (a frame of theirs lost)."""
    solves: int = 0
    solve_failures: int = 0
    deadline_misses: int = 0
    setpoints_sent: int = 0
    first_setpoint_wall_s: float = float("nan")
    """When the first setpoint went to the rig bus (``time.time()`` [s])."""
    stale_holds: int = 0
    ramps_to_safe: int = 0
    repaired_keyframes: dict[str, int] = field(default_factory=dict)
    """Per finger, key frames made while it was lost (``on_finger_loss``)."""
    finger_losses: int = 0
    """Times a finger was lost while another arrived."""
    rig_faults: list[str] = field(default_factory=list)
    stopped_by: str = ""
    solve_s: list[float] = field(default_factory=list)
    latency_s: list[float] = field(default_factory=list)
    """Per key frame: its reception to the first setpoint computed from it, handed to the bus.
    Its reception is the bus's time stamp of the frame that completed it, where that is on
    the wall clock (the kernel's, on socketcan and udp_multicast; see
    :data:`BUS_STAMP_MAX_AGE_S`), else the time the frame reached this loop."""
    round_trip_s: list[float] = field(default_factory=list)
    """Per key frame: its reception to its solution back here (the solve, both pipes and,
    from a process, the trajectory table); the rest of the latency is the wait for the next
    setpoint tick."""
    jitter_s: list[float] = field(default_factory=list)
    """Per setpoint: when it was handed to the bus minus when it was due."""
    setpoint_work_s: list[float] = field(default_factory=list)
    """Per setpoint: the work between the decision to send it and its hand-over to the bus
    (the trajectory at its time, the limiter, encoding and sending; the checks of the rig
    and the glove are made before, off this path)."""
    to_solver_s: list[float] = field(default_factory=list)
    """Per solved key frame, the parts of its latency: its reception to the worker taking
    it (this process reading the frame and those before it off the bus, decoding them, and
    the hand-over to the solver) ..."""
    in_solver_s: list[float] = field(default_factory=list)
    """... the worker taking it to its reply sent (the solve, and from a process the
    trajectory table) ..."""
    from_solver_s: list[float] = field(default_factory=list)
    """... the reply sent to its arrival at the loop ..."""
    to_bus_s: list[float] = field(default_factory=list)
    """... and its arrival to the first setpoint from it handed to the bus (the wait for a
    tick and the setpoint work)."""
    solver_drops: int = 0
    """Key frames not given to a solver process that was too far behind
    (:data:`~ocp_hand.live.solver.IN_FLIGHT_MAX`)."""
    played_delay_s: list[float] = field(default_factory=list)
    """Per setpoint: wall time minus the glove time it plays (the achieved delay)."""
    clamped: int = 0
    """Setpoints the limiter moved onto a joint bound."""
    rate_limited: int = 0
    """Setpoints the limiter held back to the rate limit."""
    cycles_skipped: int = 0
    """Setpoint cycles a stall of the process swallowed (skipped, not sent in a burst)."""
    tick_shifts: int = 0
    """Times the setpoint schedule's phase was moved to follow the solutions' arrival."""
    late_holds: int = 0
    """Ticks that waited (up to ``late_max_s``) for a key frame being solved."""
    late_sends: int = 0
    """Of those, the ones whose solution came in time and went out with them."""
    early_sends: int = 0
    """Setpoints sent before their tick (up to ``early_s``) because a new solution had
    arrived."""
    glove_bus_reopens: int = 0
    glove_bus_gaps_s: list[float] = field(default_factory=list)
    """Spans without a glove bus (it failed and was reopened) [s]."""
    played_past_window: int = 0
    """Setpoints whose glove time was past the solved window (held at its end)."""
    realtime: dict[str, str] = field(default_factory=dict)
    """What the real-time settings applied (:meth:`~ocp_hand.live.realtime.Realtime.as_dict`)."""

    def as_dict(self, decoder: Decoder | None = None) -> dict[str, Any]:
        """Plain types for JSON, with percentiles [ms]."""

        def pct(v: list[float]) -> dict[str, float | int]:
            if not v:
                return {"n": 0}
            a = np.asarray(v) * 1e3
            return {
                "n": int(a.size),
                "p50_ms": float(np.percentile(a, 50)),
                "p90_ms": float(np.percentile(a, 90)),
                "p99_ms": float(np.percentile(a, 99)),
                "max_ms": float(a.max()),
            }

        out: dict[str, Any] = {
            "keyframes": self.keyframes,
            "incomplete_keyframes": self.incomplete_keyframes,
            "solves": self.solves,
            "solve_failures": self.solve_failures,
            "deadline_misses": self.deadline_misses,
            "setpoints_sent": self.setpoints_sent,
            "first_setpoint_wall_s": self.first_setpoint_wall_s,
            "stale_holds": self.stale_holds,
            "ramps_to_safe": self.ramps_to_safe,
            "repaired_keyframes": dict(self.repaired_keyframes),
            "finger_losses": self.finger_losses,
            "rig_faults": list(self.rig_faults),
            "stopped_by": self.stopped_by,
            "solve": pct(self.solve_s),
            "latency": pct(self.latency_s),
            "round_trip": pct(self.round_trip_s),
            "setpoint_jitter": pct([abs(j) for j in self.jitter_s]),
            "setpoint_work": pct(self.setpoint_work_s),
            "latency_parts": {
                "to_solver": pct(self.to_solver_s),
                "in_solver": pct(self.in_solver_s),
                "from_solver": pct(self.from_solver_s),
                "to_bus": pct(self.to_bus_s),
            },
            "solver_drops": self.solver_drops,
            "played_delay": pct(self.played_delay_s),
            "played_past_window": self.played_past_window,
            "glove_bus_reopens": self.glove_bus_reopens,
            "glove_bus_gaps_s": [round(g, 3) for g in self.glove_bus_gaps_s],
            "cycles_skipped": self.cycles_skipped,
            "tick_shifts": self.tick_shifts,
            "early_sends": self.early_sends,
            "late_holds": self.late_holds,
            "late_sends": self.late_sends,
            "setpoints_clamped_to_bounds": self.clamped,
            "setpoints_rate_limited": self.rate_limited,
            "realtime": dict(self.realtime),
        }
        if decoder is not None:
            out["glove"] = decoder.counts.as_dict()
        return out

    def line(self) -> str:
        """One line for the terminal."""
        d = self.as_dict()
        lat = d["latency"]
        lat_s = (
            f"latency p50 {lat['p50_ms']:.1f} ms p99 {lat['p99_ms']:.1f} ms"
            if lat["n"]
            else "no latency"
        )
        rt = self.realtime
        rt_s = (
            f"; scheduler {rt.get('scheduler', '?')}, CPU latency request "
            f"{rt.get('cpu_latency', '?')}"
            if rt
            else ""
        )
        filled = sum(self.repaired_keyframes.values())
        lost_s = (
            f", {filled} filled in for {self.finger_losses} finger loss(es) "
            f"({', '.join(f'{f} {n}' for f, n in self.repaired_keyframes.items())})"
            if filled
            else ""
        )
        return (
            f"key frames {self.keyframes} (incomplete {self.incomplete_keyframes}{lost_s}), "
            f"solves {self.solves}, deadline misses {self.deadline_misses}, setpoints "
            f"{self.setpoints_sent}, stale holds {self.stale_holds}, rig faults "
            f"{len(self.rig_faults)}; {lat_s}{rt_s}"
        )


ALIGN_SOLUTIONS = 12
"""Solutions (about 1 s of key frames) between two judgements of the schedule's phase."""
ALIGN_FIRST = 3
"""Solutions between judgements while fewer than :data:`ALIGN_SOLUTIONS` have arrived (the
phase is found within the first quarter second of key frames)."""
ARRIVALS_KEPT = 100
"""Solutions (about 8 s of key frames) whose arrival times the phase is judged on."""
TICK_QUANTILE = 0.01
"""Share of the solutions allowed to arrive after the tick they aim at (and wait a period
more), and share allowed closer to a tick than :data:`TICK_MARGIN_S` (at least one of
the solutions judged: a single stall does not hold the phase)."""
TICK_MARGIN_S = 0.0002
"""How long before a setpoint tick a solution should have arrived [s]. A solution inside
the early window sends the setpoint on its own thread at once, so only one that comes
just before the tick can lose the race to the setpoint thread's own send. Measured with
the live bench's runner (20 s, thread, an idle loop's p99 0.3-0.8 ms), latency p50 3.33
and 3.55 ms with 0.5 ms, 2.94 and 2.42 ms with 0.2 ms, p99 alike; the code before this
change gave 3.5 ms in the same period."""
TICK_MIN_GAIN_S = 0.0001
"""The schedule's phase moves only when that shortens the mean wait of the recent
solutions by more than this [s]."""
RIG_POLL_AHEAD_S = 0.002
"""The setpoint thread reads the rig's frames this long before the early window of a tick
[s], and again right after each send (:meth:`~ocp_hand.rig.base.RigBackend.poll`)."""
BUS_STAMP_MAX_AGE_S = 1.0
"""A glove frame's bus time stamp is its reception time when it lies at most this far
before the time here [s] (a kernel stamp on the wall clock); else the frame is stamped here."""
SWITCH_INTERVAL_S = 0.0001
"""Python's thread switch interval while live [s]: how long a thread that wants the
interpreter lock waits for one that holds it before it is made to let go."""


def tick_shift(
    waits_s: list[float],
    period_s: float,
    early_s: float = 0.0,
    quantile: float = TICK_QUANTILE,
    margin_s: float = TICK_MARGIN_S,
    late_s: float | np.ndarray = 0.0,
) -> float:
    """How much later to put the setpoint ticks (same rate) so that solutions arrive just
    before one, not anywhere in the period before it, nor just after.

    Parameters
    ----------
    waits_s : list of float
        For recent solutions, the time from arrival to the next tick [s], in [0, period).
    period_s : float
        The setpoint period [s].
    early_s : float
        A solution that arrives within this of its tick goes out at once (``early_s`` of
        :class:`LiveConfig`): it waits ``max(0, wait - early_s)``.
    late_s : float or ndarray
        A tick waits up to this for a solution on its way (``late_s`` of
        :class:`LiveConfig`): one arriving within it after a tick waits 0, and the edge
        that matters (for the margin and for a miss) is ``late_s`` after the tick. The
        rule is the one below on the waits to that edge, ``wait + late_s``, with the early
        window ``early_s + late_s`` wide. Per solution (an array like ``waits_s``): a tick
        waits only for a key frame already with the solver, so a solution's allowance is
        at most the time from its key frame's hand-over to its arrival.

    Returns
    -------
    float
        The shift [s] in [0, period): the ticks move later by it, so every wait ``w``
        becomes ``(w + shift) mod period``. It is the shift with the least mean wait
        among those that leave at most ``quantile`` of the solutions (and at least one
        of ten or more) closer to a tick than the margin, and as many waiting more than
        half a period (those arrived just after a tick: a miss); 0 when none is shorter
        by :data:`TICK_MIN_GAIN_S` than no shift (unless no shift breaks those limits).
    """
    if not waits_s:
        return 0.0
    late = np.broadcast_to(np.asarray(late_s, dtype=float), (len(waits_s),))
    w = (np.asarray(waits_s, dtype=float) + late) % period_s
    early = early_s + late
    # the mean wait grows with the shift except where a solution's wait wraps round (from
    # a period to 0): its least, under the limits, is at a shift that puts a solution on
    # its tick or the margin before it
    shifts = np.concatenate([[0.0], (margin_s - w) % period_s, (1e-9 - w) % period_s])
    after = (w[None, :] + shifts[:, None]) % period_s  # (shifts, solutions)
    wait = np.maximum(after - early, 0.0).mean(axis=1)
    # of ten or more, one outlier (a stall) may not hold the phase
    allowed = max(float(w.size >= 10), quantile * w.size)
    ok = ((after < margin_s - 1e-12).sum(axis=1) <= allowed) & (
        (after > period_s / 2).sum(axis=1) <= allowed
    )
    now_ok = bool(ok[0])
    if not ok.any():  # arrivals spread over the period: just the least mean wait
        ok[:] = True
    # the least mean wait, and of equal ones the solutions nearest their ticks
    score = np.where(ok, wait + 1e-6 * after.mean(axis=1), np.inf)
    best = int(np.argmin(score))
    shift = float(shifts[best]) % period_s
    if best == 0 or (now_ok and wait[best] >= wait[0] - TICK_MIN_GAIN_S):
        return 0.0
    return shift if 1e-7 < shift < period_s - 1e-7 else 0.0  # not a round-off of none


def reception_time(bus_stamp_s: float | None, now_s: float) -> float:
    """When a glove frame was received [s, wall clock]: the bus's own stamp when it is on
    this clock (socketcan's and udp_multicast's come from the kernel, so the wait for the
    receiving thread is counted), at most :data:`BUS_STAMP_MAX_AGE_S` before ``now_s``;
    else (an adapter that counts from its own boot, a stamp from the future) ``now_s``."""
    stamp = float(bus_stamp_s or 0.0)
    return stamp if 0.0 <= now_s - stamp < BUS_STAMP_MAX_AGE_S else now_s


@dataclass(frozen=True)
class _Tick:
    """One setpoint cycle as the setpoint thread decided it before its time: when it is
    due (``time.monotonic()``) and what it plays (``TRACK``; ``HOLD``: a stale glove, what
    valid frames solved, then its last pose; ``RAMP``: to the safe pose)."""

    due: float
    plan: int


def _keyframe_sources(finger: Finger) -> tuple[str | float, ...]:
    """Per joint of ``finger``, the glove joint its key-frame value comes from, or the value
    when the glove does not measure it: the planar finger's given cmc angle; NaN in 3D, an
    empty cell that the solve fills with the joint's rest value
    (:attr:`~ocp_hand.model.Finger.rest_deg`), as offline key frames leave it
    (:func:`~ocp_hand.glove.keyframes.series_to_keyframes`)."""
    given = finger.cmc_deg if finger.dim == 2 else math.nan
    return tuple(given if g is None else g for g in glove_sources(finger))


def finger_loss_repair(problem: Problem, config: LiveConfig) -> FingerLossRepair:
    """The loop's repair of a lost finger, its synergy model loaded and checked to have a
    channel for every joint of the problem the glove measures
    (:func:`~ocp_hand.synergy.load_checked`)."""
    if config.on_finger_loss != "synergy":
        return FingerLossRepair(problem.hand, config.on_finger_loss)
    measured = (
        channel_of(f.name, j, f.dim == 3)
        for f in problem.hand.fingers
        for j, g in zip(f.joints, glove_sources(f), strict=True)
        if g is not None
    )
    needed = [c for c in measured if c in CHANNELS]
    model, _ = load_checked(config.synergy_model, needed, "the problem")
    return FingerLossRepair(problem.hand, "synergy", model)


def _cannot_reopen(config: BusConfig) -> can.BusABC:
    raise InputError("the glove bus was given open, without a configuration to reopen it")


def check_live(problem: Problem, layout: GloveLayout, config: LiveConfig) -> int:
    """What :class:`LiveLoop` checks of its problem, glove layout and settings before it
    starts (a caller checks them before its own work); the glove samples a key frame.

    Raises
    ------
    InputError
        A problem with objects (the loop does not keep its start pose and holds out of them,
        and the window with them upsets the setpoints' timing), a finger of the problem the
        layout lacks, or a joint of it the key frames need (the 3D hand's
        abduction), a glove message without a sequence signal, a key-frame period that is
        not a whole number of glove samples.
    """
    if problem.objects:  # said, not ignored (measured: see the docs' live loop)
        raise InputError(
            f"live: {problem.source} has objects: the loop does not keep the rig's start "
            "pose and its holds out of them, and its window with them (5-15 ms a key "
            "frame) upsets the setpoints' timing; solve it offline (`ocp-hand solve`)"
        )
    missing = [f for f in problem.hand.names if f not in layout.fingers]
    if missing:
        raise InputError(
            f"live: the glove layout has no {', '.join(missing)} (the problem's fingers)"
        )
    for f in problem.hand.fingers:
        lacks = [g for g in glove_sources(f) if g is not None and g not in layout.joints_of(f.name)]
        if lacks:
            raise InputError(
                f"live: the glove layout has no {f.name}.{lacks[0]}, which the problem's "
                f"{'3D ' if f.dim == 3 else ''}key frames need"
            )
    no_seq = [m.message.name for m in layout.messages.values() if m.sequence is None]
    if no_seq:
        raise InputError(
            f"live: glove message {no_seq[0]} has no sequence signal; the live loop times "
            f"samples by their sequence number (name it in the map's 'sequence')"
        )
    rate = layout.sample_rate_hz
    step = 1 if config.every_frame else round(config.period_s * rate)
    if not config.every_frame and abs(step / rate - config.period_s) > 1e-9:
        raise InputError(
            f"live: the key-frame period {config.period_s:g} s is not a whole number of "
            f"glove samples ({1 / rate:g} s)"
        )
    return step


class LiveLoop:
    """The live loop (see the module docstring).

    Parameters
    ----------
    problem : Problem
        Hand, bounds and OCP options.
    layout : GloveLayout
        The glove's protocol.
    glove_bus : can.BusABC or LiveSource
        The glove's bus: a :class:`~ocp_hand.canbus.bus.LiveSource` is reopened with backoff
        when it fails (the gaps are counted); a plain bus is listened to as it is. The
        caller shuts a plain bus down; a LiveSource is stopped here.
    rig : RigBackend
        The rig (the loop starts it and stops it).
    config : LiveConfig
        Periods, rates, delay and limits.
    recorder : LogRecorder, optional
        Records every glove frame while live.
    decoder : Decoder, optional
        The glove decoder (default: one for ``layout``, no calibration).
    """

    def __init__(
        self,
        problem: Problem,
        layout: GloveLayout,
        glove_bus: can.BusABC | LiveSource,
        rig: RigBackend,
        config: LiveConfig,
        recorder: LogRecorder | None = None,
        decoder: Decoder | None = None,
    ):
        self.problem = problem
        self.layout = layout
        self.config = config
        self.rig = rig
        self.recorder = recorder
        self.decoder = (
            decoder if decoder is not None else Decoder(layout, stale_cycles=config.stale_cycles)
        )
        self.fingers = problem.hand.names
        self.step = check_live(problem, layout, config)
        self.sample_rate = layout.sample_rate_hz
        self.stats = LiveStats()
        self.rig_joints = actuated_joints(problem.hand, problem.rig_actuated)
        """``finger -> joints`` the rig drives (the problem's ``[rig] actuated``)."""
        self.limiter = SetpointLimiter.for_problem(problem, config.max_rate_deg_s, self.rig_joints)
        self.worker: SolverWorker | None = None
        self._keyframe_of = {f.name: _keyframe_sources(f) for f in problem.hand.fingers}
        """``finger -> per joint: the glove joint, or the value when the glove lacks it``."""
        self._needs = tuple(
            (f, g) for f, src in self._keyframe_of.items() for g in src if isinstance(g, str)
        )
        self._needs_of = {f: tuple(k for k in self._needs if k[0] == f) for f in self.fingers}
        self._joint_rx: dict[tuple[str, str], float] = {}
        """Reception time of each glove joint's newest value (a lost finger's go stale)."""
        self.repair = finger_loss_repair(problem, config)
        self._lost: set[str] = set()
        self._loss_checked = -np.inf
        """Reception time the waiting key frames were last looked at for lost fingers."""
        self._last_key = -1
        """Sequence number of the newest key frame given to the solver."""
        self._partial: dict[int, dict[tuple[str, str], float]] = {}
        self._seq0: int | None = None
        self._finger_rx: dict[str, float] = {}
        self._offset = float("inf")
        """``min(reception wall time - glove time)``: glove time = wall time - offset."""
        self._pending_keys: list[tuple[int, float, dict[str, tuple[float, ...]]]] = []
        """Key frames completed before the worker was ready (given to it when it is)."""
        self._solution: SolvedWindow | None = None
        self._key_rx: dict[int, float] = {}
        self._arrivals: deque[tuple[float, float]] = deque(maxlen=ARRIVALS_KEPT)
        """Monotonic times the last solutions arrived (the schedule's phase follows them),
        and how long after their key frame's hand-over to the solver (inf: not known)."""
        self._key_sent: dict[int, float] = {}
        """Monotonic time each key frame went to the solver."""
        self._new_arrivals = 0
        """Solutions since the schedule's phase was last judged."""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._emit_lock = threading.Lock()
        self._splits: tuple[int, ...] = ()
        """Where each finger's driven joints start in a solution's rows."""
        self._pending_tick: _Tick | None = None
        """The tick the setpoint thread waits on, early_s before it is due: the thread a
        new solution arrives on takes it and sends its setpoint at once."""
        self._submitted: tuple[int, float] = (-1, -np.inf)
        """The last key frame given to the solver and when (``time.monotonic()``)."""
        self._replied = -1
        """The newest key frame the solver has answered for."""
        self._emitted = threading.Event()
        """Set when another thread has sent the pending tick's setpoint."""
        self._emit_error: BaseException | None = None
        self._sent_seq = -1
        """Sequence number of the solution the last setpoint came from."""
        self._stale_ticks = 0
        self._stale_since: float | None = None
        self._mode = HOLD
        self._safe: Setpoints = {}
        self._last_send: float | None = None
        self.ready = threading.Event()
        self._end_requested = threading.Event()
        self._end_reason = ""
        """Set when the solver is built, the rig started and setpoints begin."""
        self.source = (
            glove_bus
            if isinstance(glove_bus, LiveSource)
            else LiveSource(BusConfig(), [], opener=_cannot_reopen, bus=glove_bus)
        )
        self._owns_bus = isinstance(glove_bus, LiveSource)

    # -- reception ------------------------------------------------------------------------

    def _on_glove_frame(self, msg: can.Message) -> None:
        t_rx = reception_time(msg.timestamp, time.time())
        if self.recorder is not None:
            self.recorder.on_message_received(msg)
        with self._lock:
            for s in self.decoder.feed(msg):
                self._take(s, t_rx)

    def _take(self, s: Sample, t_rx: float) -> None:
        if s.sequence < 0:
            return
        if self._seq0 is None:
            self._seq0 = s.sequence - s.sequence % self.step
        glove_t = (s.sequence - self._seq0) / self.sample_rate
        self._offset = min(self._offset, t_rx - glove_t)
        for key in s.angles_deg:
            self._finger_rx[key[0]] = t_rx
            self._joint_rx[key] = t_rx
        if not (s.sequence - self._seq0) % self.step:
            part = self._partial.setdefault(s.sequence, {})
            part.update(s.angles_deg)
            if s.sequence <= self._last_key:  # a newer one went first (filled in): too late
                del self._partial[s.sequence]
                self.stats.incomplete_keyframes += 1
            elif all(key in part for key in self._needs):
                self._give(s.sequence, t_rx, ())
            elif self._lost:  # fingers already lost: the others complete it, at once
                self._fill_lost(t_rx, only=s.sequence)
        # a lost finger's key frames, looked for once a glove sample period (not per frame)
        if self._partial and t_rx - self._loss_checked >= 1.0 / self.sample_rate:
            self._loss_checked = t_rx
            self._fill_lost(t_rx)
        horizon = max(2 * self.step, self.decoder.reorder_window + 2)  # a held frame may lag
        for old in [q for q in self._partial if q < s.sequence - horizon]:
            del self._partial[old]
            self.stats.incomplete_keyframes += 1

    def _finger_lost(self, finger: str, wall_s: float) -> bool:
        """A joint ``finger``'s key frame needs has had no value for ``stale_cycles`` cycle
        times (its frames stopped, or its sensors are flagged)."""
        limit = self.config.stale_cycles * self.decoder.cycle_s[finger]
        rx = self._joint_rx
        return any(wall_s - rx.get(key, -np.inf) > limit for key in self._needs_of[finger])

    def _give(self, q: int, t_rx: float, lost: tuple[str, ...]) -> None:
        """Key frame ``q`` to the solver: its measured fingers' values, the ``lost`` ones'
        filled in by :attr:`repair` (called with ``_lock`` held)."""
        part = self._partial.pop(q)
        present = {
            f: tuple(part[(f, g)] if isinstance(g, str) else g for g in src)
            for f, src in self._keyframe_of.items()
            if f not in lost
        }
        angles = present
        if lost:
            for f in lost:
                self.stats.repaired_keyframes[f] = self.stats.repaired_keyframes.get(f, 0) + 1
                if f not in self._lost:
                    self.stats.finger_losses += 1
            filled = {**present, **self.repair.fill(present, lost)}
            angles = {f: filled[f] for f in self.fingers}
        self._lost = set(lost)
        self.repair.observe(angles, tuple(present))
        self._last_key = q
        self._submit(q, t_rx, angles)

    def _fill_lost(self, t_rx: float, only: int | None = None) -> None:
        """Give the solver every waiting key frame (or key frame ``only``) whose missing
        fingers are lost while another finger is there, oldest first; one older than a key
        frame already given is dropped (called with ``_lock`` held)."""
        for q in sorted(self._partial) if only is None else (only,):
            if q <= self._last_key:
                del self._partial[q]
                self.stats.incomplete_keyframes += 1
                continue
            part = self._partial[q]
            missing = tuple(
                f for f in self.fingers if any(k not in part for k in self._needs_of[f])
            )
            if (
                missing
                and len(missing) < len(self.fingers)
                and all(self.repair.can_fill(f) for f in missing)
                and all(self._finger_lost(f, t_rx) for f in missing)
            ):
                self._give(q, t_rx, missing)

    def _stale(self, wall_s: float) -> tuple[str, ...]:
        """Fingers with no accepted frame for ``stale_cycles`` cycle times, by reception
        time here (bus timestamps may count from the adapter's boot, not the epoch)."""
        cycles = self.config.stale_cycles
        return tuple(
            f
            for f in self.fingers
            if wall_s - self._finger_rx.get(f, -np.inf) > cycles * self.decoder.cycle_s[f]
        )

    def stop(self, reason: str = "stop") -> None:
        """End the stream at the next setpoint tick, as a duration does (``reason`` becomes
        ``stats.stopped_by``); from any thread."""
        self._end_reason = reason
        self._end_requested.set()

    def glove_time(self, wall_s: float) -> float:
        """Glove time [s] at wall time ``wall_s`` (nan before the first sample)."""
        return wall_s - self._offset if np.isfinite(self._offset) else float("nan")

    # -- solving (on a thread, or in a process of its own) ----------------------------------

    def _submit(self, seq: int, t_rx: float, angles: dict[str, tuple[float, ...]]) -> None:
        """One key frame to the solver (called with ``_lock`` held)."""
        if self._stop.is_set():
            return
        if self.worker is None:  # still being built: given to it when it is ready
            self._pending_keys.append((seq, t_rx, angles))
            return
        assert self._seq0 is not None
        self._key_rx[seq] = t_rx
        self._submitted = (seq, time.monotonic())
        self._key_sent[seq] = self._submitted[1]
        self.stats.keyframes += 1
        glove_t = (seq - self._seq0) / self.sample_rate
        # the next key frame's first glove frame, by the least delay seen (see _offset)
        next_due = self._offset + glove_t + self.step / self.sample_rate
        self.worker.push(seq, glove_t, angles, next_due if np.isfinite(next_due) else None)

    def _on_reply(self, r: Reply) -> None:
        """A reply from the solver (on the worker's thread): a solution becomes the one
        the setpoints play, and the setpoint waiting early for its tick goes out now."""
        self._replied = max(self._replied, r.seq)
        if r.kind == "error":
            self.stats.solve_failures += 1
            self.stats.rig_faults.append(f"solve failed at key frame {r.seq}: {r.why}")
            return
        if r.kind != "solution" or r.time_s is None or (r.angles_deg is None and r.sampler is None):
            return
        arrived = time.monotonic()
        now = time.time()
        sol = SolvedWindow(
            r.seq, r.solve_s, r.time_s, self.fingers, r.angles_deg, now, r.sampler, self._splits
        )
        with self._lock:
            self._solution = sol
            sent_at = self._key_sent.pop(r.seq, -np.inf)
            for old in [q for q in self._key_sent if q < r.seq]:  # consumed with it
                del self._key_sent[old]
            self._arrivals.append((arrived, arrived - sent_at))
            self._new_arrivals += 1
            rx = self._key_rx.get(r.seq)
        st = self.stats
        if rx is not None:
            got, _, sent = r.stamps
            st.round_trip_s.append(now - rx)
            st.to_solver_s.append(got - rx)
            st.in_solver_s.append(sent - got)
            st.from_solver_s.append(now - sent)
        st.solves += 1
        st.solve_s.append(r.solve_s)
        # key frames that queued behind a long solve were never solved on their own
        st.deadline_misses += int(r.solve_s > self.config.deadline) + r.consumed - 1
        with self._emit_lock:
            tick, self._pending_tick = self._pending_tick, None
        if tick is not None:
            try:
                self._emit(tick)
            except BaseException as exc:  # raised again on the setpoint thread
                self._emit_error = exc
            finally:
                self._emitted.set()

    # -- setpoints ------------------------------------------------------------------------

    def _wanted(self, sol: SolvedWindow | None, wall_s: float) -> Setpoints | None:
        if sol is None:
            return None
        tau = self.glove_time(wall_s) - self.config.delay
        if tau > sol.time_s[-1] + 1e-9:  # past the solved window: the solve is late
            self.stats.played_past_window += 1
        self.stats.played_delay_s.append(wall_s - self._offset - min(tau, sol.time_s[-1]))
        return sol.at(tau)

    def _prepare(self, due: float) -> _Tick | None:
        """What a tick will send, decided before it is due (the rig's and the glove's
        checks): None when the stream must stop (the reason in the stats)."""
        cfg = self.config
        reason = self.rig.check()
        if reason:
            self.stats.rig_faults.append(reason)
            self.stats.stopped_by = reason
            return None
        with self._lock:
            stale = self._stale(time.time())
            has_solution = self._solution is not None
        if len(stale) < len(self.fingers):  # a finger lost, not the glove: filled in
            stale = ()
        # stale on two setpoint cycles in a row: a stall of the whole process (seen
        # here: 20-40 ms on an idle loop) leaves frames queued, not lost
        self._stale_ticks = self._stale_ticks + 1 if stale else 0
        if not (self._stale_ticks >= 2 and has_solution):
            self._stale_since = None
            return _Tick(due, TRACK)
        now = time.monotonic()
        if self._stale_since is None:
            self._stale_since = now
            self.stats.stale_holds += 1
        if now - self._stale_since > cfg.hold_s:
            if self._mode != RAMP:
                self.stats.ramps_to_safe += 1
            return _Tick(due, RAMP)
        return _Tick(due, HOLD)  # what was solved from valid frames, then its last pose

    def _emit(self, tick: _Tick) -> None:
        """Send the setpoint of ``tick`` (on the setpoint thread at the tick, or on the
        worker's thread when a solution arrives within ``early_s`` before it)."""
        start = time.monotonic()
        if self.rig.state.fault_reason:  # came since the check: the next check stops
            return
        now_wall = time.time()
        with self._lock:
            sol = self._solution
        if tick.plan == RAMP:
            wanted, mode = self._safe, RAMP
        else:
            w = self._wanted(sol, now_wall)
            if w is None:
                wanted, mode = dict(self.limiter.last), HOLD
            elif tick.plan == HOLD:  # stale: play on to the end of what was solved, hold
                wanted, mode = w, HOLD if self._past_window(sol, now_wall) else TRACK
            else:
                wanted, mode = w, TRACK
        # the step allowed is the rate limit times the time since the last send (at most
        # one period): the speed never exceeds the limit, even after a stall
        period = 1.0 / self.config.rate_hz
        last = self._last_send
        dt = period if last is None else min(max(time.monotonic() - last, 0.0), period)
        out = self.limiter.limit(wanted, dt)
        try:
            self.rig.send(out, mode)
        except can.CanError as exc:  # a rig fault: the next check stops the stream
            self.rig.state.fail(f"rig bus: a setpoint could not be sent ({exc})")
            return
        handed = time.monotonic()
        sent_wall = time.time()
        if self._last_send is None:
            self.stats.first_setpoint_wall_s = sent_wall
        self._last_send = handed
        self._mode = mode
        if sol is not None:
            self._sent_seq = sol.seq
        st = self.stats
        st.setpoints_sent += 1
        st.setpoint_work_s.append(handed - start)
        st.jitter_s.append(handed - tick.due)
        st.early_sends += handed < tick.due
        if mode == TRACK and sol is not None:
            rx = self._key_rx.pop(sol.seq, None)
            if rx is not None:
                st.latency_s.append(sent_wall - rx)
                st.to_bus_s.append(sent_wall - sol.arrived_wall_s)
                # over a snapshot: reception adds key frames meanwhile
                for old in [q for q in list(self._key_rx) if q < sol.seq]:
                    self._key_rx.pop(old, None)
        self.rig.poll()  # the frames that came meanwhile (echoes of ours included)

    def _solve_in_flight(self) -> bool:
        """A key frame is with the solver, given to it within the deadline, unanswered."""
        seq, at = self._submitted
        return seq > self._replied and time.monotonic() - at < self.config.deadline

    def _send_at(self, tick: _Tick) -> None:
        """Wait for ``tick``'s time and send its setpoint; a solution arriving meanwhile
        (within ``early_s`` before it, or up to ``late_max_s`` after it while a key frame is
        being solved) sends it at once, on the solution's thread."""
        cfg = self.config
        if (cfg.early_s <= 0 and cfg.late_s <= 0) or tick.due + cfg.late_s <= time.monotonic():
            time.sleep(max(tick.due - time.monotonic(), 0.0))
            self._emit(tick)
            return
        self._emitted.clear()
        with self._emit_lock:
            sol = self._solution
            if sol is not None and sol.seq != self._sent_seq:  # a new one came: now
                mine = True
            else:
                self._pending_tick = tick
                mine = False
        if mine:
            self._emit(tick)
            return
        held = False
        try:
            if not self._emitted.wait(max(tick.due - time.monotonic(), 0.0)) and (
                cfg.late_s > 0 and self._solve_in_flight()
            ):
                held = True
                self._emitted.wait(max(tick.due + cfg.late_max_s - time.monotonic(), 0.0))
        finally:  # (Ctrl-C included) the tick withdrawn, or its send waited for
            with self._emit_lock:
                mine = self._pending_tick is tick
                self._pending_tick = None
            if not mine:
                self._emitted.wait(1.0)
        if held:
            self.stats.late_holds += 1
            self.stats.late_sends += not mine
        if mine:
            self._emit(tick)
        elif self._emit_error is not None:
            err, self._emit_error = self._emit_error, None
            raise err

    def _supervise(self) -> None:
        """Reopen the glove's bus when it fails (with backoff; on its own thread, so that
        the setpoints go on: the glove is stale meanwhile and the rig holds)."""
        while not self._stop.wait(0.05):
            try:
                self.source.supervise()
            except InputError:
                continue

    def _stop_source(self) -> None:
        if self._owns_bus:
            self.source.stop()
        elif self.source.notifier is not None:  # a plain bus: stop listening, leave it open
            self.source.notifier.stop(timeout=1.0)
            self.source.notifier = None

    def _past_window(self, sol: SolvedWindow | None, wall_s: float) -> bool:
        return sol is None or self.glove_time(wall_s) - self.config.delay > sol.time_s[-1]

    def run(self) -> LiveStats:
        """Start the rig, stream setpoints until the duration, a stop, or Ctrl-C (with the
        real-time settings of the config applied meanwhile: the threads the loop starts
        inherit the priority)."""
        cfg = self.config
        with Realtime(cfg.rt_priority, cfg.cpu_latency_us) as rt:
            self.stats.realtime = rt.as_dict()
            # the solver spins before a key frame only to keep its core awake (see
            # SPIN_AFTER_S), which a CPU latency request does instead
            return self._run(spin_after_s=0.0 if rt.latency_held else SPIN_AFTER_S)

    def _run(self, spin_after_s: float) -> LiveStats:
        cfg = self.config
        period = 1.0 / cfg.rate_hz
        period_s = self.step / self.sample_rate
        self.source.add_listener(self._on_glove_frame)
        self.source.start()
        try:
            # the table covers what the setpoints play until the next solve: glove times
            # from ``delay`` before the newest key frame on, and a key-frame period more
            worker = SOLVERS[cfg.solver_in](
                self.problem,
                cfg.window,
                period_s,
                self.rig_joints,
                table_span_s=cfg.delay + period_s,
                spin_after_s=spin_after_s,
                threads=cfg.solver_threads,
            )
        except BaseException:
            self._stop_source()
            raise
        try:
            start = self.rig.start()
        except BaseException:
            worker.close()
            self._stop_source()
            raise
        self.limiter.start_from(start)
        self._safe = {
            f: np.clip(0.0, self.limiter.lower_deg[f], self.limiter.upper_deg[f])
            for f in self.fingers
        }
        self._splits = worker.splits
        worker.listen(self._on_reply)
        with self._lock:  # key frames that came while it was built, in order, then live
            self.worker = worker
            for item in self._pending_keys:
                self._submit(*item)
            self._pending_keys.clear()
        supervisor = threading.Thread(target=self._supervise, name="live-glove-bus", daemon=True)
        old_switch = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        gc.freeze()
        gc_was = gc.isenabled()
        gc.disable()
        supervisor.start()
        t0 = time.monotonic()
        self.ready.set()
        k = 0
        try:
            while True:
                due = t0 + k * period
                if cfg.duration_s is not None and due - t0 >= cfg.duration_s:
                    self.stats.stopped_by = "duration"
                    break
                if self._end_requested.is_set():
                    self.stats.stopped_by = self._end_reason
                    break
                delay = due - time.monotonic()
                if delay > 0:
                    # what the rig sent, read a little before the tick (then the check
                    # before it has little left to read); then until early_s before it
                    if delay > cfg.early_s + RIG_POLL_AHEAD_S:
                        time.sleep(delay - cfg.early_s - RIG_POLL_AHEAD_S)
                        self.rig.poll()
                    time.sleep(max(due - cfg.early_s - time.monotonic(), 0.0))
                elif -delay > period:  # a stall: skip the cycles it swallowed, no burst
                    skipped = int(-delay / period)
                    self.stats.cycles_skipped += skipped
                    k += skipped
                    due = t0 + k * period
                tick = self._prepare(due)
                if tick is None:
                    break
                self._send_at(tick)
                k += 1
                # the schedule's phase follows the solutions' arrival (the rate stays)
                with self._lock:
                    every = (
                        ALIGN_FIRST if len(self._arrivals) < ALIGN_SOLUTIONS else ALIGN_SOLUTIONS
                    )
                    arrivals = list(self._arrivals) if self._new_arrivals >= every else []
                    if arrivals:
                        self._new_arrivals = 0
                if arrivals:
                    waits = [(t0 - a) % period for a, _ in arrivals]
                    # a tick waits only for a key frame already with the solver
                    late = np.minimum(cfg.late_s, [reach for _, reach in arrivals])
                    shift = tick_shift(waits, period, cfg.early_s, late_s=late)
                    if shift > 0.0:
                        t0 += shift
                        self.stats.tick_shifts += 1
        except KeyboardInterrupt:
            self.stats.stopped_by = "interrupt"
            self._ramp_to(self._safe, period)
        finally:
            self._stop.set()
            supervisor.join(timeout=2.0)
            self._stop_source()  # no key frame reaches the worker once it is closed
            worker.close()
            self.stats.glove_bus_reopens = self.source.reopens
            self.stats.glove_bus_gaps_s = [b - a for a, b, _ in self.source.gaps]
            self.stats.solver_drops = worker.dropped
            with self._lock:  # frames still held for reordering: counted, not lost
                self.decoder.flush()
            sys.setswitchinterval(old_switch)
            if gc_was:
                gc.enable()
            gc.unfreeze()
            self.rig.stop()
            self.stats.clamped = self.limiter.clamped
            self.stats.rate_limited = self.limiter.rate_limited
        return self.stats

    def _ramp_to(self, pose: Mapping[str, np.ndarray], period: float) -> None:
        """Setpoints toward ``pose`` within the rate limits until there (Ctrl-C, end); the
        step is the rate limit times the time since the last send, at most one period."""
        self.stats.ramps_to_safe += 1
        next_t = time.monotonic()
        last = self._last_send if self._last_send is not None else next_t - period
        for _ in range(int(10.0 / period)):
            if self.rig.check():
                return
            now = time.monotonic()
            out = self.limiter.limit(dict(pose), min(max(now - last, 0.0), period))
            self.rig.send(out, RAMP)
            last = now
            self.stats.setpoints_sent += 1
            if all(np.allclose(out[f], pose[f], atol=1e-9) for f in pose):
                return
            next_t = max(next_t + period, time.monotonic())
            time.sleep(max(0.0, next_t - time.monotonic()))


__all__ = ["LiveConfig", "LiveLoop", "LiveStats", "check_live"]
