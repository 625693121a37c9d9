"""The live loop's solver: on a thread of the live process, or in a process of its own.

The compiled kernel (:mod:`ocp_hand.ocp.kernel`) releases the interpreter lock while it
solves; the Python around it holds it for tens of microseconds a finger, so on a thread
(:class:`SolverThread`) the setpoint thread waits at most Python's switch interval for
it, and nothing is pickled between a key frame and its solution. In its own process
(:class:`SolverProcess`, ``multiprocessing``, spawned) it has a core to itself, at the
cost of a pipe each way.
Key frames go to it through a pipe; each solve comes back as a table of the window's
trajectory (its last ``table_span_s``) sampled every ``table_dt_s`` (the setpoint thread
interpolates it linearly: for a C2 spline at 5 ms the error is below 0.01 deg at
1000 deg/s^2). When key frames
queue up (a solve took longer than a key-frame period), the worker adds them all and
solves once, with the newest. Before it says it is ready, the worker solves a still hand
through every window size, so that no shape is built while the rig waits.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..errors import InputError
from ..ocp import OcpSolver
from ..problem import Problem

BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Environment variables that cap the worker's BLAS threads."""
TABLE_DT_S = 0.005
"""Spacing of the trajectory table a solve sends back [s]."""
PREWARM_LEAD_S = 0.002
"""This long before the next key frame is due (a key-frame period after the last one
came), the worker solves its current window again and drops the answer, so that the
real solve finds the code and data in the caches. Measured here, five fingers, a window
of 7, one solve (and its table) every 80 ms, over four runs each: 1.23-1.43 ms (p50)
without, 0.77-1.05 ms with a re-solve 2 ms before; 0.40 ms back to back."""


@dataclass(frozen=True)
class SolvedWindow:
    """One solve of the window, as the setpoint thread uses it."""

    seq: int
    """Sequence number of the newest key frame in it."""
    solve_s: float
    time_s: np.ndarray
    """Glove times of the table [s]."""
    angles_deg: dict[str, np.ndarray]
    """``finger -> (n, 3)`` MCP, PIP, DIP [deg] at ``time_s``."""

    def at(self, tau: float) -> dict[str, np.ndarray]:
        """Angles at glove time ``tau`` (the ends held outside the table) [deg]."""
        t = self.time_s
        i = int(np.clip(np.searchsorted(t, tau) - 1, 0, max(t.size - 2, 0)))
        if t.size < 2:
            return {f: a[0].copy() for f, a in self.angles_deg.items()}
        w = min(max((tau - t[i]) / (t[i + 1] - t[i]), 0.0), 1.0)
        return {f: (1 - w) * a[i] + w * a[i + 1] for f, a in self.angles_deg.items()}


def _warm_up(solver: OcpSolver, window: int, period_s: float) -> None:
    """Solve a still hand through windows of 2 .. ``window`` key frames ``period_s`` apart,
    and sample each solution, so that what each shape builds (CasADi functions, the
    objective's constant part) is built, and each compiled function loaded, before the
    glove's first key frame, not while the rig waits for it."""
    pose = {
        f.name: (
            f.cmc_deg,
            *(0.5 * (f.bounds_deg[j][0] + f.bounds_deg[j][1]) for j in ("mcp", "pip", "dip")),
        )
        for f in solver.problem.hand.fingers
    }
    win = solver.window(window)
    for k in range(window):
        sol = win.push(k * period_s, pose)
        if sol is not None:  # the sampler too (the compiled one loads on its first call)
            sol.sample_hand(np.array([0.0, k * period_s]))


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
    table_dt_s: float,
    period_s: float,
    table_span_s: float | None,
) -> None:
    try:
        solver = OcpSolver(problem)
        _warm_up(solver, window, period_s)
        win = solver.window(window)
    except Exception as exc:
        conn.send(("error", -1, str(exc).splitlines()[0]))
        return
    conn.send(("ready", -1, ""))
    last_rx: float | None = None
    while True:
        if last_rx is not None and win.solution is not None:
            # the caches warmed just before the next key frame is due (see PREWARM_LEAD_S)
            wait = last_rx + period_s - PREWARM_LEAD_S - time.monotonic()
            if wait > 0 and not conn.poll(wait):
                try:
                    solver.solve(win.keyframes, warm_start=win.solution)
                except Exception:  # only a warm-up: the real solve reports its failure
                    pass
        msgs = [conn.recv()]
        last_rx = time.monotonic()
        while conn.poll():
            msgs.append(conn.recv())
        if any(m[0] == "stop" for m in msgs):
            return
        *older, last = msgs
        t0 = time.perf_counter()
        try:
            for _, _seq, glove_t, angles in older:
                win.push(glove_t, angles, solve=False)
            _, seq, glove_t, angles = last
            sol = win.push(glove_t, angles)
        except Exception as exc:  # a failed solve: reported, the loop goes on
            conn.send(("error", last[1], str(exc).splitlines()[0]))
            continue
        dt = time.perf_counter() - t0
        if sol is None:
            conn.send(("none", seq, dt))
            continue
        times = win.keyframes.fingers[problem.hand.names[0]].time_s
        start = times[0] if table_span_s is None else max(times[0], times[-1] - table_span_s)
        t = np.arange(start, times[-1] + table_dt_s / 2, table_dt_s)
        table = {f: a[:, 1:4] for f, a in sol.sample_hand(t).items()}
        conn.send(("solution", seq, dt, t, table, len(older)))


