"""The site's pages made from the code itself: the env page and the scenario-file reference.

``_generated/env.md`` holds the env's class docstring (Gymnasium's sections), its registered ids,
the fields of :class:`~alkyl_gym.config.EnvConfig` and the constants of the control problem,
each with the value and the comment the code gives it, and the ``info`` keys of a real step;
``_generated/scenario_reference.md`` every field of a scenario file, its type, unit, limits and
default, read from the dataclasses of :mod:`alkyl_gym.scenarios` and from the bounds their
validators check (the ``check_support`` calls, found in their source).
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import io
import re
import sys
import textwrap
import tokenize
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the site's extensions beside it

from site_markdown import table

DOCS = Path(__file__).resolve().parents[1]
ROOT = DOCS.parent


def _roles_to_myst(text: str) -> str:
    """reST roles of a docstring (``:class:`~a.B```) as MyST roles (``{py:class}`~a.B```)."""
    return re.sub(r":(func|class|meth|mod|attr|data|obj):`", r"{py:\1}`", text)


#: a page of the site named by its repository path in running text (``docs/model.md``), not in
#: code nor as a link's target (also conf.py's, for the API reference's docstrings)
PAGE_PATH = re.compile(r"(?<![\w/`\[.-])(?<!\]\()docs/([\w/]+)\.md(?![\w`\]])")


def _page_links(text: str) -> str:
    """Repository paths of the site's pages in a docstring as links to those pages, titled as
    they are (for a page generated into ``docs/_generated/``); other paths are left alone."""
    docs = Path(__file__).resolve().parents[1]

    def link(m: re.Match[str]) -> str:
        page = docs / f"{m[1]}.md"
        if not page.is_file():
            return m[0]
        title = page.read_text(encoding="utf-8").partition("\n")[0].lstrip("# ").strip()
        return f"[{title}](../{m[1]}.md)"

    return PAGE_PATH.sub(link, text)


def _rst(doc: str | None, skip_summary: bool = False) -> str:
    """A reST docstring as a MyST block that Sphinx parses as reST (its tables, literal blocks
    and roles intact)."""
    text = inspect.cleandoc(doc or "")
    if skip_summary:
        text = text.partition("\n")[2].strip()
    return f"```{{eval-rst}}\n{text}\n```\n"


def _code(value: object) -> str:
    return f"`{value!r}`" if not isinstance(value, str) else f'`"{value}"`'


def _comments(source: str) -> dict[int, str]:
    """Line number -> the comment on it (without ``#``/``#:``), for a block of source."""
    out: dict[int, str] = {}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            out[tok.start[0]] = tok.string.lstrip("#").lstrip(":").strip()
    return out


def _documented_names(module: ModuleType) -> dict[str, str]:
    """Each top-level assignment of ``module``: name -> its ``#:`` comment block above and its
    comment on the same line, joined (what the code says about that constant)."""
    source = inspect.getsource(module)
    comments = _comments(source)
    lines = source.splitlines()
    out: dict[str, str] = {}
    previous_end = -1
    for node in ast.parse(source).body:
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign):
            targets = [node.target]
        else:
            continue
        names: list[str] = []
        for t in targets:
            elts = t.elts if isinstance(t, ast.Tuple) else [t]
            names += [e.id for e in elts if isinstance(e, ast.Name)]
        above: list[str] = []
        n = node.lineno - 1
        while n >= 1 and lines[n - 1].lstrip().startswith("#:"):
            above.insert(0, comments[n])
            n -= 1
        last = (node.end_lineno or node.lineno) + 1
        inline = [comments[k] for k in range(node.lineno, last) if k in comments]
        inline = [c for c in inline if c and not c.startswith(("noqa", "fmt:", "type:"))]
        text = " ".join(above + inline[:1])
        if not text and previous_end == node.lineno - 1:
            text = "as above"  # one comment block for a group of constants
        for i, name in enumerate(names):
            out[name] = text if i == 0 else "as above"
        previous_end = node.end_lineno or node.lineno
    return out


