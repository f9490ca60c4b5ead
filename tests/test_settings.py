"""The settings object: defaults, units, validation, the flat view, and its users (planner, CLI, database)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from reach_icr import defaults
from reach_icr.cli.args import POSE_SEARCH_KEYS
from reach_icr.cli.main import build_parser
from reach_icr.cli.plan import SETTING_FLAGS, settings_from_args
from reach_icr.database.store import plan_parameters
from reach_icr.errors import InvalidParameterError
from reach_icr.planning.planner import plan
from reach_icr.planning.scoring import SCORES
from reach_icr.settings import ContactModel, ICRSettings, IKSettings, PlanSettings, setting_info

ROOT = Path(__file__).resolve().parents[1]
UNITS = {"-", "count", "m", "rad", "s", "rad or m", "count or -", "count or rad"}  # settings.setting units


def test_every_setting_has_a_default_a_unit_a_doc_and_a_unique_flat_key():
    info = setting_info()
    flat = PlanSettings().to_dict()
    assert list(flat) == list(info)  # one flat key per setting, nothing missing or doubled
    for key, entry in info.items():
        assert entry["unit"] in UNITS, key
        assert entry["doc"], key
        assert flat[key] == entry["default"], key
    # the defaults module stays the constants' home
    s = PlanSettings()
    assert (s.contact.mu, s.icr.alpha, s.ik.tolerance, s.top) == (defaults.MU, defaults.ALPHA,
                                                                   defaults.IK_TOLERANCE, defaults.PLAN_TOP)


def test_flat_dict_round_trip_and_replace():
    s = PlanSettings().replace(mu=0.3, ik_damping=2e-3, fingers="thumb, index", directions=[[1, 0, 0], [0, 1, 0]],
                               extend="certified", standoffs=[0.01])
    assert s.contact == ContactModel(mu=0.3)
    assert s.ik.damping == 2e-3 and s["ik_damping"] == 2e-3
    assert s.fingers == ("thumb", "index")
    assert s.poses.directions == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    d = json.loads(json.dumps(s.to_dict()))
    assert PlanSettings.from_dict(d) == s
    assert PlanSettings.from_dict({**d, "poses": 96}) == s  # a plan's recorded count is not a setting
    hash(s)  # frozen all the way down


@pytest.mark.parametrize(("key", "value", "match"), [
    ("top", 0, "top must be an integer >= 1"),
    ("top", True, "top must be an integer"),
    ("mu", -0.1, "mu must be a finite number"),
    ("mu", float("nan"), "mu must be a finite number"),
    ("alpha", 0.0, r"alpha must be a finite number in \(0"),
    ("alpha", 1.5, "alpha"),
    ("test", "best", "unknown inclusion test 'best'"),
    ("extend", "more", "unknown extension method 'more'"),
    ("score", "best", "unknown score 'best'"),
    ("ik_tolerance", 0, "ik_tolerance must be a finite number"),
    ("normal_ray", "yes", "normal_ray must be true or false"),
    ("directions", [], "directions must be a count >= 1 or a non-empty list"),
    ("directions", [1.0, 0.0], "directions"),
    ("standoffs", [], "standoffs must be a non-empty list"),
    ("fingers", [], "fingers must be finger names"),
    ("object_scale", 0, "object_scale must be a finite number"),
    ("contact", "hard", "unknown contact model 'hard'"),
    ("mu_torsion", 0.01, "soft contacts only"),
    ("no_such_setting", 1, "unknown planner setting"),
])
def test_bad_values_are_refused_with_the_key_in_the_message(key, value, match):
    with pytest.raises(InvalidParameterError, match=match):
        PlanSettings.from_dict({key: value})


def test_groups_validate_on_their_own():
    with pytest.raises(InvalidParameterError, match="edges"):
        ContactModel(edges=0)
    with pytest.raises(InvalidParameterError, match="criterion"):
        ICRSettings(criterion="maybe")
    with pytest.raises(InvalidParameterError, match="ik_seeds"):
        IKSettings(seeds=0)


def test_score_registry_is_the_settings_choice_list():
    assert tuple(SCORES) == defaults.PLAN_SCORES
    for name in SCORES:
        assert PlanSettings.from_dict({"score": name}).score == name


def _verb_parser(verb):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command" or getattr(a, "choices", None))
    return sub.choices[verb]


def _plan_parser():
    return _verb_parser("plan")


def test_plan_and_hand_take_the_same_pose_search_flags_as_the_settings():
    """plan and hand: the same pose-search flags, defaults equal to PlanSettings', values checked by
    the settings (what one verb accepts or refuses, the other does too, and PlanSettings agrees)."""
    verbs = {v: _verb_parser(v) for v in ("plan", "hand")}
    defaults_ = PlanSettings().to_dict()
    for key in POSE_SEARCH_KEYS:
        actions = {v: next(a for a in p._actions if a.dest == key) for v, p in verbs.items()}
        assert actions["plan"].option_strings == actions["hand"].option_strings == ["--" + key.replace("_", "-")]
        assert actions["plan"].default == actions["hand"].default == defaults_[key], key
        assert actions["plan"].help == actions["hand"].help
    fixed = {"plan": ["bottle", "--hand", "allegro", "--json", "-"], "hand": ["allegro"]}
    good = {"directions": ("5", 5), "rolls": ("3", 3), "standoffs": ("0.01,0.02", (0.01, 0.02)),
            "pose_budget": ("2", 2)}
    for key, (text, value) in good.items():
        for v, p in verbs.items():
            got = getattr(p.parse_args([*fixed[v], "--" + key.replace("_", "-"), text]), key)
            assert got == value == PlanSettings.from_dict({key: value})[key], (v, key)
    # a list of approach directions, as the setting takes it
    got = verbs["hand"].parse_args(["allegro", "--directions", "1,0,0,0,0,-1"]).directions
    assert got == ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0)) == PlanSettings.from_dict({"directions": got})["directions"]
    for key, text in (("directions", "0"), ("rolls", "-2"), ("standoffs", "-1"), ("pose_budget", "0"),
                      ("pose_budget", "x")):
        for v, p in verbs.items():
            with pytest.raises(SystemExit):
                p.parse_args([*fixed[v], "--" + key.replace("_", "-"), text])


def test_plan_cli_flags_agree_with_the_settings():
    p = _plan_parser()
    info = setting_info()
    dests = {a.dest: a for a in p._actions}
    for dest, action in dests.items():
        if dest == "contact":  # no flag: decided by the hand (soft for a parallel-jaw gripper, else the default)
            assert action.default is None
        elif dest in info:
            assert action.default == info[dest]["default"], dest
    assert {key for _, key in SETTING_FLAGS} <= set(dests)
    # parsing no flags gives the default settings; a flag and --setting reach the object
    args = p.parse_args(["bottle", "--hand", "allegro", "--json", "-"])
    assert settings_from_args(args) == PlanSettings()
    args = p.parse_args(["bottle", "--hand", "panda_hand", "--json", "-"])
    assert settings_from_args(args).contact.kind == "soft"
    args = p.parse_args(["bottle", "--hand", "allegro", "--json", "-", "--mu", "0.7", "--standoffs", "0.01,0.02",
                         "--setting", "ik_tolerance=2e-4", "--setting", "workspace_sampler=halton"])
    s = settings_from_args(args)
    assert (s.contact.mu, s.poses.standoffs, s.ik.tolerance, s.workspace.sampler) == (
        0.7, (0.01, 0.02), 2e-4, "halton")


def test_plan_cli_setting_errors_are_one_line():
    for bad in ("no_such=1", "mu=0.3", "ik_tolerance=-1"):
        r = subprocess.run([sys.executable, "-m", "reach_icr", "plan", "circle", "--hand", "planar3", "--json", "-",
                            "--setting", bad], cwd=ROOT, capture_output=True, text=True)
        assert r.returncode != 0
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("reach-icr: error:"), r.stderr


def test_database_hashes_the_settings():
    from reach_icr.database.inputs import HASHED_ALWAYS

    full = plan_parameters()
    defaults_ = PlanSettings().to_dict()
    # the canonical form: the keywords hashed before the settings object, with their defaults
    assert full == {k: defaults_[k] for k in HASHED_ALWAYS}
    assert set(HASHED_ALWAYS) <= set(setting_info())
    # every other setting enters the hash when it is not its default (so it changes the run's key)
    for key, value in (("ik_max_step", 0.1), ("ik_damping", 2e-3), ("ext_rounds", 2), ("reach_tolerance", 0.004)):
        got = plan_parameters(**{key: value})
        assert got[key] == value and got != full
        assert PlanSettings.from_dict(got)[key] == value
    assert plan_parameters(fingers="thumb,index,middle")["fingers"] == ["thumb", "index", "middle"]
    with pytest.raises(InvalidParameterError, match="unknown planner option"):
        plan_parameters(progress=None)


def _no_timing(d: dict) -> dict:
    return {k: v for k, v in d.items() if k != "timing_s"}


def test_a_plan_re_runs_exactly_from_its_json():
    first = plan("circle", "planar3", directions=12, pose_budget=6, top=1, seed=5, ik_tolerance=2e-4,
                 restarts=8, finger_clearance=0.0002)
    assert not first.empty
    recorded = json.loads(json.dumps(first.to_dict()))
    assert recorded["parameters"]["ik_tolerance"] == 2e-4 and recorded["parameters"]["restarts"] == 8
    again = plan("circle", "planar3", PlanSettings.from_dict(recorded["parameters"]))
    assert _no_timing(json.loads(json.dumps(again.to_dict()))) == _no_timing(recorded)
    # keywords over a settings object: the keyword wins
    other = plan("circle", "planar3", first.settings, top=2)
    assert other.parameters["top"] == 2 and other.parameters["restarts"] == 8
