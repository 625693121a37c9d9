"""Shared fixtures: the shipped problems, and the real data in ../shared when present."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
PAPER = PROBLEMS / "paper_single_finger.toml"
FULL_HAND = PROBLEMS / "full_hand_power_grasp.toml"
CYBERGLOVE_DIR = ROOT.parent / "shared" / "data" / "cyberglove-reach-to-grasp"


def closed_form_points(q_deg: np.ndarray, lengths: tuple[float, ...]) -> np.ndarray:
    """Independent numpy evaluation of the paper's closed form (section 2.3).

    ``q_deg`` columns (cmc, mcp, pip, dip) = paper (th4, th3, th2, th1);
    ``lengths`` (metacarpal, proximal, middle, distal) = (L4, L3, L2, L1).
    Returns (n, 8): tip, dip, pip, mcp (x, y) [mm].
    """
    th4, th3, th2, th1 = np.radians(np.atleast_2d(q_deg)).T
    l4, l3, l2, l1 = lengths
    s4, s3, s2, s1 = th4, th3 + th4, th2 + th3 + th4, th1 + th2 + th3 + th4
    xa = l1 * np.sin(s1) + l2 * np.sin(s2) + l3 * np.sin(s3) + l4 * np.sin(s4)
    ya = l1 * np.cos(s1) + l2 * np.cos(s2) + l3 * np.cos(s3) + l4 * np.cos(s4)
    xb, yb = xa - l1 * np.sin(s1), ya - l1 * np.cos(s1)
    xc, yc = xb - l2 * np.sin(s2), yb - l2 * np.cos(s2)
    xd, yd = l4 * np.sin(s4), l4 * np.cos(s4)
    return np.column_stack([xa, ya, xb, yb, xc, yc, xd, yd])


SLOW_KINDS = ("realtime", "netns", "browser")
"""Markers whose tests are slow as well (``pytest -m "not slow"`` leaves them out)."""


def pytest_configure(config):
    """On two or more cores (pytest-xdist's ``-n``), with the slow tests selected and
    numba's cache not holding the compiled kernel (a fresh install): the kernel is
    compiled here, once, its parts in parallel processes
    (:func:`~ocp_hand.ocp.warmup.prepare_kernel`), before the workers start; each
    worker would otherwise compile all of it on its own."""
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    if "not slow" in " ".join((config.option.markexpr or "").split()):
        return
    from ocp_hand.ocp.warmup import kernel_cache_state, prepare_kernel

    if kernel_cache_state()[0] is not True:
        prepare_kernel(lambda line: print(f"tests: {line}", file=sys.stderr, flush=True))


def pytest_collection_modifyitems(config, items):
    """Tests marked ``realtime``, ``netns`` or ``browser`` are ``slow`` too."""
    for item in items:
        if any(item.get_closest_marker(k) for k in SLOW_KINDS):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def paper_problem():
    from ocp_hand.problem import load_problem

    return load_problem(PAPER)


@pytest.fixture(scope="session")
def paper_keyframes(paper_problem):
    from ocp_hand.keyframes import read_keyframes

    return read_keyframes(paper_problem.keyframes_path)


@pytest.fixture(scope="session")
def cyberglove_dir() -> Path:
    if not (CYBERGLOVE_DIR / "X_R2G_SUBJECTbyOBJECT_raw.mat").exists():
        pytest.skip("../shared/data/cyberglove-reach-to-grasp is not present")
    return CYBERGLOVE_DIR


@pytest.fixture(autouse=True)
def no_leaked_bus():
    """Fails a test that leaves a python-can virtual bus open."""
    from can.interfaces import virtual

    before = set(virtual.channels)
    yield
    leaked = set(virtual.channels) - before
    assert not leaked, f"virtual buses left open on channels {sorted(map(str, leaked))}"
