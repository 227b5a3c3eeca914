"""Compare two ``leaderboard.json`` files: the same rows and numbers, ignoring provenance.

    python benchmarks/compare_leaderboards.py /tmp/lb_before/leaderboard.json results/leaderboard.json \
        --roots /tmp/old_checkout .

Ignored: what describes the run rather than its result (timestamps, wall and job times, the
command, git commit and dirty flag, package versions, platform, core count). Everything else
(rows, columns, seeds, scenario specs, controller settings, the bootstrap's settings, failures
and skipped seeds) must be identical, floats to the bit; an agent's path only up to the
checkout it lies in (``--roots``, one per file). Exits 1 and lists the differences
otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

#: ``meta`` keys that describe the run, not its result.
PROVENANCE = (
    "started_utc",
    "wall_time_s",
    "job_time_s",
    "ms_per_step",
    "command",
    "git_commit",
    "git_dirty",
    "versions",
    "platform",
    "cpu_count",
)


def _strip(doc: dict[str, Any], root: Path | None) -> dict[str, Any]:
    meta = {k: v for k, v in doc.get("meta", {}).items() if k not in PROVENANCE}
    if root is not None:
        for rec in meta.get("policies", {}).values():
            path = rec.get("path")
            if path and Path(path).is_relative_to(root.resolve()):
                rec["path"] = str(Path(path).relative_to(root.resolve()))
    return {**doc, "meta": meta}


def differences(a: Any, b: Any, where: str = "") -> list[str]:
    """Every place where ``a`` and ``b`` differ (dict key order included), as ``path: a != b``."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        if list(a) != list(b):
            out.append(f"{where or '/'}: keys {list(a)} != {list(b)}")
        for k in a.keys() & b.keys():
            out += differences(a[k], b[k], f"{where}/{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items != {len(b)}"]
        out = []
        for i, (x, y) in enumerate(zip(a, b)):
            out += differences(x, y, f"{where}[{i}]")
        return out
    if type(a) is not type(b) or a != b:
        return [f"{where}: {a!r} != {b!r}"]
    return []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument(
        "--roots", nargs=2, type=Path, metavar=("BEFORE", "AFTER"), default=(None, None)
    )
    args = ap.parse_args(argv)
    before, after = (
        _strip(json.loads(p.read_text()), root)
        for p, root in zip((args.before, args.after), args.roots)
    )
    diff = differences(before, after)
    for line in diff[:50]:
        print(line)
    rows = len(after.get("rows", []))
    if diff:
        print(f"{len(diff)} differences ({rows} rows)", file=sys.stderr)
        return 1
    print(f"identical: {rows} rows, {len(after['meta']['seeds'])} seeds (provenance ignored)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
