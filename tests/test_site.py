"""The built site: it loads nothing from another host (the math renders offline) and it offers
each tutorial as a script and a notebook.

Two builds. The default run builds a small project of its own pages with the site's own
``docs/conf.py`` (its theme, extensions and static files; without the generated pages and the
executed tutorials: a few seconds). The ``slow`` run builds the whole site as CI does and checks
every page of it.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib.util
import inspect
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from types import ModuleType
from urllib.parse import urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TUTORIALS = sorted(p.stem for p in (DOCS / "tutorials").glob("*.md"))

#: what the small build keeps of conf.py's extensions: all but the generator of pages from the
#: code and the shipped data, which the small project does not show
SKIPPED_EXTENSIONS = {"generate"}

#: a page with each thing the site's pages use: math inline and displayed, a code block, a
#: notebook cell (myst-nb's page), a glossary and a term used twice, a card
SMALL_PAGE = """\
---
file_format: mystnb
kernelspec:
  name: python3
  display_name: Python 3
language_info:
  name: python
---
# Page

Inline $k_j(T) = A_j e^{-E_j/RT}$ and displayed:

$$
\\dot T = \\frac{Q_r - Q_c}{\\rho c_p V}
$$

```python
import gymnasium as gym
```

```{code-cell} python
print(1)
```

A {term}`term`. The ISEC is linked at its first use, not again (ISEC), nor as code: `ISEC`.

```{glossary}
term
   Its meaning.

ISEC
   The cost.
```

::::{grid} 2
:::{grid-item-card} A card
Its line.
:::
::::
"""


class _Loads(HTMLParser):
    """The addresses a page loads as it opens: scripts, stylesheets and the other ``<link>``s
    that fetch (icons, preloads), images and frames (not the links a reader may follow)."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag in ("script", "img", "iframe", "source", "audio", "video") and a.get("src"):
            self.urls.append(str(a["src"]))
        elif tag == "link" and a.get("href"):
            rel = set((a.get("rel") or "").lower().split())
            if rel & {"stylesheet", "icon", "preload", "modulepreload", "prefetch", "manifest"}:
                self.urls.append(str(a["href"]))


def remote_loads(site: Path) -> dict[str, list[str]]:
    """What each built page or stylesheet of ``site`` loads from another host, by file."""
    found: dict[str, list[str]] = {}
    for html in sorted(site.rglob("*.html")):
        parser = _Loads()
        parser.feed(html.read_text(encoding="utf-8"))
        remote = [u for u in parser.urls if urlsplit(u).scheme or u.startswith("//")]
        if remote:
            found[str(html.relative_to(site))] = remote
    for css in sorted(site.rglob("*.css")):
        text = css.read_text(encoding="utf-8", errors="replace")
        remote = re.findall(r"""(?:@import\s+|url\()\s*["']?((?:https?:)?//[^"')\s]+)""", text)
        if remote:
            found[str(css.relative_to(site))] = remote
    return found


def _scripts(page: Path) -> list[str]:
    parser = _Loads()
    parser.feed(page.read_text(encoding="utf-8"))
    return [u for u in parser.urls if u.split("?")[0].endswith(".js")]


def _mathjax(page: Path) -> Path:
    """The MathJax file a page loads, as a path in the built site."""
    (src,) = [u for u in _scripts(page) if "mathjax" in u.lower()]
    return (page.parent / src.split("?")[0]).resolve()


def test_remote_loads_finds_what_a_page_fetches_from_another_host(tmp_path: Path) -> None:
    """The checker itself: it must see a CDN script, a stylesheet and a CSS import, and leave
    local files and ordinary links alone."""
    (tmp_path / "page.html").write_text(
        '<script src="https://cdn.example/mathjax.js"></script>'
        '<link rel="stylesheet" href="//fonts.example/a.css">'
        '<link rel="canonical" href="https://example.org/page.html">'
        '<script src="_static/local.js"></script>'
        '<a href="https://example.org">a link</a>',
        encoding="utf-8",
    )
    (tmp_path / "style.css").write_text('@import url("https://fonts.example/b.css");')
    assert remote_loads(tmp_path) == {
        "page.html": ["https://cdn.example/mathjax.js", "//fonts.example/a.css"],
        "style.css": ["https://fonts.example/b.css"],
    }


def _sphinx(*args: str | Path) -> None:
    """``python -m sphinx`` in a process of its own (conf.py sets paths and variables)."""
    done = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, f"sphinx-build failed:\n{done.stdout}\n{done.stderr}"


