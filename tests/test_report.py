"""The method-comparison report."""

from __future__ import annotations

from conftest import PAPER

from ocp_hand.cli import main


def test_report_writes_markdown_and_figure(tmp_path):
    out = tmp_path / "cmp.md"
    assert (
        main(
            [
                "report",
                str(PAPER),
                "--methods",
                "ocp,joint-linear,linear+nlopt-slsqp",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    text = out.read_text()
    for m in ("| ocp |", "| joint-linear |", "| linear+nlopt-slsqp |"):
        assert m in text
    png = out.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_unknown_method(tmp_path, capsys):
    assert main(["report", str(PAPER), "--methods", "nope", "-o", str(tmp_path / "x.md")]) == 2
    assert "unknown method 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "x.md").exists()
