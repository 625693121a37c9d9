"""Hand synergies: the model, its file, the offline and live repair of a lost finger."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ocp_hand.anthropometry import FINGERS
from ocp_hand.cli import main
from ocp_hand.errors import InputError
from ocp_hand.glove.decode import Decoder
from ocp_hand.glove.keyframes import decode_all, joint_series, series_to_keyframes
from ocp_hand.glove.layout import load_layout
from ocp_hand.glove.simulate import Faults, GloveSimulator, motion_from_samples_3d
from ocp_hand.keyframes import FingerKeyFrames, KeyFrames, keyframes_to_csv, parse_keyframes_csv
from ocp_hand.sources.cyberglove import load_repetitions
from ocp_hand.synergy.fit import fit_model
from ocp_hand.synergy.model import (
    CHANNELS,
    SynergyModel,
    default_model_path,
    finger_channels,
    fit_gaussian,
    load_model,
)
from ocp_hand.synergy.repair import pchip_across, repair_keyframes

ROOT = Path(__file__).resolve().parents[1]

LAYOUT = load_layout()


def test_the_conditional_mean_is_the_gaussians_by_its_precision_matrix():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(6, 6))
    cov = a @ a.T + 0.5 * np.eye(6)
    mean = rng.normal(size=6)
    model = SynergyModel(tuple(f"index.j{i}" for i in range(6)), mean, cov)
    seen, lost = (0, 2, 3, 5), (1, 4)
    x = rng.normal(size=(7, 4))
    got = model.conditional_mean(seen, x, lost)
    # independently: mu_l - P_ll^-1 P_ls (x - mu_s), P the precision matrix
    p = np.linalg.inv(cov)
    pll = p[np.ix_(lost, lost)]
    pls = p[np.ix_(lost, seen)]
    want = mean[list(lost)] - (np.linalg.solve(pll, pls @ (x - mean[list(seen)]).T)).T
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)


def _linear_hand(n: int = 60) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Every channel an exact linear combination of two smooth latent motions."""
    t = np.arange(n) * 0.08
    z = np.column_stack([30 * np.sin(1.3 * t) + 20, 15 * np.cos(0.7 * t + 0.4)])
    mix = np.random.default_rng(3).normal(size=(len(CHANNELS), 2))
    x = z @ mix.T
    x = 40 + 15 * (x - x.mean(axis=0)) / np.abs(x - x.mean(axis=0)).max()  # within the bounds
    joints = {f: np.array(finger_channels(f)) for f in FINGERS}
    return t, x, joints


def _planar_keyframes(t: np.ndarray, x: np.ndarray) -> KeyFrames:
    fingers = {}
    for f in ("index", "middle", "ring", "little"):
        cols = [CHANNELS.index(f"{f}.{j}") for j in ("mcp", "pip", "dip")]
        angles = np.column_stack([np.full(t.size, 45.0), x[:, cols]])
        fingers[f] = FingerKeyFrames(f, t.copy(), angles, None, tuple(range(t.size)))
    return KeyFrames(fingers, "linear hand")


def _drop(kf: KeyFrames, finger: str, sl: slice) -> KeyFrames:
    f = kf[finger]
    keep = np.ones(len(f), bool)
    keep[sl] = False
    cut = replace(
        f,
        time_s=f.time_s[keep],
        angles_deg=f.angles_deg[keep],
        rows=tuple(np.array(f.rows)[keep]),
    )
    return KeyFrames({**kf.fingers, finger: cut}, kf.source)


def test_repair_of_a_hand_of_exact_linear_combinations_is_exact():
    t, x, _ = _linear_hand()
    d = np.vstack([x[k:] - x[:-k] for k in (1, 3, 6, 12)])
    mean, cov = fit_gaussian(np.vstack([d, -d]))
    model = SynergyModel(CHANNELS, 0 * mean, cov, 0.08, {f: np.ones(16) for f in FINGERS})
    kf = _planar_keyframes(t, x)
    for finger, sl in (("middle", slice(10, 22)), ("ring", slice(0, 5)), ("little", slice(50, 60))):
        out, report = repair_keyframes(_drop(kf, finger, sl), model)
        got = out[finger]
        assert report.repaired == {finger: len(range(*sl.indices(t.size)))}
        assert (
            got.repaired is not None
            and got.repaired[sl].all()
            and not got.repaired.sum() > (sl.stop - sl.start)
        )
        np.testing.assert_allclose(got.angles_deg, kf[finger].angles_deg, atol=1e-3)
        # the interpolation alone is not exact: the test can tell
        if sl.start > 0 and sl.stop < t.size:
            keep = np.ones(t.size, bool)
            keep[sl] = False
            pch = pchip_across(t[keep], kf[finger].angles_deg[keep], t[sl])
            assert np.abs(pch - kf[finger].angles_deg[sl]).max() > 0.5


