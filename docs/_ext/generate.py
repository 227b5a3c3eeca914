"""The pages of the site that are made from the code and the shipped data, at every build.

Written before Sphinx reads the sources (``builder-inited``), so that a page cannot disagree with
what it describes:

- ``_generated/env.md``: the env's class docstring (Gymnasium's sections), its registered ids,
  the fields of :class:`~alkyl_gym.config.EnvConfig` and the constants of the control problem,
  each with the value and the comment the code gives it, and the ``info`` keys of a real step;
- ``_generated/scenario_reference.md``: every field of a scenario file, its type, unit, limits and
  default, read from the dataclasses of :mod:`alkyl_gym.scenarios` and from the bounds their
  validators check (the ``check_support`` calls, found in their source);
- ``families/``: one page per built-in scenario family, its splits as they load, its figure
  (``docs/figures/families/``, made by ``docs/scripts/family_figures.py``) and its row of the
  shipped leaderboard;
- ``_generated/leaderboard_*.md``: the tables of the shipped ``leaderboard.json``.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the site's extensions beside it

from code_pages import checked_limits, env_page, scenario_reference  # noqa: F401
from results_text import best_agent, readme_headline, results_summary
from site_markdown import HEADER as _HEADER  # noqa: F401  (the pages' first line)
from site_markdown import cell as _cell  # noqa: F401
from site_markdown import table as _table
from site_markdown import write as _write

DOCS = Path(__file__).resolve().parents[1]
ROOT = DOCS.parent
GENERATED = DOCS / "_generated"
FAMILY_PAGES = DOCS / "families"
#: The leaderboard the site shows: ``python evaluate.py``'s output, shipped with the docs.
LEADERBOARD_JSON = DOCS / "data" / "leaderboard" / "leaderboard.json"
FAMILY_FIGURES = DOCS / "figures" / "families"

# ------------------------------------------------------------------------ the leaderboard


def load_leaderboard() -> Any:
    """The shipped ``leaderboard.json`` as the leaderboard's own :class:`Leaderboard` record, so
    that its tables render exactly as ``python evaluate.py`` renders them (without the
    per-episode values, which the JSON does not hold: the columns paired on them stay empty)."""
    from alkyl_gym.leaderboard.record import Leaderboard

    doc = json.loads(LEADERBOARD_JSON.read_text(encoding="utf-8"))
    nan = float("nan")
    rows = [{k: nan if v is None else v for k, v in r.items()} for r in doc["rows"]]
    return Leaderboard(
        rows=rows,
        examples={},
        meta=doc["meta"],
        per_episode={},
        aggregates=doc.get("aggregates") or {},
        head_to_head=doc.get("head_to_head") or [],
        contender=doc.get("contender") or [],
    )


def _drop_empty_columns(table: list[str]) -> list[str]:
    """A Markdown table without the columns that hold no value (``–``) in any row."""
    cells = [[c.strip() for c in line.strip().strip("|").split("|")] for line in table]
    width = len(cells[0])
    if any(len(r) != width for r in cells):
        return table  # a cell with a pipe of its own: leave the table as it is
    keep = [j for j in range(width) if any(r[j] not in ("–", "") for r in cells[2:])]
    return ["| " + " | ".join(r[j] for j in keep) + " |" for r in cells]


def _sections(markdown: str) -> dict[str, str]:
    """``leaderboard.md`` cut at its headings: heading -> the text under it (tables with an
    empty column lose it; headings moved down so that the including page owns the top)."""
    out: dict[str, str] = {}
    title = ""
    lines: list[str] = []
    for line in [*markdown.splitlines(), "## end"]:
        if line.startswith("#"):
            out[title] = "\n".join(_without_empty_columns(lines)).strip() + "\n"
            title, lines = line.lstrip("#").strip(), []
        else:
            lines.append(line)
    return out


def _without_empty_columns(lines: list[str]) -> list[str]:
    out: list[str] = []
    table: list[str] = []
    for line in [*lines, ""]:
        if line.startswith("|"):
            table.append(line)
            continue
        if table:
            out += _drop_empty_columns(table)
            table = []
        out.append(line)
    return out[:-1]


def readme_table(lb: Any) -> str:
    """The README's one summary table: per family the best agent against the observer-PI
    (the "Who wins" verdict) and against ``nmpc@family`` on the NMPC's seeds (the head-to-head),
    from the shipped leaderboard. ``tests/test_docs.py`` checks that the README holds it."""
    from alkyl_gym.leaderboard.render import to_markdown

    sections = _sections(to_markdown(lb))
    who = [line for line in sections["Who wins"].splitlines() if line.startswith("|")][2:]
    cells = {c[0]: c for c in ([x.strip() for x in line.strip("|").split("|")] for line in who)}
    rival = {h["scenario"]: h for h in lb.head_to_head}
    rows = []
    for fam in lb.meta["scenarios"]:
        if fam not in cells:
            continue
        c = cells[fam]
        h = rival.get(fam)
        versus = "–"
        if h is not None:
            r = h["ratio"]
            versus = f"{r['value']:.3f} [{r['ci_low']:.3f}, {r['ci_high']:.3f}]: **{h['verdict']}**"
        rows.append([fam, f"`{c[1]}`", c[3], c[4], versus, c[6]])
    first = lb.head_to_head[0] if lb.head_to_head else {"rival": "nmpc@family", "episodes": "its"}
    return _table(
        [
            "family",
            "best agent",
            "× observer_pi",
            "verdict",
            f"× {first['rival']} ({first['episodes']} seeds)",
            "headroom closed",
        ],
        rows,
    )


#: The learned challengers the README sets side by side: the specialist, the robust student
#: and its fine-tuning (docs/research/finetune.md).
CHALLENGERS = ("challenger", "challenger_robust", "challenger_finetuned")
#: Their validation costs on held-out plants of the declared distribution (and the nmpc's).
FINETUNE_VALIDATION = ROOT / "docs" / "data" / "finetune" / "validation.json"


def challengers_table(lb: Any) -> str:
    """Per family, each challenger's mean ISEC against the observer-PI on the leaderboard's
    test seeds, and a last row: against the ``nmpc`` on the 48 held-out plants of the declared
    distribution (validation seeds, ``docs/data/finetune/validation.json``)."""
    import numpy as np

    from alkyl_gym.leaderboard.cells import fmt_ci
    from alkyl_gym.metrics import paired_ratio

    names = [n for n in CHALLENGERS if any(r["policy"] == n for r in lb.rows)]
    cells = {(r["policy"], r["scenario"]): fmt_ci(r, "isec", True) for r in lb.rows}
    rows = [[fam, *(cells.get((n, fam), "–") for n in names)] for fam in lb.meta["scenarios"]]
    costs = json.loads(FINETUNE_VALIDATION.read_text(encoding="utf-8"))["costs"]
    keys = {"challenger_finetuned": "runs/ft/kl_s1/best"}
    held_out = []
    for n in names:
        e = paired_ratio(
            np.array(costs[keys.get(n, n)]["physical"]), np.array(costs["nmpc"]["physical"])
        )
        held_out.append(f"{e.value:.3f} [{e.ci_low:.3f}, {e.ci_high:.3f}] × nmpc")
    rows.append(["48 held-out plants", *held_out])
    return _table(["family (× observer_pi)", *(f"`{n}`" for n in names)], rows)


#: The sections of ``leaderboard.md`` that the leaderboard page shows, in order, by the start of
#: their titles (the rest names the registered roles' policies); the per-family tables go to
#: the family pages and the controllers' settings to the baselines page.
OVERVIEW_SECTIONS = (
    "Who wins",
    "ISEC relative to observer_pi (lower is better)",
    "Across the families",
    "RL against the NMPC",
    "The contender against the NMPC",
)


def leaderboard_pages(lb: Any) -> dict[str, str]:
    from alkyl_gym.leaderboard.render import to_markdown

    sections = _sections(to_markdown(lb))
    titles = {s: next((t for t in sections if t.startswith(s)), None) for s in OVERVIEW_SECTIONS}
    missing = [s for s, t in titles.items() if t is None] + [
        s for s in ("Controllers",) if s not in sections
    ]
    if missing:
        raise ValueError(f"leaderboard.md has no section {missing}: update docs/_ext/generate.py")
    (intro,) = [v for k, v in sections.items() if k.startswith("Leaderboard:")]
    overview = [intro, *(f"## {t}\n\n{sections[t]}" for t in titles.values() if t)]
    pages = {"leaderboard_overview.md": "\n".join(overview)}
    pages["leaderboard_controllers.md"] = sections["Controllers"]
    pages["leaderboard_headline.md"], pages["leaderboard_summary.md"] = results_summary(lb)
    for name in lb.meta["scenarios"]:
        pages[f"leaderboard_{name}.md"] = sections.get(name, "")
    return pages


# ------------------------------------------------------------------ the scenario families


#: The columns of a family's table on its page, of the 16 that ``leaderboard.md`` has: the
#: ranking, the cost and its ratios, the regret, and the plant's spec (a page's width: at 16
#: columns the table scrolled sideways on a 1600 px screen).
FAMILY_COLUMNS = (
    "#",
    "policy",
    "ISEC [K² s]",
    "× observer_pi",
    "score",
    "regret [K² s]",
    "headroom closed",
    "time in ±1 K",
    "settling [s]",
    "ms / step",
)


def family_columns(table: str, columns: Sequence[str] = FAMILY_COLUMNS) -> str:
    """The Markdown ``table`` (its first lines, up to a blank one) with only ``columns``."""
    text, sep, rest = table.partition("\n\n")
    lines = text.strip().splitlines()

    def cells(line: str) -> list[str]:
        return [c.strip() for c in line.strip().strip("|").split(" | ")]

    header = cells(lines[0])
    missing = [c for c in columns if c not in header]
    if missing:
        raise ValueError(
            f"the leaderboard's family table has no column {missing} (it has {header}): "
            "update FAMILY_COLUMNS in docs/_ext/generate.py"
        )
    keep = [header.index(c) for c in columns]
    rows = [cells(line) for line in lines]
    if any(len(r) != len(header) for r in rows):
        raise ValueError(f"a row of the family table has not {len(header)} cells: {text}")
    out = "\n".join("| " + " | ".join(r[i] for i in keep) + " |" for r in rows)
    return out + sep + rest


def family_page(name: str, lb: Any | None) -> str:
    import yaml

    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    splits = SCENARIO_FAMILIES[name]
    test = splits["test"]
    out = [f"# {name}\n\n{test.description[:1].upper() + test.description[1:]}.\n\n"]
    figure = FAMILY_FIGURES / f"{name}.png"
    if figure.is_file():
        out.append(
            f"```{{figure}} ../figures/families/{name}.png\n:alt: a test episode of {name}\n\n"
            f"The first test episode of `{name}` (made by `docs/scripts/family_figures.py`): "
            "what the scenario does to the plant, then the reactor temperature and the coolant "
            "under the tuned observer-PI, the NMPC tuned for the family (`nmpc@family`, played "
            "back from its shipped cache) and the family's best agent on the shipped "
            "leaderboard.\n```\n\n"
        )
    if lb is not None:
        out.append("## On the leaderboard\n\n")
        best = best_agent(lb, name)
        if best:
            out.append(f"The best agent on `{name}/test` is `{best}`. ")
        out.append(
            "The family's rows of the [shipped leaderboard](../results.md) "
            "(how to read them: [The leaderboard](../leaderboard.md)):\n\n"
        )
        table = leaderboard_pages(lb)[f"leaderboard_{name}.md"]
        # the section opens with the family's description, which heads this page already
        out.append(family_columns(table[table.index("|") :]) + "\n")
        out.append(
            "\nThe other columns (IAE, the largest error, violations, saturation, terminations) "
            "are in `leaderboard.md` and `leaderboard.csv` of the run "
            "([what each holds](../leaderboard.md)).\n"
        )
    for split in ("train", "test"):
        text = yaml.safe_dump(
            splits[split].to_dict(),
            sort_keys=False,
            allow_unicode=True,
            default_flow_style=None,
            width=96,
        )
        out.append(f"## The {split} split\n\n```yaml\n{text.rstrip()}\n```\n\n")
    out.append(
        'Either split is `gymnasium.make("Alkylation-v1", scenario='
        f'"{name}", split="test")` (or `split="train"`); the fields are those of the '
        "[scenario-file reference](../scenario_reference.md).\n"
    )
    return "".join(out)


def family_index(names: Sequence[str]) -> str:
    """The families as a gallery: a card per family, its figure and its test split's line."""
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    out = [
        "# Scenario families\n\n"
        "Each built-in family has a `train` and a held-out `test` split; the leaderboard scores "
        "every policy on `test`. How the families differ, and how to write one's own: "
        "[Scenarios](../scenarios.md). Each card opens the family's page: its splits, its first "
        "test episode under the baselines and the best agent, and its rows of the leaderboard.\n\n"
        "::::{grid} 1 2 3 3\n:gutter: 3\n\n"
    ]
    for n in names:
        line = SCENARIO_FAMILIES[n]["test"].description
        figure = FAMILY_FIGURES / f"{n}.png"
        image = f":img-top: ../figures/families/{n}.png\n:img-alt: a test episode of {n}\n"
        out.append(
            f":::{{grid-item-card}} {n}\n:link: {n}\n:link-type: doc\n"
            + (image if figure.is_file() else "")
            + f"\n{line[:1].upper() + line[1:]}.\n:::\n\n"
        )
    out.append("::::\n\n```{toctree}\n:hidden:\n:maxdepth: 1\n\n")
    out += [f"{n}\n" for n in names]
    out.append("```\n")
    return "".join(out)


