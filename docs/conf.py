"""Sphinx configuration of the alkyl_gym documentation site.

Build: ``sphinx-build -W --keep-going -b html docs docs/_build/html`` from the repository root
(the ``docs`` extra installs what it needs). Pages that describe the code are generated from it
at every build (``docs/_ext/generate.py``, into ``docs/_generated/``), the tutorials are executed
(myst-nb), and every page reads shipped data only: no leaderboard run, no training beyond the
tutorials' few seconds.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
# The applications (baselines/, agents/, evaluate.py) are run from the checkout, not installed:
# the autodoc imports, the generators and the executed tutorials' kernels all find them here.
sys.path[:0] = [str(ROOT), str(DOCS / "_ext")]
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(ROOT), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
)
# the tutorials' kernels and the autodoc imports need no display
os.environ.setdefault("MPLBACKEND", "Agg")

from code_pages import PAGE_PATH  # noqa: E402  (docs/_ext)

import alkyl_gym  # noqa: E402

project = "alkyl_gym"
author = "alkyl_gym developers"
copyright = "alkyl_gym developers"
release = alkyl_gym.__version__
version = release

extensions = [
    "myst_nb",  # MyST Markdown (myst-parser) and the executed tutorials
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",  # the Google-style docstrings
    "sphinx.ext.mathjax",
    # MathJax 3.2.2 shipped with the site (_static/mathjax/, from the package): the math renders
    # offline, and no page loads a script from another host (tests/test_site.py)
    "sphinx-mathjax-offline",
    "sphinxarg.ext",  # the CLI reference
    "sphinx_copybutton",  # a copy button on every code block (not on the cells' outputs)
    "sphinx_design",  # the families' gallery of cards
    "site_links",  # docs/_ext: repository paths in included files -> pages of this site
    "generate",  # docs/_ext: the pages generated from the code and the shipped data
    "glossary_links",  # docs/_ext: a glossary term's first use on a page links to its entry
    "tutorial_downloads",  # docs/_ext: each tutorial as a .py script and a .ipynb (jupytext)
    "field_docs",  # docs/_ext: a dataclass field's unit and meaning from its comment in the code
]

source_suffix = {".md": "myst-nb", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = [
    "_build",
    "_generated",  # included by the pages that show them, not pages themselves
    "data",  # run records (configs, logs) that pages link to
    "examples",
    "scripts",
    "figures/*.md",
    "README.md",
]

# --- MyST ------------------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 4  # the pages' "#section" links, as GitHub makes them
myst_dmath_double_inline = True

# --- the executed tutorials -------------------------------------------------------------------
nb_execution_mode = "force"  # every build runs them: a tutorial that breaks fails the build
nb_execution_timeout = 120
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

# --- the copy button: prompts and the executed cells' outputs are not copied -------------------
copybutton_prompt_text = r">>> |\.\.\. |\$ "
copybutton_prompt_is_regexp = True
copybutton_exclude = ".linenos, .gp, .go"
copybutton_selector = "div:not(.output) > div.highlight pre"  # myst-nb's outputs: div.output

# --- autodoc ----------------------------------------------------------------------------------
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_preserve_defaults = True  # the defaults as the source writes them (functions)
# (a dataclass's generated __init__ has no source: docs/_ext/field_docs.py writes its signature)
autodoc_inherit_docstrings = False  # Gymnasium's own docstrings are not this site's to check
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False

# --- HTML -------------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"alkyl_gym {release}"
html_static_path = ["_static"]
html_css_files = ["custom.css"]
# sphinx-mathjax-offline's copy, relative to _static (the package sets it too: said here so that
# the choice is read where the other settings are)
mathjax_path = "mathjax/tex-chtml.js"


def _markdown_docstring(app, what, name, obj, options, lines) -> None:
    """A docstring written in Gymnasium's Markdown sections (the env's) is a page of its own,
    made from it (``env.md``); in the reST of the API reference it points there."""
    if any(line.startswith("## ") for line in lines):
        summary = lines[0] if lines else ""
        lines[:] = [summary, "", "The full description, made from this docstring: :doc:`/env`.", ""]


#: ``|e|`` in a docstring means an absolute value, which reST would read as a substitution
_ABSOLUTE = re.compile(r"(?<![\w`\\|])\|(?=[^\s|])([^|\n`]*?[^\s|\\])\|(?![\w`|])")


_LITERAL = re.compile(r"(``.+?``)")


def _absolute_values(app, what, name, obj, options, lines) -> None:
    for i, line in enumerate(lines):
        if not line.lstrip().startswith(("|", "+")):
            parts = _LITERAL.split(line)  # inline literals (the odd parts) keep their pipes
            parts[::2] = [_ABSOLUTE.sub(r"\\|\1\\|", p) for p in parts[::2]]
            lines[i] = "".join(parts)


def _page_links(app, what, name, obj, options, lines) -> None:
    """``docs/model.md`` in a docstring is a link to that page (its title) in the reference."""

    def link(m: re.Match[str]) -> str:
        return f":doc:`/{m[1]}`" if (DOCS / f"{m[1]}.md").is_file() else m[0]

    for i, line in enumerate(lines):
        parts = _LITERAL.split(line)
        parts[::2] = [PAGE_PATH.sub(link, p) for p in parts[::2]]
        lines[i] = "".join(parts)


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _markdown_docstring)
    app.connect("autodoc-process-docstring", _absolute_values)
    app.connect("autodoc-process-docstring", _page_links)
