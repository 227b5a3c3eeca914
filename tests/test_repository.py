"""The repository stands on its own: nothing in it points to files outside it (the model it
implements is docs/model.md) or to the tickets of a tracker that is not part of it (a comment gives
the reason, not the ticket)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: What no file may contain, by why (the patterns are split so that this file does not match).
FORBIDDEN = {
    "the old specification outside the repository": re.compile("MODEL" + "_SPEC"),
    "a path outside the repository": re.compile(r"\.\./" + "shared|/work/" + "shared"),
    "a tracker's ticket number": re.compile(r"\b[Ii]ssues? #?\d+\b|#issue-\d+|-issue-\d+\b"),
}


def _files() -> list[Path]:
    """The repository's files: git's list where there is a checkout, else every file but caches."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, text=True
        ).stdout
        return [ROOT / name for name in out.split("\0") if name]
    except (OSError, subprocess.CalledProcessError):
        skip = {".git", "__pycache__", ".pytest_cache", ".mypy_cache", ".ruff_cache"}
        return [
            p for p in ROOT.rglob("*") if p.is_file() and not skip & set(p.relative_to(ROOT).parts)
        ]


def _offences(paths: list[Path]) -> list[str]:
    found = []
    for path in paths:
        if path == Path(__file__) or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:  # binary: a model, a figure
            continue
        for n, line in enumerate(text.splitlines(), 1):
            for why, pattern in FORBIDDEN.items():
                if pattern.search(line):
                    found.append(f"{path.relative_to(ROOT)}:{n}: {why}: {line.strip()[:80]}")
    return found


def test_the_patterns_catch_what_they_are_for() -> None:
    lines = [
        "see " + "MODEL" + "_SPEC.md §2",
        "in ../" + "shared/seeds/",
        "(issue 12)",
        "Issue 16's",
    ]
    lines += ["[x](README.md#the-generalist-issue-13)"]
    for line in lines:
        assert any(p.search(line) for p in FORBIDDEN.values()), line
    for line in ("the tissue 5 mm", "see docs/model.md", "issues are reported per reactor"):
        assert not any(p.search(line) for p in FORBIDDEN.values()), line


def test_nothing_points_outside_the_repository() -> None:
    assert _offences(_files()) == []


#: An absolute path of the machine that wrote a file (POSIX ``/a/b/...`` or Windows ``C:\...``),
#: not a URL's path, a unit (``K/s``) or a relative path (``agents/trained/x``).
ABSOLUTE_PATH = re.compile(r"(?<![\w.~:/\\-])(/(?:[\w.+-]+/)+[\w.+-]*|[A-Za-z]:\\[\w.+-]+)")
#: The shipped data: what a run wrote, copied into the repository.
SHIPPED_DATA = ("docs/data", "agents/trained")
TEXT_SUFFIXES = {".json", ".yml", ".yaml", ".txt", ".csv", ".md", ".log"}


def test_the_absolute_path_pattern_tells_machine_paths_from_the_rest() -> None:
    for text in ('"path": "/work/main/agents/trained/ppo_mixed"', "--out /tmp/cmp/x", r"C:\runs"):
        assert ABSOLUTE_PATH.search(text), text
    for text in (
        '"path": "agents/trained/ppo_mixed"',
        "https://minari.farama.org/main/api",
        "1.2 K/s, 3/4",
        "--out runs/cmp",
    ):
        assert not ABSOLUTE_PATH.search(text), text


def test_shipped_data_holds_no_absolute_path() -> None:
    found = []
    for path in _files():
        rel = path.relative_to(ROOT).as_posix()
        if not rel.startswith(SHIPPED_DATA) or path.suffix not in TEXT_SUFFIXES:
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if m := ABSOLUTE_PATH.search(line):
                found.append(f"{rel}:{n}: {m.group(1)}")
    assert found == [], "paths of the machine that wrote them:\n" + "\n".join(found[:20])
