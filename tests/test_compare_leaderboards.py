"""benchmarks/compare_leaderboards.py: the before/after check of a refactoring can fail."""

from __future__ import annotations

import json

from benchmarks import compare_leaderboards as cmp


def _doc(isec: float, commit: str = "abc", path: str = "/a/agents/trained/x") -> dict:
    return {
        "meta": {
            "git_commit": commit,
            "wall_time_s": 1.0,
            "seeds": [1, 2],
            "policies": {"x": {"path": path}},
        },
        "columns": ["policy", "isec_mean"],
        "rows": [{"policy": "x", "isec_mean": isec}],
    }


def test_identical_but_for_provenance(tmp_path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_doc(1.5)))
    b.write_text(json.dumps(_doc(1.5, commit="def", path="/b/agents/trained/x")))
    assert cmp.main([str(a), str(b), "--roots", "/a", "/b"]) == 0
    assert cmp.main([str(a), str(b)]) == 1  # the paths differ without the roots


def test_a_changed_number_or_order_is_reported(tmp_path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_doc(1.5)))
    b.write_text(json.dumps(_doc(1.5 + 1e-15)))
    assert cmp.main([str(a), str(b)]) == 1
    assert cmp.differences({"p": 1, "q": 2}, {"q": 2, "p": 1}) == [
        "/: keys ['p', 'q'] != ['q', 'p']"
    ]
    assert cmp.differences([1, 2], [1, 2.0]) == ["[1]: 2 != 2.0"]
