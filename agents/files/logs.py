"""A run folder's CSV logs (``logs/validation.csv``): one row appended per entry, the header
with the first, so that a run that is resumed or interrupted keeps one readable file."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def append_row(path: Path, header: Sequence[str], row: Sequence[Any]) -> None:
    """Append ``row`` to the CSV file ``path``, writing ``header`` first if the file is new."""
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(header)
        w.writerow(row)
