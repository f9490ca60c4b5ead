"""Results do not change: fixed-seed ICR, extension and Table I/II outputs against the goldens
recorded before the restructuring (``tests/golden/``, made by ``tests/golden_cases.py``).

Exact comparison of indices, counts and structure; floats to 1e-9 relative
(``golden_cases.differences``: other library builds change last bits), timing fields excluded.
The default suite checks a representative subset; ``-m slow`` checks every case.
"""

from __future__ import annotations

import golden_cases as gc
import pytest


def _params(keys, fast, ids):
    return [pytest.param(k, id=ids(k), marks=() if k in fast else pytest.mark.slow) for k in keys]


_ICR_FAST = set(gc.icr_keys(fast_only=True))


@pytest.fixture(scope="module")
def golden_icr():
    return gc.load("icr")


@pytest.fixture(scope="module")
def golden_extension():
    return gc.load("extension")


def test_golden_files_cover_every_case(golden_icr, golden_extension):
    assert set(golden_icr) == {gc.icr_key_str(k) for k in gc.icr_keys()}
    assert set(golden_extension) == {gc.extension_key_str(c) for c in gc.EXTENSION_CASES}
    assert len(gc.icr_keys()) == 2 * 30 * 3  # 30 results per inclusion test on the box and the bottle


@pytest.mark.parametrize("key", _params(gc.icr_keys(), _ICR_FAST, gc.icr_key_str))
def test_icr_matches_golden(key, golden_icr):
    k = gc.icr_key_str(key)
    assert not gc.golden_differences(k, golden_icr[k], gc.icr_case(*key))


@pytest.mark.parametrize(
    "key", _params(gc.audit_keys(), {k for k in gc.audit_keys() if k[3] in gc.AUDIT_FAST_SEEDS}, gc.icr_key_str))
def test_audit_matches_golden(key):
    k = gc.icr_key_str(key)
    assert not gc.golden_differences(k, gc.load("audit")[k], gc.audit_case(*key))


_EXT_FAST = {gc.EXTENSION_CASES[i] for i in gc.EXTENSION_FAST}


@pytest.mark.parametrize("case", _params(gc.EXTENSION_CASES, _EXT_FAST, gc.extension_key_str))
def test_extension_matches_golden(case, golden_extension):
    k = gc.extension_key_str(case)
    assert not gc.golden_differences(k, golden_extension[k], gc.extension_case(case))


def test_table1_rows_match_golden_fast():
    assert not gc.differences(gc.load("table1")["fast"], gc.table1(gc.TABLE1_FAST))


def test_table2_rows_match_golden_fast():
    assert not gc.differences(gc.load("table2")["fast"], gc.table2(gc.TABLE2_FAST))


@pytest.mark.slow
def test_table1_rows_match_golden_3_trials():
    assert not gc.differences(gc.load("table1")["full"], gc.table1(gc.TABLE1_FULL))


@pytest.mark.slow
def test_table2_rows_match_golden_3_trials():
    assert not gc.differences(gc.load("table2")["full"], gc.table2(gc.TABLE2_FULL))


def test_runs_encoding_round_trips():
    import numpy as np

    rng = np.random.default_rng(0)
    a = np.unique(rng.integers(0, 500, 200))
    back = np.concatenate([np.arange(s, e) for s, e in gc.runs(a)])
    assert np.array_equal(back, a)
    assert gc.runs([]) == []


def test_rounding_sensitive_cases_still_compare_everything_else():
    old = {"grasp": [1, 2, 3], "quality": 0.5, "sizes": [51, 29, 1], "volume": 1479, "regions": [[[0, 29]]]}
    moved = {**old, "sizes": [51, 28, 1], "volume": 1428, "regions": [[[0, 28]]]}
    key = next(iter(gc.ROUNDING_SENSITIVE))
    assert gc.golden_differences(key, old, moved) == []
    assert gc.golden_differences("box/other", old, moved) != []  # any other key: exact
    assert gc.golden_differences(key, old, {**moved, "volume": 1300}) == [
        "$.volume: 1479 became 1300 (more than 5%)"]
    assert gc.golden_differences(key, old, {**moved, "grasp": [1, 2, 4]}) == ["$.grasp[2]: 3 became 4"]
