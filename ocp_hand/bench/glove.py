"""Bench block ``glove``: decoding throughput and replay-to-key-frames time.

A 60 s five-finger glove log at 100 Hz (the power grasp closing and opening, again and
again) is made by the simulator and written as BLF; then, in the same process:

* the decoder's throughput (frames a second, CRC, counters and order checked) on the
  frames in memory, clean and with the issue's faults injected, against the floor of a
  bare ``cantools`` decode of the same frames;
* replay to key frames: read the BLF, decode, key frames every 80 ms, end to end.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import can
import numpy as np

from ..canbus.logs import read_log
from ..glove.decode import Decoder
from ..glove.keyframes import decode_all, joint_series, series_to_keyframes
from ..glove.layout import load_layout
from ..glove.simulate import Faults, GloveSimulator, Motion, motion_from_keyframes
from ..synth import builtin_problem

LOG_S = 60.0
RATE_HZ = 100.0
TARGET_FRAMES_PER_S = 100_000.0
ACCEPTANCE_FAULTS = Faults(
    drop=0.05, corrupt=0.02, duplicate=0.01, reorder=0.01, outage=(20.0, 0.2), seed=1
)


def _grasps(duration_s: float, rate_hz: float) -> Motion:
    """The power grasp closing then opening, repeated for ``duration_s``."""
    _, kf = builtin_problem("full_hand_power_grasp")
    one = motion_from_keyframes(kf, rate_hz)
    n = int(duration_s * rate_hz) + 1
    out = {}
    for key, v in one.angles_deg.items():
        cycle = np.concatenate([v, v[::-1]])
        out[key] = np.resize(cycle, n)
    return Motion(rate_hz, out, f"power grasp, closed and opened for {duration_s:g} s")


def _median_s(fn: Any, repeats: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def bench_glove(ctx: Any) -> dict[str, Any]:
    """Decode throughput and replay-to-key-frames time (see the module docstring)."""
    layout = load_layout()
    motion = _grasps(LOG_S, RATE_HZ)
    repeats = max(3, ctx.repeats)
    rows: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "glove.blf"
        sim = GloveSimulator(layout, motion, start_s=1.7e9)

        def write() -> int:
            with can.Logger(log) as w:
                for m in sim.frames():
                    w.on_message_received(m)
            return log.stat().st_size

        t_write, size = _median_s(write, 1)
        frames = list(read_log(log))
        by_id = {m.message.frame_id: m.message for m in layout.messages.values()}
        assert layout.status is not None
        by_id[layout.status.message.frame_id] = layout.status.message

        def bare() -> int:
            for f in frames:
                by_id[f.arbitration_id].decode(bytes(f.data), decode_choices=False)
            return len(frames)

        t_bare, _ = _median_s(bare, repeats)
        t_clean, dec = _median_s(lambda: decode_all(frames, Decoder(layout)), repeats)
        faulty = list(GloveSimulator(layout, motion, ACCEPTANCE_FAULTS, start_s=0.0).frames())
        t_faulty, dec_f = _median_s(lambda: decode_all(faulty, Decoder(layout)), repeats)

        def replay() -> int:
            d = decode_all(read_log(log), Decoder(layout))
            kf = series_to_keyframes(joint_series(d), 0.08, d.sample_rate_hz, str(log))
            return sum(len(k) for k in kf.fingers.values())

        t_replay, n_key = _median_s(replay, repeats)
    rate_clean = len(frames) / t_clean
    rows = {
        "log": {
            "seconds": LOG_S,
            "rate_hz": RATE_HZ,
            "fingers": len(layout.fingers),
            "frames": len(frames),
            "blf_bytes": size,
            "simulate_and_write_s": t_write,
        },
        "decode_clean": {
            "median_s": t_clean,
            "frames_per_s": rate_clean,
            "lost": dec.counts.lost,
            "dropped": int(sum(dec.counts.dropped.values())),
        },
        "decode_with_faults": {
            "median_s": t_faulty,
            "frames_per_s": len(faulty) / t_faulty,
            "counts": dec_f.counts.as_dict() | {"stale_spans": len(dec_f.counts.stale_spans)},
        },
        "bare_cantools_decode": {"median_s": t_bare, "frames_per_s": len(frames) / t_bare},
        "decoder_over_bare_cantools": t_clean / t_bare,
        "replay_to_keyframes": {"median_s": t_replay, "keyframes": n_key},
    }
    return {
        "repeats": repeats,
        "baseline": "bare cantools Message.decode of the same frames, same run",
        "targets": {
            "decode_frames_per_s": {
                "target": TARGET_FRAMES_PER_S,
                "measured": rate_clean,
                "met": rate_clean >= TARGET_FRAMES_PER_S,
            }
        },
        "results": rows,
    }
