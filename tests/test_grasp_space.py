"""Grasp space and optimal ICRs: against Qhull and against brute force over all boxes."""

from __future__ import annotations

import numpy as np
import pytest

from reach_icr import defaults
from reach_icr.errors import (
    GraspIndexError,
    InvalidParameterError,
    NotForceClosureError,
    ReachICRError,
)
from reach_icr.geometry.closure import grasp_quality
from reach_icr.geometry.objects import circle, ellipse, get_object, polar
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr.grasp_space import (
    GraspSpace,
    batched_quality,
    box_cells,
    check_box,
    cone_lower_bounds,
    cyclic_interval,
    largest_box_dense,
    optimal_icr,
    quality_and_normal,
)
from reach_icr.icr.regions import random_grasp


def _ws(obj, mu=0.45):
    return primitive_wrenches(obj, mu=mu, n_edges=6)


def _qhull_valid(ws, cells, threshold, criterion):
    q = np.array([grasp_quality(ws.of(c)) for c in cells])
    if criterion == "fc":
        return q > defaults.FACET_TOL
    return q >= threshold * (1 - defaults.QUALITY_RTOL) - 1e-12


def _intervals_containing(s, N):
    """Every cyclic interval containing s, as index arrays (the full circle once)."""
    out = [cyclic_interval(s, a, L - 1 - a, N) for L in range(1, N) for a in range(L)]
    out.append(cyclic_interval(s, 0, N - 1, N))
    return out


def _brute_best(valid, seed, contains=None):
    """Largest all-valid box containing seed (and the intervals ``contains``): enumerate the
    first p-1 axes' intervals, take the longest run around the seed on the last axis."""
    p, N = valid.ndim, valid.shape[0]
    ivs = [_intervals_containing(int(s), N) for s in seed[:-1]]
    if contains is not None:
        ivs = [[iv for iv in a if set(np.asarray(c).tolist()) <= set(iv.tolist())] for a, c in zip(ivs, contains)]
    best = 0

    def last_axis_best(line):
        s = int(seed[-1])
        if not line[s] or (contains is not None and not line[np.asarray(contains[-1])].all()):
            return 0
        if line.all():
            return N
        n_fwd = next(j for j in range(1, N) if not line[(s + j) % N]) - 1
        n_bwd = next(j for j in range(1, N) if not line[(s - j) % N]) - 1
        return n_fwd + n_bwd + 1

    def rec(axis, sub, vol):
        nonlocal best
        if axis == p - 1:
            line = sub.reshape(-1, N).all(axis=0)
            best = max(best, vol * last_axis_best(line))
            return
        for iv in ivs[axis]:
            nxt = np.take(sub, iv, axis=0).all(axis=0)
            if nxt[tuple(int(x) for x in seed[axis + 1 :])]:  # the seed cell must stay valid
                rec(axis + 1, nxt, vol * len(iv))

    rec(0, valid, 1)
    return best


def _grown_by_one(regions, N):
    """Each box one point larger than ``regions`` on one side of one axis (full axes skipped)."""
    for i, reg in enumerate(regions):
        if len(reg) == N:
            continue
        for grown in ((reg[0] - 1) % N, (reg[-1] + 1) % N):
            regs = list(regions)
            regs[i] = np.r_[reg, grown]
            yield regs


def _dense_valid(ws, p, threshold, criterion):
    N = ws.obj.n_points
    cells = np.indices((N,) * p).reshape(p, -1).T
    return _qhull_valid(ws, cells, threshold, criterion).reshape((N,) * p)


# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name,p", [("ellipse", 2), ("ellipse", 3), ("polar", 3), ("polar", 4)])
def test_batched_quality_matches_qhull(name, p):
    ws = _ws(get_object(name))
    rng = np.random.default_rng(p)
    cells = rng.integers(0, ws.obj.n_points, size=(1500, p))  # repeated indices included
    W = ws.wrenches[cells].reshape(len(cells), -1, 3)
    q, nrm = batched_quality(W, p)
    ref = np.array([grasp_quality(x) for x in W])
    np.testing.assert_allclose(q, ref, atol=1e-9)
    fc = ref > 1e-9
    assert 0.02 < fc.mean() < 0.98
    # the returned normal is the nearest facet's: the support there equals Q
    h = np.einsum("bkc,bc->bk", W[fc], nrm[fc]).max(axis=1)
    np.testing.assert_allclose(h, q[fc], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(nrm[fc], axis=1), 1.0, atol=1e-12)


def test_batched_quality_degenerate_is_zero():
    ws = _ws(ellipse(24))
    W = ws.wrenches[[[3, 3], [5, 5]]].reshape(2, -1, 3)  # one point twice: planar wrenches
    q, _ = batched_quality(W, 2)
    assert np.all(np.abs(q) < 1e-12)


