"""One Registry type: lazy entries, tags, closest-name suggestions; every registry obeys it."""

from __future__ import annotations

import sys

import pytest

from ocp_hand import ik, interpolate, methods
from ocp_hand.bench import BLOCKS
from ocp_hand.errors import UnknownNameError
from ocp_hand.registry import TAGS, Registry
from ocp_hand.rig import RIGS
from ocp_hand.sources import SOURCES
from ocp_hand.trajectory import FORMATS
from ocp_hand.trajectory.formats import MotionFormat

REGISTRIES = {
    "interpolation": interpolate.REGISTRY,
    "ik": ik.REGISTRY,
    "methods": methods.REGISTRY,
    "bench": BLOCKS,
    "formats": FORMATS,
    "sources": SOURCES,
    "rigs": RIGS,
}


@pytest.mark.parametrize("name", list(REGISTRIES))
def test_every_entry_is_tagged_described_and_loads(name):
    reg = REGISTRIES[name]
    assert len(reg) > 0
    for e in reg:
        assert e.tag in TAGS, e.name
        assert e.description and "\n" not in e.description and len(e.description) < 200
        loaded = reg.get(e.name)
        assert callable(loaded) or isinstance(loaded, MotionFormat), e.name


@pytest.mark.parametrize("name", list(REGISTRIES))
def test_unknown_name_suggests_instead_of_listing(name):
    reg = REGISTRIES[name]
    first = reg.names()[0]
    with pytest.raises(UnknownNameError) as err:
        reg.get(first + "x")
    msg = str(err.value)
    assert "\n" not in msg
    if len(reg) > 8:
        assert f"did you mean {first!r}" in msg or repr(first) in msg
        assert len(msg) < 200
    else:
        assert "known: " + ", ".join(reg.names()) in msg


def test_lazy_target_is_imported_on_first_use():
    reg: Registry[object] = Registry("thing")
    reg.add("json-dumps", "a lazily imported function", "baseline", "json:dumps")
    reg.add("now", "an object given directly", "experimental", 42)
    sys.modules.pop("json", None)
    assert "json" not in sys.modules
    assert reg.names(tag="baseline") == ("json-dumps",)
    assert "json" not in sys.modules  # listing imports nothing
    assert reg.get("json-dumps")({"a": 1}) == '{"a": 1}'
    assert reg.get("now") == 42


def test_registry_refuses_bad_tags_and_duplicates():
    reg: Registry[int] = Registry("thing")
    reg.add("a", "one", "recommended", 1)
    with pytest.raises(ValueError, match="registered twice"):
        reg.add("a", "again", "recommended", 2)
    with pytest.raises(ValueError, match="tag"):
        reg.add("b", "bad", "favourite", 3)


def test_providers_fill_on_first_read():
    calls = []
    reg: Registry[int] = Registry("thing")

    def provide(r: Registry[int]) -> None:
        calls.append(1)
        r.add("late", "added by a provider", "baseline", 7)

    reg.add_provider(provide)
    assert calls == []
    assert "late" in reg and reg.get("late") == 7
    assert calls == [1]


def test_method_families_and_tags():
    reg = methods.REGISTRY
    assert set(reg.families()) == {"joint", "paper", "ik", "ocp"}
    assert set(reg.names(family="paper")) == set(methods.PAPER_PIPELINES)
    assert {"ocp", "ocp-joint", "joint-pchip"} <= set(reg.names(tag="recommended"))
    assert len(reg) == 4 + len(interpolate.names()) * len(ik.names()) + 6


def test_nlopt_names_match_the_library_table():
    from ocp_hand.ik.library_methods import NLOPT_ALGORITHMS

    assert set(NLOPT_ALGORITHMS) == {n for n in ik.names() if n.startswith("nlopt-")}


def test_methods_listing_shows_tags(capsys):
    from ocp_hand.cli import main

    assert main(["methods", "--family", "ocp"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 6
    assert lines[0].split()[:3] == ["ocp", "recommended", "ocp"]
    assert main(["methods", "--tag", "paper", "--json"]) == 0
    import json

    rows = json.loads(capsys.readouterr().out)
    assert {r["name"] for r in rows} >= set(methods.PAPER_PIPELINES)
    assert main(["methods", "--family", "magic"]) == 2
    assert "unknown family" in capsys.readouterr().err