def _conf_value(name: str) -> object:
    """A literal that docs/conf.py assigns, read without running it."""
    tree = ast.parse((DOCS / "conf.py").read_text(encoding="utf-8"))
    (value,) = [
        n.value
        for n in tree.body
        if isinstance(n, ast.Assign) and any(getattr(t, "id", None) == name for t in n.targets)
    ]
    return ast.literal_eval(value)


@pytest.fixture(scope="module")
def small_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-page project built with the site's conf.py, its notebook not executed."""
    extensions = _conf_value("extensions")
    assert isinstance(extensions, list), extensions
    assert "sphinx-mathjax-offline" in extensions, f"conf.py's extensions: {extensions}"
    kept = [e for e in extensions if e not in SKIPPED_EXTENSIONS]
    src = tmp_path_factory.mktemp("small_src")
    (src / "index.md").write_text(SMALL_PAGE, encoding="utf-8")
    out = tmp_path_factory.mktemp("small_site")
    _sphinx(
        "-b", "html", "-c", DOCS, "-D", f"extensions={','.join(kept)}",
        "-D", "nb_execution_mode=off", "-D", "exclude_patterns=_build", src, out,
    )  # fmt: skip
    return out


def test_the_site_loads_nothing_from_another_host(small_site: Path) -> None:
    assert (small_site / "index.html").is_file()
    assert remote_loads(small_site) == {}


def test_the_code_blocks_have_a_copy_button(small_site: Path) -> None:
    scripts = _scripts(small_site / "index.html")
    (copybutton,) = [s for s in scripts if "copybutton" in s]
    assert (small_site / copybutton.split("?")[0]).is_file()


def test_a_glossary_term_links_to_its_entry_at_its_first_use_only(small_site: Path) -> None:
    html = (small_site / "index.html").read_text(encoding="utf-8")
    links = re.findall(r'<a class="reference internal" href="(#term-[^"]+)"', html)
    assert links == ["#term-term", "#term-ISEC"], links
    assert html.count("ISEC") >= 4, "the page lost its other uses of ISEC"


def test_the_math_is_typeset_by_the_mathjax_shipped_with_the_site(small_site: Path) -> None:
    page = small_site / "index.html"
    assert 'class="math' in page.read_text(encoding="utf-8"), "the page lost its math"
    mathjax = _mathjax(page)
    assert mathjax.is_file(), f"the page loads {mathjax}, which the build did not write"
    # its fonts are there too: MathJax's CHTML output fetches them beside its script
    assert list((mathjax.parent / "output" / "chtml" / "fonts" / "woff-v2").glob("*.woff")), (
        f"MathJax's fonts are missing beside {mathjax}"
    )


# ----------------------------------------------------------------- the front page and the gallery