def _field_comments(cls: type) -> dict[str, str]:
    """Each field of dataclass ``cls``: the comment on its line and the ``#:`` block above."""
    source = textwrap.dedent(inspect.getsource(cls))
    comments = _comments(source)
    lines = source.splitlines()
    out: dict[str, str] = {}
    (node,) = ast.parse(source).body
    assert isinstance(node, ast.ClassDef)
    for item in node.body:
        if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
            above: list[str] = []
            n = item.lineno - 1
            while n >= 1 and lines[n - 1].lstrip().startswith("#:"):
                above.insert(0, comments[n])
                n -= 1
            inline = comments.get(item.lineno, "")
            out[item.target.id] = " ".join([*above, inline]).strip()
    return out


def _attributes(doc: str | None) -> dict[str, str]:
    """The ``Attributes:`` section of a Google-style docstring: name -> description."""
    out: dict[str, str] = {}
    if not doc:
        return out
    lines = inspect.cleandoc(doc).splitlines()
    try:
        start = lines.index("Attributes:")
    except ValueError:
        return out
    name = None
    for line in lines[start + 1 :]:
        if line and not line.startswith(" "):
            break
        m = re.match(r"^    (\w+): (.*)$", line)
        if m:
            name = m[1]
            out[name] = m[2]
        elif name and line.strip():
            out[name] += " " + line.strip()
    return out


def _unit(text: str) -> str:
    """The first ``[unit]`` of a description, or ``–``."""
    m = re.search(r"\[([^\]]+)\]", text)
    return m[1] if m else "–"


_OPS = {"ge": "≥", "gt": ">", "le": "≤", "lt": "<"}


def _loop_of(node: ast.AST, var: str, parents: dict[ast.AST, ast.AST]) -> ast.For | None:
    while node in parents:
        node = parents[node]
        if (
            isinstance(node, ast.For)
            and isinstance(node.target, ast.Name)
            and node.target.id == var
        ):
            return node
        if isinstance(node, ast.For) and isinstance(node.target, ast.Tuple):
            if any(isinstance(e, ast.Name) and e.id == var for e in node.target.elts):
                return node
    return None


def _checked_fields(arg: ast.AST, parents: dict[ast.AST, ast.AST], path: ast.AST) -> list[str]:
    """The field(s) a ``check_support(path, dist, ...)`` call checks, from its ``dist``."""
    if (
        isinstance(arg, ast.Attribute)
        and isinstance(arg.value, ast.Name)
        and arg.value.id == "self"
    ):
        return [arg.attr]
    if isinstance(arg, ast.Call) and getattr(arg.func, "id", None) == "getattr":
        var = arg.args[1]
        if isinstance(var, ast.Name) and (loop := _loop_of(arg, var.id, parents)):
            if isinstance(loop.iter, (ast.Tuple, ast.List)):
                return [e.value for e in loop.iter.elts if isinstance(e, ast.Constant)]
    if isinstance(arg, ast.Name) and (loop := _loop_of(arg, arg.id, parents)):
        return [
            n.attr
            for n in ast.walk(loop.iter)
            if isinstance(n, ast.Attribute)
            and isinstance(n.value, ast.Name)
            and n.value.id == "self"
        ]
    if isinstance(path, ast.Constant) and isinstance(path.value, str):
        return [path.value]
    raise ValueError(f"cannot tell which field {ast.unparse(arg)} is")


def checked_limits(func: Callable[..., Any]) -> dict[str, list[str]]:
    """Field -> the bounds that ``func`` checks on it with ``check_support`` (``["≥ 0", "≤ 1e+09",
    "integer"]``), read from its source and evaluated in its module: the code's own limits."""
    source = textwrap.dedent(inspect.getsource(func))
    tree = ast.parse(source)
    namespace = vars(sys.modules[func.__module__])
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    out: dict[str, list[str]] = {}
    for call in ast.walk(tree):
        if not (isinstance(call, ast.Call) and getattr(call.func, "id", None) == "check_support"):
            continue
        bounds = []
        for kw in call.keywords:
            # the bound as the validator writes it (a constant, an index of one, a negation),
            # evaluated among the names of its own module: the code's value, never a copy
            value = eval(compile(ast.Expression(kw.value), "<limit>", "eval"), namespace)
            if kw.arg == "integer":
                if value:
                    bounds.append("integer")
            elif kw.arg in _OPS:
                bounds.append(f"{_OPS[kw.arg]} {value:g}")
        for name in _checked_fields(call.args[1], parents, call.args[0]):
            out.setdefault(name, []).extend(bounds)
    return out