def test_repaired_key_frames_are_marked_in_the_file_and_read_back():
    t, x, _ = _linear_hand(20)
    kf = _planar_keyframes(t, x)
    out, _ = repair_keyframes(_drop(kf, "ring", slice(5, 9)), load_model(default_model_path()))
    text = keyframes_to_csv(out)
    assert text.splitlines()[0].endswith(",repaired")
    back = parse_keyframes_csv(text, "k.csv")
    np.testing.assert_array_equal(back["ring"].repaired, (np.arange(20) >= 5) & (np.arange(20) < 9))
    assert back["ring"].repaired.sum() == 4 and back["index"].repaired is None
    with pytest.raises(InputError, match=r"k.csv: line 3, column repaired: 'yes' is not 0, 1"):
        lines = text.splitlines()
        lines[2] = lines[2].rsplit(",", 1)[0] + ",yes"
        parse_keyframes_csv("\n".join(lines), "k.csv")


def test_the_shipped_model_is_the_one_in_data_and_carries_its_provenance():
    assert (ROOT / "data" / "synergy_model.npz").read_bytes() == default_model_path().read_bytes()
    model = load_model(default_model_path())
    assert model.channels == CHANNELS
    p = model.provenance
    assert p["subjects"] == [1, 2, 3, 4, 5, 6, 7] and p["kind"] == "change"
    assert "Zenodo" in p["data_set"] and p["command"].startswith("ocp-hand synergies fit")
    share, comps = model.components()
    assert share[:3].sum() > 0.7  # a few components carry most of a grasp's motion
    np.testing.assert_allclose(comps @ comps.T, np.eye(len(CHANNELS)), atol=1e-9)


