"""The package's shape: no import cycle (module-level or inside a function), no module over
500 lines without a reason in its docstring."""

import ast
import functools
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import tdbs

PACKAGE = Path(tdbs.__file__).parent
MAX_LINES = 500


@functools.cache
def _tree(path: Path) -> ast.AST:
    """The parsed module (once for every test here)."""
    return ast.parse(path.read_text(encoding="utf-8"))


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
    for node in ast.walk(_tree(path)):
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


@functools.cache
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


# --- one home for replacing writes (#29 item 1, #30) --------------------------------------

#: calls that rename or remove files or folders wholesale
_REPLACING = {("os", "replace"), ("os", "rename"), ("os", "renames"), ("os", "rmdir"),
              ("os", "removedirs"), ("shutil", "rmtree"), ("shutil", "move")}
#: modules that may, and why: none of them touches an output folder
_MAY_REPLACE = {
    "tdbs.atomic": "the home of atomic writes and folder swaps",
    "tdbs.kernel.build": "installs the built module into tdbs's own cache",
    "tdbs.kernel.check": "the probe's verdict, in tdbs's own cache",
    "tdbs.model.urdf": "the URDF check's cache, in tdbs's own cache",
    "tdbs.bundle": "a study's inputs unpacked into a worker's cache, in tdbs's own cache",
}


#: objects whose ``.replace(x)`` returns a copy, not a path's rename (Drives.replace(list))
_VALUE_OBJECTS = {"drives"}


def _receiver(f: ast.Attribute) -> str:
    value = f.value
    return value.attr if isinstance(value, ast.Attribute) else getattr(value, "id", "")


def _replacing_calls(source: str) -> list[str]:
    """The replacing calls in ``source``: ``os.replace``/``shutil.rmtree``... (also imported
    by name: ``from shutil import rmtree``), and a path's own ``.rename(x)``, ``.rmdir()``
    and ``.replace(x)`` (one positional argument, no keyword: not ``str.replace(a, b)`` nor
    a frozen object's ``.replace(key=...)``)."""
    tree = ast.parse(source)
    by_name = {a.asname or a.name: (node.module, a.name) for node in ast.walk(tree)
               if isinstance(node, ast.ImportFrom) for a in node.names}
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) \
                and (f.value.id, f.attr) in _REPLACING:
            found.append(f"{f.value.id}.{f.attr} (line {node.lineno})")
        elif isinstance(f, ast.Name) and by_name.get(f.id) in _REPLACING:
            found.append(f"{f.id} (line {node.lineno})")
        elif isinstance(f, ast.Attribute) and not node.keywords and (
                (f.attr in ("rename", "replace") and len(node.args) == 1
                 and _receiver(f) not in _VALUE_OBJECTS)
                or (f.attr == "rmdir" and not node.args)):
            found.append(f".{f.attr}() (line {node.lineno})")
    return found


def test_the_replacing_call_finder_finds_each_form():
    source = ("import os, shutil\nfrom shutil import rmtree as rm\n"
              "def f(out, old):\n    os.replace(old, out)\n    shutil.rmtree(out)\n"
              "    rm(out)\n    out.rename(old)\n    old.replace(out)\n    out.rmdir()\n"
              "    'a'.replace('a', 'b')\n    s = summary.replace(run_id=1)\n")
    assert len(_replacing_calls(source)) == 6, _replacing_calls(source)


def test_no_module_but_atomic_renames_or_removes_folders_by_itself():
    """A folder swap or removal outside tdbs/atomic.py is the bug of #29 item 1 coming back
    (identify's own lock-less swap deleted what it did not write): use
    tdbs.atomic.replace_files / atomic_write."""
    offenders = {name: calls for name, path in _modules().items()
                 if name not in _MAY_REPLACE
                 and (calls := _replacing_calls(path.read_text(encoding="utf-8")))}
    assert not offenders, offenders
    for name in _MAY_REPLACE:                  # each exception still needs its exception
        assert _replacing_calls(_modules()[name].read_text(encoding="utf-8")), name


