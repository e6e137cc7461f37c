"""The API reference and the size of the public API: docs/api.md is what tests/_api_reference.py renders
from the docstrings, every public name of every subpackage documents itself, and the subpackages
export at most :data:`MAX_NAMES` names in all."""

import importlib
from pathlib import Path

import pytest

from tests._api_reference import PACKAGE, SUBPACKAGES, Unresolved, is_constant, own_doc, public_names, render

API_MD = Path(__file__).resolve().parents[1] / "docs" / "api.md"
MAX_NAMES = 100  #: names across the subpackages' __all__ (one per subpackage that exports it; the top level not counted)


def test_docs_api_md_is_current():
    assert API_MD.is_file(), f"{API_MD} is missing: regenerate with `python -m tests._api_reference > docs/api.md`"
    assert API_MD.read_text(encoding="utf-8") == render(), (
        "docs/api.md is out of date: regenerate with `python -m tests._api_reference > docs/api.md`")


@pytest.mark.parametrize("sub", SUBPACKAGES)
def test_every_public_name_has_its_own_docstring(sub):
    module = f"{PACKAGE}.{sub}"
    importlib.import_module(module)
    bad = []
    for name, obj in public_names(module):
        if isinstance(obj, Unresolved):
            bad.append(f"{name} (does not resolve: {obj.error})")
        elif not is_constant(obj) and not own_doc(obj).strip():
            bad.append(name)
    assert not bad, f"{module}: {len(bad)} public names without a docstring of their own: {', '.join(bad)}"


def test_the_subpackages_export_at_most_max_names():
    counts = {sub: len(importlib.import_module(f"{PACKAGE}.{sub}").__all__) for sub in SUBPACKAGES}
    total = sum(counts.values())
    assert total <= MAX_NAMES, (f"the subpackages export {total} names (at most {MAX_NAMES}): "
                                + ", ".join(f"{s} {n}" for s, n in counts.items()))
