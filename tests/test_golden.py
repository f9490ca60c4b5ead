"""Golden outputs: the planner's results do not change under restructuring (tests/golden/record.py).

Each case is re-run and compared with its recording: structure, integers and strings exactly,
floats to 1e-9 relative (``golden_cases.differences``; other library builds change last bits),
except timing fields and keys added since the recording: a value present in the recording must be
present and equal in the new output.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

GOLDEN = Path(__file__).resolve().parent / "golden"
sys.path.insert(0, str(GOLDEN))

import golden_cases as gc  # noqa: E402
import record  # noqa: E402


def differences(old, new, path="$") -> list[str]:
    """Where ``new`` differs from ``old`` (keys only in ``new`` and timing fields are ignored)."""
    return gc.differences(old, new, path, record.TIMING_KEYS)


def test_differences_sees_changes_and_ignores_timing_and_new_keys():
    old = {"a": [1, 2.5], "timing_s": {"total": 1.0}, "b": {"c": "x"}}
    assert differences(old, {"a": [1, 2.5], "timing_s": {"total": 9.0}, "b": {"c": "x", "new": 1}}) == []
    assert differences(old, {"a": [1, 2.5000001], "b": {"c": "x"}}) == ["$.a[1]: 2.5 became 2.5000001"]
    assert differences(old, {"a": [1, 2.5 * (1 + 1e-14)], "b": {"c": "x"}}) == []  # last bits of another build
    assert differences(old, {"a": [1, 2.5]}) == ["$.b: missing"]
    assert differences({"n": 1}, {"n": 1.0}) == ["$.n: 1 became 1.0"]


@pytest.mark.parametrize("name", record.CASES)
def test_golden_output_unchanged(name, tmp_path):
    expected = json.loads((GOLDEN / f"{name}.json").read_text())
    got = json.loads(json.dumps(record.compute(name, tmp_path), sort_keys=True))
    diffs = differences(expected, got)
    assert not diffs, f"{len(diffs)} difference(s) from tests/golden/{name}.json, first: " + "; ".join(diffs[:8])
