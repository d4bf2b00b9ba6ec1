"""The package's import graph: no cycle between modules, no arrow from a lower layer up.

The layers are the ones ``docs/design.md`` draws, top to bottom; a unit (a
subpackage or a top-level module of ``trialrunner``) may import units of its own
layer or of any layer below it, never one above. Imports are read with ``ast`` from
the source (``TYPE_CHECKING``-only and function-local imports count too: a cycle
hidden in a function is still a cycle a reader must untangle).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "trialrunner"

# Top to bottom, as in docs/design.md ("Layers").
LAYERS: tuple[frozenset[str], ...] = (
    frozenset({"cli", "__main__"}),
    frozenset({"sweep", "campaign"}),
    frozenset({"modes"}),
    frozenset({"console"}),
    frozenset({"session"}),
    frozenset({"sim", "emulators"}),
    frozenset({"engine"}),
    frozenset({"safety", "recording", "drivers", "live", "analysis"}),
    frozenset({"devices", "inputs"}),
    frozenset({"clock", "errors", "types"}),
)
LEVEL = {unit: n for n, layer in enumerate(LAYERS) for unit in layer}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, name: str, modules: set[str]) -> Iterator[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            # ``from pkg import sub`` imports the submodule (a package's own __init__ is
            # always imported before its modules: that is no edge of anyone's making)
            subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in modules]
            yield from subs
            if len(subs) < len(node.names):
                yield module


def module_graph() -> dict[str, set[str]]:
    """Every ``trialrunner`` module and the package modules it imports."""
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        targets = set()
        for imported in _imports(path, name, set(files)):
            # a package's own __init__ (an ancestor: ``from trialrunner import
            # __version__``) is imported before any of its modules anyway: no edge
            ancestor = name.startswith(f"{imported}.")
            if imported in files and imported != name and not ancestor:
                targets.add(imported)
        graph[name] = targets
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        found.append(sorted(comp))
    return found


def _unit(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def upward_arrows(graph: dict[str, set[str]]) -> list[str]:
    """``a -> b`` for every import from a lower layer into a higher one."""
    out = []
    for source, targets in sorted(graph.items()):
        su = _unit(source)
        for target in sorted(targets):
            tu = _unit(target)
            if su is None or tu is None or su == tu:
                continue
            if LEVEL[tu] < LEVEL[su]:
                out.append(f"{source} -> {target}")
    return out


def unit_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The same imports between units (``sim``, ``emulators``, …): two units of one
    layer may import each other's modules without a module cycle, yet be one knot."""
    units: dict[str, set[str]] = {}
    for source, targets in graph.items():
        su = _unit(source)
        if su is None:
            continue
        units.setdefault(su, set())
        for target in targets:
            tu = _unit(target)
            if tu is not None and tu != su:
                units[su].add(tu)
    return units


def test_every_unit_has_a_layer() -> None:
    units = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()
             if (p.suffix == ".py" and p.stem != "__init__")
             or (p / "__init__.py").is_file()}  # fmt: skip
    assert units - set(LEVEL) == set(), "give each new unit a layer (here and in docs/design.md)"
    assert set(LEVEL) - units == set(), "a unit in LAYERS no longer exists"


def test_no_import_cycles() -> None:
    assert cycles(module_graph()) == []


def test_no_cycle_between_units() -> None:
    assert cycles(unit_graph(module_graph())) == []


def test_no_arrow_points_up() -> None:
    assert upward_arrows(module_graph()) == []


def test_the_checker_finds_a_cycle_and_an_upward_arrow() -> None:
    """The checks themselves: a made-up graph with both defects is caught."""
    graph = {
        "trialrunner.engine.a": {"trialrunner.cli.x"},
        "trialrunner.cli.x": {"trialrunner.engine.a"},
    }
    assert cycles(graph) == [["trialrunner.cli.x", "trialrunner.engine.a"]]
    assert upward_arrows(graph) == ["trialrunner.engine.a -> trialrunner.cli.x"]
    # two units of one layer, each importing a different module of the other
    knot = {
        "trialrunner.sim.a": {"trialrunner.emulators.b"},
        "trialrunner.emulators.b": set(),
        "trialrunner.emulators.c": {"trialrunner.sim.d"},
        "trialrunner.sim.d": set(),
    }
    assert cycles(knot) == []
    assert cycles(unit_graph(knot)) == [["emulators", "sim"]]


def test_docs_draw_the_same_layers() -> None:
    text = (PACKAGE.parent / "docs" / "design.md").read_text(encoding="utf-8")
    for layer in LAYERS:
        for unit in layer:
            assert f"{unit}" in text, f"docs/design.md does not name the layer of {unit!r}"
