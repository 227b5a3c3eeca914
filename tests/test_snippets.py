"""Every code block of the site and the README runs, from where its page says it runs.

A small parser of MyST fences rather than Sybil or pytest-codeblocks: those run a page's blocks
inside the pytest process, whose ``sys.path`` holds the checkout (``pythonpath = ["."]``), so a
snippet that imports ``baselines`` would pass from any folder while failing for a reader who
pastes it into a file of a new folder. Here each page's code runs in a fresh interpreter, in a
temporary folder outside the checkout, where only the installed library is importable, or,
when the page says it needs the checkout, from the checkout's root, as a reader at a prompt
there (``python -``: the current folder first on ``sys.path``).

The marks, HTML comments that neither GitHub nor the site shows:

- ``<!-- snippets: checkout -->`` (a page): its code runs from the checkout's root, and the
  page must say so in its first lines (or, on the README, in the section of its first runnable
  block); run from another folder it must fail with one clear line. The root the test runs it
  in is a temporary folder of links to the checkout's files, so that what the code writes
  (``datasets/``, ``results/``) does not land in the checkout.
- ``<!-- snippets: slow -->`` (a page): its test is marked slow (the tutorials: the site's build
  runs them anyway).
- ``<!-- snippet: skip REASON -->`` (the line before a block): not run, for the reason given
  (an install, a run of minutes, a command that writes into the checkout, an excerpt).
- ``<!-- snippet: file NAME -->`` (the line before a block): written to ``NAME`` in the folder
  the page runs in, before its code runs (a scenario file the code loads).

A page whose blocks, run or not, call the checkout's scripts or import its applications
(``python evaluate.py``, ``import baselines``) says in its first lines that they run from the
checkout.

What runs: the ``python`` blocks and the tutorials' ``{code-cell}`` cells of a page, in order, as
one script (one namespace, as a reader's session; a cell tagged ``remove-cell`` is the build's
scaffolding and is left out), after its ``bash`` blocks. ``text``, ``yaml``, ``json`` and
directives other than ``code-cell`` are not code; a fence without a language is refused.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the pages whose code blocks a reader sees: the site's sources and the files it includes
PAGES = sorted(
    [
        ROOT / "README.md",
        ROOT / "agents" / "README.md",
        *(
            p
            for p in (ROOT / "docs").rglob("*.md")
            if not {"_build", "_generated", "families"} & set(p.relative_to(ROOT / "docs").parts)
        ),
    ]
)
RUN = {"python", "{code-cell}", "bash"}
NOT_CODE = {"text", "yaml", "json", "toml", "csv"}
#: the lines of a page (after its front matter and title) that must say it needs the checkout
FIRST_LINES = 15
#: what a checkout's mirror leaves out (outputs, caches, the repository)
NOT_MIRRORED = {
    ".git",
    "results",
    "runs",
    "datasets",
    ".pytest_cache",
    ".ruff_cache",
    ".mypy_cache",
}
#: how a snippet that needs the checkout may fail outside it: one line that says what is missing
OUTSIDE = re.compile(
    r"^(.*ModuleNotFoundError: No module named '(baselines|agents)'.*|.*checkout.*)$", re.I
)
_FENCE = re.compile(
    r"^(?P<fence>`{3,}|~{3,})(?P<info>[^\n]*)\n(?P<body>.*?)^(?P=fence)\s*$", re.M | re.S
)
_MARK = re.compile(r"<!--\s*snippet:\s*(?P<what>skip|file)\b\s*(?P<arg>.*?)\s*-->\s*\n?$")


@dataclass
class Block:
    page: Path
    line: int
    lang: str
    body: str
    skip: str | None = None
    file: str | None = None


@dataclass
class Page:
    path: Path
    checkout: bool
    slow: bool
    blocks: list[Block] = field(default_factory=list)

    @property
    def name(self) -> str:
        return str(self.path.relative_to(ROOT))

    def runnable(self, lang: set[str]) -> list[Block]:
        return [b for b in self.blocks if b.lang in lang and b.skip is None]


def _cell_code(body: str) -> str | None:
    """A ``{code-cell}``'s code without its option lines; ``None`` for build scaffolding."""
    lines = body.splitlines()
    options = []
    while lines and (lines[0].startswith(":") or (options and not lines[0].strip())):
        options.append(lines.pop(0))
    if any("remove-cell" in o for o in options):
        return None
    return "\n".join(lines) + "\n"


