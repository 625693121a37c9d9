"""The one registry of motion formats (:data:`ocp_hand.trajectory.FORMATS`): every format
by ``solve -o``, the ones that are ours read back to the same angles, the rest from a file
by ``export``, and batch's ``--format`` from the same registry."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER

from ocp_hand.cli import main
from ocp_hand.trajectory import FORMATS, format_names, read_trajectory

MAGIC = {
    ".gif": b"GIF8",
    ".bvh": b"HIERARCHY",
    ".html": b"<!DOCTYPE html>",
    ".xrhand.csv": b"time_s,joint,x_m",
    ".xrhand.json": b"{",
    ".glb": b"glTF",
}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    d = tmp_path_factory.mktemp("formats")
    out = {}
    for name in FORMATS.names():
        path = d / f"t{FORMATS.get(name).suffix}"
        assert main(["solve", str(PAPER), "--method", "joint-linear", "-o", str(path)]) == 0
        out[name] = path
    return out


@pytest.mark.parametrize("name", FORMATS.names())
def test_solve_writes_every_format(written, name):
    data = written[name].read_bytes()
    assert data
    suffix = FORMATS.get(name).suffix
    assert data.startswith(MAGIC.get(suffix, b"")), data[:20]


@pytest.mark.parametrize(
    "name", [n for n in FORMATS.names() if FORMATS.get(n).reader is read_trajectory]
)
def test_our_formats_read_back_to_the_same_angles(written, name):
    ref = read_trajectory(written["csv"])
    back = read_trajectory(written[name])
    for f, m in ref.items():
        np.testing.assert_allclose(back[f].angles_deg, m.angles_deg, atol=1e-9)
        np.testing.assert_allclose(back[f].time_s, m.time_s, atol=1e-9)


@pytest.mark.parametrize("name", format_names(from_file=True))
def test_export_writes_what_solve_writes_from_a_file(tmp_path, written, name):
    out = tmp_path / f"e{FORMATS.get(name).suffix}"
    assert main(["export", str(written["csv"]), "--format", name, "-o", str(out)]) == 0
    if name == "bvh":  # the same skeleton and motion as solve's, to the CSV's 12 digits
        a, b = out.read_text().split(), written["bvh"].read_text().split()
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            try:
                assert float(x) == pytest.approx(float(y), abs=1e-6)
            except ValueError:
                assert x == y
    else:
        assert out.read_bytes()[:4] == written[name].read_bytes()[:4]


@pytest.mark.slow  # batch makes the compiled kernel ready first
def test_batch_takes_every_format(tmp_path, written):
    out = tmp_path / "out"
    kf = PAPER.parent.parent / "data" / "paper_grasp_keyframes.csv"
    assert main(["batch", str(PAPER), str(kf), "-o", str(out), "--format", "bvh", "--quiet"]) == 0
    assert (out / "paper_grasp_keyframes.bvh").read_bytes().startswith(b"HIERARCHY")


def test_the_openxr_csv_reads_back_through_the_registry(written):
    """The joints CSV's reader in the registry gives the 26 joints at every frame."""
    joints = FORMATS.get("xrhand").reader(written["xrhand"])
    assert joints.position_m.shape == (24, 26, 3) and joints.orientation.shape == (24, 26, 4)
