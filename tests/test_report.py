"""The method-comparison report: a directory, written whole or not at all."""

from __future__ import annotations

import os

from conftest import PAPER

from ocp_hand.cli import main


def test_report_writes_markdown_and_figure(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["report", str(PAPER), "--methods", "ocp,joint-linear,linear+newton", "-o", str(out)]
    assert main(argv) == 0
    text = (out / "report.md").read_text()
    for m in (
        "| ocp | converged |",
        "| joint-linear | converged |",
        "| linear+newton | degraded |",
    ):
        assert m in text
    assert "saddle 3" in text  # the paper's Newton stalls near the stretched finger
    assert (out / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "1 degraded (linear+newton)" in capsys.readouterr().out
    # -o over an existing report replaces it whole, leaving no temporary behind
    (out / "stale.txt").write_text("old")
    assert main(["report", str(PAPER), "--methods", "joint-linear", "-o", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["figure.png", "report.md"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_report_default_is_a_new_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper_single_finger").mkdir()
    (tmp_path / "paper_single_finger" / "mine.txt").write_text("keep")
    assert main(["report", str(PAPER), "--methods", "joint-linear"]) == 0
    assert (tmp_path / "paper_single_finger" / "mine.txt").read_text() == "keep"
    assert (tmp_path / "paper_single_finger-2" / "report.md").exists()


def test_report_all_fingers_and_failed_method(tmp_path):
    from conftest import FULL_HAND

    out = tmp_path / "hand"
    assert main(["report", str(FULL_HAND), "--methods", "joint-linear", "-o", str(out)]) == 0
    assert (out / "figure.png").stat().st_size > 0


def test_report_unknown_method(tmp_path, capsys):
    assert main(["report", str(PAPER), "--methods", "nope", "-o", str(tmp_path / "x")]) == 2
    assert "unknown method 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_report_onto_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "x.md"
    f.write_text("precious")
    assert main(["report", str(PAPER), "--methods", "joint-linear", "-o", str(f)]) == 2
    assert "it is a file" in capsys.readouterr().err
    assert f.read_text() == "precious"
    assert os.listdir(tmp_path) == ["x.md"]
