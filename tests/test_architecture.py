"""The house keeps its layers: read from the code's own import statements (docs/architecture.md).

base (errors, seeding, prior_spec, compiled) -> model -> priors -> tracking -> engine -> planning -> output -> cli:
a module imports only from its own layer or layers before it; no import circle; no module over 600
lines; nothing below cli/ names a command-line flag; nothing loads our own modules through importlib.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "occplan"
LAYERS = ("base", "model", "priors", "tracking", "engine", "planning", "output", "cli")
MAX_LINES = 600


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> str:
    if module == "occplan.__main__":  # `python -m occplan`: the command's other door
        return "cli"
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else "base"


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(path: Path) -> set[str]:
    """The occplan modules `path` imports (anywhere in the file), resolved to module names."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
        for n in names:
            while n and n not in MODULES:
                n = n.rpartition(".")[0]
            if n.startswith("occplan") and n != "occplan":
                out.add(n)
    return out


GRAPH = {m: _imports(p) - {m} for m, p in MODULES.items()}


def test_every_import_goes_down_the_layers():
    up = [
        f"{m} ({_layer(m)}) imports {t} ({_layer(t)})"
        for m, targets in GRAPH.items()
        for t in targets
        if LAYERS.index(_layer(t)) > LAYERS.index(_layer(m))
    ]
    assert not up, "imports that run up a layer:\n" + "\n".join(up)


def test_no_import_circle():
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in GRAPH:
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"


def test_no_module_over_600_lines():
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines: {long}"


FLAG = re.compile(r"""(?<![\w-])--[a-z][a-z0-9-]+""")


@pytest.mark.parametrize("module", [m for m in MODULES if _layer(m) != "cli"])
def test_nothing_below_the_cli_names_a_flag(module):
    """Errors and advice below the CLI name the API's parameters; the CLI maps them to flags."""
    hits = [
        f"{module}:{i}: {line.strip()}"
        for i, line in enumerate(MODULES[module].read_text().splitlines(), 1)
        if FLAG.search(line) and not line.lstrip().startswith("#")
    ]
    assert not hits, "\n".join(hits)


def test_no_module_loads_our_own_code_through_importlib():
    users = [
        m for m, p in MODULES.items() if re.search(r"\bimportlib\b|__import__\(", p.read_text())
    ]
    assert not users, f"importlib used in {users}"


def test_every_layer_says_its_job_and_what_it_may_import():
    for layer in LAYERS[1:]:
        doc = ast.get_docstring(ast.parse((PACKAGE / layer / "__init__.py").read_text())) or ""
        assert "May import" in doc, layer


def test_the_layers_are_what_the_docs_draw():
    text = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    missing = [
        m
        for m in MODULES
        if (leaf := m.rsplit(".", 1)[-1]) not in (*LAYERS, "occplan", "__main__")
        and f"{leaf}.py" not in text
    ]
    assert not missing, f"docs/architecture.md does not place {missing}"