def _default(f: dataclasses.Field[Any]) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    if hasattr(value, "to_spec"):
        value = value.to_spec()
    elif hasattr(value, "to_dict"):
        value = value.to_dict()
    if value == () or value == {}:
        return "none"
    if isinstance(value, (dict, list)):  # as a scenario file writes it
        import yaml

        return f"`{yaml.safe_dump(value, default_flow_style=True, width=1000).strip()}`"
    return _code(value)


def _type(f: dataclasses.Field[Any]) -> str:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    return f"`{t}`"


# -------------------------------------------------------------------------------- the env


def env_page() -> str:
    import gymnasium as gym

    import alkyl_gym
    from alkyl_gym import config, env
    from alkyl_gym.physics import operating

    doc = inspect.cleandoc(env.AlkylationEnv.__doc__ or "")
    summary, _, body = doc.partition("\n")
    out = [f"{summary.strip()}\n", _page_links(_roles_to_myst(body)).strip() + "\n"]

    out.append("\n## Registered ids\n")
    rows = []
    for env_id in (alkyl_gym.ENV_ID, alkyl_gym.ENV_ID_V0):
        spec = gym.spec(env_id)
        rows.append(
            [
                f"`{env_id}`",
                f"`{spec.entry_point}`",
                f"`{spec.vector_entry_point}`",
                _code(spec.kwargs) if spec.kwargs else "none",
            ]
        )
    out.append(table(["id", "entry point", "vector entry point", "arguments"], rows))

    out.append("\n## Arguments in detail\n")
    out.append(
        "The fields of {py:class}`~alkyl_gym.config.EnvConfig` (pass them to `gymnasium.make` "
        "or as `config=EnvConfig(...)`), with the defaults and comments of the code:\n\n"
    )
    notes = _field_comments(config.EnvConfig)
    rows = [
        [
            f"`{f.name}`",
            _type(f),
            _default(f),
            _unit(notes.get(f.name, "")),
            re.sub(r"^\[[^\]]*\]\s*", "", notes.get(f.name, "")),
        ]
        for f in dataclasses.fields(config.EnvConfig)
    ]
    out.append(table(["field", "type", "default", "unit", "meaning"], rows))

    out.append("\n## Constants\n")
    out.append(
        "What the env's limits and scalings are, as defined in "
        "{py:mod}`alkyl_gym.physics.operating` and {py:mod}`alkyl_gym.config`:\n\n"
    )
    rows = []
    for module in (operating, config):
        notes = _documented_names(module)
        for name, note in notes.items():
            if name.isupper():
                rows.append([f"`{name}`", _code(getattr(module, name)), note])
    out.append(table(["constant", "value", "meaning"], rows))

    out.append("\n## The default env, as made\n")
    e = gym.make(alkyl_gym.ENV_ID)
    _, info = e.reset(seed=0)
    _, _, _, _, step_info = e.step(e.action_space.sample())
    out.append(
        '`gymnasium.make("Alkylation-v1")` at this build:\n\n'
        f"- action space: `{e.action_space}`\n"
        f"- observation space: `{e.observation_space}`\n"
        f"- episode: {e.unwrapped.config.n_steps} steps of {e.unwrapped.config.dt:g} s\n"
        f"- `info` keys at reset: {', '.join(f'`{k}`' for k in info)}\n"
        f"- `info` keys after a step: {', '.join(f'`{k}`' for k in step_info)}\n"
    )
    e.close()
    return "".join(out)


# -------------------------------------------------------------------- the scenario file


