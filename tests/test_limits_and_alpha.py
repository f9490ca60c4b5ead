"""Memory budget (reach_icr.limits) and the alpha = 1 corner of the inclusion tests."""

from __future__ import annotations

import pytest
from scipy.spatial import ConvexHull

import reach_icr as ri
from reach_icr import limits
from reach_icr.errors import InvalidParameterError, ProblemTooLargeError


@pytest.mark.parametrize("text,expected", [("512M", 512 * 2**20), ("8G", 8 * 2**30), ("8GB", 8 * 2**30),
                                           ("2000000000", 2_000_000_000), ("1.5K", 1536)])
def test_budget_from_the_environment(monkeypatch, text, expected):
    monkeypatch.setenv("REACH_ICR_MEMORY_BUDGET", text)
    assert limits.memory_budget() == expected


def test_budget_fraction_default_and_bad_values(monkeypatch):
    monkeypatch.delenv("REACH_ICR_MEMORY_BUDGET", raising=False)
    assert limits.memory_budget() == int(limits.DEFAULT_FRACTION * limits.physical_memory())
    monkeypatch.setenv("REACH_ICR_MEMORY_BUDGET", "0.25")
    assert limits.memory_budget() == int(0.25 * limits.physical_memory())
    for bad in ("lots", "-1G", "0", "nanG", "3Q"):
        monkeypatch.setenv("REACH_ICR_MEMORY_BUDGET", bad)
        with pytest.raises(InvalidParameterError, match="REACH_ICR_MEMORY_BUDGET"):
            limits.memory_budget()


def test_hull_facet_estimate_is_an_overestimate_of_qhull():
    """The estimate that refuses large hulls never under-counts real grasp hulls (second method: Qhull)."""
    obj = ri.get_object("sphere")
    for edges in (4, 8, 16, 24):
        ws = ri.primitive_wrenches(obj, mu=0.5, n_edges=edges)
        for seed in range(3):
            g = ri.random_grasp(ws, 3, seed=seed)
            W = ws.of(g)
            assert len(ConvexHull(W).simplices) <= limits.hull_facets(len(W), W.shape[1])


def test_requests_over_the_budget_are_refused_before_allocating(monkeypatch):
    monkeypatch.setenv("REACH_ICR_MEMORY_BUDGET", "64M")
    obj = ri.get_object("sphere")
    with pytest.raises(ProblemTooLargeError, match=r"lower --edges") as e:
        ri.primitive_wrenches(obj, mu=0.5, n_edges=20000)
    assert "MiB" in str(e.value) and "REACH_ICR_MEMORY_BUDGET" in str(e.value)
    ws = ri.primitive_wrenches(obj, mu=0.5, n_edges=200)
    with pytest.raises(ProblemTooLargeError, match="convex hull of 600 grasp wrenches"):
        ri.grasp_quality(ws.of([0, 100, 200]))
    ell = ri.get_object("ellipse")
    ws2 = ri.primitive_wrenches(ell, mu=0.45, n_edges=300)
    with pytest.raises(ProblemTooLargeError, match="grasp-space facet table"):
        ri.optimal_icr(ws2, [0, 30])
    monkeypatch.setenv("REACH_ICR_MEMORY_BUDGET", "8G")
    assert ri.grasp_quality(ri.primitive_wrenches(obj, mu=0.5, n_edges=8).of([0, 100, 200])) is not None


@pytest.mark.parametrize("name,mu,fingers", [("sphere", 0.5, 3), ("bottle", 0.6, 4), ("parallelepiped", 0.3, 3),
                                             ("ellipse", 0.45, 2), ("polar", 0.45, 3)])
def test_alpha_one_keeps_every_initial_contact_in_its_region(name, mu, fingers):
    """At alpha = 1 the initial grasp has Q = Q0: each contact is in its own region (and the audit holds)."""
    ws = ri.primitive_wrenches(ri.get_object(name), mu=mu)
    for seed in range(3):
        g = ri.random_grasp(ws, fingers, seed=seed)
        for test in ("paper", "vertex", "convex"):
            icr = ri.compute_icr(ws, g, alpha=1.0, test=test)
            assert all(int(c) in set(r.tolist()) for c, r in zip(g, icr.regions)), (seed, test, icr.sizes)
            if test != "paper":
                assert icr.audit(samples=200, seed=seed).quality_fraction == 1.0