def parse(path: Path) -> Page:
    text = path.read_text(encoding="utf-8")
    page = Page(path, "<!-- snippets: checkout -->" in text, "<!-- snippets: slow -->" in text)
    for m in _FENCE.finditer(text):
        info = m["info"].strip()
        lang = info.split()[0] if info else ""
        if lang == "{code-cell}":
            body = _cell_code(m["body"])
            if body is None:
                continue
        else:
            body = m["body"]
        if lang.startswith("{") and lang != "{code-cell}":
            continue  # a directive ({include}, {toctree}, ...), not a code block
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1] + "\n"
        mark = _MARK.search(before)
        page.blocks.append(
            Block(
                path,
                text[: m.start()].count("\n") + 1,
                lang,
                body,
                skip=mark["arg"] or "(no reason)" if mark and mark["what"] == "skip" else None,
                file=mark["arg"] if mark and mark["what"] == "file" else None,
            )
        )
    return page


PARSED = [parse(p) for p in PAGES]
WITH_CODE = [p for p in PARSED if p.runnable(RUN)]


def _params(pages: list[Page]) -> list:
    return [pytest.param(p, id=p.name, marks=[pytest.mark.slow] if p.slow else []) for p in pages]


@pytest.fixture(scope="module")
def library_only(tmp_path_factory) -> dict[str, str]:
    """The environment of a reader's shell after the README's install: the library importable
    (this checkout's, as its editable install gives), ``baselines`` and ``agents`` not."""
    site = tmp_path_factory.mktemp("site")
    (site / "alkyl_gym").symlink_to(ROOT / "alkyl_gym", target_is_directory=True)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(PYTHONPATH=str(site), MPLBACKEND="Agg", TQDM_DISABLE="1", PYTHONUNBUFFERED="1")
    return env


@pytest.fixture
def checkout(tmp_path) -> Path:
    """A folder that is the checkout's root for a reader's commands: a link to each of its
    top-level files and folders, so that outputs go here, not into the checkout."""
    root = tmp_path / "checkout"
    root.mkdir()
    for entry in ROOT.iterdir():
        if entry.name not in NOT_MIRRORED:
            (root / entry.name).symlink_to(entry, target_is_directory=entry.is_dir())
    return root