# ------------------------------------------------------------------------------- baselines


def baselines_table() -> str:
    """Every registered baseline (:data:`baselines.POLICIES`): name, description, how scored."""
    import baselines
    from baselines.cache import CACHE_EPISODES
    from baselines.cached_rows import known_rows

    cached = known_rows()
    rows = []
    for name, entry in baselines.POLICIES.items():
        how = (
            f"replayed from its shipped cache (the first {CACHE_EPISODES} test seeds)"
            if name in cached
            else "run on every test seed"
        )
        rows.append([f"`{name}`" + (" †" if entry.privileged else ""), entry.description, how])
    for name, make in cached.items():
        if name not in baselines.POLICIES:  # a reference that is no controller: the bound
            row = make()
            how = f"read from its shipped cache (the first {CACHE_EPISODES} test seeds)"
            rows.append([f"`{name}`" + (" †" if row.privileged else ""), row.description, how])
    return _table(["name", "what it is", "scored on the leaderboard"], rows)


# ---------------------------------------------------------------------------------- agents


def algorithms_table() -> str:
    """Every algorithm of the registry (agents/registry.py), as ``train.py --algo`` takes it."""
    from agents import registry

    rows = [
        (
            f"`{a.name}`",
            a.kind,
            a.summary,
            f"`{a.policy}`" if a.policy else "",
            ", ".join(
                x
                for x, on in (("--init", a.finetune), ("privileged_critic", a.privileged_critic))
                if on
            ),
        )
        for a in registry.ALGORITHMS.values()
    ]
    kinds = "\n".join(f"- **{k}**: {v}" for k, v in registry.KINDS.items())
    return (
        "The algorithms `train.py --algo` takes, from the registry (`agents/registry.py`):\n\n"
        + _table(("algo", "kind", "what", "policy", "also takes"), rows)
        + "\n"
        + kinds
        + "\n"
    )


