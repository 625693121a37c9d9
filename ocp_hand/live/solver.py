"""The live loop's solver: on a thread of the live process, or in a process of its own.

The compiled kernel (:mod:`ocp_hand.ocp.kernel`) releases the interpreter lock while it
solves; the Python around it holds it for tens of microseconds a finger, so on a thread
(:class:`SolverThread`) the setpoint thread waits at most Python's switch interval for
it, and nothing is pickled between a key frame and its solution. In its own process
(:class:`SolverProcess`, ``multiprocessing``, spawned) it has a core to itself, at the
cost of a pipe each way. Key frames go to it through a queue (or that pipe); each solve
comes back (:class:`Reply`): on a thread as the solution itself, which the setpoints
sample where they need it (:meth:`~ocp_hand.ocp.OcpSolution.point_sampler`, 1.5 us a
finger; measured with the live bench's runner, two 20 s runs: the solve's reply 0.06 ms
after the solve at p50, against 0.13 ms with the table), from a process as a table of the
window's trajectory (its last ``table_span_s``) sampled every ``table_dt_s`` (the
setpoints interpolate it linearly: for a C2 spline at 5 ms the error is below 0.01 deg at
1000 deg/s^2). When key frames
queue up (a solve took longer than a key-frame period), the worker adds them all and
solves once, with the newest. Before it says it is ready, the worker solves a still hand
through every window size, so that no shape is built while the rig waits.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any, NamedTuple, Protocol

import numpy as np

from ..actuation import RigJoints, actuated_joints
from ..errors import InputError
from ..ocp import OcpSolver
from ..options import OcpOptions
from ..problem import Problem

LIVE_EXACT_TOUCHES = False
"""The live loop's solver keeps the OCP option ``exact_touches`` off, whatever the problem
says: moving the bound rows onto their touches takes a few more SQP iterations on the
solves where a joint touches a bound (up to :data:`~ocp_hand.ocp.tolerances.MAX_MOVES`), and a
deadline cannot wait for them. Measured with ``ocp-hand bench live`` (30 s), latency p50
1.21 ms and p99 6.4 ms with it (the solve's p99 2.4 ms), against the run committed
before it, without it (0.81 and 2.07 ms); the answers differ by at most about 1e-5 deg, far below
what a rig follows."""
LIVE_THREADS = min(2, os.cpu_count() or 1)
"""Threads the live loop's solver puts the fingers on (the OCP option ``threads``): two
where the machine has two cores. Measured on the window bench (``ocp_window``, three
runs), a key frame's solve 0.44-0.58 ms median on two against 0.63-0.64 ms on one."""


def live_options(options: OcpOptions, threads: int = LIVE_THREADS) -> OcpOptions:
    """The live loop's OCP options: a problem's own with :data:`LIVE_EXACT_TOUCHES`, the
    fingers on ``threads`` threads."""
    return replace(options, exact_touches=LIVE_EXACT_TOUCHES, threads=threads)


BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Environment variables that cap the worker's BLAS threads."""
TABLE_DT_S = 0.005
"""Spacing of the trajectory table a solve sends back [s]."""
PREWARM_LEAD_S = 0.002
"""This long before the next key frame is due (when the live loop expects it from the
glove's clock: it does not move when one key frame reaches the worker late), the worker
solves its current window again and drops the answer, so that the real solve finds the
code and data in the caches. Measured here, five fingers, a window
of 7, one solve (and its table) every 80 ms, over four runs each: 1.23-1.43 ms (p50)
without, 0.77-1.05 ms with a re-solve 2 ms before; 0.40 ms back to back."""
SPIN_AFTER_S = 0.002
"""After that re-solve the worker spins (``sched_yield``, which lets go of the core and of
the interpreter lock) rather than sleeps until the key frame comes, or until this long
after it was due: a core that sleeps for those 2 ms comes back with colder caches.
Measured with the live bench's runner (15-20 s runs, a noisy period), the solve's p50 on
a thread: 0.98, 1.18 and 1.11 ms sleeping, 0.88, 0.92 and 0.85 ms spinning; in a process
0.94, 0.78 and 0.91 ms sleeping, 0.73, 0.64 and 0.95 ms spinning. It costs about 2 % of
a core. With a CPU latency request held (:mod:`~ocp_hand.live.realtime`) the cores do
not sleep, and the spin only takes the interpreter lock from the glove's reader: with
``SCHED_FIFO`` and the request, two 20 s runs each gave latency p50 1.53 and 1.18 ms
without the spin, 1.94 and 1.79 ms with it (reception to the worker 0.32 and 0.14 ms
against 0.64 and 0.36 ms), so the live loop spins only without the request."""


class Reply(NamedTuple):
    """A message from the worker: ``kind`` is ``"ready"`` (built), ``"solution"``,
    ``"none"`` (fewer than two key frames yet) or ``"error"`` (``why``)."""

    kind: str
    seq: int = -1
    """Sequence number of the newest key frame the reply is for (-1: none)."""
    consumed: int = 0
    """Key frames the worker took for this reply (several when they queued up)."""
    solve_s: float = 0.0
    time_s: np.ndarray | None = None
    """Glove times of the trajectory table [s]."""
    angles_deg: np.ndarray | None = None
    """``(len(time_s), n)`` the driven joints of every finger, one after the other [deg], at
    ``time_s``."""
    why: str = ""
    stamps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Wall times [s] the worker got the key frame, finished the solve, and sent this."""
    sampler: Callable[[float], np.ndarray] | None = None
    """On a thread: the solution itself, ``tau -> (n,)`` the driven joints [deg] at glove
    time ``tau`` (held at the ends of ``time_s``, then the window's first and last key
    frame), instead of a table."""


@dataclass(frozen=True)
class SolvedWindow:
    """One solve of the window, as the setpoints use it."""

    seq: int
    """Sequence number of the newest key frame in it."""
    solve_s: float
    time_s: np.ndarray
    """Glove times of the table [s] (with ``sampler``: the window's first and last key
    frame)."""
    fingers: tuple[str, ...]
    angles_deg: np.ndarray | None
    """``(len(time_s), n)`` the driven joints of every finger, one after the other [deg],
    at ``time_s`` (None: by ``sampler``)."""
    arrived_wall_s: float = float("nan")
    """Wall time it arrived at the live loop [s]."""
    sampler: Callable[[float], np.ndarray] | None = None
    """The solution itself (see :attr:`Reply.sampler`)."""
    splits: tuple[int, ...] = ()
    """Where each finger's joints start in a row, the first finger's left out (``np.split``)."""

    def at(self, tau: float) -> dict[str, np.ndarray]:
        """Driven joints' angles at glove time ``tau`` (the ends held outside the table)
        [deg], ``finger -> array``."""
        if self.sampler is not None:
            row = self.sampler(tau)
        else:
            t, a = self.time_s, self.angles_deg
            assert a is not None
            if t.size < 2:
                row = a[0].copy()
            else:
                i = min(max(int(np.searchsorted(t, tau)) - 1, 0), t.size - 2)
                w = min(max((tau - t[i]) / (t[i + 1] - t[i]), 0.0), 1.0)
                row = (1 - w) * a[i] + w * a[i + 1]
        return dict(zip(self.fingers, np.split(row, self.splits), strict=True))


def rig_columns(problem: Problem, rig_joints: RigJoints) -> list[list[int]]:
    """Per finger of ``problem`` (in order), the indices of its driven joints among its
    joints (what a solve's reply samples)."""
    return [[f.joints.index(j) for j in rig_joints[f.name]] for f in problem.hand.fingers]


def _warm_up(solver: OcpSolver, window: int, period_s: float) -> None:
    """Solve a still hand through windows of 2 .. ``window`` key frames ``period_s`` apart,
    and sample each solution, so that what each shape builds (CasADi functions, the
    objective's constant part) is built, and each compiled function loaded, before the
    glove's first key frame, not while the rig waits for it."""
    pose = {
        f.name: tuple(
            f.fixed_deg.get(j, 0.5 * (f.bounds_deg[j][0] + f.bounds_deg[j][1])) for j in f.joints
        )
        for f in solver.problem.hand.fingers
    }
    if solver.problem.hand.dim == 2:  # the planar cmc as the glove gives it
        pose = {f.name: (f.cmc_deg, *pose[f.name][1:]) for f in solver.problem.hand.fingers}
    win = solver.window(window)
    for k in range(window):
        sol = win.push(k * period_s, pose)
        if sol is not None:  # the sampler too (the compiled one loads on its first call)
            sol.sample_hand(np.array([0.0, k * period_s]))
    if solver.problem.hand.dim == 3:
        # the conditioning's LP (a 3D key frame on two bounds or more) imports scipy's
        # optimiser on its first use: measured, a 0.2-0.5 s first solve once a live 3D
        # grasp put the palm arch on its bound, had it not been loaded here
        import scipy.optimize  # noqa: F401


class _Channel(Protocol):
    """What the worker loop needs of its end of the channel (a pipe's ``Connection``, or
    :class:`_QueueEnd` in a thread)."""

    def send(self, obj: Any) -> None: ...
    def recv(self) -> Any: ...
    def poll(self, timeout: float | None = 0.0) -> bool: ...


class _QueueEnd:
    """One end of a two-way channel of queues: a pipe's ``send``, ``recv`` and ``poll``
    for a worker thread (nothing is pickled)."""

    def __init__(self, inbox: queue.Queue[Any], outbox: queue.Queue[Any]):
        self._in, self._out = inbox, outbox
        self._held: list[Any] = []

    def send(self, obj: Any) -> None:
        self._out.put(obj)

    def recv(self) -> Any:
        return self._held.pop() if self._held else self._in.get()

    def poll(self, timeout: float | None = 0.0) -> bool:
        if self._held:
            return True
        try:
            if timeout is None:
                self._held.append(self._in.get())
            elif timeout > 0:
                self._held.append(self._in.get(timeout=timeout))
            else:
                self._held.append(self._in.get_nowait())
        except queue.Empty:
            return False
        return True


def _serve(
    conn: _Channel,
    problem: Problem,
    window: int,
    rig_joints: RigJoints,
    table_dt_s: float,
    period_s: float,
    table_span_s: float | None,
    spin_after_s: float = SPIN_AFTER_S,
    direct: bool = False,
) -> None:
    try:
        solver = OcpSolver(problem)  # the live options (SolverWorker)
        _warm_up(solver, window, period_s)
        win = solver.window(window)
    except Exception as exc:
        conn.send(Reply("error", why=str(exc).splitlines()[0]))
        return
    conn.send(Reply("ready"))
    names = problem.hand.names
    columns = rig_columns(problem, rig_joints)
    next_due: float | None = None
    """When the next key frame is expected (``time.monotonic()``)."""
    while True:
        if next_due is not None and win.solution is not None:
            # the caches warmed just before the next key frame is due (see PREWARM_LEAD_S)
            wait = next_due - PREWARM_LEAD_S - time.monotonic()
            if wait > 0 and not conn.poll(wait):
                try:
                    solver.solve(win.keyframes, warm_start=win.solution)
                except Exception:  # only a warm-up: the real solve reports its failure
                    pass
                # then spin (yielding the core and the interpreter lock) rather than sleep
                # until the key frame comes (see SPIN_AFTER_S)
                spin_until = next_due + spin_after_s
                while spin_after_s > 0 and not conn.poll(0) and time.monotonic() < spin_until:
                    os.sched_yield()
        msgs = [conn.recv()]
        got_mono = time.monotonic()
        got = time.time()
        while conn.poll():
            msgs.append(conn.recv())
        if any(m[0] == "stop" for m in msgs):
            return
        *older, last = msgs
        seq, due_wall = last[1], last[4]
        # the next key frame: when the loop expects it, else a period after this one came
        next_due = got_mono + (period_s if due_wall is None else due_wall - got)
        t0 = time.perf_counter()
        try:
            for _, _seq, glove_t, angles, _due in older:
                win.push(glove_t, angles, solve=False)
            _, seq, glove_t, angles, _ = last
            sol = win.push(glove_t, angles)
        except Exception as exc:  # a failed solve: reported, the loop goes on
            conn.send(Reply("error", seq, len(msgs), why=str(exc).splitlines()[0]))
            continue
        dt = time.perf_counter() - t0
        if sol is None:
            conn.send(Reply("none", seq, len(msgs), dt))
            continue
        solved = time.time()
        times = win.keyframes.fingers[names[0]].time_s
        if direct:  # the solution itself, sampled where the setpoints need it
            ends = np.array([times[0], times[-1]])
            at = sol.point_sampler(columns)
            stamps = (got, solved, time.time())
            conn.send(Reply("solution", seq, len(msgs), dt, ends, None, stamps=stamps, sampler=at))
            continue
        start = times[0] if table_span_s is None else max(times[0], times[-1] - table_span_s)
        t = np.arange(start, times[-1] + table_dt_s / 2, table_dt_s)
        hand = sol.sample_hand(t)
        table = np.concatenate([hand[f][:, c] for f, c in zip(names, columns, strict=True)], axis=1)
        conn.send(
            Reply("solution", seq, len(msgs), dt, t, table, stamps=(got, solved, time.time()))
        )


IN_FLIGHT_MAX = 64
"""Key frames a worker process may have unanswered in its pipe: at about 0.4 kB each, far
less than the pipe holds, so that :meth:`SolverProcess.push` never waits. Beyond it (a
worker five seconds behind) a key frame is dropped, and counted, rather than wait."""


class SolverWorker:
    """Where the sliding window runs: key frames in (:meth:`push`, which never waits),
    replies (:class:`Reply`) out to a listener (:meth:`listen`), called on a thread of the
    worker's own as each solve ends.

    ``table_span_s`` limits each solve's table to the last stretch of the window (what the
    setpoints can still play before the next solve: the delay and a margin); None sends
    the whole window. ``spin_after_s`` is :data:`SPIN_AFTER_S`, or 0 for no spin (when a
    CPU latency request keeps the cores awake: :mod:`~ocp_hand.live.realtime`).

    Raises
    ------
    InputError
        The worker could not build the solver (its one-line reason).
    """

    dropped = 0
    """Key frames :meth:`push` dropped because the worker was :data:`IN_FLIGHT_MAX` behind."""

    def __init__(
        self,
        problem: Problem,
        window: int,
        period_s: float,
        rig_joints: RigJoints | None = None,
        table_dt_s: float = TABLE_DT_S,
        table_span_s: float | None = None,
        spin_after_s: float = SPIN_AFTER_S,
        threads: int = LIVE_THREADS,
    ):
        if threads < 1:
            raise InputError(f"live: the solver needs at least 1 thread, got {threads}")
        problem = replace(problem, ocp=live_options(problem.ocp, threads))
        if rig_joints is None:
            rig_joints = actuated_joints(problem.hand, problem.rig_actuated)
        self.rig_joints = dict(rig_joints)
        sizes = np.cumsum([len(rig_joints[f]) for f in problem.hand.names])
        self.splits = tuple(int(s) for s in sizes[:-1])
        """Where each finger's driven joints start in a reply's rows
        (:attr:`SolvedWindow.splits`)."""
        conn = self._start(
            (problem, window, self.rig_joints, table_dt_s, period_s, table_span_s, spin_after_s)
        )
        self._handshake(conn)

    def _start(self, args: tuple[Any, ...]) -> _Channel:
        """Start the worker on ``_serve``'s arguments (after its channel end); return this
        side's end of the channel."""
        raise NotImplementedError

    def listen(self, listener: Callable[[Reply], None]) -> None:
        """From now on, hand each reply to ``listener``, on the worker's thread (the solver
        thread, or the thread reading the worker process's pipe)."""
        raise NotImplementedError

    def push(
        self,
        seq: int,
        glove_t: float,
        angles: Mapping[str, tuple[float, ...]],
        next_due_wall_s: float | None = None,
    ) -> None:
        """Send one key frame (solved as soon as the worker is free); never waits.
        ``next_due_wall_s`` is when the key frame after it is expected (wall clock [s]):
        the worker warms its caches :data:`PREWARM_LEAD_S` before it (None: a key-frame
        period after this one reached the worker)."""
        self._send_key(("key", seq, glove_t, dict(angles), next_due_wall_s))

    def _send_key(self, message: tuple[Any, ...]) -> None:
        """Hand a key frame's message to the worker (never waits)."""
        raise NotImplementedError

    def close(self) -> None:
        """Stop the worker."""
        raise NotImplementedError

    def _exit_reason(self) -> str:
        return "the worker ended"

    def _handshake(self, conn: _Channel) -> None:
        """Wait for the worker's "ready" (it builds the solver and every window shape; where
        numba compiles something its cache lacks, that takes minutes): said on stderr after
        :data:`HANDSHAKE_NOTE_S`, given up after :data:`HANDSHAKE_S`."""
        if not conn.poll(HANDSHAKE_NOTE_S):
            print(
                "ocp-hand: live: waiting for the solver to start (numba compiling what its "
                "cache lacks?)",
                file=sys.stderr,
                flush=True,
            )
            if not conn.poll(HANDSHAKE_S - HANDSHAKE_NOTE_S):
                self.close()
                raise InputError(f"live: the solver did not start within {HANDSHAKE_S:g} s")
        try:
            reply = conn.recv()
        except EOFError:
            reply = Reply("error", why=self._exit_reason())
        if reply.kind != "ready":
            self.close()
            raise InputError(f"live: the solver could not be built: {reply.why}")


HANDSHAKE_NOTE_S = 5.0
"""The live loop says it is waiting for its solver after this long [s]."""
HANDSHAKE_S = 600.0
"""... and gives up after this long [s] (a cold compile of the kernel takes about two minutes
on 2 cores; ``ocp-hand live`` compiles it first when numba's cache lacks it)."""


class SolverProcess(SolverWorker):
    """A worker process running the sliding window; see the module docstring. Its replies
    are read by a thread of this process (started by :meth:`listen`)."""

    def _start(self, args: tuple[Any, ...]) -> _Channel:
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._in_flight = 0
        self._count_lock = threading.Lock()
        self._reader: threading.Thread | None = None
        self._closing = threading.Event()
        self.proc = ctx.Process(
            target=_serve,
            args=(child, *args),
            name="live-solver",
            daemon=True,
        )
        # one BLAS thread in the worker: a multi-threaded BLAS would spin on both cores
        # and starve the setpoint thread (seen: 20-50 ms stalls on this 2-core machine)
        saved = {k: os.environ.get(k) for k in BLAS_THREAD_VARS}
        os.environ.update(dict.fromkeys(BLAS_THREAD_VARS, "1"))
        try:
            self.proc.start()
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        child.close()
        return self._conn

    def _exit_reason(self) -> str:
        return f"the process exited with status {self.proc.exitcode}"

    def listen(self, listener: Callable[[Reply], None]) -> None:
        def read() -> None:
            while not self._closing.is_set():
                try:
                    if not self._conn.poll(0.05):
                        continue
                    reply = self._conn.recv()
                except (EOFError, OSError):
                    return
                with self._count_lock:
                    self._in_flight -= reply.consumed
                listener(reply)

        self._reader = threading.Thread(target=read, name="live-solutions", daemon=True)
        self._reader.start()

    def _send_key(self, message: tuple[Any, ...]) -> None:
        with self._count_lock:
            if self._in_flight >= IN_FLIGHT_MAX:
                self.dropped += 1
                return
            self._in_flight += 1
        self._conn.send(message)

    def close(self) -> None:
        try:
            self._conn.send(("stop",))
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(timeout=2.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=1.0)
        self._closing.set()
        if self._reader is not None:
            self._reader.join(timeout=1.0)
        self._conn.close()


class _DeliveringEnd(_QueueEnd):
    """The worker thread's end: once a listener is set, replies go to it, called on the
    worker's thread, instead of into the queue."""

    listener: Callable[[Reply], None] | None = None

    def send(self, obj: Any) -> None:
        if self.listener is None:
            self._out.put(obj)
        else:
            self.listener(obj)


class SolverThread(SolverWorker):
    """The same worker on a thread of the calling process: no pipe and no pickling between
    a key frame and its solution, and each reply handed over on the solver's thread as it
    ends. The compiled kernel releases the interpreter lock while it solves (and so does
    CasADi while IPOPT runs), so the setpoint thread waits at most Python's switch
    interval for it."""

    def listen(self, listener: Callable[[Reply], None]) -> None:
        self._child.listener = listener

    def _start(self, args: tuple[Any, ...]) -> _Channel:
        to_worker: queue.Queue[Any] = queue.Queue()
        from_worker: queue.Queue[Any] = queue.Queue()
        child = self._child = _DeliveringEnd(to_worker, from_worker)
        self._end = _QueueEnd(from_worker, to_worker)
        self.thread = threading.Thread(
            target=_serve,
            args=(child, *args, True),  # replies carry the solution, not a table
            name="live-solver",
            daemon=True,
        )
        self.thread.start()
        return self._end

    def _send_key(self, message: tuple[Any, ...]) -> None:
        self._end.send(message)

    def close(self) -> None:
        self._end.send(("stop",))
        self.thread.join(timeout=2.0)


SOLVERS = {"thread": SolverThread, "process": SolverProcess}
"""Where the live loop's solver runs (``--solver-in``)."""


__all__ = [
    "IN_FLIGHT_MAX",
    "SOLVERS",
    "TABLE_DT_S",
    "Reply",
    "SolvedWindow",
    "SolverProcess",
    "SolverThread",
    "SolverWorker",
]