@pytest.mark.parametrize(
    "obj,seed,criterion",
    [
        (ellipse(20), 0, "quality"),
        (ellipse(20), 1, "fc"),
        (circle(16), 2, "quality"),
        (polar(24), 3, "quality"),
        (polar(24), 4, "fc"),
    ],
)
def test_two_fingers_brute_force(obj, seed, criterion):
    ws = _ws(obj)
    for k in range(3):
        g = random_grasp(ws, 2, seed=10 * seed + k)
        res = optimal_icr(ws, g, alpha=0.5, criterion=criterion)
        valid = _dense_valid(ws, 2, res.threshold, criterion)
        assert res.volume == _brute_best(valid, g)
        cells = box_cells(res.regions)
        assert valid[tuple(cells.T)].all()


@pytest.mark.parametrize("obj", [ellipse(16), polar(15)], ids=["ellipse16", "polar15"])
def test_three_fingers_brute_force(obj):
    ws = _ws(obj)
    valid_fc = _dense_valid(ws, 3, 0.0, "fc")
    for k in range(2):
        g = random_grasp(ws, 3, seed=k)
        for criterion in ("quality", "fc"):
            res = optimal_icr(ws, g, alpha=0.5, criterion=criterion)
            valid = valid_fc if criterion == "fc" else _dense_valid(ws, 3, res.threshold, criterion)
            assert res.volume == _brute_best(valid, g)
            assert valid[tuple(box_cells(res.regions).T)].all()
            assert res.cells_evaluated < obj.n_points**3 / 2


def test_four_fingers_brute_force():
    ws = _ws(ellipse(8))
    g = random_grasp(ws, 4, seed=5)
    res = optimal_icr(ws, g, alpha=0.3)
    valid = _dense_valid(ws, 4, res.threshold, "quality")
    assert res.volume == _brute_best(valid, g)
    assert valid[tuple(box_cells(res.regions).T)].all()


def test_box_valid_by_qhull_on_benchmark_object():
    ws = _ws(ellipse(60))
    g = random_grasp(ws, 3, seed=7)
    res = optimal_icr(ws, g)
    cells = box_cells(res.regions)
    assert len(cells) == res.volume
    assert _qhull_valid(ws, cells, res.threshold, "quality").all()
    # it is maximal: growing any side by one point breaks it
    N = ws.obj.n_points
    for regs in _grown_by_one(res.regions, N):
        assert not _qhull_valid(ws, box_cells(regs), res.threshold, "quality").all()
    for i, reg in enumerate(res.regions):  # contiguous, in cyclic order, contains the seed
        assert g[i] in reg
        assert np.all(np.diff(reg) % N == 1)
    d = res.to_dict()
    keys = {"grasp", "quality", "criterion", "regions", "volume", "cells_evaluated", "timing_s"}
    assert set(d) >= keys
    assert "optimal" in d["timing_s"]


def test_fc_box_contains_quality_box():
    ws = _ws(polar(129))
    g = random_grasp(ws, 2, seed=3)
    a = optimal_icr(ws, g, alpha=0.5)
    b = optimal_icr(ws, g, criterion="fc")
    assert b.volume >= a.volume


def test_cyclic_interval_wraps():
    np.testing.assert_array_equal(cyclic_interval(1, 3, 2, 10), [8, 9, 0, 1, 2, 3])
    np.testing.assert_array_equal(cyclic_interval(4, 6, 7, 10), np.arange(4, 14) % 10)


def test_largest_box_dense_matches_brute():
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = rng.random((7, 9)) < 0.7
        area, ((r0, r1), (c0, c1)) = largest_box_dense(v)
        best = max(
            ((r1_ - r0_ + 1) * (c1_ - c0_ + 1))
            for r0_ in range(7) for r1_ in range(r0_, 7)
            for c0_ in range(9) for c1_ in range(c0_, 9)
            if v[r0_ : r1_ + 1, c0_ : c1_ + 1].all()
        ) if v.any() else 0
        assert area == best
        if area:
            assert v[r0 : r1 + 1, c0 : c1 + 1].all() and (r1 - r0 + 1) * (c1 - c0 + 1) == area


def test_errors():
    ws = _ws(ellipse(30))
    g = random_grasp(ws, 2, seed=0)
    with pytest.raises(InvalidParameterError, match="criterion"):
        optimal_icr(ws, g, criterion="best")
    with pytest.raises(InvalidParameterError, match="alpha"):
        optimal_icr(ws, g, alpha=0)
    with pytest.raises(GraspIndexError):
        optimal_icr(ws, [1, 1])
    with pytest.raises(InvalidParameterError, match="2, 3 or 4"):
        optimal_icr(ws, [0, 5, 10, 15, 20])
    with pytest.raises(NotForceClosureError):
        optimal_icr(ws, [0, 1])
    ws3 = primitive_wrenches(get_object("sphere"), mu=0.5)
    with pytest.raises(InvalidParameterError, match="2D"):
        optimal_icr(ws3, [0, 100])
    assert issubclass(InvalidParameterError, ReachICRError)