#: names whose home is not the module that re-exports them (kept importable for users)
_HOMES = {"atomic_write": "tdbs.atomic", "atomic_write_bytes": "tdbs.atomic",
          "atomic_write_text": "tdbs.atomic", "output_file": "tdbs.run_folder",
          "RUN_MARKERS": "tdbs.run_folder"}


def test_atomic_writes_and_output_checks_are_imported_from_their_home():
    modules = _modules()
    wrong = []
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom) or name == "tdbs.results":
                continue
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            wrong += [f"{name}: {a.name} from {base}" for a in node.names
                      if a.name in _HOMES and base != _HOMES[a.name]]
    assert not wrong, wrong


# --- one reader path for run and case folders (#29, round 5) -------------------------------

#: the files of a run folder, as a reader names them
_RUN_FILE_NAMES = {"result.npz", "summary.json", "config.yaml", "checkpoint.json",
                   "manifest.json"}
#: their names in tdbs (tdbs.run_folder, tdbs.results)
_RUN_FILE_CONSTANTS = {"MANIFEST", "CHECKPOINT", "CONFIG"}
#: modules that may join them to a folder by themselves: the home of the reader path (its
#: lock, manifest and output checks look at the folder itself) and the run's writer
_MAY_JOIN_RUN_FILES = {"tdbs.run_folder", "tdbs.results"}


def _run_file_joins(source: str) -> list[str]:
    """``folder / "result.npz"`` (a run file's name joined to a path) in a function that does
    not ask :func:`tdbs.run_folder.run_files` where the run is read: a reader that would read
    a half-replaced folder in place of the earlier run kept whole."""
    found = []
    for function in ast.walk(ast.parse(source)):
        if not isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        asks = any(isinstance(n, ast.Call) and getattr(n.func, "id", getattr(
            n.func, "attr", None)) == "run_files" for n in ast.walk(function))
        for node in ast.walk(function):
            if not (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div)) or asks:
                continue
            right = node.right
            name = (right.value if isinstance(right, ast.Constant) else
                    getattr(right, "id", getattr(right, "attr", None)))
            if name in _RUN_FILE_NAMES or name in _RUN_FILE_CONSTANTS:
                found.append(f"{function.name}: {name} (line {node.lineno})")
    return sorted(set(found))


def test_the_run_file_join_finder_finds_a_reader_that_does_not_ask():
    source = ("def reads(case):\n    return np.load(case / 'result.npz')\n"
              "def asks(case):\n    return np.load(run_files(case) / 'result.npz')\n"
              "def other(case):\n    return case / 'report.html'\n"
              "def named(case):\n    return case / rf.MANIFEST\n")
    assert _run_file_joins(source) == ["named: MANIFEST (line 8)", "reads: result.npz (line 2)"]


def test_every_reader_of_a_run_folder_asks_run_files_where_it_is():
    """A reader that joins ``result.npz`` (or another run file) to a case folder by itself
    reads a mix of two runs after a killed replacement (tdbs/atomic.py keeps the earlier run
    whole in .tdbs-previous/): ask tdbs.run_folder.run_files."""
    offenders = {name: joins for name, path in _modules().items()
                 if name not in _MAY_JOIN_RUN_FILES
                 and (joins := _run_file_joins(path.read_text(encoding="utf-8")))}
    assert not offenders, offenders


