"""The package's shape: no import cycle (module-level or inside a function), no module over
500 lines without a reason in its docstring."""

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import tdbs

PACKAGE = Path(tdbs.__file__).parent
MAX_LINES = 500


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, modules) -> set[str]:
    """The tdbs modules ``name`` imports, at any depth of its code (functions included)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for target in targets:
            while target and target not in modules:   # a name inside a module: the module
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def _graph():
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}
    # importing a.b.c runs a/__init__ and a/b/__init__ first: an edge from a module to its
    # packages is not a cycle a user meets, so the graph leaves it out
    return {name: {t for t in targets if not name.startswith(t + ".")}
            for name, targets in graph.items()}


def _cycle(graph) -> list[str] | None:
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_import_graph_sees_imports_inside_functions():
    # tdbs.cli imports the command registry inside _parser and main only
    assert "tdbs.commands" in _graph()["tdbs.cli"]
    assert "tdbs.experiment" in _graph()["tdbs.commands.run"]


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle_through_any_import_even_inside_a_function():
    cycle = _cycle(_graph())
    assert cycle is None, " -> ".join(cycle)


@pytest.mark.slow  # about 17 s, an interpreter per module (the static graph runs by default)
def test_every_module_imports_first_in_a_fresh_interpreter():
    # the leaves of the import graph first would hide a cycle; each module alone cannot
    names = [n for n in _modules() if n != "tdbs.__main__"]   # that one runs the command
    code = ("import importlib, sys\n"
            "for name in sys.argv[1:]:\n"
            "    for m in [m for m in sys.modules if m == 'tdbs' or m.startswith('tdbs.')]:\n"
            "        del sys.modules[m]\n"
            "    importlib.import_module(name)\n")
    done = subprocess.run([sys.executable, "-c", code, *names], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.parametrize("name", sorted(_modules()))
def test_no_module_over_500_lines_without_a_reason_in_its_docstring(name):
    path = _modules()[name]
    text = path.read_text(encoding="utf-8")
    lines = len(text.splitlines())
    if lines <= MAX_LINES:
        return
    doc = ast.get_docstring(ast.parse(text)) or ""
    assert "over 500 lines" in doc, (f"{path.relative_to(PACKAGE.parent)} has {lines} lines: "
                                     "split it, or say in its docstring why it is one module "
                                     "over 500 lines")


def test_each_module_is_importable_by_its_name():
    for name in ("tdbs.commands.run", "tdbs.model.describe", "tdbs.project", "tdbs.progress"):
        assert importlib.import_module(name).__name__ == name
