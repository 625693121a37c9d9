"""Bench block ``live``: glove simulator, live loop and rig simulator as three processes.

They run inside a private network namespace this block makes (loopback up with a
multicast route): ``unshare -n`` where this process may (root), so that the live loop keeps
the right to its real-time settings (:mod:`~ocp_hand.live.realtime`; a user namespace
has no ``CAP_SYS_NICE`` outside itself), else ``unshare -rn``. They talk over
python-can's ``udp_multicast`` interface: the glove on one group, the rig on another.
The glove plays 30 s of five-finger grasps at 100 Hz; the live loop's own counters
(``--stats-json``) give the latency from a glove frame's reception to the first setpoint
computed from it being handed to the rig bus, the setpoint period jitter, lost frames and
deadline misses. Measured in the same run, for comparison: the one-way transport between
two processes over the same loopback multicast, and how late an idle 10 ms sleep loop
wakes up on this machine.

The rig simulator runs at ``nice 10``: it stands in for hardware on a bus of its own, and
its servo model should not take the core from the live loop. Run as
``python -m ocp_hand.bench.live probe send|recv GROUP N`` it is the transport probe.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any

import can
import numpy as np

from ..keyframes import FingerKeyFrames, KeyFrames, write_keyframes
from ..live.loop import LiveConfig
from ..live.solver import SOLVERS
from ..synth import BUILTIN_PROBLEMS, builtin_problem

GLOVE_GROUP = "239.74.163.2"
RIG_GROUP = "239.74.163.3"
PROBE_GROUP = "239.74.163.4"
RIG_PORT = 43114
"""The rig's UDP port: a socket on the glove's port would also get the rig's groups."""
"""Multicast groups used only inside the block's own network namespace."""
PLAY_S = 30.0
FINGER_LOSS = (
    "--lose-finger ring:5:1 --lose-finger middle:14:0.48 --sensor-fault little:22:0.8 "
    "--lose-finger index:26:0.24"
)
"""The glove faults of the run with the synergy repair at work (``with_finger_loss``)."""
TARGETS = {"latency_p50_ms": 1.0, "latency_p99_ms": 5.0, "setpoint_jitter_p99_ms": 2.0}


def _grasps_keyframes(seconds: float) -> KeyFrames:
    """The power grasp closing and opening again and again, key frames every 80 ms."""
    _, kf = builtin_problem("full_hand_power_grasp")
    out = {}
    for f, k in kf.fingers.items():
        assert k.angles_deg is not None
        cycle = np.concatenate([k.angles_deg, k.angles_deg[-2:0:-1]])
        n = int(seconds / 0.08) + 1
        angles = np.resize(cycle, (n, 4))
        out[f] = FingerKeyFrames(f, np.arange(n) * 0.08, angles)
    return KeyFrames(out, f"power grasp, closed and opened for {seconds:g} s")


def _idle_loop_lateness(seconds: float = 5.0) -> dict[str, float]:
    t0 = time.monotonic()
    late = []
    for k in range(int(seconds * 100)):
        due = t0 + k * 0.01
        d = due - time.monotonic()
        if d > 0:
            time.sleep(d)
        late.append(time.monotonic() - due)
    a = np.asarray(late) * 1e3
    return {
        "p50_ms": float(np.percentile(a, 50)),
        "p99_ms": float(np.percentile(a, 99)),
        "max_ms": float(a.max()),
    }


def _netns_ok() -> str:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "no unshare or ip command"
    if importlib.util.find_spec("msgpack") is None:
        return "msgpack is not installed (python-can's udp_multicast needs it)"
    return "" if _netns_command() else "cannot make a network namespace (unshare -n or -rn)"


def _netns_command() -> list[str]:
    """``unshare`` with a private network namespace: without a user namespace where this
    process may make one (the live loop's real-time settings need the caller's rights),
    else inside one; empty when neither can be made."""
    for flags in ("-n", "-rn"):
        if subprocess.run(["unshare", flags, "true"], capture_output=True).returncode == 0:
            return ["unshare", flags]
    return []


def bench_live(ctx: Any) -> dict[str, Any]:
    """Three processes in a private network namespace (see the module docstring), once
    with the live loop's solver on a thread of the live process (the default, judged
    against the targets), once in a process of its own (``other_solver_in``), and once
    with fingers lost and a sensor flagged (``with_finger_loss``: the repair at work)."""
    why = _netns_ok()
    if why:
        return {"skipped": why}
    default = LiveConfig().solver_in
    out = _run_live(default)
    if "live" in out:
        other_in = next(s for s in SOLVERS if s != default)
        out["other_solver_in"] = {"solver_in": other_in} | _brief(_run_live(other_in))
        if LiveConfig().solver_threads > 1:
            out["one_solver_thread"] = {"solver_threads": 1} | _brief(_run_live(default, 1))
        lossy = _run_live(default, glove_args=FINGER_LOSS)
        out["with_finger_loss"] = {"glove_faults": FINGER_LOSS} | _brief(lossy)
        if "live" in lossy:
            out["with_finger_loss"] |= {
                k: lossy["live"].get(k) for k in ("repaired_keyframes", "finger_losses")
            }
    return out


def _brief(run: dict[str, Any]) -> dict[str, Any]:
    """A further run's figures beside the main one's: its measured targets, solve, round
    trip, latency, jitter and the idle loop's lateness (or why it failed)."""
    if "live" not in run:
        return run
    return (
        {k: v["measured"] for k, v in run["targets"].items()}
        | {k: run["live"][k] for k in ("solve", "round_trip", "latency", "setpoint_jitter")}
        | {"idle_10ms_loop_lateness": run["idle_10ms_loop_lateness"]}
    )


