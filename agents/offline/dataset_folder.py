"""The datasets folder of ``python -m agents.datasets``: checked before any episode is collected
(:func:`check_root`, :func:`check_target`), locked while a build writes into it
(:func:`build_lock`), and each dataset moved into place only once it is whole
(:func:`move_into_place`), so that an interrupt leaves no half-written dataset and an old one
is replaced only by a complete new one.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

#: The lock file a build holds in its datasets folder (:func:`build_lock`).
LOCK_FILE = ".agents-datasets.lock"


def check_root(root: str | Path) -> Path:
    """The datasets folder ``root``, created if missing, or a ValueError saying why it cannot
    hold datasets (a file, ``/proc/x``, ``/dev/full/x``, not writable): checked before any
    episode is collected, as ``evaluate.py`` checks its ``--out``."""
    path = Path(root)
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {str(path)!r} is a file: give a folder (it is created if missing)")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f"--out {str(path)!r} cannot be written: {err.strerror or err}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"--out {str(path)!r} is not writable")
    return path.resolve()


def check_target(root: str | Path, ident: str, overwrite: bool) -> Path:
    """The folder dataset ``ident`` will have under ``root`` (checked by :func:`check_root`);
    a ValueError if it exists and ``overwrite`` is False, before anything is collected."""
    target = check_root(root) / ident
    if target.exists() and not overwrite:
        raise ValueError(f"{str(target)!r} exists (--overwrite replaces it)")
    return target


def move_into_place(staging: Path, ident: str, target: Path, overwrite: bool) -> None:
    """Move the complete dataset ``staging/ident`` to ``target``, with Minari's namespace
    files where the target's namespaces lack them. An old dataset at ``target`` is renamed
    aside first and removed only once the new one is in place."""
    if target.exists() and not overwrite:
        raise ValueError(f"{str(target)!r} exists (--overwrite replaces it)")
    target.parent.mkdir(parents=True, exist_ok=True)
    parts = ident.split("/")
    for k in range(1, len(parts)):
        namespace = "/".join(parts[:k])
        meta = staging / namespace / "namespace_metadata.json"
        there = target.parents[len(parts) - 1 - k] / "namespace_metadata.json"
        if meta.is_file() and not there.exists():
            shutil.copy2(meta, there)
    old = target.with_name(f".{target.name}.old-{os.getpid()}")
    if target.exists():
        target.rename(old)
    try:
        (staging / ident).rename(target)
    except BaseException:
        if old.exists() and not target.exists():
            old.rename(target)  # the old dataset back, as it was
        raise
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def build_lock(root: str | Path) -> Iterator[Path]:
    """Hold the lock file ``root/.agents-datasets.lock`` (``flock``) while the block runs: two
    builds into one folder at once are refused, as one line, instead of ending in Minari's
    own error. The lock goes with the process, however it ends.

    Raises:
        ValueError: another build holds the lock, or ``root`` cannot hold datasets.
    """
    import fcntl

    path = check_root(root) / LOCK_FILE
    with path.open("a") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(
                f"another build is writing datasets into {str(path.parent)!r} (it holds "
                f"{str(path)!r}); wait for it to end or give another --out"
            ) from None
        try:
            yield path.parent
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


__all__ = ["LOCK_FILE", "build_lock", "check_root", "check_target", "move_into_place"]
