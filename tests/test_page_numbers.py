"""The numbers that the pages' sentences state agree with the data they come from.

Tables and the results page's summary are generated (docs/_ext/generate.py); the sentences
written by hand are checked here: every ratio to the observer-PI stated as "0.85× on `load`"
against the shipped ``leaderboard.json`` (the policy is the last one the sentence names), every
count of the families against the registry, and the run time of ``python evaluate.py`` stated on
the README and Getting started against the one measurement the leaderboard page records.
"""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from alkyl_gym.scenarios import SCENARIO_FAMILIES

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
LEADERBOARD = DOCS / "data" / "leaderboard" / "leaderboard.json"
#: the pages a reader meets; the research logs and the changelog are records of their own runs
PAGES = [
    ROOT / "README.md",
    ROOT / "agents" / "README.md",
    *sorted(DOCS.glob("*.md")),
    *sorted((DOCS / "tutorials").glob("*.md")),
]
NUMBER_WORDS = ("zero one two three four five six seven eight nine ten eleven twelve").split()
#: "0.85× on `load`", "0.88× [0.83, 0.93] on `delayed`"
RATIO = re.compile(r"(?<![\d.–-])(\d+\.\d+)× (?:\[[^\]]*\] )?on `([\w@]+)`")
#: a count of the families as a whole: "the nine families", "all 9 families", "nine families ("
FAMILY_COUNT = re.compile(
    r"\b(?:the|all|of|each of the|its|on all)\s+(\w+)\s+(?:scenario\s+)?families\b", re.I
)
#: "about 2 min on two cores" after "python evaluate.py" in the README and Getting started
RUN_TIME = re.compile(r"about (\d+(?:\.\d+)?) min on two cores")
MEASURED = re.compile(r"`python evaluate\.py` took (\d+)–(\d+) s end to end")


def _generate() -> ModuleType:
    spec = importlib.util.spec_from_file_location("generate", DOCS / "_ext" / "generate.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("generate", module)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def record() -> dict[str, Any]:
    return json.loads(LEADERBOARD.read_text(encoding="utf-8"))


def _prose(path: Path) -> str:
    """A page's sentences: no code blocks, no HTML comments, no tables."""
    text = re.sub(
        r"^(`{3,}|~{3,}).*?^\1\s*$", "", path.read_text(encoding="utf-8"), flags=re.M | re.S
    )
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("|"))


def ratio_claims(text: str, policies: set[str]) -> list[tuple[str, str, str]]:
    """``(policy, family, stated value)`` of every "0.85× on `family`" in ``text``: the policy
    is the last registered one named in backticks before it, in the same paragraph."""
    out = []
    for para in re.split(r"\n\s*\n", text):
        for m in RATIO.finditer(para):
            named = [
                n for n in re.findall(r"`([\w@]+)(?: †)?`", para[: m.start()]) if n in policies
            ]
            if named and m[2] in SCENARIO_FAMILIES:
                out.append((named[-1], m[2], m[1]))
    return out


def test_the_ratio_checker_reads_sentences_as_a_reader_does() -> None:
    text = (
        "`nmpc` is 0.85× on `nominal`, 0.88× [0.83, 0.93] on `delayed`; tuned per family "
        "(`nmpc@family`) 0.70× on `load`.\n\nAnd `x` 1.5× on `noisy`."
    )
    assert ratio_claims(text, {"nmpc", "nmpc@family"}) == [
        ("nmpc", "nominal", "0.85"),
        ("nmpc", "delayed", "0.88"),
        ("nmpc@family", "load", "0.70"),
    ]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_ratio_a_sentence_states_is_the_shipped_leaderboards(page: Path, record) -> None:
    rows = {(r["policy"], r["scenario"]): r["isec_ratio"] for r in record["rows"]}
    policies = {p for p, _ in rows}
    wrong = []
    for policy, family, stated in ratio_claims(_prose(page), policies):
        decimals = len(stated.split(".")[1])
        actual = rows.get((policy, family))
        if actual is None or f"{actual:.{decimals}f}" != stated:
            wrong.append(f"{policy} on {family}: the page says {stated}×, the data {actual}")
    assert wrong == []


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_count_of_the_families_is_the_registrys(page: Path) -> None:
    n = len(SCENARIO_FAMILIES)
    for m in FAMILY_COUNT.finditer(_prose(page)):
        word = m[1].lower()
        if word in NUMBER_WORDS or word.isdigit():
            count = int(word) if word.isdigit() else NUMBER_WORDS.index(word)
            assert count == n, f"{page.name}: {m[0]!r}, but there are {n} families"


def test_the_run_time_is_one_number_and_the_measured_one() -> None:
    stated = {
        p.name: RUN_TIME.findall(p.read_text(encoding="utf-8"))
        for p in (ROOT / "README.md", DOCS / "getting_started.md")
    }
    assert all(stated.values()), f"a page does not state the run time: {stated}"
    (minutes,) = {float(m) for found in stated.values() for m in found}
    measured = MEASURED.search((DOCS / "leaderboard.md").read_text(encoding="utf-8"))
    assert measured, "docs/leaderboard.md records no measured run time of python evaluate.py"
    low, high = int(measured[1]), int(measured[2])
    assert low <= minutes * 60 <= high * 1.1, (minutes, low, high)


def test_the_results_summary_names_a_classical_controller_that_beats_the_best_agent(
    record,
) -> None:
    gen = _generate()
    lb = gen.load_leaderboard()
    family = "uncertain"
    agent_rows = [r for r in lb.rows if r["scenario"] == family and r["kind"] == "agent"]
    best = min(agent_rows, key=lambda r: r["isec_mean"])
    classical = next(
        r for r in lb.rows if r["scenario"] == family and r["policy"] == "observer_pi@family"
    )
    headline, _ = gen.results_summary(lb)
    # said where (and only where) it holds: move the classical row above or below the best agent
    for ratio, said in ((best["isec_ratio"] * 0.9, True), (best["isec_ratio"] * 1.1, False)):
        classical["isec_ratio"] = ratio
        headline, _ = gen.results_summary(lb)
        assert (f"`{family}` ({ratio:.3f} against `{best['policy']}`'s" in headline) is said
    n = len(record["meta"]["scenarios"])
    assert f"each of the {NUMBER_WORDS[n]} families" in headline


def test_the_readme_sentence_follows_the_head_to_head() -> None:
    gen = _generate()
    lb = gen.load_leaderboard()
    for h in lb.head_to_head:
        h["verdict"] = "RL loses"
    assert "and the NMPC on none." in gen.readme_headline(lb) or "and the NMPC on none;" in (
        gen.readme_headline(lb)
    )
    lb.head_to_head[0]["verdict"] = "RL wins"
    lb.head_to_head[1]["verdict"] = "tie"
    said = gen.readme_headline(lb)
    assert f"the NMPC on one (a tie on `{lb.head_to_head[1]['scenario']}`)" in said
    assert f"on {NUMBER_WORDS[len(lb.head_to_head) - 2]} of the" in said
