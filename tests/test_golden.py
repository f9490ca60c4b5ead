"""Golden outputs: the planner's results do not change under restructuring (tests/golden/record.py).

Each case is re-run and compared with its recording exactly (``==`` on the parsed JSON, floats
included), except timing fields and keys added since the recording: a value present in the
recording must be present and equal in the new output.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

GOLDEN = Path(__file__).resolve().parent / "golden"
sys.path.insert(0, str(GOLDEN))

import record  # noqa: E402


def differences(old, new, path="$") -> list[str]:
    """Where ``new`` differs from ``old`` (keys only in ``new`` and timing fields are ignored)."""
    if isinstance(old, dict):
        if not isinstance(new, dict):
            return [f"{path}: was a dict, now {type(new).__name__}"]
        out = []
        for k, v in old.items():
            if k in record.TIMING_KEYS:
                continue
            if k not in new:
                out.append(f"{path}.{k}: missing")
            else:
                out.extend(differences(v, new[k], f"{path}.{k}"))
        return out
    if isinstance(old, list):
        if not isinstance(new, list) or len(new) != len(old):
            size = len(new) if isinstance(new, list) else "-"
            return [f"{path}: list of {len(old)} became {type(new).__name__} of {size}"]
        return [d for j, (a, b) in enumerate(zip(old, new)) for d in differences(a, b, f"{path}[{j}]")]
    return [] if old == new and type(old) is type(new) else [f"{path}: {old!r} became {new!r}"]


def test_differences_sees_changes_and_ignores_timing_and_new_keys():
    old = {"a": [1, 2.5], "timing_s": {"total": 1.0}, "b": {"c": "x"}}
    assert differences(old, {"a": [1, 2.5], "timing_s": {"total": 9.0}, "b": {"c": "x", "new": 1}}) == []
    assert differences(old, {"a": [1, 2.5000000001], "b": {"c": "x"}}) == ["$.a[1]: 2.5 became 2.5000000001"]
    assert differences(old, {"a": [1, 2.5]}) == ["$.b: missing"]
    assert differences({"n": 1}, {"n": 1.0}) == ["$.n: 1 became 1.0"]


@pytest.mark.parametrize("name", record.CASES)
def test_golden_output_unchanged(name, tmp_path):
    expected = json.loads((GOLDEN / f"{name}.json").read_text())
    got = json.loads(json.dumps(record.compute(name, tmp_path), sort_keys=True))
    diffs = differences(expected, got)
    assert not diffs, f"{len(diffs)} difference(s) from tests/golden/{name}.json, first: " + "; ".join(diffs[:8])