def test_show_prints_the_components_and_the_rule(capsys):
    assert main(["synergies", "show"]) == 0
    out = capsys.readouterr().out
    assert "PC1:" in out and "offline rule" in out and "ring.mcp" in out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["synergies", "show", "{bad}"], "not a synergy model (not an .npz archive"),
        (["synergies", "show", "{missing}"], "does not exist"),
        (["synergies", "fit", "{data}", "-o", "{out}", "--exclude-subject", "9"],
         "--exclude-subject must be a subject of the recordings, 1 to 7; got 9"),
        (["glove", "keyframes", "{log}", "-o", "{out}", "--repair", "synergy", "--model",
          "{other}"], "the synergy model is for other channels"),
    ],
)  # fmt: skip
def test_bad_models_are_one_line(tmp_path, capsys, cyberglove_dir, argv, needle):
    bad = tmp_path / "bad.npz"
    bad.write_text("not a model")
    other = tmp_path / "other.npz"
    SynergyModel(("index.mcp_abd",), np.zeros(1), np.eye(1)).save(other)
    log = tmp_path / "g.blf"
    assert main(["glove", "simulate", str(ROOT / "problems" / "paper_single_finger.toml"),
                 "-o", str(log)]) == 0  # fmt: skip
    capsys.readouterr()
    subs = {
        "bad": bad, "missing": tmp_path / "none.npz", "data": cyberglove_dir,
        "out": tmp_path / "o.npz" if argv[0] == "synergies" else tmp_path / "k.csv",
        "log": log, "other": other,
    }  # fmt: skip
    args = [a.format(**{k: str(v) for k, v in subs.items()}) for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o.npz").exists() and not (tmp_path / "k.csv").exists()


def test_a_sensor_fault_takes_the_fingers_samples_out_and_a_lost_finger_sends_none():
    t = np.arange(0, 1.5, 0.01)
    angles = {f: np.column_stack([20 + 10 * np.sin(t + i)] * 5)[:, :5] for i, f in
              enumerate(FINGERS)}  # fmt: skip
    angles["thumb"] = angles["thumb"][:, :4]
    motion = motion_from_samples_3d(t, angles, 100.0, "sines")
    faults = Faults(lose_finger=(("ring", 0.3, 0.4),), sensor_fault=(("middle", 0.8, 0.3),))
    sim = GloveSimulator(LAYOUT, motion, faults, start_s=0.0)
    decoded = decode_all(sim.frames(), Decoder(LAYOUT))
    exp = sim.injected.expected()
    assert decoded.counts.lost == exp["lost"] and decoded.counts.decoded == exp["decoded"]
    assert sim.injected.finger_lost_frames == 2 * 40 and sim.injected.faulted_frames == 2 * 30
    spans = decoded.counts.fault_spans
    assert [s[0] for s in spans] == ["middle"] and spans[0][1] == pytest.approx(0.8, abs=0.011)
    assert decoded.counts.faulted == sim.injected.faulted_frames  # a sample per frame
    kf = series_to_keyframes(joint_series(decoded), 0.08, 100.0, "sim", three_d=True)
    missing = {f: 19 - len(kf[f]) for f in FINGERS}
    assert missing["ring"] == 5 and missing["middle"] == 4 and missing["index"] == 0


@pytest.fixture(scope="module")
def held_out(cyberglove_dir):
    """Subject 3's repetitions and a model (with its rule) fitted without subject 3."""
    reps = load_repetitions(cyberglove_dir)
    return [r for r in reps if r.subject == 3], fit_model(reps, exclude_subject=3)


def _glove_keyframes(motion, faults):
    """The 3D key frames every 80 ms that the decoder makes of ``motion`` played as a glove
    with ``faults``."""
    sim = GloveSimulator(LAYOUT, motion, faults, start_s=0.0)
    series = joint_series(decode_all(sim.frames(), Decoder(LAYOUT)))
    return series_to_keyframes(series, 0.08, 100.0, motion.source, three_d=True)


def _moving_spans(rep, finger: str, length_s: float, count: int) -> list[float]:
    """Starts of ``count`` non-overlapping spans where ``finger``'s MCP moves most."""
    a = rep.angles_3d(finger)[:, 3]
    t = rep.time_s - rep.time_s[0]
    starts = np.arange(0.3, t[-1] - length_s - 0.3, length_s + 0.16)
    ranges = [np.ptp(a[(t >= s) & (t < s + length_s)]) for s in starts]
    best = sorted(np.argsort(ranges)[::-1][:count])
    return [float(starts[k]) for k in best]


def test_a_simulated_log_with_a_lost_finger_is_repaired_on_a_held_out_subject(held_out):
    """Ring lost for 480 ms where it moves most, on subject 3's repetitions, repaired with
    the fold fitted without subject 3: the issue's offline target (>= 25 % below PCHIP)
    and the live one (>= 40 % below holding), median over the gaps."""
    reps, model = held_out
    pchip_only = replace(model, offline_weight={f: np.zeros(16) for f in FINGERS})
    errors: dict[str, list[float]] = {"synergy": [], "pchip": [], "hold": []}
    for rep in reps[::4]:
        angles = {f: rep.angles_3d(f) for f in FINGERS}
        motion = motion_from_samples_3d(rep.time_s, angles, 100.0, rep.label)
        spans = _moving_spans(rep, "ring", 0.48, 2)
        faults = Faults(lose_finger=tuple(("ring", s, 0.48) for s in spans))
        truth, kf = (_glove_keyframes(motion, f) for f in (Faults(), faults))
        fixed, report = repair_keyframes(kf, model)
        plain, _ = repair_keyframes(kf, pchip_only)
        assert report.repaired["ring"] == 2 * 6
        ring = truth["ring"]
        cols = [ring.joints.index(j) for j in ("mcp_abd", "mcp", "pip", "dip")]
        for g in report.gaps:
            sel = (ring.time_s >= g["from_s"] - 1e-9) & (ring.time_s <= g["to_s"] + 1e-9)
            want = ring.angles_deg[np.ix_(sel, cols)]
            k0 = int(np.flatnonzero(sel)[0]) - 1
            for name, got in (("synergy", fixed["ring"]), ("pchip", plain["ring"])):
                err = got.angles_deg[np.ix_(sel, cols)] - want
                errors[name].append(float(np.sqrt(np.mean(err**2))))
            held = ring.angles_deg[k0, cols]
            errors["hold"].append(float(np.sqrt(np.mean((want - held) ** 2))))
    med = {k: float(np.median(v)) for k, v in errors.items()}
    assert len(errors["synergy"]) >= 8
    assert med["synergy"] <= 0.75 * med["pchip"], med
    assert med["synergy"] <= 0.6 * med["hold"], med


def test_a_problem_with_repair_fills_in_its_lost_key_frames_and_counts_them(tmp_path, capsys):
    """`[repair]` in a problem file: the key-frame file lacks the ring's rows for 0.48 s;
    the solve fills them in, says so on its line and in the result's details, and the
    trajectory passes through the repaired key frames."""
    t, x, _ = _linear_hand(24)
    kf = _drop(_planar_keyframes(t, x), "ring", slice(8, 14))
    keys = tmp_path / "k.csv"
    keys.write_text(keyframes_to_csv(kf))
    paper = (ROOT / "problems" / "full_hand_power_grasp.toml").read_text()
    text = "\n".join(ln for ln in paper.splitlines() if not ln.startswith("file =")).replace(
        "[keyframes]", f'[keyframes]\nfile = "{keys}"'
    )
    prob = tmp_path / "p.toml"
    prob.write_text(
        text.replace('fingers = ["thumb", ', "fingers = [") + '\n[repair]\nmethod = "synergy"\n'
    )
    out = tmp_path / "o.json"
    assert main(["solve", str(prob), "-o", str(out), "--method", "joint-pchip"]) == 0
    line = capsys.readouterr().out
    assert "6 key frame(s) repaired (ring 6)" in line, line
    doc = json.loads(out.read_text())
    rep = doc["result"]["details"]["repair"]
    assert rep["repaired"] == {"ring": 6} and rep["this_solve"]["gaps"][0]["frames"] == 6
    bad = tmp_path / "bad.toml"
    bad.write_text(prob.read_text().replace('method = "synergy"', 'method = "synergie"'))
    assert main(["solve", str(bad), "-o", str(tmp_path / "b.csv")]) == 2
    err = capsys.readouterr().err
    assert "unknown repair method 'synergie'" in err and len(err.strip().splitlines()) == 1
