"""The search among confirmed points whose fingers are free of each other
(:mod:`reach_icr.planning.attained`), against brute force: every combination of confirmed points
checked one by one with coal (another library), and the exact ``Q`` of every combination."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from reach_icr import defaults
from reach_icr.geometry.closure import grasp_quality
from reach_icr.hand.recheck import CoalRecheck
from reach_icr.planning.attained import best_compatible_grasps, compatible_tuples, pair_compatibility
from reach_icr.planning.poses import palm_poses
from reach_icr.planning.probing import filter_and_probe
from reach_icr.planning.scene import PlanningScene, StageTimer, Tally
from reach_icr.planning.stages import PlanRun
from reach_icr.settings import PlanSettings

POINTS = 6  # confirmed points per finger tried (6^4 = 1296 combinations for the brute force)


def _confirmed(run, fp):
    points, confs = [], []
    for fi, f in enumerate(run.scene.hand.fingers):
        idx = np.flatnonzero(fp.candidates.mask[fi])
        idx = np.unique(idx[np.linspace(0, len(idx) - 1, 4 * POINTS).round().astype(int)])
        b = run.confirm(fp.object_to_palm, f, idx, fp.candidates)
        points.append(idx[b.success][:POINTS])
        confs.append(np.asarray(b.configurations)[b.success][:POINTS])
    return points, confs


@pytest.fixture(scope="module")
def small_sphere(tmp_path_factory):
    """A 5 cm sphere (small for the Allegro: its fingers meet), a pose, and confirmed points."""
    import trimesh

    path = tmp_path_factory.mktemp("attained") / "sphere-5cm.stl"
    trimesh.creation.icosphere(3, radius=0.025).export(path)
    s = PlanSettings().replace(directions=4, rolls=2)
    timer = StageTimer()
    scene = PlanningScene.build(str(path), "allegro", s, timer, {"use_cache": True, "cache_dir": None})
    run = PlanRun(scene, timer, Tally(), lambda msg: None)
    _, probed = filter_and_probe(run, palm_poses(scene.hand, scene.workspace, scene.obj, s.poses))
    for pp in probed:  # the first pose where some, not all, combinations keep the fingers apart
        points, confs = _confirmed(run, pp.filtered)
        if all(len(p) for p in points):
            n = len(compatible_tuples(pair_compatibility(run.clearance, points, confs)))
            if 0 < n < np.prod([len(p) for p in points]):
                break
    else:
        pytest.fail("no test pose where some combinations of confirmed points collide and some do not")
    return run, points, confs


def test_pair_compatibility_matches_coal_point_pair_by_point_pair(small_sphere):
    run, points, confs = small_sphere
    hand = run.scene.hand
    compat = pair_compatibility(run.clearance, points, confs)
    coal = CoalRecheck(hand)
    margin = run.clearance.margin
    names = hand.finger_names
    for f, name in enumerate(names):
        want = [coal.min_distance({name: q}) >= margin for q in confs[f]]
        assert compat.usable[f].tolist() == want
    some_conflict = False
    for a, b in itertools.combinations(range(len(names)), 2):
        want = np.array([[compat.usable[a][i] and compat.usable[b][j] and points[a][i] != points[b][j]
                          and coal.min_distance({names[a]: qi, names[b]: qj}, static=False) >= margin
                          for j, qj in enumerate(confs[b])] for i, qi in enumerate(confs[a])])
        assert np.array_equal(compat.pair[(a, b)], want), (names[a], names[b])
        some_conflict |= not want.all()
    assert some_conflict, "the small sphere was chosen so that some fingers meet"


def test_compatible_tuples_are_exactly_the_free_combinations(small_sphere):
    run, points, confs = small_sphere
    compat = pair_compatibility(run.clearance, points, confs)
    rows = compatible_tuples(compat)
    got = {tuple(r) for r in rows.tolist()}
    assert len(got) == len(rows)
    # brute force: every combination, one certified check of the placement each
    want = {combo for combo in itertools.product(*[range(len(p)) for p in points])
            if len({int(points[f][i]) for f, i in enumerate(combo)}) == len(points)
            and run.fingers_free([confs[f][i] for f, i in enumerate(combo)])}
    assert got == want
    assert 0 < len(want) < np.prod([len(p) for p in points])
    # sampled beyond the limit: a subset of the right size
    few = compatible_tuples(compat, limit=max(1, len(want) // 3))
    assert {tuple(r) for r in few.tolist()} <= want
    assert len(few) <= max(1, len(want) // 3)


def test_best_compatible_grasps_are_the_force_closure_combinations_by_q(small_sphere):
    run, points, confs = small_sphere
    compat = pair_compatibility(run.clearance, points, confs)
    rows = compatible_tuples(compat)
    got = best_compatible_grasps(run.scene.wrenches, run.scene.directions, points, rows, top=len(rows))
    want = []
    for r in rows:
        g = np.array([points[f][i] for f, i in enumerate(r)], np.int64)
        q = grasp_quality(run.scene.wrenches.of(g))
        if q > defaults.FACET_TOL:
            want.append((q, g.tolist()))
    want.sort(key=lambda t: (-t[0], t[1]))
    assert [g.tolist() for _, g in got] == [g for _, g in want]
    assert np.allclose([q for q, _ in got], [q for q, _ in want])
    # the pruned best-first search finds the same top grasps (the bound never falls below Q)
    top = best_compatible_grasps(run.scene.wrenches, run.scene.directions, points, rows, top=3)
    assert [g.tolist() for _, g in top] == [g for _, g in want[:3]]


def test_attained_first_plans_keep_all_three_promises(tmp_path):
    """With ``attained_first`` the planner searches among confirmed points only; its plans keep
    what every plan promises, re-checked by the audit on its own paths (Qhull + LP for ``Q``,
    FCL against the object, coal finger against finger) over sampled placements."""
    import trimesh

    from reach_icr.planning.planner import plan

    path = tmp_path / "box-7cm.stl"
    trimesh.creation.box((0.07, 0.05, 0.06)).export(path)
    s = PlanSettings().replace(directions=4, rolls=2, attained_first=True)
    res = plan(str(path), "allegro", settings=s)
    assert res.results, res.reason
    assert res.settings.grasp.attained_first
    audit = res.audit(samples=30, object=str(path))
    for g in audit.grasps:
        assert g.fc_fraction == 1.0 and g.quality_fraction == 1.0 and g.lp_disagreements == 0
        assert g.object_collisions == 0 and g.finger_contacts == 0 and g.outside_regions == 0
    assert audit.sound
