"""The Markdown API reference (docs/api.md), built from the docstrings of the public names.

One section for the package's top level (``railsusp_jax.__all__``) and one per subpackage
(:data:`SUBPACKAGES`, each its ``__all__``, in ``__all__`` order); one entry per name: its
signature (functions: ``inspect.signature``; classes: their ``__init__``'s; equinox Modules:
their dataclass fields with annotations and defaults; constants: their value) and its own
docstring (the first paragraph in full, plus the ``Arguments:`` and ``Returns:`` sections
where it has them). The output is deterministic: default values are rendered with ``repr``,
a repr holding a memory address (`` at 0x``) as ``...``. tests/test_api_reference.py checks
that docs/api.md is up to date; regenerate it with

    python -m tests._api_reference > docs/api.md
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
import sys
import textwrap

import equinox as eqx
import numpy as np

PACKAGE = "railsusp_jax"
SUBPACKAGES = ("model", "control", "track", "simulate", "metrics", "design", "studies")
SECTIONS = ("Arguments", "Returns")  #: the docstring sections an entry carries besides the first paragraph
_MAX_REPR = 100  #: longer reprs (of defaults and constants) are cut to this many characters
_ADDRESS = re.compile(r"<[^<>]* at 0x[0-9a-fA-F]+>")


# --- what a name is -------------------------------------------------------------------------------------------


def is_constant(obj) -> bool:
    """A plain value (no class, function, module or other callable; typing aliases count as values)."""
    if isinstance(obj, type) or inspect.ismodule(obj):
        return False
    return not callable(obj) or type(obj).__module__ in ("typing", "types")


def _auto_class_doc(cls, doc: str) -> bool:
    """The docstring dataclasses / namedtuple write for a class that has none: ``Name(fields...)``."""
    return re.fullmatch(rf"{re.escape(cls.__name__)}\(.*\)", doc.strip(), re.S) is not None


def own_doc(obj) -> str:
    """The docstring the object itself carries ('' where it has none or only inherits one: from its
    class, from a base class, or the ``Name(fields)`` line dataclasses make up; '' for constants)."""
    if isinstance(obj, type):
        doc = obj.__dict__.get("__doc__")
        if not isinstance(doc, str) or _auto_class_doc(obj, doc):
            return ""
    elif inspect.ismodule(obj) or inspect.isfunction(obj) or inspect.ismethod(obj):
        doc = obj.__doc__
    else:
        doc = getattr(obj, "__doc__", None)
        if is_constant(obj) or doc == type(obj).__doc__:  # a value's __doc__ is its type's
            return ""
    return inspect.cleandoc(doc) if isinstance(doc, str) else ""


# --- rendering pieces -----------------------------------------------------------------------------------------


def render_value(value) -> str:
    """``repr`` of a default or a constant, on one line, cut to a readable length, no memory addresses."""
    if isinstance(value, np.generic):
        value = value.item()  # the same text whatever numpy's scalar repr
    if isinstance(value, (set, frozenset)):  # in a fixed order whatever the hash seed
        items = ", ".join(sorted(render_value(v) for v in value))
        text = f"{type(value).__name__}({{{items}}})" if items else f"{type(value).__name__}()"
    else:
        text = " ".join(repr(value).split())
    if " at 0x" in text:
        return "..."
    return text if len(text) <= _MAX_REPR else text[:_MAX_REPR - 3] + "..."


def _annotation(ann) -> str:
    return ann if isinstance(ann, str) else inspect.formatannotation(ann)


class _Shown:
    """A stand-in default or annotation whose repr is the rendered text (so ``str(Signature)`` prints it)."""

    def __init__(self, text):
        self.text = text

    def __repr__(self):
        return self.text


def render_signature(obj) -> str:
    """``(a, b=1, *, c: int = 2) -> R`` with the defaults rendered by :func:`render_value`; ``(...)`` where
    Python cannot tell the signature."""
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return "(...)"
    params = []
    for p in sig.parameters.values():
        if p.default is not p.empty:
            p = p.replace(default=_Shown(render_value(p.default)))
        if p.annotation is not p.empty:
            p = p.replace(annotation=_Shown(_annotation(p.annotation)))
        params.append(p)
    ret = sig.return_annotation
    ret = ret if ret is sig.empty else _Shown(_annotation(ret))
    return str(sig.replace(parameters=params, return_annotation=ret))


def _base_name(base) -> str:
    if base is eqx.Module:
        return "eqx.Module"
    if base.__module__ in ("builtins",) or base.__module__.startswith(PACKAGE):
        return base.__qualname__
    return f"{base.__module__}.{base.__qualname__}"


def render_code(name: str, obj) -> str:
    """The code line(s) of an entry: ``def``, ``class`` (with fields or ``__init__``), module or value."""
    if inspect.ismodule(obj):
        return f"module {obj.__name__}"
    if isinstance(obj, type):
        bases = [_base_name(b) for b in obj.__bases__ if b is not object]
        head = f"class {name}({', '.join(bases)}):" if bases else f"class {name}:"
        if issubclass(obj, eqx.Module):
            lines = []
            for f in dataclasses.fields(obj):
                line = f"    {f.name}: {_annotation(f.type)}"
                if f.default is not dataclasses.MISSING:
                    line += f" = {render_value(f.default)}"
                elif f.default_factory is not dataclasses.MISSING:
                    line += " = <factory>"
                lines.append(line)
            return "\n".join([head] + (lines or ["    pass"]))
        sig = render_signature(obj)
        init = "(self, *args, **kwargs)" if sig == "(...)" else "(self" + (", " if sig[1:2] != ")" else "") + sig[1:]
        return f"{head}\n    def __init__{init}"
    if is_constant(obj):
        return f"{name} = {render_value(obj)}"
    return f"def {name}{render_signature(obj)}"


def doc_parts(doc: str) -> tuple[str, dict[str, str]]:
    """The first paragraph of a cleaned docstring and its :data:`SECTIONS` (each its lines, dedented)."""
    lines = doc.splitlines()
    first = []
    for line in lines:
        if not line.strip() or re.fullmatch(rf"({'|'.join(SECTIONS)}):\s*", line.strip()):
            break
        first.append(line.strip())
    sections = {}
    for i, line in enumerate(lines):
        m = re.fullmatch(rf"({'|'.join(SECTIONS)}):\s*", line)  # a header at the docstring's own indentation
        if not m:
            continue
        body = []
        for nxt in lines[i + 1:]:
            if nxt.strip() and not nxt[:1].isspace():
                break  # the next unindented line ends the section
            body.append(nxt)
        while body and not body[-1].strip():
            body.pop()
        sections[m.group(1)] = textwrap.dedent("\n".join(body))
    return " ".join(first), sections


def _section_markdown(title: str, body: str) -> str:
    """``Arguments:`` as a list of ``name: text`` items (continuation lines joined), ``Returns:`` as text."""
    items: list[str] = []
    for line in body.splitlines():
        if not line.strip():
            continue
        if line[:1].isspace() and items:
            items[-1] += " " + line.strip()
        else:
            items.append(line.strip())
    if title == "Arguments":
        out = []
        for item in items:
            m = re.match(r"([\w*]+)(\s*\([^)]*\))?:\s*(.*)", item)
            out.append(f"- `{m.group(1)}`{m.group(2) or ''}: {m.group(3)}" if m else f"- {item}")
        return f"**{title}:**\n\n" + "\n".join(out)
    return f"**{title}:** " + " ".join(items)


def render_entry(name: str, obj) -> str:
    """One name: a heading, the code block, where it is defined and its docstring."""
    parts = [f"### `{name}`", "```python\n" + render_code(name, obj) + "\n```"]
    module = getattr(obj, "__module__", None) if not is_constant(obj) else None
    if isinstance(module, str) and module.startswith(PACKAGE) and not inspect.ismodule(obj):
        parts.append(f"Defined in `{module}`.")
    doc = own_doc(obj)
    if doc:
        first, sections = doc_parts(doc)
        if first:
            parts.append(first)
        parts += [_section_markdown(title, sections[title]) for title in SECTIONS if title in sections]
    elif not is_constant(obj):
        parts.append("*(no docstring)*")
    return "\n\n".join(parts)


# --- the reference --------------------------------------------------------------------------------------------


def _error(exc: BaseException) -> str:
    """An exception as deterministic text (no file paths)."""
    return f"{type(exc).__name__}: {re.sub(r' [(]/[^)]*[)]', '', str(exc))}"


@dataclasses.dataclass(frozen=True)
class Unresolved:
    """An ``__all__`` name that ``getattr`` cannot give (the exception it raised)."""

    error: str


def public_names(module: str) -> list[tuple[str, object]]:
    """``(name, object)`` for each name of ``module.__all__`` in order (an :class:`Unresolved` where the
    name does not resolve)."""
    mod = importlib.import_module(module)
    out = []
    for name in mod.__all__:
        try:
            out.append((name, getattr(mod, name)))
        except Exception as exc:  # an export that does not resolve is reported, not fatal
            out.append((name, Unresolved(_error(exc))))
    return out


def render_section(module: str) -> str:
    """The section of one module: its docstring's first paragraph and an entry per ``__all__`` name."""
    parts = [f"## `{module}`"]
    try:
        mod = importlib.import_module(module)
        names = public_names(module)
    except Exception as exc:
        return "\n\n".join(parts + [f"*(import failed: {_error(exc)})*"])
    first, _ = doc_parts(own_doc(mod))
    if first:
        parts.append(first)
    parts.append(f"{len(names)} names.")
    for name, obj in names:
        if isinstance(obj, Unresolved):
            parts.append(f"### `{name}`\n\n*(does not resolve: {obj.error})*")
        else:
            parts.append(render_entry(name, obj))
    return "\n\n".join(parts)


def render() -> str:
    """The whole reference (docs/api.md), ending in one newline."""
    head = ("# API reference\n\n"
            "Generated from the docstrings by `python -m tests._api_reference > docs/api.md` (do not edit by hand; "
            "tests/test_api_reference.py checks that it is current). One section for the package's top level and "
            "one per subpackage, each name of its `__all__` in order: the signature (for equinox Modules their "
            "fields), where it is defined and the first paragraph of its docstring with its `Arguments:` and "
            "`Returns:` sections.")
    sections = [render_section(PACKAGE)] + [render_section(f"{PACKAGE}.{s}") for s in SUBPACKAGES]
    text = "\n\n".join([head] + sections)
    return _ADDRESS.sub("...", text).rstrip("\n") + "\n"


if __name__ == "__main__":
    sys.stdout.buffer.write(render().encode("utf-8"))
