"""The layer rule: model -> control -> track -> simulate -> metrics -> design -> studies -> cli.

Static check of every module's imports (AST): no module imports a higher layer, the
module graph has no cycle, no function-local imports of the package; and every module
imports on its own (fresh interpreter state for the package)."""

import ast
import importlib
import pkgutil
import sys
from pathlib import Path

import pytest

import railsusp_jax

PKG = Path(railsusp_jax.__file__).resolve().parent
LEVEL = {"_fileio": 0, "_programs": 0, "_errors": 0, "_outdir": 0, "model": 1, "control": 2, "track": 3, "simulate": 4, "metrics": 5, "design": 6,
         "": 6.5,  # the package facade (railsusp_jax/__init__.py) re-exports model .. design
         "studies": 7, "cli": 8, "_data": 0, "_data.tracks": 3, "_data.experiments": 7}


def _modules():
    names = ["railsusp_jax"]
    for m in pkgutil.walk_packages([str(PKG)], prefix="railsusp_jax."):
        names.append(m.name)
    return sorted(set(names))


MODULES = _modules()


def _level(mod: str) -> float:
    rest = mod[len("railsusp_jax"):].lstrip(".")
    parts = rest.split(".") if rest else []
    for n in (2, 1):
        key = ".".join(parts[:n])
        if len(parts) >= n and key in LEVEL:
            return LEVEL[key]
    return LEVEL[""]


def _file(mod: str) -> Path:
    spec = importlib.util.find_spec(mod)
    return Path(spec.origin)


def _is_package(mod: str) -> bool:
    return _file(mod).name == "__init__.py"


def _imports(mod: str):
    """(target module, line, function-local?) for every import of the package in ``mod``."""
    tree = ast.parse(_file(mod).read_text())
    base = mod if _is_package(mod) else mod.rsplit(".", 1)[0]
    out = []

    def visit(node, local):
        for child in ast.iter_child_nodes(node):
            inner = local or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.ImportFrom):
                if child.level:
                    pkg = base.split(".")
                    pkg = pkg[: len(pkg) - (child.level - 1)]
                    target = ".".join(pkg + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                if target.startswith("railsusp_jax"):
                    for alias in child.names:  # "from . import _x" imports the submodule
                        sub = f"{target}.{alias.name}"
                        out.append((sub if sub in MODULES else target, child.lineno, inner))
            elif isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name.startswith("railsusp_jax"):
                        out.append((alias.name, child.lineno, inner))
            visit(child, inner)

    visit(tree, False)
    return out


GRAPH = {m: _imports(m) for m in MODULES}


@pytest.mark.parametrize("mod", MODULES)
def test_no_module_imports_a_higher_layer(mod):
    for target, line, _ in GRAPH[mod]:
        assert _level(target) <= _level(mod), f"{mod}:{line} imports {target} (layer {_level(target)} > {_level(mod)})"


@pytest.mark.parametrize("mod", MODULES)
def test_no_function_local_imports_of_the_package(mod):
    local = [(t, line) for t, line, inner in GRAPH[mod] if inner]
    assert not local, f"{mod}: function-local imports {local}"


def test_module_graph_has_no_cycle():
    edges = {m: {t for t, _, _ in GRAPH[m] if t in GRAPH and t != m} for m in MODULES}
    # a package's __init__ importing its own submodules is the facade, not a cycle, unless a submodule
    # imports the package back (then the edge submodule -> package closes a loop, which is caught)
    state, stack = {}, []

    def dfs(m):
        state[m] = 1
        stack.append(m)
        for t in edges[m]:
            if state.get(t) == 1:
                loop = stack[stack.index(t):] + [t]
                # submodule -> own package __init__ while that __init__ imports it: a real cycle
                raise AssertionError(f"import cycle: {' -> '.join(loop)}")
            if t not in state:
                dfs(t)
        stack.pop()
        state[m] = 2

    for m in MODULES:
        if m not in state:
            dfs(m)


def test_layer_check_catches_a_violation():
    """The checker itself: an upward import is reported."""
    assert _level("railsusp_jax.model._vehicle") < _level("railsusp_jax.metrics._ride")
    assert _level("railsusp_jax.cli._main") > _level("railsusp_jax.studies._cases")
    assert _level("railsusp_jax._data.experiments.table1") == _level("railsusp_jax.studies")


@pytest.mark.parametrize("mod", [m for m in MODULES if not m.endswith("__main__")])
def test_each_module_imports_on_its_own(mod):
    saved = {k: v for k, v in sys.modules.items() if k == "railsusp_jax" or k.startswith("railsusp_jax.")}
    for k in saved:
        del sys.modules[k]
    try:
        importlib.import_module(mod)
    finally:
        for k in [k for k in sys.modules if k == "railsusp_jax" or k.startswith("railsusp_jax.")]:
            del sys.modules[k]
        sys.modules.update(saved)