# ---------------------------------------------------------------------------------- Sphinx


def generate_all() -> None:
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    _write(GENERATED / "env.md", env_page())
    _write(GENERATED / "scenario_reference.md", scenario_reference())
    _write(GENERATED / "baselines.md", baselines_table())
    _write(GENERATED / "algorithms.md", algorithms_table())
    lb = load_leaderboard() if LEADERBOARD_JSON.is_file() else None
    if lb is not None:
        for name, text in leaderboard_pages(lb).items():
            _write(GENERATED / name, text)
    names = list(SCENARIO_FAMILIES)
    _write(FAMILY_PAGES / "index.md", family_index(names))
    for name in names:
        _write(FAMILY_PAGES / f"{name}.md", family_page(name, lb))
    stale = {p for p in FAMILY_PAGES.glob("*.md")} - {
        FAMILY_PAGES / f"{n}.md" for n in [*names, "index"]
    }
    for p in stale:
        p.unlink()


if __name__ == "__main__":  # python docs/_ext/generate.py: the README's table, to paste
    sys.path.insert(0, str(ROOT))
    print(readme_table(load_leaderboard()), end="")
    print()
    print(readme_headline(load_leaderboard()), end="")
    print()
    print(challengers_table(load_leaderboard()), end="")


def _builder_inited(app: Any) -> None:
    generate_all()


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _builder_inited)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
