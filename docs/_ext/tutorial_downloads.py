"""Each tutorial offered as a Python script and a Jupyter notebook, made from its page.

A tutorial is a MyST notebook (``docs/tutorials/*.md``); at every build jupytext converts it to a
percent-format script (``# %%`` cells, which editors run cell by cell) and to an ``.ipynb``
without outputs, into ``docs/_generated/downloads/``, and the page gets the two download links
under its title as it is read. The tutorial's own file is left as it is: one source, three forms.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parents[1]
TUTORIALS = DOCS / "tutorials"
DOWNLOADS = DOCS / "_generated" / "downloads"
#: the forms a tutorial is offered in: suffix -> jupytext's format
FORMATS = {".py": "py:percent", ".ipynb": "ipynb"}


def convert(page: Path, out: Path) -> list[Path]:
    """``page`` as a script and a notebook in ``out``; the paths written."""
    import jupytext

    notebook = jupytext.read(page, fmt="md:myst")
    # what the site's reader needs (the kernel), not how the page was stored
    notebook.metadata.pop("jupytext", None)
    notebook.metadata.pop("file_format", None)
    notebook.metadata["language_info"] = {"name": "python"}
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for suffix, fmt in FORMATS.items():
        path = out / f"{page.stem}{suffix}"
        text = jupytext.writes(notebook, fmt=fmt)
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")  # unchanged files keep Sphinx's cache
        written.append(path)
    return written


def links(stem: str) -> str:
    """The MyST line under a tutorial's title that offers its two downloads."""
    script, notebook = (f"/_generated/downloads/{stem}{s}" for s in FORMATS)
    return (
        f"Download this tutorial as a script, {{download}}`{stem}.py <{script}>`, or as a "
        f"notebook, {{download}}`{stem}.ipynb <{notebook}>`.\n"
    )


def _builder_inited(app: Any) -> None:
    for page in sorted(TUTORIALS.glob("*.md")):
        convert(page, DOWNLOADS)


def _source_read(app: Any, docname: str, source: list[str]) -> None:
    if not docname.startswith("tutorials/"):
        return
    stem = docname.split("/", 1)[1]
    if not (TUTORIALS / f"{stem}.md").is_file():
        return
    lines = source[0].splitlines(keepends=True)
    title = next((i for i, line in enumerate(lines) if line.startswith("# ")), None)
    if title is None:
        raise ValueError(f"tutorials/{stem}.md has no '# ' title to put its downloads under")
    lines.insert(title + 1, "\n" + links(stem))
    source[0] = "".join(lines)


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _builder_inited)
    app.connect("source-read", _source_read)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