def _run_live(solver_in: str, threads: int | None = None, glove_args: str = "") -> dict[str, Any]:
    """One run of the three processes, the live loop's solver on a thread or a process (on
    ``threads`` threads; default the live loop's), the glove simulator given ``glove_args``
    (its faults)."""
    threads_arg = "" if threads is None else f"--solver-threads {threads}"
    py = sys.executable
    ocp = f"{py} -m ocp_hand"
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        write_keyframes(_grasps_keyframes(PLAY_S), d / "grasps.csv")
        text, _ = BUILTIN_PROBLEMS["full_hand_power_grasp"]  # the shipped problem, as text
        (d / "hand.toml").write_text(text)
        script = f"""
        set -e
        ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo
        {py} -m ocp_hand.bench.live probe recv {PROBE_GROUP} 1000 > probe.json &
        PROBE=$!
        sleep 1.0
        {py} -m ocp_hand.bench.live probe send {PROBE_GROUP} 1000
        wait $PROBE
        nice -n 10 {ocp} rig simulate --rig dbc --interface udp_multicast --channel {RIG_GROUP} \\
            --bus-option port={RIG_PORT} \\
            --problem hand.toml --duration {PLAY_S + 40} > rig.out 2>&1 &
        RIG=$!
        sleep 1.0
        {ocp} live hand.toml --glove-interface udp_multicast --glove-channel {GLOVE_GROUP} \\
            --rig-interface udp_multicast --rig-channel {RIG_GROUP} --duration {PLAY_S + 4} \\
            --rig-bus-option port={RIG_PORT} \\
            --solver-in {solver_in} {threads_arg} --stats-json live.json > live.out 2>&1 &
        LIVE=$!
        sleep 8.0
        {ocp} glove simulate grasps.csv --interface udp_multicast --channel {GLOVE_GROUP} \\
            {glove_args} --summary-json glove.json > glove.out 2>&1
        wait $LIVE || true
        kill $RIG 2>/dev/null || true
        wait $RIG 2>/dev/null || true
        """
        idle_before = _idle_loop_lateness()
        t0 = time.perf_counter()
        netns = _netns_command()
        r = subprocess.run(
            [*netns, "sh", "-c", textwrap.dedent(script)],
            cwd=d,
            capture_output=True,
            text=True,
            timeout=PLAY_S + 180,
        )
        wall = time.perf_counter() - t0
        idle_after = _idle_loop_lateness()
        if r.returncode != 0 or not (d / "live.json").exists():
            tail = " | ".join(
                (d / f).read_text()[-300:]
                for f in ("live.out", "rig.out", "glove.out")
                if (d / f).exists()
            )
            return {"failed": f"exit {r.returncode}: {r.stderr[-300:]} {tail}"}
        live = json.loads((d / "live.json").read_text())
        glove = json.loads((d / "glove.json").read_text())
        probe = json.loads((d / "probe.json").read_text())
    lat, jit = live["latency"], live["setpoint_jitter"]
    measured = {
        "latency_p50_ms": lat.get("p50_ms", float("nan")),
        "latency_p99_ms": lat.get("p99_ms", float("nan")),
        "setpoint_jitter_p99_ms": jit.get("p99_ms", float("nan")),
    }
    return {
        "processes": "glove simulator, live loop, dbc rig simulator (udp_multicast, own loopback)",
        "namespace": " ".join(netns),
        "realtime": live.get("realtime", {}),
        "solver_in": solver_in,
        "solver_threads": LiveConfig().solver_threads if threads is None else threads,
        "window": LiveConfig().window,
        "played_s": PLAY_S,
        "wall_s": wall,
        "targets": {
            k: {"target": v, "measured": measured[k], "met": bool(measured[k] <= v)}
            for k, v in TARGETS.items()
        }
        | {
            "zero_frames_lost": {
                "measured": live["glove"]["lost"],
                "met": live["glove"]["lost"] == 0,
            }
        },
        "live": live,
        "glove_sent": glove["sent"],
        "transport_one_way": probe,
        "idle_10ms_loop_lateness": {"before": idle_before, "after": idle_after},
    }


def _probe(role: str, group: str, n: int) -> None:
    bus = can.Bus(interface="udp_multicast", channel=group)
    try:
        if role == "send":
            t0 = time.monotonic()
            for k in range(n):
                due = t0 + k * 0.01
                time.sleep(max(0.0, due - time.monotonic()))
                bus.send(
                    can.Message(arbitration_id=0x123, data=time.time_ns().to_bytes(8, "little"))
                )
            return
        delays: list[float] = []
        t_end = time.monotonic() + n * 0.01 + 5.0
        while len(delays) < n and time.monotonic() < t_end:
            msg = bus.recv(0.5)
            if msg is not None:
                delays.append((time.time_ns() - int.from_bytes(bytes(msg.data), "little")) / 1e6)
        a = np.asarray(delays) if delays else np.full(1, np.nan)
        print(
            json.dumps(
                {
                    "frames": len(delays),
                    "p50_ms": float(np.percentile(a, 50)),
                    "p99_ms": float(np.percentile(a, 99)),
                    "max_ms": float(np.max(a)),
                }
            )
        )
    finally:
        bus.shutdown()


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "probe":
        _probe(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    else:
        sys.exit("usage: python -m ocp_hand.bench.live probe send|recv GROUP N")
