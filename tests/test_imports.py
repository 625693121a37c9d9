"""Imports go one way: no cycles, no imports inside functions (but the heavy optional ones),
and the CLI imports no solver, plotting or scipy module it does not use."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

PACKAGE = ROOT / "ocp_hand"

LAZY_ALLOWED = {
    "matplotlib",
    "matplotlib.pyplot",
    "matplotlib.animation",
    "scipy.io",
    "scipy.optimize",  # the coupled finger's closed-form IK, when it runs (0.1 s of import)
    "scipy.interpolate",  # PCHIP across a lost finger's gap, when one is repaired (55 ms)
    "scipy.linalg",  # banded LAPACK where numpy ships none of its own (0.19 s of import)
    "importlib.metadata",  # package versions, when one is asked for (35 ms of import)
    "dask.distributed",  # the optional dask extra, imported only for its executor
    "can",  # python-can, when a CAN log is read or written (0.12 s of import at start-up)
    "trimesh",  # a mesh object's signed distance, when a problem has one (0.3 s of import)
    # the OCP's compiled kernel and numba, imported when the kernel first runs (numba's
    # import costs about 0.35 s, more than a one-shot solve gains)
    "numba",
    "ocp_hand.ocp.kernel",
}
"""Heavy optional dependencies that may be imported inside a function (plotting; the
CyberGlove .mat reader)."""


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _resolve(module: str, node: ast.ImportFrom, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph() -> tuple[dict[str, set[str]], list[str]]:
    """Static module-level import graph of ocp_hand, and the imports found inside functions."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    inside: list[str] = []
    for mod, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        is_pkg = path.name == "__init__.py"
        funcs = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
        nested = {
            id(n) for f in funcs for n in ast.walk(f) if isinstance(n, ast.Import | ast.ImportFrom)
        }
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(mod, node, is_pkg)
                # `from pkg import sub` depends on the module pkg.sub; `from mod import name`
                # on mod itself
                subs = [f"{base}.{a.name}" for a in node.names]
                targets = [t for t in subs if t in modules] or [base]
                if not base.startswith("ocp_hand"):
                    targets = [base]
            else:
                continue
            if id(node) in nested:
                names = [t for t in targets if not t.startswith("ocp_hand")] or targets
                if not set(names) <= LAZY_ALLOWED:
                    inside.append(f"{mod}: {', '.join(names)}")
                continue
            for t in targets:
                if t in modules and t != mod:
                    graph[mod].add(t)
    return graph, inside


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    found, state, stack = [], {}, []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                found.append([*stack[stack.index(n) :], n])
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return found


def test_no_import_cycles():
    graph, _ = import_graph()
    # a package importing its own submodules is not a cycle of concern; submodules importing
    # their package's __init__ back is, and is caught here
    assert _cycles(graph) == []


def test_the_graph_sees_a_cycle():
    """The checker itself: a made-up cycle is found."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]


def test_no_imports_inside_functions():
    _, inside = import_graph()
    assert inside == []


def _loaded_after(code: str, modules: tuple[str, ...]) -> list[str]:
    """Which of ``modules`` a fresh interpreter has imported after running ``code``."""
    probe = f"{code}\nimport sys\nprint(','.join(m for m in {modules!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return [m for m in out.stdout.strip().split(",") if m]


HEAVY = ("scipy.interpolate", "scipy.optimize", "matplotlib", "nlopt")


def test_cli_import_loads_no_scipy_interpolate_or_matplotlib():
    assert _loaded_after("import ocp_hand.cli", HEAVY) == []


def test_listing_methods_imports_no_solver():
    code = (
        "import io, contextlib\n"
        "from ocp_hand.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(['methods'])"
    )
    assert _loaded_after(code, (*HEAVY, "ocp_hand.ocp", "ocp_hand.ik.paper_methods")) == []


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The import graph between ``ocp_hand``'s packages (and top-level modules): an edge
    where any module of one imports any module of another."""

    def package(m: str) -> str:
        parts = m.split(".")
        return ".".join(parts[:2])

    out: dict[str, set[str]] = {}
    for m, targets in graph.items():
        src = package(m)
        out.setdefault(src, set())
        for t in targets:
            if package(t) != src:
                out[src].add(package(t))
    return out


def test_no_cycle_between_packages():
    """One arrow through the packages: canbus below glove and rig, live on top."""
    graph, _ = import_graph()
    assert _cycles(package_graph(graph)) == []


@pytest.mark.parametrize(
    ("package", "forbidden"),
    [
        ("ocp_hand.canbus", {"ocp_hand.glove", "ocp_hand.rig", "ocp_hand.live", "ocp_hand.ocp"}),
        ("ocp_hand.glove", {"ocp_hand.rig", "ocp_hand.live", "ocp_hand.ocp"}),
        ("ocp_hand.rig", {"ocp_hand.glove", "ocp_hand.live", "ocp_hand.ocp"}),
        ("ocp_hand.ocp", {"ocp_hand.glove", "ocp_hand.rig", "ocp_hand.live"}),
    ],
)
def test_lower_packages_do_not_import_upper_ones(package, forbidden):
    graph, _ = import_graph()
    assert package_graph(graph)[package] & forbidden == set()


def test_the_package_check_sees_a_cycle():
    """The checker on a made-up graph: a module of each package importing the other."""
    graph = {
        "ocp_hand.a.x": {"ocp_hand.b.y"},
        "ocp_hand.b.y": {"ocp_hand.a.z"},
        "ocp_hand.a.z": set(),
    }
    assert _cycles(package_graph(graph)) == [["ocp_hand.a", "ocp_hand.b", "ocp_hand.a"]]
