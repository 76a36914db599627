"""The package's layout holds: no import cycle between the orchestrator's modules, and the
layers import downwards only (the reports never import the simulation), counting the imports
inside functions too. The README's table lists the layers in the same order, bottom first."""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "orchestrator"

# Each layer may import from itself and the ones after it in this list, never before.
LAYERS = ["cli", "reports", "analysis", "study", "sim", "problem", "optimizers"]
PROBLEM_MODULES = {"design", "limits", "terrain", "problem", "physics", "files"}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in PACKAGE.rglob("*.py")}


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The orchestrator modules a module imports, when it is loaded or inside its functions
    (an import kept inside a function, e.g. to load without fmpy, still depends on its target)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rsplit(".", 1)[0]
            target = node.module if node.level == 0 else ".".join(filter(None, [base, node.module]))
            if not target or not target.startswith("orchestrator"):
                continue
            for alias in node.names:
                child = f"{target}.{alias.name}"
                found.add(child if child in known else target)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("orchestrator")}
    return found - {name}


def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imports(name, path, set(known)) for name, path in known.items()}


def layer(name: str) -> int:
    parts = name.split(".")
    top = parts[1] if len(parts) > 1 else "cli"
    if top in PROBLEM_MODULES:
        top = "problem"
    if top == "__main__":
        top = "cli"
    return LAYERS.index(top)


def test_no_module_imports_itself_round_a_cycle():
    edges = graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append(path[path.index(nxt):] + [nxt] if nxt in path else [node, nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    assert cycles == []


def test_layers_import_downwards_only():
    upward = [(a, b) for a, targets in graph().items() for b in targets
              if a.count(".") and b.count(".") and layer(b) < layer(a)]
    assert upward == []


def test_the_graph_sees_the_imports_it_checks():
    """A check that cannot fail is no check: the reports do import the study's results."""
    edges = graph()
    assert "orchestrator.study.results" in edges["orchestrator.study.reading"]
    assert "orchestrator.sim.fmu" in edges["orchestrator.sim.evaluator"]
    assert layer("orchestrator.sim.fmu") > layer("orchestrator.reports.figures")
    assert "orchestrator.sim.tasks" in edges["orchestrator.analysis.compare"]   # imported inside a function


def test_the_readmes_table_lists_the_layers_bottom_first():
    """Each row of the README's layer table names its modules; their layers rise row by row."""
    readme = (PACKAGE.parent / "README.md").read_text()
    table = readme.split("The orchestrator is in layers", 1)[1].split("\n\n", 2)[1]
    rows = [line for line in table.splitlines() if line.startswith("| `orchestrator/")]
    named = [line.split("`")[1].removesuffix(".py").removesuffix("/").replace("/", ".") for line in rows]
    levels = [layer(name) for name in named]
    assert len(rows) >= 7 and levels == sorted(levels, reverse=True), list(zip(named, levels))
