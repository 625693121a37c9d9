"""Calibration: a synthetic glove with known gains and offsets, recovered from held poses."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import POSES, held_poses_motion
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp_hand.errors import InputError
from ocp_hand.glove.calibration import (
    calibration_to_toml,
    fit_calibration,
    parse_calibration,
    parse_poses,
)
from ocp_hand.glove.decode import Decoder
from ocp_hand.glove.keyframes import decode_all, joint_series
from ocp_hand.glove.layout import load_layout
from ocp_hand.glove.simulate import GloveSimulator

LAYOUT = load_layout()


def test_known_gains_and_offsets_are_recovered():
    rng = np.random.default_rng(5)
    distort = {
        (f, j): (float(rng.uniform(0.7, 1.4)), float(rng.uniform(-20, 20)))
        for f in LAYOUT.fingers
        for j in ("mcp", "pip", "dip", "abd")
    }
    sim = GloveSimulator(LAYOUT, held_poses_motion(), distort=distort, serial=77, start_s=0.0)
    d = decode_all(sim.frames(), Decoder(LAYOUT))
    poses = parse_poses(POSES, "poses", LAYOUT.fingers)
    cal = fit_calibration(joint_series(d), poses, LAYOUT, d.serial)
    assert cal.serial == 77
    for key, (gain, offset) in distort.items():
        c = cal.joints[key]
        # readings are quantised to 0.01 deg: the gain is as good as 0.01 over the poses' span
        span = max(p.angles_deg.get(key, 0.0) for p in poses) or 1.0
        assert c.gain == pytest.approx(gain, rel=0.02 / span), key
        for a in {p.angles_deg[key] for p in poses if key in p.angles_deg}:
            assert c.gain * (a - offset) / gain + c.offset == pytest.approx(a, abs=0.01), key
        assert c.rms_deg < 0.01
    # applied when decoding, the calibration gives the anatomical angles back
    d2 = decode_all(sim.frames(), Decoder(LAYOUT, parse_calibration(calibration_to_toml(cal))))
    s = joint_series(d2)
    t, v = s[("index", "pip")]
    fist = (t >= 2.2) & (t <= 2.8)
    assert np.abs(v[fist] - 100.0).max() < 0.02


@settings(max_examples=40, deadline=None)
@given(
    st.floats(0.2, 5.0),
    st.floats(-50, 50),
    st.lists(st.floats(-90, 120), min_size=2, max_size=5, unique=True).filter(
        lambda a: max(a) - min(a) >= 1.0
    ),
)
def test_a_line_through_two_or_more_poses_is_fitted_exactly(gain, offset, angles):
    poses = tuple(
        parse_poses(
            "".join(
                f"[poses.p{i}]\nfrom_s = {i}.0\nto_s = {i}.5\nangles_deg = {{ mcp = {a!r} }}\n"
                for i, a in enumerate(angles)
            ),
            "p",
            ("index",),
        )
    )
    t = np.repeat(np.arange(len(angles)), 6) + np.tile(np.linspace(0, 0.5, 6), len(angles))
    reading = (np.repeat(angles, 6) - offset) / gain
    cal = fit_calibration({("index", "mcp"): (t, reading)}, poses, LAYOUT)
    c = cal.joints[("index", "mcp")]
    assert c.gain == pytest.approx(gain, rel=1e-7) and c.offset == pytest.approx(offset, abs=1e-6)


def test_one_pose_fits_the_offset_only_and_says_so():
    poses = parse_poses(
        "[poses.flat]\nfrom_s = 0\nto_s = 1\nangles_deg = { mcp = 0.0 }\n", "p", ("index",)
    )
    t = np.linspace(0, 1, 20)
    cal = fit_calibration({("index", "mcp"): (t, np.full(20, 12.5))}, poses, LAYOUT)
    assert cal.joints[("index", "mcp")].gain == 1.0
    assert cal.joints[("index", "mcp")].offset == pytest.approx(-12.5)
    assert any("offset fitted" in n for n in cal.notes)


def test_calibration_for_another_glove_is_refused():
    cal = fit_calibration({}, (), LAYOUT, serial=5)
    other = parse_calibration(calibration_to_toml(cal).replace(LAYOUT.fingerprint, "0" * 16))
    with pytest.raises(InputError, match="made for glove layout"):
        Decoder(LAYOUT, other)
    with pytest.raises(InputError, match="serial 5"):
        cal.check_serial(6)
    cal.check_serial(5)
    cal.check_serial(None)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[poses.a]\nfrom_s = 1\nto_s = 0.5\n", "must be after"),
        ("[poses.a]\nto_s = 1\n", "missing from_s"),
        ("[poses.a]\nfrom_s = 0\nto_s = 1\nangles_deg = { knee = 3 }\n", "unknown joint"),
        ("[poses.a]\nfrom_s = 0\nto_s = 1\nfingers.toe = { mcp = 3 }\n", "unknown finger"),
        ("[poses.a]\nfrom_s = 0\nto_s = 1\nangles_deg = { mcp = 'x' }\n", "finite number"),
        ("[other]\n", "needs [poses.NAME]"),
        ("[poses.a\n", "not valid TOML"),
    ],
)
def test_bad_poses_file(text, needle):
    with pytest.raises(InputError, match=needle.replace("[", r"\[")):
        parse_poses(text, "POSES.toml", LAYOUT.fingers)


def test_bad_calibration_file():
    with pytest.raises(InputError, match="not a glove calibration"):
        parse_calibration("x = 1\n", "cal.toml")
    good = calibration_to_toml(fit_calibration({}, (), LAYOUT))
    with pytest.raises(InputError, match="gain must be finite and non-zero"):
        parse_calibration(good + "\n[joints.index]\nmcp = { gain = 0.0, offset = 1.0 }\n")