def scenario_reference() -> str:
    from alkyl_gym.scenarios import distributions, profiles, spec, uncertainty

    out = []
    sc = spec.Scenario
    attrs = _attributes(sc.__doc__)
    limits = checked_limits(sc.__post_init__)
    # the checks that are not distribution bounds, with the constants they use
    limits.setdefault("name", []).append(f"1–{spec.MAX_NAME_LENGTH} printable characters, no `/`")
    limits.setdefault("description", []).append(
        f"at most {spec.MAX_DESCRIPTION_LENGTH} printable characters"
    )
    limits.setdefault("split", []).append("one of " + ", ".join(f"`{s}`" for s in spec.SPLITS))
    limits.setdefault("params", []).append(
        "names of `ReactorParams` scalars; each value valid for `ReactorParams` and at most "
        f"{spec.MAX_PARAM_FACTOR:g} × its nominal value, a positive one at least "
        f"{spec.MIN_PARAM_FACTOR:g} × (`T_in` excepted; the concentrations may be 0); a "
        "profile's reach stays within the same bounds; the first "
        f"{spec.CHECKED_DRAWS} draws each start at a steady state"
    )
    limits["rate_limit"] = ["`null` (none) or " + " and ".join(limits.get("rate_limit", []))]
    out.append("## Top-level fields\n\n")
    out.append(
        "A scenario file is a YAML (`.yaml`, `.yml`) or JSON (`.json`) mapping of these fields, "
        f"at most {spec.MAX_FILE_BYTES:,} bytes; every field is optional. `Dist` is a number or "
        "a distribution (below).\n\n"
    )
    rows = [
        [
            f"`{f.name}`",
            _type(f),
            _unit(attrs.get(f.name, "")),
            "; ".join(limits.get(f.name, [])) or "–",
            _default(f),
            _roles_to_myst(attrs.get(f.name, "")),
        ]
        for f in dataclasses.fields(sc)
    ]
    out.append(table(["field", "type", "unit", "limits", "default", "meaning"], rows))
    out.append(
        "\n`splits: {train: {...}, test: {...}}` holds per-split fields that replace the shared "
        "ones whole; the env's `split` picks one.\n"
    )

    out.append("\n## Distributions\n\n")
    out.append(_rst(distributions.__doc__, skip_summary=True) + "\n")
    rows = [["number", "`0.1`", inspect.cleandoc(distributions.Fixed.__doc__ or "")]]
    for kind, cls in distributions._KINDS.items():
        rows.append(
            [f"`{kind}`", f"`{{{kind}: [low, high]}}`", inspect.cleandoc(cls.__doc__ or "")]
        )
    rows.append(
        [
            "`mixture`",
            "`{mixture: [dist, ...]}`",
            inspect.cleandoc(distributions.Mixture.__doc__ or ""),
        ]
    )
    out.append(
        table(["form", "written", "meaning"], [[a, b, _roles_to_myst(c)] for a, b, c in rows])
    )

    out.append("\n## Profiles\n\n")
    out.append(_rst(profiles.__doc__, skip_summary=True) + "\n")
    targets = ", ".join(f"`{t}`" for t in profiles.TARGETS)
    relative = ", ".join(f"`{t}`" for t in profiles.RELATIVE_TARGETS)
    for kind, cls in profiles.PROFILE_TYPES.items():
        doc = _rst(cls.__doc__)
        lim = checked_limits(cls.validate)
        units = dict(re.findall(r"``(\w+)`` \[([^\]]+)\]", inspect.cleandoc(cls.__doc__ or "")))
        out.append(f"### `type: {kind}`\n\n{doc}\n")
        rows = [["`target`", "`str`", "–", f"one of {targets}", "required"]]
        for f in dataclasses.fields(cls):
            if f.name == "target":
                continue
            bounds = list(lim.get(f.name, []))
            if f.name in ("amplitude", "bound"):
                bounds.append(
                    f"on {relative}: > −1 (a relative offset keeps its parameter positive)"
                )
            rows.append(
                [
                    f"`{f.name}`",
                    _type(f),
                    units.get(f.name, "–" if f.type == "bool" else "as the target"),
                    "; ".join(bounds) or "–",
                    _default(f),
                ]
            )
        out.append(table(["field", "type", "unit", "limits", "default"], rows))
        out.append("\n")

    out.append("## Uncertainty\n\n")
    u = uncertainty.Uncertainty
    out.append(_rst(u.__doc__) + "\n")
    notes = _field_comments(u)
    lim = checked_limits(u.validate)
    rows = [
        [
            f"`uncertainty.{f.name}`",
            _type(f),
            _unit(notes.get(f.name, "")) if notes.get(f.name) else "× nominal",
            "; ".join(lim.get(f.name, [])) or "–",
            _default(f),
        ]
        for f in dataclasses.fields(u)
    ]
    out.append(table(["field", "type", "unit", "limits", "default"], rows))
    return "".join(out)