def _ext(name: str) -> ModuleType:
    """A module of docs/_ext, imported by path (the site's extensions are not a package)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, DOCS / "_ext" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_every_term_linked_on_first_use_is_an_entry_of_the_glossary() -> None:
    links = _ext("glossary_links")
    terms = links.glossary_terms((DOCS / "glossary.md").read_text(encoding="utf-8"))
    assert {"ISEC", "SIMC", "EKF", "NMPC", "DAgger", "IQM", "STRATCO", "observer-PI"} <= set(terms)
    assert set(links.LINKED) <= set(terms), set(links.LINKED) - set(terms)


def test_the_index_links_the_glossary_and_keeps_the_research_logs_apart() -> None:
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    assert "](glossary.md)" in index
    trees = {}
    for block in re.findall(r"^```\{toctree\}\n(.*?)^```", index, re.S | re.M):
        options = dict(re.findall(r"^:(\w+):[ ]*(.*)$", block, re.M))
        trees[options.get("caption")] = [x for x in block.splitlines() if x and x[0] != ":"]
    logs = sorted(f"research/{p.stem}" for p in (DOCS / "research").glob("*.md"))
    assert logs and sorted(trees["Research logs"]) == logs, trees
    assert not set(logs) & set(trees["Results"])


def test_the_front_pages_episode_runs_anywhere_and_prints_what_the_page_says(
    tmp_path: Path,
) -> None:
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    section = index.split("## An episode\n", 1)[1].split("\n## ", 1)[0]
    (code,) = re.findall(r"```python\n(.*?)```", section, re.S)
    (said,) = re.findall(r"It prints `([^`]+)`", section)
    done = subprocess.run(  # from a folder outside the checkout: the env library alone
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == said


def test_the_families_index_is_a_gallery_of_one_card_per_family() -> None:
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    names = list(SCENARIO_FAMILIES)
    page = _ext("generate").family_index(names)
    cards = [c.split("\n:::\n")[0] for c in page.split(":::{grid-item-card} ")[1:]]
    assert [c.split("\n")[0] for c in cards] == names, page
    for name, card in zip(names, cards, strict=True):
        options = dict(re.findall(r"^:([\w-]+): (.*)$", card, re.M))
        image = DOCS / "families" / options["img-top"]
        assert options["link"] == name and image.resolve().is_file(), (name, image)
        line = card.rstrip().splitlines()[-1]
        assert line.rstrip(".").lower() == SCENARIO_FAMILIES[name]["test"].description.lower()


# ------------------------------------------------------------------------ smaller fixes (list 11)


def test_a_family_table_keeps_the_columns_that_fit_a_page() -> None:
    generate = _ext("generate")
    table = generate.leaderboard_pages(generate.load_leaderboard())["leaderboard_load.md"]
    narrow = generate.family_columns(table[table.index("|") :])
    header = [c.strip() for c in narrow.splitlines()[0].strip("|").split(" | ")]
    assert header == list(generate.FAMILY_COLUMNS)
    rows = [line for line in narrow.splitlines() if line.startswith("|")]
    assert len(rows) > 3 and all(r.count(" | ") == len(header) - 1 for r in rows)
    with pytest.raises(ValueError, match=r"no column \['IAE'\]"):
        generate.family_columns("| # | policy |\n| --- | --- |\n", ["policy", "IAE"])


def test_a_page_named_by_its_path_in_the_env_docstring_is_a_link() -> None:
    code_pages = _ext("code_pages")
    text = "the model of the paper (docs/model.md), not `docs/model.md`, nor docs/no_page.md"
    assert code_pages._page_links(text) == (
        "the model of the paper ([The reactor model](../model.md)), not `docs/model.md`, "
        "nor docs/no_page.md"
    )


def test_the_isec_tables_are_on_the_reproduction_page_where_its_links_go() -> None:
    links = _ext("site_links")
    target = links._rewrite_target("docs/figures/isec_table.md", ROOT, DOCS)
    assert target == "reproduction.md#the-isec-tables"
    page = (DOCS / "reproduction.md").read_text(encoding="utf-8")
    assert "## The ISEC tables" in page and "{include} figures/isec_table.md" in page
    assert "](docs/figures/isec_table.md)" in (ROOT / "REPRODUCTION.md").read_text()


def test_the_isec_ratio_figure_of_nine_families_is_three_rows_of_three() -> None:
    pytest.importorskip("matplotlib")
    from alkyl_gym.leaderboard.plots import isec_ratio_figure

    lb = _ext("generate").load_leaderboard()
    fig = isec_ratio_figure(lb)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == len(lb.meta["scenarios"]) == 9
    rows = {round(ax.get_position().y0, 3) for ax in panels}
    assert len(rows) == 3, rows
    width, height = fig.get_size_inches()
    assert height < 1.5 * width, (width, height)


# ------------------------------------------------------------------------- the API reference


def test_the_api_reference_is_by_concept_the_env_first() -> None:
    api = (DOCS / "api.rst").read_text(encoding="utf-8")
    pages = re.findall(r"^   (api/\w+)$", api, re.M)
    assert pages[0] == "api/env", pages
    assert {"api/scenarios", "api/evaluation", "api/leaderboard", "api/physics"} <= set(pages)
    assert {"api/baselines", "api/agents"} <= set(pages)
    for page in pages:
        assert (DOCS / f"{page}.rst").is_file(), page
    physics = (DOCS / "api" / "physics.rst").read_text(encoding="utf-8")
    objects = re.findall(r"^\.\. auto\w+:: (\w+)", physics, re.M)
    assert objects[1] == "ReactorParams" and objects[-2:] == [
        "IntegrationError",
        "SteadyStateError",
    ]


def test_each_reactor_parameter_gets_its_unit_and_meaning_from_its_comment() -> None:
    from alkyl_gym import EnvConfig, ReactorParams

    fields = _ext("field_docs")
    comments = fields.field_comments(ReactorParams)
    assert set(comments) == {f.name for f in dataclasses.fields(ReactorParams)}
    for name, text in comments.items():
        assert re.match(r"^\[[^\]]+\] \S", text), f"{name}: {text!r} has no [unit] and meaning"
    assert comments["theta"] == "[1/s] inverse residence time (20 min)"
    lines = ["Every physical parameter.", ""]
    fields._process_docstring(None, "class", "ReactorParams", ReactorParams, None, lines)
    assert ":param theta: [1/s] inverse residence time (20 min)" in lines
    assert ":param dt: [s] control interval" in _docstring(fields, EnvConfig)


def test_a_dataclass_attributes_section_becomes_its_parameters() -> None:
    from sphinx.ext.napoleon import Config, GoogleDocstring

    from alkyl_gym.scenarios import Scenario

    fields = _ext("field_docs")
    lines = GoogleDocstring(inspect.getdoc(Scenario), Config(), what="class", obj=Scenario).lines()
    fields._process_docstring(None, "class", "Scenario", Scenario, None, lines)
    assert not [x for x in lines if x.startswith(".. attribute::")], "a field listed twice"
    params = dict(re.findall(r"^:param (\w+): (.*)$", "\n".join(lines), re.M))
    assert set(params) == {f.name for f in dataclasses.fields(Scenario)}
    assert "[samples]" in params["delay"] and "[K/s]" in params["rate_limit"]


def test_a_dataclass_signature_shows_the_defaults_as_the_source_writes_them() -> None:
    from alkyl_gym import ReactorParams

    fields = _ext("field_docs")
    signature, _ = fields._process_signature(None, "class", "", ReactorParams, None, "", None)
    assert signature.startswith("(theta=8.33e-4, T_in=283.0,"), signature
    assert "A=tuple(A_SI.tolist())" in signature and len(signature) < 250, signature


def _docstring(fields: ModuleType, cls: type) -> list[str]:
    lines: list[str] = []
    fields._process_docstring(None, "class", cls.__name__, cls, None, lines)
    return lines


# --------------------------------------------------------------------- the tutorials' downloads


@pytest.mark.parametrize("stem", TUTORIALS)
def test_a_tutorial_converts_to_a_script_and_a_notebook_with_its_code(
    stem: str, tmp_path: Path
) -> None:
    import jupytext
    import nbformat

    downloads = _ext("tutorial_downloads")
    page = DOCS / "tutorials" / f"{stem}.md"
    script, notebook = downloads.convert(page, tmp_path)
    assert (script.name, notebook.name) == (f"{stem}.py", f"{stem}.ipynb")
    code = [c.source for c in jupytext.read(page, fmt="md:myst").cells if c.cell_type == "code"]
    assert code, f"{page} has no code cells"
    nb = nbformat.read(notebook, as_version=4)
    nbformat.validate(nb)
    assert [c.source for c in nb.cells if c.cell_type == "code"] == code
    assert nb.metadata.kernelspec.name == "python3"
    text = script.read_text(encoding="utf-8")
    compile(text, str(script), "exec")  # a script Python reads, the cells in order
    positions = [text.index(c) for c in code]
    assert positions == sorted(positions)


def test_a_tutorial_page_offers_its_downloads_under_its_title() -> None:
    downloads = _ext("tutorial_downloads")
    source = ["---\nfile_format: mystnb\n---\n\n# A tutorial\n\nIts first line.\n"]
    downloads._source_read(None, "tutorials/train_ppo", source)
    lines = source[0].splitlines()
    title = lines.index("# A tutorial")
    assert lines[title + 2] == downloads.links("train_ppo").rstrip("\n")
    assert "{download}`train_ppo.py </_generated/downloads/train_ppo.py>`" in lines[title + 2]
    assert "{download}`train_ppo.ipynb </_generated/downloads/train_ppo.ipynb>`" in lines[title + 2]
    other = ["# Not a tutorial\n"]
    downloads._source_read(None, "env", other)
    assert other == ["# Not a tutorial\n"]


# ------------------------------------------------------------------------------ the whole site


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The whole site, built as CI builds it (the tutorials executed: about a minute)."""
    out = tmp_path_factory.mktemp("site")
    _sphinx("-b", "html", DOCS, out)
    return out


@pytest.mark.slow
def test_no_page_of_the_site_loads_anything_from_another_host(site: Path) -> None:
    assert remote_loads(site) == {}
    assert _mathjax(site / "model.html").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("stem", TUTORIALS)
def test_each_tutorial_page_links_its_script_and_its_notebook(site: Path, stem: str) -> None:
    page = site / "tutorials" / f"{stem}.html"
    hrefs = re.findall(r'class="reference download internal"[^>]*href="([^"]+)"', page.read_text())
    names = sorted(Path(h).name for h in hrefs)
    assert names == sorted([f"{stem}.ipynb", f"{stem}.py"]), hrefs
    for href in hrefs:
        assert (page.parent / href).resolve().is_file(), f"{page} links a missing {href}"
