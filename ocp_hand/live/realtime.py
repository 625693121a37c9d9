"""Real-time settings of the live process: a ``SCHED_FIFO`` priority and a CPU latency request.

Two standard measures of a real-time loop on Linux (the ones ``cyclictest`` takes):

* **a real-time priority** (``SCHED_FIFO``, :func:`os.sched_setscheduler`) for the live
  loop's threads. A thread woken by a glove frame, a solution or its tick then runs at
  once, ahead of every ordinary process, instead of waiting for the task on its core to
  use up its time slice. It is set on the thread that starts the loop before the loop
  starts its own threads (the glove bus's reader, the solver), which inherit it; the
  caller's thread gets its old policy back at the end.
* **a CPU latency request** (PM QoS, ``/dev/cpu_dma_latency``): while the file is held
  open with a value written to it, no CPU enters an idle state whose wake-up takes longer
  than that value [us]. With 0 an idle CPU polls instead of halting; on a virtual machine
  a halted virtual CPU also gives its core (and its caches) back to the host. Measured
  here (a 2-core virtual machine, ``haltpoll`` idle driver): decoding a glove burst after a
  10 ms sleep took 20 us a frame without the request and 6.6 us with it (3.6 us back to
  back); a five-finger window solve after a 10 ms sleep 1.03 ms against 0.65 ms (p50).

Neither is more than a request: where the process may not make it (no ``CAP_SYS_NICE``
or ``RLIMIT_RTPRIO``; no permission on the device, or no device), the loop runs as it
would without it, and :meth:`Realtime.as_dict` says why.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from types import TracebackType

from ..errors import InputError

CPU_LATENCY_DEVICE = "/dev/cpu_dma_latency"
"""The PM QoS device of the CPU wake-up latency (Linux)."""
MAX_RT_PRIORITY = 99
"""The highest ``SCHED_FIFO`` priority on Linux."""
DEFAULT_PRIORITY = 20
"""The ``SCHED_FIFO`` priority ``ocp-hand live`` asks for (``--rt-priority``): above every
ordinary process, below the kernel's threaded interrupt handlers (50), which deliver the
frames."""


def check_settings(priority: int, cpu_latency_us: int | None) -> None:
    """Raise :class:`~ocp_hand.errors.InputError` (one line, naming the option) unless
    ``priority`` is a ``SCHED_FIFO`` priority or 0 and ``cpu_latency_us`` is >= 0 or None."""
    if not 0 <= priority <= MAX_RT_PRIORITY:
        raise InputError(
            f"live: rt_priority must be in 0..{MAX_RT_PRIORITY} (--rt-priority), got {priority}"
        )
    if cpu_latency_us is not None and cpu_latency_us < 0:
        raise InputError(
            f"live: cpu_latency_us must be >= 0 us (--cpu-latency), got {cpu_latency_us}"
        )


@dataclass
class Realtime:
    """Context manager that applies the real-time settings for the duration of a block.

    Parameters
    ----------
    priority : int
        ``SCHED_FIFO`` priority (1-99) for the calling thread and the threads it starts
        inside the block; 0 leaves the scheduling as it is.
    cpu_latency_us : int or None
        The CPU wake-up latency to ask for [us] (0: idle CPUs poll); None asks nothing.

    Attributes
    ----------
    scheduler : str
        What was applied (``"SCHED_FIFO 20"``), or why not.
    cpu_latency : str
        What was asked (``"0 us"``), or why not.
    """

    priority: int = 0
    cpu_latency_us: int | None = None
    scheduler: str = field(default="not requested", init=False)
    cpu_latency: str = field(default="not requested", init=False)
    _old_policy: tuple[int, int] | None = field(default=None, init=False, repr=False)
    _fd: int | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        check_settings(self.priority, self.cpu_latency_us)

    def __enter__(self) -> Realtime:
        if self.priority > 0:
            self._set_priority()
        if self.cpu_latency_us is not None:
            self._request_latency()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the file withdraws the request
            self._fd = None
        if self._old_policy is not None:
            policy, prio = self._old_policy
            self._old_policy = None
            try:
                os.sched_setscheduler(0, policy, os.sched_param(prio))
            except OSError:  # lowering one's own priority is always allowed; be safe
                pass

    def _set_priority(self) -> None:
        if not hasattr(os, "sched_setscheduler"):
            self.scheduler = "not available on this system"
            return
        try:
            old = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
        except OSError as exc:
            self.scheduler = f"not permitted ({exc.strerror}): ordinary scheduling"
            return
        self._old_policy = old
        self.scheduler = f"SCHED_FIFO {self.priority}"

    def _request_latency(self) -> None:
        assert self.cpu_latency_us is not None
        try:
            fd = os.open(CPU_LATENCY_DEVICE, os.O_WRONLY)
        except OSError as exc:
            self.cpu_latency = f"not made ({CPU_LATENCY_DEVICE}: {exc.strerror})"
            return
        try:
            os.write(fd, struct.pack("i", int(self.cpu_latency_us)))
        except OSError as exc:
            os.close(fd)
            self.cpu_latency = f"not made ({CPU_LATENCY_DEVICE}: {exc.strerror})"
            return
        self._fd = fd
        self.cpu_latency = f"{self.cpu_latency_us} us"

    @property
    def fifo(self) -> bool:
        """Whether the block runs at a ``SCHED_FIFO`` priority."""
        return self._old_policy is not None

    @property
    def latency_held(self) -> bool:
        """Whether a CPU latency request is held."""
        return self._fd is not None

    def as_dict(self) -> dict[str, str]:
        """What was applied, for the stats."""
        return {"scheduler": self.scheduler, "cpu_latency": self.cpu_latency}


__all__ = [
    "CPU_LATENCY_DEVICE",
    "DEFAULT_PRIORITY",
    "MAX_RT_PRIORITY",
    "Realtime",
    "check_settings",
]