def test_pictures_and_table1_smoke(tmp_path):
    pytest.importorskip("matplotlib")
    from reach_icr.bench.table1 import run_table1
    from reach_icr.cli.optimal import write_pictures

    ws = _ws(polar(40))
    g = random_grasp(ws, 2, seed=1)
    files = write_pictures(ws, optimal_icr(ws, g), tmp_path / "gs.png")
    g3 = random_grasp(ws, 3, seed=1)
    files += write_pictures(ws, optimal_icr(ws, g3), tmp_path / "c3.png")
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res, md = run_table1(trials=1, fingers=(2,), objects=("ellipse",), audit_samples=20,
                         progress=None)
    modes = res["rows"][0]["modes"]
    assert modes["optimal"]["percent_of_optimal"] == 100.0
    for name, mode in modes.items():  # the optimal box is the largest valid one
        if name.startswith("initial") and mode["audit_quality_fraction"] == 1.0:
            assert mode["mean_volume"] <= modes["optimal"]["mean_volume"]
    assert "alpha = 0.5" in md and "| ellipse | 2 | optimal |" in md


# ---------------------------------------------------------------------------------------------
# box checks in direction space
def _space(ws, p, g, alpha, criterion):
    q0 = grasp_quality(ws.of(g))
    thr = alpha * q0 if criterion == "quality" else defaults.FACET_TOL
    return GraspSpace(ws, p, thr, strict=(criterion == "fc")), thr


def _random_box(rng, g, N, max_side):
    return [cyclic_interval(s, rng.integers(0, max_side), rng.integers(0, max_side), N) for s in g]


def test_cone_lower_bounds_hold_inside_the_cone():
    ws = _ws(polar(40))
    rng = np.random.default_rng(0)
    G = rng.normal(size=(30, 3, 3))
    G /= np.linalg.norm(G, axis=2, keepdims=True)
    L = cone_lower_bounds(ws.wrenches, G)  # (N, T)
    lam = rng.random((200, 3))  # directions of each cone
    for t in range(len(G)):
        u = lam @ G[t]
        h = (np.einsum("nmc,kc->nkm", ws.wrenches, u)).max(axis=2)  # (N, 200)
        bound = np.where(L[:, t, None] >= 0, L[:, t, None] * np.linalg.norm(u, axis=1), -np.inf)
        assert np.all(h >= bound - 1e-12)


@pytest.mark.parametrize("p,criterion", [(2, "quality"), (3, "quality"), (3, "fc"), (4, "quality"),
                                         (4, "fc")])
def test_check_box_agrees_with_qhull_on_every_cell(p, criterion):
    ws = _ws(polar(36))
    N = ws.obj.n_points
    rng = np.random.default_rng(10 + p)
    outcomes = set()
    for k in range(12 if p < 4 else 8):
        g = random_grasp(ws, p, seed=100 * p + k)
        space, thr = _space(ws, p, g, 0.5, criterion)
        box = _random_box(rng, g, N, 1 + k % (5 if p < 4 else 3))
        res = check_box(space, box)  # direct_limit=0: always through the cones
        cells = box_cells(box)
        valid = _qhull_valid(ws, cells, thr, criterion)
        assert res.valid == bool(valid.all())
        outcomes.add(res.valid)
        if not res.valid:
            assert not _qhull_valid(ws, res.failing[None], thr, criterion)[0]
            assert any((res.failing[i] == box[i]).any() for i in range(p))
            # every witness is a direction some cell of the box leaves uncovered
            h = np.einsum("nmc,kc->knm", ws.wrenches, res.witnesses).max(axis=2)  # (K, N)
            for i in range(len(res.witnesses)):
                assert all((h[i, iv] < space.cert_level).any() for iv in box)
        else:  # cells the check never looked at were certified by the cones
            assert res.cells < len(cells) or len(cells) <= 16
    assert outcomes == {True, False}


