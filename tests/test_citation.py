"""CITATION.cff: valid Citation File Format 1.2 in the keys a citation needs, and in step with
the project (its version, licence and the paper's title as the pages give it)."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

import alkyl_gym

ROOT = Path(__file__).resolve().parents[1]
CFF = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))


def _person_or_entity(author: dict[str, object]) -> bool:
    """CFF 1.2's two kinds of author: a person (``family-names``) or an entity (``name``)."""
    return isinstance(author.get("family-names") or author.get("name"), str)


def test_citation_has_the_keys_cff_1_2_requires() -> None:
    assert CFF["cff-version"] == "1.2.0"
    for key in ("message", "title", "authors"):
        assert CFF.get(key), f"CITATION.cff lacks `{key}`"
    assert CFF["type"] == "software"
    assert CFF["authors"] and all(_person_or_entity(a) for a in CFF["authors"]), CFF["authors"]
    for ref in CFF["references"]:
        assert ref.get("type") and ref.get("title"), ref
        assert ref.get("authors") and all(_person_or_entity(a) for a in ref["authors"]), ref


def test_citation_matches_the_project() -> None:
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")  # no tomllib on 3.10
    (licence,) = re.findall(r'^license = \{ text = "([^"]+)" \}$', pyproject, re.M)
    assert str(CFF["version"]) == alkyl_gym.__version__
    assert CFF["license"] == licence


def test_citation_names_the_paper_as_the_model_page_does() -> None:
    model = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    (title,) = set(re.findall(r'\*"(Temperature control via[^"]+)"', " ".join(model.split())))
    (paper,) = [r for r in CFF["references"] if r["type"] == "article"]
    assert paper["title"] == title
    # no venue or year the paper's text does not give
    assert not {"journal", "year", "doi", "volume"} & set(paper)