class SolverWorker:
    """Where the sliding window runs: key frames in (:meth:`push`), messages out
    (:meth:`receive`: ``("solution", seq, solve_s, t, table, caught_up)``, ``("error", seq,
    why)``, ``("none", seq, solve_s)``).

    A worker whose :attr:`delivers` is true hands its messages, once :meth:`listen` is
    given a listener, to that listener on its own thread as each solve ends (no thread
    between it and the caller wakes up for them); the others are read with
    :meth:`receive`. :attr:`push_may_block` says whether :meth:`push` can wait (a pipe that
    is full), so that the caller keeps it off a thread that must not wait.

    ``table_span_s`` limits each solve's table to the last stretch of the window (what the
    setpoints can still play before the next solve: the delay and a margin); None sends
    the whole window.

    Raises
    ------
    InputError
        The worker could not build the solver (its one-line reason).
    """

    def __init__(
        self,
        problem: Problem,
        window: int,
        period_s: float,
        table_dt_s: float = TABLE_DT_S,
        table_span_s: float | None = None,
    ):
        conn = self._start((problem, window, table_dt_s, period_s, table_span_s))
        self._handshake(conn)

    delivers = False
    push_may_block = True

    def _start(self, args: tuple[Any, ...]) -> _Channel:
        """Start the worker on ``_serve``'s arguments (after its channel end); return this
        side's end of the channel."""
        raise NotImplementedError

    def listen(self, listener: Callable[[tuple[Any, ...]], None]) -> None:
        """Hand the worker's messages to ``listener`` as they are sent (workers that
        :attr:`delivers`)."""
        raise NotImplementedError

    def push(self, seq: int, glove_t: float, angles: Mapping[str, tuple[float, ...]]) -> None:
        """Send one key frame (solved as soon as the worker is free)."""
        raise NotImplementedError

    def receive(self, timeout_s: float) -> tuple[Any, ...] | None:
        """The next message from the worker, or None after ``timeout_s``."""
        raise NotImplementedError

    def close(self) -> None:
        """Stop the worker."""
        raise NotImplementedError

    def _exit_reason(self) -> str:
        return "the worker ended"

    def _handshake(self, conn: _Channel) -> None:
        """Wait for the worker's "ready" (it builds the solver and every window shape)."""
        if not conn.poll(60.0):
            self.close()
            raise InputError("live: the solver did not start within 60 s")
        try:
            kind, _, why = conn.recv()
        except EOFError:
            kind, why = "error", self._exit_reason()
        if kind != "ready":
            self.close()
            raise InputError(f"live: the solver could not be built: {why}")


class SolverProcess(SolverWorker):
    """A worker process running the sliding window; see the module docstring."""

    def _start(self, args: tuple[Any, ...]) -> _Channel:
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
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

    def push(self, seq: int, glove_t: float, angles: Mapping[str, tuple[float, ...]]) -> None:
        self._conn.send(("key", seq, glove_t, dict(angles)))

    def receive(self, timeout_s: float) -> tuple[Any, ...] | None:
        if self._conn.poll(timeout_s):
            try:
                return tuple(self._conn.recv())
            except EOFError:
                return None
        return None

    def close(self) -> None:
        try:
            self._conn.send(("stop",))
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(timeout=2.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=1.0)
        self._conn.close()


class _DeliveringEnd(_QueueEnd):
    """The worker thread's end: once a listener is set, messages go to it, called on the
    worker's thread, instead of into the queue."""

    listener: Callable[[tuple[Any, ...]], None] | None = None

    def send(self, obj: Any) -> None:
        if self.listener is None:
            self._out.put(obj)
        else:
            self.listener(tuple(obj))


class SolverThread(SolverWorker):
    """The same worker on a thread of the calling process: no pipe and no pickling between
    a key frame and its solution, and (:meth:`listen`) each solution handed over on the
    solver's thread as it ends. The compiled kernel releases the interpreter lock while
    it solves, so the setpoint thread waits at most Python's switch interval for it."""

    delivers = True
    push_may_block = False

    def listen(self, listener: Callable[[tuple[Any, ...]], None]) -> None:
        self._child.listener = listener

    def _start(self, args: tuple[Any, ...]) -> _Channel:
        to_worker: queue.Queue[Any] = queue.Queue()
        from_worker: queue.Queue[Any] = queue.Queue()
        child = self._child = _DeliveringEnd(to_worker, from_worker)
        self._end = _QueueEnd(from_worker, to_worker)
        self.thread = threading.Thread(
            target=_serve,
            args=(child, *args),
            name="live-solver",
            daemon=True,
        )
        self.thread.start()
        return self._end

    def push(self, seq: int, glove_t: float, angles: Mapping[str, tuple[float, ...]]) -> None:
        self._end.send(("key", seq, glove_t, dict(angles)))

    def receive(self, timeout_s: float) -> tuple[Any, ...] | None:
        return tuple(self._end.recv()) if self._end.poll(timeout_s) else None

    def close(self) -> None:
        self._end.send(("stop",))
        self.thread.join(timeout=2.0)


SOLVERS = {"thread": SolverThread, "process": SolverProcess}
"""Where the live loop's solver runs (``--solver-in``)."""


__all__ = [
    "SOLVERS",
    "TABLE_DT_S",
    "SolvedWindow",
    "SolverProcess",
    "SolverThread",
    "SolverWorker",
]
