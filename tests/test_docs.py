"""The documentation: the README's promises, CI's build of the site, and the generators behind
the site's pages (docs/_ext), which must follow the code they read rather than a copy of it.

The site itself is built by CI (``.ci/run``: ``sphinx-build -W``); these checks need no Sphinx.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
#: The README's front-page budget (what it is, a figure, setup, an example, a table, links).
MAX_README_LINES = 150
BUILD_COMMAND = "sphinx-build -W --keep-going -b html docs docs/_build/html"


def _module(name: str) -> ModuleType:
    """A module of docs/_ext, imported by path (the site's extensions are not a package)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, DOCS / "_ext" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _readme_commands() -> list[str]:
    """The shell commands of the README's bash blocks, comments dropped."""
    blocks = re.findall(r"```bash\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    lines = [line.split("#", 1)[0].strip() for block in blocks for line in block.splitlines()]
    return [line for line in lines if line]


# --------------------------------------------------------------------------- the README and CI


def test_readme_is_a_front_page() -> None:
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_README_LINES
    assert "pip install torch==2.13.0 && pip install -e '.[all]' && python evaluate.py" in text
    assert re.search(r"!\[[^\]]+\]\(docs/figures/[\w/]+\.png\)", text), "the README lost its figure"
    for target in re.findall(r"\]\(([^)#\s]+)", text):
        if not re.match(r"[a-z]+:", target):
            assert (ROOT / target).exists(), f"the README links to a missing {target}"


def test_ci_runs_the_readme_test_command_first_then_the_checks_then_the_site() -> None:
    readme = _readme_commands()
    (test_command,) = [c for c in readme if c.endswith("python -m pytest")]
    assert "'.[all,dev,distributed,docs]'" in test_command  # the tests' install builds the site
    assert BUILD_COMMAND in readme
    run = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    steps = [line for line in run if line and not line.startswith(("#", "set ", "cd "))]
    assert steps == [
        test_command,
        "ruff check .",
        "ruff format --check .",
        "mypy",
        "lint-imports",
        BUILD_COMMAND,
    ]


def test_readme_table_is_the_shipped_leaderboards() -> None:
    generate = _module("generate")
    table = generate.readme_table(generate.load_leaderboard())
    assert table in README.read_text(encoding="utf-8"), (
        "the README's leaderboard table differs from docs/data/leaderboard/leaderboard.json: "
        "paste `python docs/_ext/generate.py`'s output"
    )


def test_readme_challengers_table_is_the_shipped_data() -> None:
    """The three challengers side by side: test rows of leaderboard.json, held-out plants of
    docs/data/finetune/validation.json."""
    generate = _module("generate")
    table = generate.challengers_table(generate.load_leaderboard())
    assert "challenger_robust" in table and "48 held-out plants" in table
    assert table in README.read_text(encoding="utf-8"), (
        "the README's challengers table differs from the shipped data: "
        "paste `python docs/_ext/generate.py`'s output"
    )


def test_readme_sentences_under_its_table_are_the_shipped_leaderboards() -> None:
    generate = _module("generate")
    sentence = generate.readme_headline(generate.load_leaderboard()).strip()
    text = " ".join(README.read_text(encoding="utf-8").split())
    assert sentence in text, (
        "the README's sentences under its table differ from the shipped leaderboard's: paste "
        f"`python docs/_ext/generate.py`'s last line:\n{sentence}"
    )


def test_the_docs_extra_installs_what_conf_py_loads() -> None:
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    (extra,) = re.findall(r"^docs = \[(.*)\]$", pyproject, re.M)
    names = {re.split(r"[<>=\[]", n.strip().strip('"'))[0] for n in extra.split(",")}
    assert {"sphinx", "furo", "myst-parser", "myst-nb", "sphinx-argparse"} <= names
    conf = (DOCS / "conf.py").read_text(encoding="utf-8")
    assert 'html_theme = "furo"' in conf and '"myst_nb"' in conf and '"sphinxarg.ext"' in conf


# --------------------------------------------------------------------------- the site's links


@pytest.mark.parametrize(
    ("link", "source", "page", "expected"),
    [
        # a repository file the site includes becomes its page, anchor kept
        ("../REPRODUCTION.md#1-transfer", DOCS, DOCS, "reproduction.md#1-transfer"),
        ("agents/README.md#the-generalist", ROOT, DOCS, "agents.md#the-generalist"),
        # a page or figure of docs/ stays itself, relative to the including page
        ("../docs/figures/bound_load.png", ROOT / "agents", DOCS, "figures/bound_load.png"),
        ("scenarios.md#seeds", DOCS, DOCS / "families", "../scenarios.md#seeds"),
        # a file that is no page loses its link, keeps its text
        ("../baselines/tuned.json", DOCS, DOCS, None),
        ("data/challenger/examples.md", DOCS, DOCS, None),
        # what does not exist is left for Sphinx to report
        ("no_such_page.md", DOCS, DOCS, "no_such_page.md"),
        ("https://docs.ray.io", DOCS, DOCS, "https://docs.ray.io"),
    ],
)
def test_links_are_rewritten_to_the_pages_that_show_them(
    link: str, source: Path, page: Path, expected: str | None
) -> None:
    site_links = _module("site_links")
    out = site_links.rewrite_links(f"see [the file]({link}).\n", source, page)
    assert out == (f"see [the file]({expected}).\n" if expected else "see the file.\n")


def test_links_in_code_blocks_are_left_alone() -> None:
    site_links = _module("site_links")
    text = "```python\nx = d[k](../REPRODUCTION.md)\n```\n"
    assert site_links.rewrite_links(text, DOCS, DOCS) == text


# ------------------------------------------------------------------- pages made from the code


def test_limits_are_read_from_the_validators() -> None:
    from alkyl_gym.scenarios import profiles, spec, uncertainty

    generate = _module("generate")
    limits = generate.checked_limits(spec.Scenario.__post_init__)
    assert limits["noise_std"] == ["≥ 0", f"≤ {spec.MAX_NOISE_STD:g}"]
    assert limits["delay"] == ["≥ 0", f"≤ {spec.MAX_DELAY:g}", "integer"]
    assert limits["rate_limit"] == ["> 0"]
    assert generate.checked_limits(profiles.Ramp.validate)["duration"] == [
        f"≥ {profiles.MIN_TIME:g}",
        f"≤ {profiles.MAX_TIME:g}",
    ]
    u = generate.checked_limits(uncertainty.Uncertainty.validate)
    assert u["E_shift"] == [f"≥ {-uncertainty.MAX_E_SHIFT:g}", f"≤ {uncertainty.MAX_E_SHIFT:g}"]
    assert set(u) == {f.name for f in dataclasses.fields(uncertainty.Uncertainty)}


def test_a_check_it_cannot_place_fails_the_build() -> None:
    from alkyl_gym.scenarios.distributions import check_support

    def validate(self: object) -> None:
        check_support(str(self), self.values()[0], ge=0.0)  # type: ignore[attr-defined]

    with pytest.raises(ValueError, match="cannot tell which field"):
        _module("generate").checked_limits(validate)


def test_scenario_reference_has_every_field() -> None:
    from alkyl_gym.scenarios import profiles, spec, uncertainty

    page = _module("generate").scenario_reference()
    for f in dataclasses.fields(spec.Scenario):
        assert f"| `{f.name}` |" in page
    for kind, cls in profiles.PROFILE_TYPES.items():
        assert f"### `type: {kind}`" in page
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in page
    for f in dataclasses.fields(uncertainty.Uncertainty):
        assert f"| `uncertainty.{f.name}` |" in page


def test_env_page_has_the_docstring_the_config_and_the_info_keys() -> None:
    import gymnasium as gym

    import alkyl_gym
    from alkyl_gym.config import EnvConfig

    page = _module("generate").env_page()
    for section in (
        "Action Space",
        "Observation Space",
        "Rewards",
        "Episode End",
        "Version History",
    ):
        assert f"## {section}" in page
    for f in dataclasses.fields(EnvConfig):
        assert f"| `{f.name}` |" in page
    env = gym.make(alkyl_gym.ENV_ID)
    env.reset(seed=0)
    *_, info = env.step(env.action_space.sample())
    assert all(f"`{key}`" in page for key in info)


def test_every_family_has_its_figure_and_the_figures_show_the_pages_best_agent() -> None:
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    generate = _module("generate")
    sys.path.insert(0, str(DOCS / "scripts"))
    try:
        import family_figures
    finally:
        sys.path.remove(str(DOCS / "scripts"))
    lb = generate.load_leaderboard()
    figure_agents = family_figures.best_agents()
    for name in SCENARIO_FAMILIES:
        assert (generate.FAMILY_FIGURES / f"{name}.png").is_file(), (
            f"no figure for {name}: python docs/scripts/family_figures.py --families {name}"
        )
        assert figure_agents.get(name) == generate.best_agent(lb, name)


def test_the_cli_reference_captures_the_datasets_parser() -> None:
    parser = _module("cli_parsers").datasets_parser()
    assert parser.prog == "python -m agents.datasets"
    assert {"--kind", "--scenario", "--episodes", "--out"} <= set(parser._option_string_actions)
    # the capture leaves argparse as it was
    assert argparse.ArgumentParser().parse_args([]) == argparse.Namespace()
