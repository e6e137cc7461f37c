"""Rules of the design-layer redesign, checked on the source (each can fail)."""

import ast
import importlib
import pathlib
import re

import pytest

import railsusp_jax as rs

PKG = pathlib.Path(rs.__file__).resolve().parent
#: names of strategies that were compared as strings (PSD, engine names and spec strings are data)
STRATEGY_NAMES = {"ideal", "eq17", "electromechanical", "passive", "lqr", "switching", "guarded", "SLSQP",
                  "trust-constr", "auglag", "the passive vehicle"}


def _modules(skip_cli=True):
    for f in sorted(PKG.rglob("*.py")):
        if skip_cli and "cli" in f.relative_to(PKG).parts:
            continue
        yield f, ast.parse(f.read_text())


def _strings(node):
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return [node.value]
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return [s for e in node.elts for s in _strings(e)]
    return []


def test_no_strategy_string_compared_below_the_cli():
    bad = []
    for f, tree in _modules():
        for n in ast.walk(tree):
            if isinstance(n, ast.Compare):
                vals = _strings(n.left) + [s for c in n.comparators for s in _strings(c)]
                if any(v in STRATEGY_NAMES for v in vals):
                    bad.append(f"{f.relative_to(PKG)}:{n.lineno}")
    assert not bad, f"strategy names compared as strings: {bad}"


def test_the_rule_sees_a_comparison():
    tree = ast.parse('if controller == "passive":\n    pass\nif a in ("ideal", "eq17"):\n    pass')
    hits = [n for n in ast.walk(tree) if isinstance(n, ast.Compare)
            and any(v in STRATEGY_NAMES for v in _strings(n.left) + [s for c in n.comparators for s in _strings(c)])]
    assert len(hits) == 2


@pytest.mark.parametrize("layer", ["design", "studies"])
def test_no_function_over_80_lines(layer):
    long = []
    for f in sorted((PKG / layer).glob("*.py")):
        for n in ast.walk(ast.parse(f.read_text())):
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno + 1 > 80:
                long.append(f"{f.name}:{n.name} ({n.end_lineno - n.lineno + 1} lines)")
    assert not long, long


OPTION = re.compile(r"(?<![\w-])--[a-z][a-z-]+")


def _raised_text(node) -> str:
    parts = []
    for n in ast.walk(node):
        if isinstance(n, ast.Constant) and isinstance(n.value, str):
            parts.append(n.value)
    return " ".join(parts)


def test_no_library_error_names_a_cli_option():
    bad = []
    for f, tree in _modules():
        for n in ast.walk(tree):
            if isinstance(n, ast.Raise) and n.exc is not None and OPTION.search(_raised_text(n.exc)):
                bad.append(f"{f.relative_to(PKG)}:{n.lineno}: {OPTION.search(_raised_text(n.exc)).group(0)}")
    assert not bad, f"library errors naming CLI options: {bad}"


def test_optimize_is_the_one_entry_point():
    names = set(rs.__all__)
    assert "optimize" in names
    old = {"continuation_map", "solve", "solve_al", "solve_al_stepwise", "problem_solver", "design_map",
           "optimize_guarded", "pareto_front", "OptimizeResult", "ContinuationMap"}
    assert not names & old
    design = importlib.import_module("railsusp_jax.design")
    assert not set(design.__all__) & old
    callables = [n for n in design.__all__ if callable(getattr(design, n)) and not isinstance(getattr(design, n), type)]
    assert callables == ["optimize"], callables


LEFTOVERS = {"railsusp_jax.design": ["Problem", "CompiledProblem"],
             "railsusp_jax.simulate": ["SimResult", "stream_metrics", "ride_from_sums"],
             "railsusp_jax.model": ["passive_system"],
             "railsusp_jax.control": ["closed_loop_system", "K_P_RHO", "design_gain", "design_gain_checked",
                                      "lqr_gain", "care_jvp"],
             "railsusp_jax.studies": ["legacy_stand_in"]}


@pytest.mark.parametrize("module", sorted(LEFTOVERS))
def test_leftovers_are_gone(module):
    mod = importlib.import_module(module)
    left = [n for n in LEFTOVERS[module] if hasattr(mod, n)]
    assert not left
    assert not (PKG / "simulate" / "_streaming.py").exists()


def test_unstable_system_error_is_numerical_only():
    assert issubclass(rs.UnstableSystemError, rs.NumericalError)
    assert not issubclass(rs.UnstableSystemError, ValueError)


def test_version_matches_the_package_metadata():
    import tomllib

    meta = tomllib.loads((PKG.parent / "pyproject.toml").read_text()) if (PKG.parent / "pyproject.toml").exists() \
        else None
    if meta is None:
        from importlib.metadata import version

        assert version("railsusp_jax") == rs.__version__
    else:
        assert meta["project"]["version"] == rs.__version__
