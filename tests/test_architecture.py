"""The layout's rules that the import-linter layers contract cannot see (docs/README.md).

Sources of truth: grimp's import graph of the package (every import, inside functions too,
``TYPE_CHECKING`` blocks excluded, as lint-imports reads them) and the syntax tree of every
module. The layers contract itself runs in CI (``lint-imports``, pyproject.toml).
"""

from __future__ import annotations

import ast
from pathlib import Path

import grimp

PACKAGE = Path(__file__).resolve().parent.parent / "safetykit"
#: The one import of our own code inside a function: the command line's door to its work,
#: so that ``safetykit --help`` loads no numeric stack (safetykit/cli/commands.py).
DEFERRED_ALLOWED = {("safetykit/cli/commands.py", "safetykit.cli")}


def _modules() -> list[tuple[str, ast.Module]]:
    return [
        (str(path.relative_to(PACKAGE.parent)), ast.parse(path.read_text(encoding="utf-8")))
        for path in sorted(PACKAGE.rglob("*.py"))
    ]


def _own(node: ast.Import | ast.ImportFrom) -> list[str]:
    """The modules of safetykit an import statement names."""
    if isinstance(node, ast.ImportFrom):
        return [node.module or ""] if node.level == 0 else ["safetykit (relative)"]
    return [alias.name for alias in node.names]


def _imports_in_functions(tree: ast.Module):
    for func in ast.walk(tree):
        if isinstance(func, ast.FunctionDef | ast.AsyncFunctionDef):
            for node in ast.walk(func):
                if isinstance(node, ast.Import | ast.ImportFrom):
                    yield node


def _cycles(graph: grimp.ImportGraph) -> list[set[str]]:
    """Strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[set[str]] = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        for target in graph.find_modules_directly_imported_by(module):
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in on_stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == module:
                    break
            if len(component) > 1:
                found.append(component)

    for module in sorted(graph.modules):
        if module not in index:
            visit(module)
    return found


def test_no_import_cycle_anywhere_in_the_package():
    graph = grimp.build_graph("safetykit", exclude_type_checking_imports=True)
    # The graph is the package's: the pipeline imports the simulator, the CLI its work.
    assert "safetykit.sim" in graph.find_modules_directly_imported_by("safetykit.pipeline")
    assert "safetykit.cli.actions" in graph.find_modules_directly_imported_by(
        "safetykit.cli.commands"
    )
    assert _cycles(graph) == []


def test_our_own_modules_are_imported_at_the_top_but_for_the_cli_door():
    deferred = {
        (path, name)
        for path, tree in _modules()
        for node in _imports_in_functions(tree)
        for name in _own(node)
        if name.startswith("safetykit")
    }
    assert deferred == DEFERRED_ALLOWED


def test_no_private_name_is_imported_across_modules():
    private = [
        f"{path}:{node.lineno}: {alias.name}"
        for path, tree in _modules()
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("safetykit")
        for alias in node.names
        if alias.name.startswith("_") and not alias.name.startswith("__")
    ]
    assert private == []
