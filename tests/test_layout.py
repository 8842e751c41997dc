"""The layout's rules (STYLE.md, "Architecture"): imports point one way, no cycles, small modules.

Imports are read from the source (module level and inside functions alike), so a lazy
``from server.cli import main`` inside a function counts as much as one at the top. Imports
under ``if TYPE_CHECKING:`` never run and are left out.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sim", "model", "server")
# Layers may import only layers before them: sim <- model <- server.
ALLOWED = {"sim": {"sim"}, "model": {"sim", "model"}, "server": {"sim", "model", "server"}}
MAX_LINES = 400


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The project module an imported dotted name lives in (longest known prefix), else None."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def _imports(module: str, path: Path) -> set[str]:
    """Project modules that ``module`` imports anywhere in its source."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    tree = ast.parse(path.read_text(), filename=str(path))
    typing_only = {id(n) for block in ast.walk(tree) if isinstance(block, ast.If) and _is_type_checking(block.test)
                   for stmt in block.body for n in ast.walk(stmt)}
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, *([base] if base else [])])
            # `from pkg import sub` may name a submodule; otherwise the name lives in `pkg` itself.
            names = [f"{base}.{alias.name}" for alias in node.names] + [base]
        else:
            continue
        for name in names:
            target = _resolve(name)
            if target is not None and target != module:
                found.add(target)
    return found


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


GRAPH = {module: _imports(module, path) for module, path in MODULES.items()}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_one_way(module):
    layer = module.split(".")[0]
    wrong = sorted(t for t in GRAPH[module] if t.split(".")[0] not in ALLOWED[layer])
    assert not wrong, f"{module} ({layer}) imports {wrong}: imports point sim <- model <- server"


def test_no_import_cycles():
    # A package's __init__ re-exporting its submodules is the facade, not a cycle: drop the
    # edges from a package to its own submodules before looking for cycles.
    graph = {m: {t for t in targets if not t.startswith(m + ".")} for m, targets in GRAPH.items()}
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def _kernel_exempt(path: Path) -> bool:
    """A compiled kernel may be longer: numba's cache tracks only the cached function's own file,
    so its compiled helpers must stay in that file (the kernel's docstring says so)."""
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    return "numba's cache" in " ".join(doc.split())


@pytest.mark.parametrize("module", sorted(MODULES))
def test_modules_stay_small(module):
    path = MODULES[module]
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_LINES or _kernel_exempt(path), f"{path.relative_to(ROOT)} has {lines} lines (> {MAX_LINES})"


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "web_assets").glob("*.js")))
def test_browser_modules_stay_small(script):
    """The editor's and viewer's modules keep the same limit (STYLE.md applies to the page too)."""
    lines = len((ROOT / "web_assets" / script).read_text().splitlines())
    assert lines <= MAX_LINES, f"web_assets/{script} has {lines} lines (> {MAX_LINES})"