@pytest.mark.parametrize("criterion", ["quality", "fc"])
def test_certified_boxes_are_valid_by_qhull(criterion):
    """Boxes proved valid by the cones alone (no exact cell): Qhull agrees on every cell."""
    ws = _ws(ellipse(40))
    N = ws.obj.n_points
    rng = np.random.default_rng(3)
    certified = 0
    for k in range(40):
        p = 2 + k % 3
        g = random_grasp(ws, p, seed=500 + k)
        space, thr = _space(ws, p, g, 0.5, criterion)
        box = _random_box(rng, g, N, 4 if p < 4 else 3)
        res = check_box(space, box, exact=False)
        if res.valid:
            assert res.certified and res.cells == 0
            assert _qhull_valid(ws, box_cells(box), thr, criterion).all()
            certified += 1
        elif res.valid is False:
            assert not _qhull_valid(ws, res.failing[None], thr, criterion)[0]
    assert certified >= 5


def test_quality_and_normal_qhull_path():
    ws = _ws(polar(60))
    rng = np.random.default_rng(4)
    cells = rng.integers(0, ws.obj.n_points, size=(300, 4))
    W = ws.wrenches[cells].reshape(len(cells), -1, 3)
    q, nrm = quality_and_normal(W, 4)
    qb, _ = batched_quality(W, 4)
    np.testing.assert_allclose(q, qb, atol=1e-9)
    fc = q > 1e-9
    h = np.einsum("bkc,bc->bk", W[fc], nrm[fc]).max(axis=1)
    np.testing.assert_allclose(h, q[fc], atol=1e-9)


def test_four_fingers_fc_brute_force():
    ws = _ws(polar(8))
    g = random_grasp(ws, 4, seed=2)
    res = optimal_icr(ws, g, criterion="fc")
    valid = _dense_valid(ws, 4, 0.0, "fc")
    assert res.volume == _brute_best(valid, g)
    assert valid[tuple(box_cells(res.regions).T)].all()


def test_four_fingers_benchmark_box_is_valid_and_maximal():
    """Ellipse(60), 4 fingers: every cell of the optimal box is valid (a Qhull sample here, all
    cells through check_box, which agrees with Qhull above), and growing any side breaks it."""
    ws = _ws(ellipse(60))
    N = ws.obj.n_points
    g = random_grasp(ws, 4, seed=40028)
    res = optimal_icr(ws, g)
    cells = box_cells(res.regions)
    assert len(cells) == res.volume > 1000
    sample = cells[np.random.default_rng(0).choice(len(cells), 600, replace=False)]
    assert _qhull_valid(ws, sample, res.threshold, "quality").all()
    space, _ = _space(ws, 4, g, 0.5, "quality")
    assert check_box(space, res.regions).valid
    for regs in _grown_by_one(res.regions, N):
        chk = check_box(space, regs)
        assert chk.valid is False
        assert not _qhull_valid(ws, chk.failing[None], res.threshold, "quality")[0]
        assert all(np.isin(chk.failing[j], regs[j]) for j in range(4))


@pytest.mark.parametrize("obj,p", [(ellipse(20), 2), (polar(24), 2), (polar(12), 3), (ellipse(12), 3)],
                         ids=["ellipse20-2", "polar24-2", "polar12-3", "ellipse12-3"])
def test_box_containing_given_regions_brute_force(obj, p):
    """``contains=``: the largest valid box that contains the initial ICRs, against brute force."""
    from reach_icr.icr.regions import compute_icr

    ws = _ws(obj)
    for k in range(3):
        g = random_grasp(ws, p, seed=20 + k)
        init = compute_icr(ws, g, alpha=0.5, test="vertex")
        res = optimal_icr(ws, g, alpha=0.5, contains=init.regions)
        valid = _dense_valid(ws, p, res.threshold, "quality")
        assert res.volume == _brute_best(valid, g, contains=init.regions)
        assert all(set(a.tolist()) <= set(b.tolist()) for a, b in zip(init.regions, res.regions))
        assert valid[tuple(box_cells(res.regions).T)].all()
        assert res.volume <= optimal_icr(ws, g, alpha=0.5).volume


def test_box_containing_rejects_bad_regions():
    ws = _ws(ellipse(20))
    g = random_grasp(ws, 2, seed=1)
    with pytest.raises(InvalidParameterError, match="interval"):
        optimal_icr(ws, g, contains=[np.array([g[0]]), np.array([g[1], (g[1] + 5) % 20])])
    with pytest.raises(InvalidParameterError, match="does not contain"):
        optimal_icr(ws, g, contains=[np.array([(g[0] + 1) % 20]), np.array([g[1]])])
    from reach_icr.errors import UncertifiedRegionsError

    whole = [np.arange(20), np.array([g[1]])]  # finger 0 anywhere: not a valid box here
    q = np.array([grasp_quality(ws.of([x, g[1]])) for x in range(20)])
    assert (q < 0.5 * grasp_quality(ws.of(g))).any()
    with pytest.raises(UncertifiedRegionsError, match="not a valid box"):
        optimal_icr(ws, g, alpha=0.5, contains=whole)
