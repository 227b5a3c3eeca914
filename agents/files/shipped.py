"""The shipped agents: the run folders in ``agents/trained/`` and their index,
``agents/trained/index.yml`` (written by :mod:`agents.files.export`)."""

from __future__ import annotations

from pathlib import Path

from alkyl_gym import yaml_io

#: Where the shipped agents live, and their index (name -> folder relative to it, and notes).
TRAINED_DIR = Path(__file__).resolve().parents[1] / "trained"
INDEX_FILE = TRAINED_DIR / "index.yml"


def shipped_agents() -> dict[str, Path]:
    """The trained agents shipped in the repository: name -> run folder (for :func:`load_policy`).

    Empty if none is shipped yet. The index is ``agents/trained/index.yml``.
    """
    if not INDEX_FILE.is_file():
        return {}
    index = yaml_io.load(INDEX_FILE.read_text()) or {}
    agents = index.get("agents", {}) or {}
    return {str(name): TRAINED_DIR / str(entry["path"]) for name, entry in agents.items()}