def _run_page(page: Page, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    for block in page.blocks:
        if block.file:
            (cwd / block.file).write_text(block.body, encoding="utf-8")
    for block in page.runnable({"bash"}):
        done = subprocess.run(
            ["bash", "-euo", "pipefail", "-c", block.body],
            cwd=cwd,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        if done.returncode != 0:
            done.stderr = f"(the bash block of line {block.line})\n{done.stderr}"
            return done
    script = "\n".join(b.body for b in page.runnable({"python", "{code-cell}"}))
    return subprocess.run(
        [sys.executable, "-"],
        input=script,
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def _numbered(script: str) -> str:
    return "\n".join(f"{i:4d}  {line}" for i, line in enumerate(script.splitlines(), 1))


@pytest.mark.parametrize("page", _params(WITH_CODE))
def test_the_pages_code_runs_where_the_page_says(
    page: Page, library_only, checkout, tmp_path
) -> None:
    cwd = checkout if page.checkout else tmp_path
    done = _run_page(page, cwd, library_only)
    script = "\n".join(b.body for b in page.runnable({"python", "{code-cell}"}))
    assert done.returncode == 0, (
        f"{page.name}, run from {'the checkout' if page.checkout else 'a new folder'}:\n"
        f"{done.stderr[-3000:]}\n--- the script (<stdin>):\n{_numbered(script)}"
    )


CHECKOUT_PAGES = [p for p in PARSED if p.checkout]


@pytest.mark.parametrize("page", _params(CHECKOUT_PAGES))
def test_a_page_that_needs_the_checkout_says_so_and_fails_clearly_outside(
    page: Page, library_only, tmp_path
) -> None:
    assert _says_checkout(page), f"{page.name} needs the checkout but its first lines do not say so"
    if not page.runnable(RUN):
        return
    done = _run_page(page, tmp_path, library_only)
    last = done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ""
    assert done.returncode != 0, f"{page.name} runs outside the checkout: drop its mark"
    assert OUTSIDE.match(last), f"{page.name} outside the checkout fails with: {last!r}"


#: code that runs only from the checkout: its scripts, its applications' modules
CHECKOUT_CODE = re.compile(
    r"python (evaluate\.py|train\.py|-m (baselines|agents|benchmarks))"
    r"|^\s*(from|import) (baselines|agents)\b",
    re.M,
)


def _says_checkout(page: Page) -> bool:
    """Whether the page says it runs from the checkout in its first lines (the README: in the
    section of its first runnable block, its front page being about the project)."""
    text = page.path.read_text(encoding="utf-8")
    body = re.sub(r"\A---\n.*?\n---\n", "", text, flags=re.S)  # front matter
    body = re.sub(r"<!--.*?-->", "", body, flags=re.S)
    head = " ".join(body.strip().splitlines()[1 : 1 + FIRST_LINES])
    first = page.runnable(RUN)[0] if page.runnable(RUN) else None
    if page.path == ROOT / "README.md" and first is not None:
        before = text.splitlines()[: first.line - 1]
        start = max(i for i, line in enumerate(before) if line.startswith("#"))
        head = " ".join(before[start:] + first.body.splitlines())
    return "checkout" in head


@pytest.mark.parametrize(
    "page", _params([p for p in PARSED if any(CHECKOUT_CODE.search(b.body) for b in p.blocks)])
)
def test_a_page_whose_commands_need_the_checkout_says_so_first(page: Page) -> None:
    assert _says_checkout(page), f"{page.name}: its commands run from the checkout; say so first"


@pytest.mark.parametrize("page", _params([p for p in PARSED if p.blocks]))
def test_every_block_is_code_that_runs_or_marked(page: Page) -> None:
    for block in page.blocks:
        where = f"{page.name}:{block.line}"
        assert block.lang, f"{where}: a fence without a language (python, bash, text, yaml, ...)"
        assert block.lang in RUN | NOT_CODE, f"{where}: unknown language {block.lang!r}"
        if block.skip is not None:
            assert block.skip != "(no reason)", f"{where}: a skipped block says why"
            assert block.lang in RUN, f"{where}: {block.lang} is not run anyway: drop the mark"


def test_the_parser_finds_marks_cells_and_fences(tmp_path) -> None:
    page = tmp_path / "p.md"
    page.write_text(
        "# T\n\n<!-- snippets: checkout -->\n\n```python\nx = 1\n```\n\n"
        "<!-- snippet: skip an install -->\n```bash\npip install x\n```\n\n"
        "```{code-cell} python\n:tags: [remove-cell]\nimport os\n```\n\n"
        "```{code-cell} python\n:tags: [hide-output]\n\ny = x\n```\n\n"
        "<!-- snippet: file a.yaml -->\n```yaml\nname: a\n```\n\n```{include} x.md\n```\n",
        encoding="utf-8",
    )
    parsed = parse(page)
    assert parsed.checkout and not parsed.slow
    assert [(b.lang, b.skip, b.file) for b in parsed.blocks] == [
        ("python", None, None),
        ("bash", "an install", None),
        ("{code-cell}", None, None),
        ("yaml", None, "a.yaml"),
    ]
    assert parsed.blocks[2].body == "y = x\n"
    assert [b.line for b in parsed.runnable(RUN)] == [5, 19]
