"""The report page and the HTML player in headless Chromium (Debian's ``chromium``, which
``.ci/run`` installs where it is missing): no console errors, and the pixels show the
figures and the hand (a screenshot, not just the DOM). Skipped where there is no Chromium."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from conftest import PAPER

from ocp_hand.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(CHROMIUM is None, reason="no chromium on this machine"),
]
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--enable-logging=stderr",
    "--v=0",
)


def screenshot(page, out, profile, size="1200,1600"):
    """Load ``page`` from the file system, let its scripts run, take a screenshot; the
    console's messages (Chromium's log on stderr)."""
    r = subprocess.run(
        [
            CHROMIUM,
            *FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={size}",
            "--virtual-time-budget=3000",
            f"--screenshot={out}",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.exists(), r.stderr[-2000:]
    return [ln for ln in r.stderr.splitlines() if "CONSOLE" in ln or "Uncaught" in ln]


def screenshot_url(url, out, profile, size):
    """:func:`screenshot` of an address (a page with a ``#`` part)."""
    r = subprocess.run(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", f"--window-size={size}",
         "--virtual-time-budget=3000", f"--screenshot={out}", url],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.exists(), r.stderr[-2000:]
    return [ln for ln in r.stderr.splitlines() if "CONSOLE" in ln or "Uncaught" in ln]


def pixels(path):
    import matplotlib.image as mpimg

    return mpimg.imread(path)[..., :3]


def test_report_page_draws_its_figures(tmp_path):
    out = tmp_path / "rep"
    assert (
        main(
            [
                "report",
                str(PAPER),
                "--methods",
                "ocp,linear+sd,linear+newton",
                "-o",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    shot = tmp_path / "page.png"
    console = screenshot(out / "index.html", shot, tmp_path / "profile")
    errors = [ln for ln in console if "ERROR" in ln or "Uncaught" in ln]
    assert errors == [], errors
    img = pixels(shot)
    # the page is mostly white; the table and the first figures bring colour and ink
    coloured = (np.ptp(img, axis=2) > 0.2).mean()
    dark = (img.mean(axis=2) < 0.5).mean()
    assert coloured > 0.002 and dark > 0.01, (coloured, dark)


def test_player_draws_the_hand(tmp_path):
    traj = tmp_path / "hand.csv"
    assert main(["solve", str(PAPER), "--method", "ocp", "-o", str(traj)]) == 0
    page = tmp_path / "player.html"
    assert main(["export", str(traj), "--format", "html", "-o", str(page)]) == 0
    shot = tmp_path / "player.png"
    console = screenshot(page, shot, tmp_path / "profile", size="600,500")
    errors = [ln for ln in console if "ERROR" in ln or "Uncaught" in ln]
    assert errors == [], errors
    img = pixels(shot)
    blue = (img[..., 2] > 0.5) & (img[..., 0] < 0.3)  # the links, drawn in #1f77b4
    red = (img[..., 0] > 0.6) & (img[..., 1] < 0.3)  # the joints, #d62728
    assert blue.sum() > 200 and red.sum() > 20, (blue.sum(), red.sum())


def test_the_3d_player_draws_the_hand_from_any_view_and_marks_the_key_frames(tmp_path):
    """The 3D hand's player: bones (blue) and joints (red) drawn from the palm and from the
    side (the page's address sets the view; the two pictures differ), the key frames as
    orange marks under the scrubber, no console error."""
    hand = PAPER.parent / "full_hand_3d_power_grasp.toml"
    page = tmp_path / "hand.html"
    assert main(["solve", str(hand), "--method", "joint-pchip", "-o", str(page)]) == 0
    shots = {}
    for view in ("az=0&el=0", "az=90&el=0"):
        shot = tmp_path / f"{view[:5]}.png"
        url = f"{page.as_uri()}#frame=60&{view}"
        console = screenshot_url(url, shot, tmp_path / "profile", size="700,620")
        errors = [ln for ln in console if "ERROR" in ln or "Uncaught" in ln]
        assert errors == [], errors
        img = pixels(shot)
        blue = (img[..., 2] > 0.5) & (img[..., 0] < 0.3)
        red = (img[..., 0] > 0.6) & (img[..., 1] < 0.3)
        orange = (img[..., 0] > 0.9) & (np.abs(img[..., 1] - 0.5) < 0.1) & (img[..., 2] < 0.2)
        assert blue.sum() > 500 and red.sum() > 100 and orange.sum() > 10, (
            blue.sum(),
            red.sum(),
            orange.sum(),
        )
        shots[view] = blue
    a, b = shots.values()
    assert (a ^ b).sum() > 0.3 * a.sum()  # another view, another picture
