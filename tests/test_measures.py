"""Regions in millimetres (:mod:`reach_icr.icr.measures`) against brute force."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from reach_icr import errors
from reach_icr.geometry.objects import from_trimesh
from reach_icr.icr.measures import region_centre, region_depths, region_tolerance


@pytest.fixture(scope="module")
def sphere():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ReachICRWarning)
        return from_trimesh(trimesh.creation.icosphere(4, 0.04), surface="sampled", spacing=0.002, seed=0)


def _ragged_regions(obj, count, seed):
    """Regions of 1 to ~60 points with ragged rims (points kept within a jittered radius)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        c = int(rng.integers(obj.n_points))
        r = rng.uniform(0.001, 0.008)
        d = np.linalg.norm(obj.points - obj.points[c], axis=1)
        region = np.flatnonzero(d <= r * rng.uniform(0.7, 1.3, obj.n_points))
        yield region, int(region[rng.integers(region.size)])


def _full_graph(obj):
    ip, ix = obj.neighbor_indptr, obj.neighbor_indices
    rows = np.repeat(np.arange(obj.n_points), np.diff(ip))
    return csr_matrix((np.linalg.norm(obj.points[rows] - obj.points[ix], axis=1), ix, ip))


def _reference(obj, region, contact):
    """The definitions on the whole graph: (depths of the region's points, tolerance at contact)."""
    g = _full_graph(obj)
    inside = np.zeros(obj.n_points, bool)
    inside[region] = True
    depth = dijkstra(g, directed=False, indices=np.flatnonzero(~inside), min_only=True)[region]
    d = dijkstra(g, directed=False, indices=int(contact))
    ok = d[inside][d[inside] < d[~inside].min()]
    return depth, (float(ok.max()) if ok.size else 0.0)


def test_depths_and_tolerance_match_the_whole_graph(sphere):
    """They are computed on the region and its ring of outside neighbours only: the same values
    as shortest paths on the whole graph."""
    for region, contact in _ragged_regions(sphere, 30, seed=5):
        depth, tol = _reference(sphere, region, contact)
        assert np.allclose(region_depths(sphere, region), depth, rtol=1e-12, atol=0)
        assert region_tolerance(sphere, region, contact) == pytest.approx(tol, rel=1e-12, abs=0)


def _tolerances(obj, region):
    """``(m,)``: the tolerance at every point of ``region``, by the definition on the whole graph
    (one Dijkstra per region point, as :func:`_reference` reads each)."""
    inside = np.zeros(obj.n_points, bool)
    inside[region] = True
    d = dijkstra(_full_graph(obj), directed=False, indices=region)
    d_in = np.where(d[:, inside] < d[:, ~inside].min(axis=1, keepdims=True), d[:, inside], -np.inf)
    return np.maximum(d_in.max(axis=1), 0.0)


def test_region_centre_is_the_point_of_largest_tolerance(sphere):
    for region, contact in _ragged_regions(sphere, 40, seed=1):
        tol = _tolerances(sphere, region)  # brute force, whole graph
        c = region_centre(sphere, region, contact)
        assert c in region
        assert region_tolerance(sphere, region, c) == pytest.approx(tol.max(), abs=1e-12)
        depth = region_depths(sphere, region)
        tied = np.flatnonzero(tol >= tol.max() * (1 - 1e-9))
        assert depth[np.searchsorted(region, c)] == depth[tied].max()  # ties go to the deeper point


def test_region_centre_beats_the_deepest_point_on_a_small_region(sphere):
    """The deepest point of a few-point region can have tolerance 0 (no region point nearer than
    its nearest outside point): found among the regions above, the centre is then another point."""
    seen = 0
    for region, contact in _ragged_regions(sphere, 300, seed=2):
        depth = region_depths(sphere, region)
        deepest = int(region[np.argmax(depth)])
        if region.size > 1 and region_tolerance(sphere, region, deepest) == 0.0:
            best = max(region_tolerance(sphere, region, int(p)) for p in region)
            if best > 0.0:
                assert region_tolerance(sphere, region, region_centre(sphere, region, contact)) == best
                seen += 1
    assert seen > 0, "no such region drawn: the case this test is for did not occur"


def test_region_centre_of_a_region_covering_everything_keeps_the_contact(sphere):
    everything = np.arange(sphere.n_points)
    assert region_centre(sphere, everything, 17) == 17
    assert region_centre(sphere, [5], 5) == 5


def test_tolerance_bound_holds_for_every_sub_region_and_point(sphere):
    """The pose score's bound once the regions are grown: no sub-region (what confirmation and
    clearance leave) has a larger tolerance around any of its points (brute force)."""
    from reach_icr.planning.scoring import tolerance_bound_mm

    rng = np.random.default_rng(3)
    regions = [r for r, _ in _ragged_regions(sphere, 12, seed=4)]
    contacts = [int(r[0]) for r in regions]
    for a in range(0, 12, 3):
        regs, cons = regions[a:a + 3], contacts[a:a + 3]
        bound = tolerance_bound_mm(sphere, regs, cons)
        best = min(max(1e3 * region_tolerance(sphere, r, int(p)) for p in r) for r in regs)
        assert bound == pytest.approx(best, abs=1e-9)
        for _ in range(10):  # sub-regions: each point kept with probability 0.8, around any kept point
            subs = [r[rng.random(r.size) < 0.8] for r in regs]
            if any(s.size == 0 for s in subs):
                continue
            worst = min(max(1e3 * region_tolerance(sphere, s, int(p)) for p in s) for s in subs)
            assert worst <= bound + 1e-9
        depth_bound = min(1e3 * float(np.max(region_depths(sphere, r))) for r in regs)
        assert bound < depth_bound  # tighter than the regions' depths


def test_region_centre_is_exact_where_path_sums_tie():
    """On the built-in bottle's regular mesh a region point and an outside point can lie at the
    same distance, summed in two orders that differ by an ulp; the centre's search must read the
    tolerance as region_tolerance does (brute force over every region point). Region 42 of this
    seeded draw is such a case (it picked a point 0.03 mm short of the best before the fix)."""
    from reach_icr.geometry.objects import get_object

    bottle = get_object("bottle")
    rng = np.random.default_rng(1)
    for i in range(50):
        c = int(rng.integers(bottle.n_points))
        r = rng.uniform(0.003, 0.02)
        d = np.linalg.norm(bottle.points - bottle.points[c], axis=1)
        region = np.flatnonzero(d <= r * rng.uniform(0.7, 1.3, bottle.n_points))
        contact = int(region[rng.integers(region.size)])
        if i < 35:
            continue
        best = max(region_tolerance(bottle, region, int(p)) for p in region)
        centre = region_centre(bottle, region, contact)
        assert region_tolerance(bottle, region, centre) == pytest.approx(best, rel=1e-9), i
