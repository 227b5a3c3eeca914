"""Links between the repository's Markdown files, made into links between the site's pages.

The Markdown files are written to be read on a code host, where ``[REPRODUCTION.md]
(../REPRODUCTION.md)`` opens the file. On the site that file is a page of its own (the page that
includes it), so every relative link of a page or of an included file is rewritten, as the file is
read, to the page that shows its target: a repository file that the site includes becomes that
page (with its ``#anchor``), a page or a figure under ``docs/`` stays itself (its path now relative
to the including page), and any other file of the repository (a script, a data file, a folder) is
no page of the site, so its link text stays and the link goes. A link to a page that does not exist
is left alone, so that Sphinx still fails the build on it.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parents[1]
ROOT = DOCS.parent

#: Repository files that a page of the site includes (outside ``docs/``, or among its records
#: under ``figures/``): file -> that page.
INCLUDED = {
    ROOT / "README.md": DOCS / "index.md",
    ROOT / "REPRODUCTION.md": DOCS / "reproduction.md",
    ROOT / "BENCHMARKS.md": DOCS / "benchmarks.md",
    ROOT / "agents" / "README.md": DOCS / "agents.md",
    DOCS / "figures" / "isec_table.md": DOCS / "reproduction.md",
}
#: The section of its page where an included file is shown, when it is not the page's top.
ANCHORS = {DOCS / "figures" / "isec_table.md": "the-isec-tables"}

#: Folders of ``docs/`` whose Markdown files are records, not pages (``exclude_patterns``).
NOT_PAGES = {"data", "examples", "scripts", "_generated", "_build", "_ext", "_static"}

_LINK = re.compile(r"(?P<text>!?\[(?:[^\[\]]|\[[^\[\]]*\])*\])\((?P<target>[^)\s]+)\)")
_FENCE = re.compile(r"^(```|~~~)")


def _rewrite_target(target: str, source_dir: Path, page_dir: Path) -> str | None:
    """The new target of a link written in a file of ``source_dir`` and shown on a page in
    ``page_dir``; ``None`` to drop the link (keep its text)."""
    if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith(("#", "/")):
        return target  # a URL, an anchor of the same page, or a path Sphinx resolves itself
    path, _, anchor = target.partition("#")
    resolved = (source_dir / path).resolve()
    page = INCLUDED.get(resolved)
    if page is None and resolved.is_relative_to(DOCS) and resolved.suffix in (".md", ".png"):
        # a figure anywhere under docs/; a Markdown file only where it is a page (conf.py leaves
        # out the run records and examples, which are files of the repository, not pages)
        if resolved.suffix == ".png" or resolved.relative_to(DOCS).parts[0] not in NOT_PAGES:
            page = resolved
    if page is None:
        if resolved.is_relative_to(ROOT) and resolved.exists():
            return None  # a file of the repository that is no page of the site
        return target  # let Sphinx report what does not exist
    new = Path(os.path.relpath(page, page_dir)).as_posix()
    anchor = anchor or ANCHORS.get(resolved, "")
    return new + (f"#{anchor}" if anchor else "")


def rewrite_links(text: str, source_dir: Path, page_dir: Path) -> str:
    """``text`` (Markdown from a file in ``source_dir``) with its links rewritten for a page in
    ``page_dir``; fenced code blocks are left as they are."""
    out = []
    fenced = False
    for line in text.splitlines(keepends=True):
        if _FENCE.match(line.lstrip()):
            fenced = not fenced
        if fenced or "](" not in line:
            out.append(line)
            continue

        def sub(m: re.Match[str]) -> str:
            new = _rewrite_target(m["target"], source_dir, page_dir)
            if new is None:
                return m["text"][1:-1] if not m["text"].startswith("!") else m["text"]
            return f"{m['text']}({new})"

        out.append(_LINK.sub(sub, line))
    return "".join(out)


def _source_read(app: Any, docname: str, source: list[str]) -> None:
    path = Path(app.env.doc2path(docname))
    if path.suffix == ".md":
        source[0] = rewrite_links(source[0], path.parent, path.parent)


def _include_read(app: Any, relative_path: Path, parent_docname: str, content: list[str]) -> None:
    included = (Path(app.srcdir) / relative_path).resolve()
    if included.suffix != ".md":
        return
    # myst-parser passes the including page's file stem: the pages that include files are at
    # the top of docs/ (a nested one would be found by its stem among the documents)
    page = DOCS / f"{parent_docname}.md"
    if not page.is_file():
        found = [d for d in app.env.found_docs if d.rsplit("/", 1)[-1] == parent_docname]
        page = Path(app.env.doc2path(found[0])) if found else page
    content[0] = rewrite_links(content[0], included.parent, page.parent)


def setup(app: Any) -> dict[str, Any]:
    app.connect("source-read", _source_read)
    app.connect("include-read", _include_read)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
