"""The named choices: one registry per kind, and every front end takes its names from it."""

from __future__ import annotations

import pytest

from reach_icr import defaults
from reach_icr.errors import InvalidParameterError
from reach_icr.geometry.objects import get_object
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr.choices import CRITERIA, EXTENSION_METHODS, INCLUSION_TESTS, InclusionTest
from reach_icr.icr.extension import ExtensionOptions, extend_icr
from reach_icr.icr.grasp_space import CRITERIA as GRASP_SPACE_CRITERIA
from reach_icr.icr.regions import compute_icr, random_grasp
from reach_icr.registry import Registry


def test_registry_checks_names_and_lists_the_valid_ones():
    reg = Registry("fruit")
    reg.add(InclusionTest("apple", True, "round"))
    reg.add(InclusionTest("pear", False, "not round"))
    assert reg.names == ("apple", "pear") and len(reg) == 2 and "apple" in reg and "kiwi" not in reg
    assert reg.get("pear").sound is False
    assert reg.check("apple") == "apple"
    with pytest.raises(InvalidParameterError, match=r"unknown fruit 'kiwi': use one of apple, pear"):
        reg.check("kiwi")
    with pytest.raises(InvalidParameterError):
        reg.get(None)
    with pytest.raises(ValueError, match="twice"):
        reg.add(InclusionTest("apple", True, "again"))
    assert "apple: round" in reg.help()


def test_defaults_and_grasp_space_take_the_names_from_the_registries():
    assert defaults.TESTS == INCLUSION_TESTS.names == ("paper", "vertex", "convex")
    assert defaults.EXTENSION_METHODS == EXTENSION_METHODS.names == ("paper", "certified")
    assert defaults.EXTENSION_CRITERIA == CRITERIA.names == GRASP_SPACE_CRITERIA == ("quality", "fc")
    assert defaults.TEST in INCLUSION_TESTS and defaults.EXTENSION_METHOD in EXTENSION_METHODS


def test_soundness_flags_match_the_results():
    ws = primitive_wrenches(get_object("ellipse"), mu=0.45, n_edges=6)
    g = random_grasp(ws, 3, seed=1)
    for test in INCLUSION_TESTS:
        icr = compute_icr(ws, g, test=test.name)
        assert icr.sound_by_construction is test.sound
        if test.sound:  # a sound test's regions audit at 100%
            assert icr.audit(samples=300).sound
    with pytest.raises(InvalidParameterError, match="unknown inclusion test 'nope'"):
        compute_icr(ws, g, test="nope")
    icr = compute_icr(ws, g, test="convex")
    with pytest.raises(InvalidParameterError, match="unknown extension method 'nope'"):
        extend_icr(icr, method="nope")
    with pytest.raises(InvalidParameterError, match="unknown criterion 'nope'"):
        extend_icr(icr, criterion="nope")
    for method in EXTENSION_METHODS:
        ext = extend_icr(icr, method=method.name)
        assert all(set(a) <= set(b) for a, b in zip(icr.regions, ext.regions))
        if method.certified:
            assert ext.audit(samples=300).sound


def test_extension_options_are_checked_by_name():
    ws = primitive_wrenches(get_object("ellipse"), mu=0.45, n_edges=6)
    icr = compute_icr(ws, random_grasp(ws, 2, seed=0), test="convex")
    with pytest.raises(InvalidParameterError, match="unknown extension option"):
        extend_icr(icr, method="certified", roudns=2)
    with pytest.raises(InvalidParameterError, match="rounds must be an integer"):
        extend_icr(icr, method="certified", rounds="many")
    assert ExtensionOptions.from_keywords({"rounds": 2.0}).rounds == 2
    assert ExtensionOptions.from_keywords({}) == ExtensionOptions()
