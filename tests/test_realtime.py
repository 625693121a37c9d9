"""The live loop's real-time settings: a SCHED_FIFO priority and a CPU latency request.

Each is a request the machine may refuse; the tests check what was asked for against the
kernel's own view (the thread's policy, the PM QoS device's aggregate value) on either
outcome.
"""

from __future__ import annotations

import os
import struct
import threading

import pytest

from ocp_hand.live.realtime import CPU_LATENCY_DEVICE, Realtime

needs_sched = pytest.mark.skipif(
    not hasattr(os, "sched_setscheduler"), reason="no sched_setscheduler on this system"
)


def _policy() -> tuple[int, int]:
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority


def _latency_now() -> int | None:
    """The CPU latency the kernel now keeps to [us], or None where it cannot be read."""
    try:
        fd = os.open(CPU_LATENCY_DEVICE, os.O_RDONLY)
    except OSError:
        return None
    try:
        return int(struct.unpack("i", os.read(fd, 4))[0])
    finally:
        os.close(fd)


def test_nothing_requested_changes_nothing():
    before = _policy() if hasattr(os, "sched_getscheduler") else None
    with Realtime() as rt:
        assert not rt.fifo and not rt.latency_held
        if before is not None:
            assert _policy() == before
    assert rt.as_dict() == {"scheduler": "not requested", "cpu_latency": "not requested"}


@needs_sched
def test_a_priority_is_applied_inherited_by_new_threads_and_given_back():
    before = _policy()
    seen: list[tuple[int, int]] = []
    with Realtime(priority=7) as rt:
        inside = _policy()
        t = threading.Thread(target=lambda: seen.append(_policy()))
        t.start()
        t.join()
    assert _policy() == before
    if rt.scheduler.startswith("not permitted"):  # refused: nothing changed
        assert inside == before and seen == [before]
    else:
        assert rt.scheduler == "SCHED_FIFO 7"
        assert inside == (os.SCHED_FIFO, 7) and seen == [(os.SCHED_FIFO, 7)]


def test_a_cpu_latency_request_holds_while_open_and_is_withdrawn():
    before = _latency_now()
    with Realtime(cpu_latency_us=3) as rt:
        inside = _latency_now()
    after = _latency_now()
    if rt.latency_held or rt.cpu_latency == "3 us":
        assert inside is not None and inside <= 3
        assert after == before  # ours withdrawn: back to the others' requests, or none
    else:
        assert rt.cpu_latency.startswith("not made") and CPU_LATENCY_DEVICE in rt.cpu_latency
    assert not rt.latency_held  # closed at the end of the block


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"priority": 100}, "0..99"),
        ({"priority": -1}, "0..99"),
        ({"cpu_latency_us": -5}, ">= 0 us"),
    ],
)
def test_bad_settings_are_refused(kw, needle):
    with pytest.raises(ValueError, match=needle.replace(".", r"\.")):
        Realtime(**kw)
