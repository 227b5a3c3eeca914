"""The first use of a glossary term on each page links to its entry in ``glossary.md``.

The terms are read from the page's ``{glossary}`` directives (one source); those in
:data:`LINKED` are looked for in every other page's running text, in the order it reads, and
their first occurrence becomes the reference that ``{term}`` would make (so Sphinx resolves it,
and fails the build if the entry goes). Code, headings, links, math, tables, signatures and
emphasis (the paper's title, quoted) are left alone. Words too common to mean the term
everywhere (``run``, ``design``, ``family``) are entries without being linked.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from docutils import nodes
from sphinx import addnodes
from sphinx.transforms import SphinxTransform

DOCS = Path(__file__).resolve().parents[1]
GLOSSARY = DOCS / "glossary.md"

#: The terms linked on first use; each must be an entry of the glossary.
LINKED = (
    "STRATCO",
    "heat generation",
    "ISEC",
    "ISE",
    "ISC",
    "observer-PI",
    "SIMC",
    "FOPDT",
    "NMPC",
    "EKF",
    "privileged",
    "ratio base",
    "clairvoyant bound",
    "regret",
    "headroom",
    "normalised score",
    "IQM",
    "rival",
    "challenger",
    "cached row",
    "seed block",
    "DAgger",
)

#: Nodes whose text is not running text.
_SKIPPED = (
    nodes.literal,
    nodes.literal_block,
    nodes.title,
    nodes.emphasis,  # a title quoted in italics (the paper's) is no use of its words
    nodes.table,  # a table's cells are data (a policy named `challenger`), not prose
    nodes.reference,
    nodes.math,
    nodes.math_block,
    nodes.raw,
    nodes.term,
    nodes.comment,
    nodes.target,
    addnodes.desc_signature,
    addnodes.pending_xref,
    addnodes.toctree,
)


def glossary_terms(text: str) -> list[str]:
    """The terms of the ``{glossary}`` blocks of a MyST page: their unindented lines."""
    blocks = re.findall(r"^```\{glossary\}\n(.*?)^```", text, re.S | re.M)
    return [
        line.strip()
        for block in blocks
        for line in block.splitlines()
        if line.strip() and not line[0].isspace() and not line.startswith(":")
    ]


def _pattern(term: str) -> re.Pattern[str]:
    """An acronym as written; a term in lower case also with a capital (a sentence's start)."""
    body = re.escape(term)
    if term.islower():
        body = f"[{term[0].upper()}{term[0]}]{re.escape(term[1:])}"
    return re.compile(rf"(?<![\w-]){body}(?![\w-])")


class FirstUseLinks(SphinxTransform):
    default_priority = 500  # after the directives have made their nodes, before references

    def apply(self, **kwargs: Any) -> None:
        if self.env.docname == "glossary":
            return
        patterns: dict[str, re.Pattern[str]] = self.app._glossary_patterns  # type: ignore[attr-defined]
        left = dict(patterns)
        for text in list(self.document.findall(nodes.Text)):
            if not left:
                return
            if _skipped(text):
                continue
            self._link(text, left)

    def _link(self, text: nodes.Text, left: dict[str, re.Pattern[str]]) -> None:
        value = str(text)
        found = sorted(
            (m.start(), -len(m.group()), term, m)
            for term, pattern in left.items()
            if (m := pattern.search(value))
        )
        if not found:
            return
        start, _, term, match = found[0]
        del left[term]
        ref = addnodes.pending_xref(
            "",
            refdomain="std",
            reftype="term",
            reftarget=term.lower(),
            refexplicit=True,
            refwarn=True,
        )
        ref += nodes.inline(match.group(), match.group(), classes=["xref", "std", "std-term"])
        rest = nodes.Text(value[match.end() :])
        parent = text.parent
        index = parent.index(text)
        parent.replace(text, nodes.Text(value[:start]))
        parent.insert(index + 1, ref)
        parent.insert(index + 2, rest)
        self._link(rest, left)  # the same text node may hold another term's first use


def _skipped(node: nodes.Node) -> bool:
    parent = node.parent
    while parent is not None:
        if isinstance(parent, _SKIPPED):
            return True
        parent = parent.parent
    return False


def _builder_inited(app: Any) -> None:
    terms = set(glossary_terms(GLOSSARY.read_text(encoding="utf-8")))
    missing = [t for t in LINKED if t not in terms]
    if missing:
        raise ValueError(
            f"glossary_links.LINKED names {missing}, which glossary.md does not define"
        )
    app._glossary_patterns = {t: _pattern(t) for t in LINKED}


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _builder_inited)
    app.add_transform(FirstUseLinks)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
