"""The planner's stages on their own: the interleaved filter and attainability probe."""

import numpy as np
import pytest

from reach_icr.planning.poses import palm_poses
from reach_icr.planning.probing import (
    PROBE_ROUNDS,
    ProbeRounds,
    _coarse_candidates,
    filter_and_probe,
    filter_ranked,
    probe_attainability,
)
from reach_icr.planning.scene import PlanningScene, StageTimer, Tally
from reach_icr.planning.stages import PlanRun
from reach_icr.settings import PlanSettings


@pytest.fixture(scope="module")
def bottle_run():
    def make(**kw):
        s = PlanSettings().replace(directions=4, rolls=2, **kw)
        timer = StageTimer()
        scene = PlanningScene.build("bottle", "allegro", s, timer, {"use_cache": True, "cache_dir": None})
        return PlanRun(scene, timer, Tally(), lambda msg: None)
    return make


def _key(probed):
    return [(p.filtered.pose.index, p.estimate) for p in probed]


@pytest.mark.parametrize("k", [3])
def test_probe_goes_on_down_the_ranking_until_enough_positive_poses(bottle_run, k):
    run = bottle_run(probe_poses=k)
    poses = palm_poses(run.scene.hand, run.scene.workspace, run.scene.obj, run.scene.settings.poses)
    filtered, probed = filter_and_probe(run, poses)
    # brute force: every pose with candidates for all fingers, probed, in the coarse ranking's order
    ref_run = bottle_run(probe_poses=k)
    ranked = _coarse_candidates(ref_run, poses)
    every = probe_attainability(ref_run, filtered_all := filter_ranked(ref_run, ranked, len(ranked)))
    by_index = {p.filtered.pose.index: p.estimate for p in every}
    order = [fp.pose.index for fp in filtered_all]
    # the expected prefix: rounds of k filtered poses until k positive estimates (or PROBE_ROUNDS rounds)
    n, positive = 0, 0
    for _ in range(PROBE_ROUNDS):
        if n >= len(order) or positive >= k:
            break
        chunk = order[n:n + k]
        n += len(chunk)
        positive += sum(by_index[i] > 0 for i in chunk)
    assert [fp.pose.index for fp in filtered] == order[:n]
    want = sorted(((i, by_index[i]) for i in order[:n]), key=lambda t: (-t[1], t[0]))
    assert _key(probed) == want
    assert np.all(np.diff([p.estimate for p in probed]) <= 0)


def test_probe_rounds_go_down_the_whole_ranking(bottle_run):
    """The anytime search's further rounds: disjoint, in the ranking's order, until it runs out."""
    run = bottle_run(probe_poses=3)
    poses = palm_poses(run.scene.hand, run.scene.workspace, run.scene.obj, run.scene.settings.poses)
    rounds = ProbeRounds(run, poses)
    seen = []
    while not rounds.done:
        chunk = rounds.next()
        assert len(chunk) <= 3
        assert np.all(np.diff([p.estimate for p in chunk]) <= 0)
        seen += [p.filtered.pose.index for p in chunk]
    assert rounds.next() == []
    ref_run = bottle_run(probe_poses=3)
    every = filter_ranked(ref_run, _coarse_candidates(ref_run, poses), len(poses))
    assert [fp.pose.index for fp in rounds.filtered] == [fp.pose.index for fp in every]
    assert sorted(seen) == sorted(fp.pose.index for fp in every)
