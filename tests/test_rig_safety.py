"""The setpoint limiter: inside the bounds and the rate limit, always, and the nearest such
point to what was wanted (per joint, the clip to the bounds, then to the rate step), for
fingers with different numbers of driven joints (the 3D hand's thumb 4, a long finger 5)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp_hand.rig.safety import SetpointLimiter

SIZES = {"thumb": 4, "index": 5, "middle": 3}
FINGERS = tuple(SIZES)
angle = st.floats(-200.0, 200.0, allow_nan=False)
pose = st.tuples(*(st.tuples(*[angle] * n) for n in SIZES.values()))


@settings(max_examples=200, deadline=None)
@given(
    wanted=st.lists(pose, min_size=1, max_size=6),
    known=st.lists(st.booleans(), min_size=3, max_size=3),
    dt=st.floats(0.0, 0.05),
    rate=st.floats(1.0, 1000.0),
)
@pytest.mark.slow
def test_the_limiter_keeps_bounds_and_rate(wanted, known, dt, rate):
    lo = {
        f: np.array([-10.0, 0.0, 5.0, -20.0, -5.0][:n]) - i
        for i, (f, n) in enumerate(SIZES.items())
    }
    hi = {
        f: np.array([90.0, 100.0, 70.0, 20.0, 5.0][:n]) + i
        for i, (f, n) in enumerate(SIZES.items())
    }
    lim = SetpointLimiter(lo, hi, rate)
    lim.start_from({f: np.zeros(SIZES[f]) for f, k in zip(FINGERS, known, strict=True) if k})
    clamped = rate_limited = 0
    for step in wanted:
        last = {f: v.copy() for f, v in lim.last.items()}
        w = {f: np.array(v) for f, v in zip(FINGERS, step, strict=True)}
        out = lim.limit(w, dt)
        for f in FINGERS:
            expect = np.clip(w[f], lo[f], hi[f])
            clamped += bool(np.any(expect != w[f]))
            if f in last:
                moved = np.clip(expect, last[f] - rate * dt, last[f] + rate * dt)
                rate_limited += bool(np.any(moved != expect))
                expect = moved
                assert np.all(np.abs(out[f] - last[f]) <= rate * dt + 1e-9)
            np.testing.assert_array_equal(out[f], expect)
            assert np.all(out[f] >= lo[f]) and np.all(out[f] <= hi[f])
        out[FINGERS[0]][:] = 1e9  # the limiter keeps its own copy of what it sent
        assert np.all(lim.last[FINGERS[0]] <= hi[FINGERS[0]])
    assert (lim.clamped, lim.rate_limited) == (clamped, rate_limited)
