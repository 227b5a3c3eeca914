"""The API reference's parameters with their units and meanings, read from the code's comments.

The frozen dataclasses (:class:`~alkyl_gym.ReactorParams`, :class:`~alkyl_gym.EnvConfig`, the
scenarios' fields, ...) give each field its unit and meaning in a comment beside it, as the house
style asks (``theta: float = 8.33e-4  # [1/s] inverse residence time (20 min)``), or in a ``#:``
comment above it, or in the class docstring's ``Attributes:`` section. That text is the one
source: this extension makes it the field's ``:param:`` entry in the reference, where autodoc
would show only its type (and the field no second entry as an attribute), and writes a
dataclass's signature with the defaults as its source writes them (``A=tuple(A_SI.tolist())``,
not the seventeen numbers).
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import io
import re
import textwrap
import tokenize
from functools import cache
from typing import Any

#: a default whose source is longer than this is shown as ``…`` in a signature
MAX_DEFAULT = 40
_PARAM = re.compile(r"^:param (?:\S+ )?(\w+):")


@cache
def _class_fields(cls: type) -> tuple[dict[str, str], dict[str, str]]:
    """``(comments, defaults)`` of the annotated fields in ``cls``'s own body: the comment beside
    or above each field, and the source text of its default."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}, {}
    tree = ast.parse(source)
    if not tree.body or not isinstance(tree.body[0], ast.ClassDef):
        return {}, {}
    comments_at: dict[int, str] = {}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            comments_at[tok.start[0]] = tok.string
    lines = source.splitlines()
    comments: dict[str, str] = {}
    defaults: dict[str, str] = {}
    for node in tree.body[0].body:
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
            continue
        name = node.target.id
        above = []
        line = node.lineno - 1  # the lines above, 1-based
        while line >= 1 and lines[line - 1].strip().startswith("#:"):
            above.insert(0, lines[line - 1].strip()[2:].strip())
            line -= 1
        beside = comments_at.get(node.end_lineno or node.lineno, "")
        text = " ".join([*above, beside.lstrip("#").strip()]).strip()
        if text:
            comments[name] = text
        if node.value is not None:
            defaults[name] = _default_source(source, node.value)
    return comments, defaults


def _default_source(source: str, value: ast.expr) -> str:
    """A field's default as its source writes it; ``field(default_factory=F)`` as ``F()``."""
    if isinstance(value, ast.Call) and getattr(value.func, "id", None) == "field":
        for kw in value.keywords:
            if kw.arg == "default":
                return _default_source(source, kw.value)
            if kw.arg == "default_factory":
                factory = ast.get_source_segment(source, kw.value) or "…"
                return f"{factory}()" if not factory.startswith("lambda") else "…"
    text = ast.get_source_segment(source, value) or "…"
    return " ".join(text.split())


def field_comments(cls: type) -> dict[str, str]:
    """Each field's comment, from ``cls`` and the classes it inherits from (nearest first)."""
    out: dict[str, str] = {}
    for base in reversed(cls.__mro__):
        if base is not object:
            out.update(_class_fields(base)[0])
    return out


def _attribute_blocks(lines: list[str], names: set[str]) -> dict[str, str]:
    """Take napoleon's ``.. attribute:: NAME`` blocks (a Google ``Attributes:`` section) for the
    ``names`` out of ``lines``; their descriptions by name."""
    found: dict[str, str] = {}
    i = 0
    while i < len(lines):
        m = re.match(r"^\.\. attribute:: (\w+)\s*$", lines[i])
        if not (m and m.group(1) in names):
            i += 1
            continue
        end = i + 1
        while end < len(lines) and (not lines[end].strip() or lines[end].startswith(" ")):
            end += 1
        body = [x.strip() for x in lines[i + 1 : end]]
        found[m.group(1)] = " ".join(x for x in body if x and not x.startswith(":"))
        del lines[i:end]
    return found


def _process_docstring(
    app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    if what != "class" or not isinstance(obj, type):
        return
    try:
        parameters = inspect.signature(obj).parameters
    except (TypeError, ValueError):
        return
    described = dict(field_comments(obj))
    if dataclasses.is_dataclass(obj):
        # a dataclass's fields are its parameters: the docstring's Attributes are theirs
        described.update(_attribute_blocks(lines, set(parameters)))
    documented = {m.group(1) for line in lines if (m := _PARAM.match(line))}
    missing = [p for p in parameters if p in described and p not in documented]
    if missing:
        while lines and not lines[-1].strip():
            lines.pop()
        lines.append("")
        lines += [f":param {p}: {described[p]}" for p in missing]
        lines.append("")


def _process_signature(
    app: Any,
    what: str,
    name: str,
    obj: Any,
    options: Any,
    signature: str | None,
    return_annotation: str | None,
) -> tuple[str, str | None] | None:
    if what != "class" or not (isinstance(obj, type) and dataclasses.is_dataclass(obj)):
        return None
    defaults: dict[str, str] = {}
    for base in reversed(obj.__mro__):
        if base is not object:
            defaults.update(_class_fields(base)[1])
    parts = []
    for f in dataclasses.fields(obj):
        if not f.init:
            continue
        default = defaults.get(f.name)
        if default is None and (
            f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
        ):
            default = "…"
        if default is not None and len(default) > MAX_DEFAULT:
            default = "…"
        parts.append(f.name if default is None else f"{f.name}={default}")
    return f"({', '.join(parts)})", return_annotation


def setup(app: Any) -> dict[str, Any]:
    app.connect("autodoc-process-docstring", _process_docstring)
    app.connect("autodoc-process-signature", _process_signature)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
