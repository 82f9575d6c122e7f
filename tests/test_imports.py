"""The core package's import structure: every module of ``fgm_drake/``
imports alone, in a fresh interpreter, without pydrake; and no module of
the core imports, at its top or inside a function, one that imports it back
(no import circle: the kernels, which every stage imports, import no stage;
the warm-up that plans with them is ``fgm_drake/compile_kernels.py``, above
the planner)."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[1] / "fgm_drake"
MODULES = sorted(p.stem for p in CORE.glob("*.py"))


def _module_name(stem: str) -> str:
    return "fgm_drake" if stem == "__init__" else f"fgm_drake.{stem}"


@pytest.mark.parametrize("stem", MODULES)
def test_each_core_module_imports_alone_without_pydrake(stem):
    name = _module_name(stem)
    code = (f"import sys, {name}\n"
            "loaded = sorted(m for m in sys.modules if m.split('.')[0] == 'pydrake')\n"
            "print(loaded)\n"
            "sys.exit(1 if loaded else 0)")
    # The numpy path, so that importing a module compiles no kernel.
    env = {**os.environ, "FGM_DRAKE_KERNELS": "numpy"}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env=env, timeout=120)
    assert result.returncode == 0, f"import {name}:\n{result.stdout}{result.stderr}"


# The installed package's subpackages that are not the core (pyproject.toml).
SUBPACKAGES = {"data", "systems", "models", "scenarios"}


def _imported_core_modules(path: Path) -> set[str]:
    """The core modules (``fgm_drake/*.py`` stems, ``__init__`` for the
    package) that ``path`` imports anywhere in it (module level, functions,
    classes)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from . import x, from .x import y
                base = "fgm_drake" + (f".{base}" if base else "")
            if base != "fgm_drake":
                modules = [base]
            else:
                # from fgm_drake import x: a module, or a name __init__ hands on.
                modules = [f"fgm_drake.{alias.name}"
                           if (CORE / f"{alias.name}.py").exists() or alias.name in SUBPACKAGES
                           else "fgm_drake" for alias in node.names]
        else:
            continue
        for module in modules:
            parts = module.split(".")
            if parts[0] != "fgm_drake":
                continue
            if len(parts) == 1:
                found.add("__init__")
            elif (CORE / f"{parts[1]}.py").exists():
                found.add(parts[1])
            else:
                assert parts[1] in SUBPACKAGES, f"{path.name} imports {module}: unknown"
    found.discard(path.stem)
    return found


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` (module -> modules it imports), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        path.append(module)
        for imported in sorted(graph.get(module, ())):
            if state.get(imported) == 1:
                return path[path.index(imported):] + [imported]
            if imported not in state and (found := visit(imported)):
                return found
        path.pop()
        state[module] = 2
        return None

    for module in sorted(graph):
        if module not in state and (found := visit(module)):
            return found
    return None


def test_the_core_has_no_import_circle():
    graph = {p.stem: _imported_core_modules(p) for p in CORE.glob("*.py")}
    # The graph is read right: the planner's entry point loads the kernels.
    assert {"compile_kernels", "search"} <= graph["planner"]
    assert "search" in graph["compile_kernels"]
    cycle = _cycle(graph)
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_the_cycle_check_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_no_compiled_loop_calls_a_loop_of_another_file():
    # numba's cache notices a change to the file of the function it compiled,
    # not to another file whose functions that one calls: each file of
    # kernels calls only its own, and imports nothing of the core.
    files = sorted(CORE.glob("_*_kernels.py"))
    assert len(files) >= 3
    defined = {path.stem: {node.name for node in ast.parse(path.read_text()).body
                           if isinstance(node, ast.FunctionDef)} for path in files}
    for path in files:
        others = set().union(*(names for stem, names in defined.items() if stem != path.stem))
        called = {node.func.id for node in ast.walk(ast.parse(path.read_text()))
                  if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)}
        assert not called & others, f"{path.name} calls {sorted(called & others)}"
        assert _imported_core_modules(path) == set(), f"{path.name} imports the core"