# --- private names stay in their package; exit codes come from errors.py (#30) ------------
def _private_imports(name: str, tree: ast.AST, modules) -> list[str]:
    """The private names (``_x``, or any name of a private module) module ``name`` imports
    from a package it is not inside: ``tdbs.realtime.loop`` may not import
    ``tdbs.sim.simulate._what_ran``; ``tdbs.sim.simulate`` may import ``tdbs._arguments``
    (tdbs.sim is inside tdbs), and ``tdbs.commands.hil`` ``tdbs.commands.options._argument``."""
    path = modules.get(name)
    package = name if path is not None and path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            pairs = [(base, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            pairs = [(a.name.rpartition(".")[0], a.name.rpartition(".")[2]) for a in node.names]
        else:
            continue
        for base, item in pairs:
            if not base.startswith("tdbs"):
                continue
            target = f"{base}.{item}"
            owner_module = target if target in modules else base
            owner_path = modules.get(owner_module)
            # the package a private name belongs to: a module's package, or the package itself
            owner = (owner_module if owner_path is not None and owner_path.name == "__init__.py"
                     else owner_module.rpartition(".")[0])
            segments = target.split(".")[1:]
            if not any(s.startswith("_") and not s.startswith("__") for s in segments):
                continue
            if not (package == owner or package.startswith(owner + ".")):
                found.append(f"{name}: {target}")
    return found


def test_the_private_import_finder_finds_one_across_packages():
    modules = _modules()
    across = ast.parse("from ..sim.simulate import _what_ran\n")
    assert _private_imports("tdbs.realtime.loop", across, modules) == [
        "tdbs.realtime.loop: tdbs.sim.simulate._what_ran"]
    assert _private_imports("tdbs.realtime.loop", ast.parse("import tdbs.sim._x\n"), modules)
    inside = ast.parse("from .. import _arguments as a\nfrom .options import _argument\n"
                       "from .._yaml import load\n")
    assert _private_imports("tdbs.commands.serve_plant", inside, modules) == []


def test_no_private_name_is_imported_across_packages():
    modules = _modules()
    found = [hit for name, path in modules.items()
             for hit in _private_imports(name, _tree(path), modules)]
    assert not found, ("private names imported from another package (make them public, "
                       "or move the code beside them): " + "; ".join(found))


def _exit_literals(path: Path, tree: ast.AST) -> list[str]:
    """Exit codes written as numbers: ``sys.exit(2)``, ``SystemExit(1)``, ``os._exit(0)``
    anywhere; in the command line (cli.py, __main__.py, commands/) a number returned."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            called = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            if (called in ("exit", "_exit", "SystemExit") and node.args
                    and isinstance(node.args[0], ast.Constant)
                    and type(node.args[0].value) is int):
                found.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
    if "commands" in path.parts or path.name in ("cli.py", "__main__.py"):
        for node in ast.walk(tree):
            if (isinstance(node, ast.Return) and isinstance(node.value, ast.Constant)
                    and type(node.value.value) is int):
                found.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
            if isinstance(node, ast.Dict) and any(
                    isinstance(v, ast.Constant) and type(v.value) is int and v.value > 1
                    for v in node.values) and any(
                    isinstance(k, ast.Constant) and k.value in ("ok", "diverged", "singular")
                    for k in node.keys):
                found.append(f"{path.name}:{node.lineno}: a table of exit codes")
    return found


def test_the_exit_code_finder_finds_literals():
    commands, parse = PACKAGE / "commands" / "toy.py", ast.parse
    assert _exit_literals(commands, parse("def run(args):\n    return 1\n"))
    assert _exit_literals(PACKAGE / "x.py", parse("import sys\nsys.exit(2)\n"))
    assert _exit_literals(commands, parse("_S = {'ok': 0, 'diverged': 11}\n"))
    assert not _exit_literals(commands, parse("from ..errors import EXIT_OK\n"
                                              "def run(args):\n    return EXIT_OK\n"))
    assert not _exit_literals(PACKAGE / "x.py", parse("def f():\n    return 1\n"))


def test_no_exit_code_is_written_outside_errors_py():
    found = [hit for path in sorted(PACKAGE.rglob("*.py")) if path.name != "errors.py"
             for hit in _exit_literals(path, _tree(path))]
    assert not found, ("exit codes written as numbers (take them from tdbs.errors: "
                       "EXIT_OK, status_exit, an error's exit_code): " + "; ".join(found))


def test_the_real_time_package_keeps_the_wire_not_the_application():
    # tdbs/realtime/ holds the wire, the I/O interface, its adapters and the loop; the
    # application (a config's run into a run folder, a config's plant) is tdbs/hil.py
    graph = _graph()
    application = {"tdbs.experiment", "tdbs.run_folder", "tdbs.plots", "tdbs.hil"}
    for name, targets in graph.items():
        if name.startswith("tdbs.realtime"):
            assert not targets & application, (name, sorted(targets & application))
    assert "tdbs.experiment" in graph["tdbs.hil"]


# --- a study's file and case names have one home: tdbs/study_files.py ----------------------
#: what a second writer of a study's names would spell: the journal, the case-folder patterns
_STUDY_NAMES = ("cases.jsonl", "sample_{", "trial_{", "sample_%", "trial_%")
_STUDY_HOME = "tdbs.study_files"


def _docstrings(tree) -> set[int]:
    """ids of the docstring nodes of ``tree`` (prose may name a file; code may not)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value,
                                                                     ast.Constant):
                out.add(id(body[0].value))
    return out


def _study_names_spelled(source: str) -> list[str]:
    """The string literals of ``source`` (f-strings as their text with ``{`` for each
    formatted value) that spell a study's file or case-folder name."""
    tree = ast.parse(source)
    skip = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            text = "".join(v.value if isinstance(v, ast.Constant) else "{"
                           for v in node.values)
            for v in node.values:
                skip.add(id(v))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and id(node) not in skip:
            text = node.value
        else:
            continue
        found += [name for name in _STUDY_NAMES if name in text]
    return found


def test_the_study_name_check_finds_a_second_writer():
    assert _study_names_spelled('path = out / "cases.jsonl"') == ["cases.jsonl"]
    assert _study_names_spelled('name = f"sample_{i:05d}"') == ["sample_{"]
    assert _study_names_spelled('name = "trial_{:05d}".format(i)') == ["trial_{"]
    assert _study_names_spelled('"""Rows go to ``cases.jsonl``."""\nfrom x import JOURNAL') \
        == []


def test_only_study_files_spells_the_study_names():
    spelled = {name: found for name, path in _modules().items() if name != _STUDY_HOME
               for found in [_study_names_spelled(path.read_text(encoding="utf-8"))] if found}
    assert not spelled, (f"{spelled}: import the names from {_STUDY_HOME} (JOURNAL, "
                         "sample_name, trial_name) instead of spelling them")
    home = _study_names_spelled(_modules()[_STUDY_HOME].read_text(encoding="utf-8"))
    assert set(home) >= {"cases.jsonl", "sample_{", "trial_{"}


MAX_FUNCTION_LINES = 100


def _long_functions(source: str) -> list[tuple[str, int]]:
    """(name, lines) of each function over MAX_FUNCTION_LINES lines whose docstring does not
    say why ("over 100 lines" and the reason)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            lines = node.end_lineno - node.lineno + 1
            if lines > MAX_FUNCTION_LINES and "over 100 lines" not in (
                    ast.get_docstring(node) or ""):
                found.append((node.name, lines))
    return found


def test_the_long_function_finder_finds_one_and_its_stated_reason():
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    assert _long_functions(f"def f():\n{body}\n") == [("f", MAX_FUNCTION_LINES + 1)]
    assert _long_functions(f'def f():\n    """One frame, over 100 lines: speed."""\n{body}\n') \
        == []
    assert _long_functions(f"def f():\n{body[:-20]}\n") == []


def test_no_function_over_100_lines_without_a_reason_in_its_docstring():
    long = {f"{path.relative_to(PACKAGE.parent)}:{name}": lines
            for path in _modules().values()
            for name, lines in _long_functions(path.read_text(encoding="utf-8"))}
    assert not long, (f"{long}: split each at its natural seams, or say in its docstring why "
                      "it is one function over 100 lines")


# --- tdbs never changes the user's matplotlib backend ---------------------------------------
def test_no_module_draws_through_pyplot_or_sets_the_backend():
    # the class: identify's fit.png and hil's timing plot called matplotlib.use("Agg") and
    # drew through pyplot, changing a notebook's inline backend; every figure is
    # tdbs.plots.figure's (its own Agg canvas)
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(_tree(path)):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [f"{node.module}.{a.name}" for a in node.names]
                     if isinstance(node, ast.ImportFrom) and node.module else [])
            found += [f"{path.relative_to(PACKAGE)}:{node.lineno} imports {n}" for n in names
                      if n.startswith("matplotlib.pyplot")]
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "use"
                    and isinstance(node.func.value, ast.Name)
                    and node.func.value.id == "matplotlib"):
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno} calls matplotlib.use")
    assert not found, "draw with tdbs.plots.figure instead: " + "; ".join(found)
