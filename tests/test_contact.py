"""Soft-finger contacts: known answers, the point-contact limit, monotonicity, LP vs Qhull, audits."""

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import linprog

from reach_icr import errors
from reach_icr.database.store import plan_parameters
from reach_icr.geometry import objects
from reach_icr.geometry.closure import grasp_quality, lp_force_closure
from reach_icr.geometry.contact import check_contact_model, torsion_primitives
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr.regions import compute_icr, random_grasp

MU = 0.5


@pytest.fixture(scope="module")
def sphere():
    return objects.sphere()


def _pair_at_angle(obj, angle):
    """Point 0 and the point whose direction from the centre is closest to ``angle`` [rad] from it."""
    d = obj.points - obj.center
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ang = np.arccos(np.clip(d @ d[0], -1, 1))
    return 0, int(np.argmin(np.abs(ang - angle))), float(ang[np.argmin(np.abs(ang - angle))])


def test_antipodal_soft_contacts_are_force_closure_only_with_torsion(sphere):
    i, j, ang = _pair_at_angle(sphere, np.pi)
    assert ang == pytest.approx(np.pi, abs=1e-9)
    for mt in (0.0005, 0.002, 0.01):
        W = primitive_wrenches(sphere, mu=MU, contact="soft", mu_torsion=mt).of([i, j])
        assert grasp_quality(W) > 1e-6
        assert lp_force_closure(W)[0][0]
    W0 = primitive_wrenches(sphere, mu=MU, contact="soft", mu_torsion=0.0).of([i, j])
    assert grasp_quality(W0) <= 1e-9
    assert not lp_force_closure(W0)[0][0]
    # and the hard-contact pair is not force closure either (it spins about the axis)
    assert not lp_force_closure(primitive_wrenches(sphere, mu=MU).of([i, j]))[0][0]


def test_soft_pair_outside_the_friction_cone_is_not_force_closure(sphere):
    # on a sphere, the line between points at central angle phi makes (pi - phi) / 2 with the
    # normals: inside the (inscribed hexagonal) cone when well under atan(mu), outside when over it
    half = np.arctan(MU)
    ws = primitive_wrenches(sphere, mu=MU, contact="soft", mu_torsion=0.01)
    i, j, ang = _pair_at_angle(sphere, np.pi - 2 * 0.4 * half)
    assert (np.pi - ang) / 2 < 0.6 * half
    assert lp_force_closure(ws.of([i, j]))[0][0]
    i, j, ang = _pair_at_angle(sphere, np.pi - 2 * 1.5 * half)
    assert (np.pi - ang) / 2 > 1.3 * half
    assert not lp_force_closure(ws.of([i, j]))[0][0]
    assert grasp_quality(ws.of([i, j])) <= 1e-9


@pytest.mark.parametrize("name", ["sphere", "bottle"])
def test_soft_with_zero_torsion_is_the_point_set(name):
    obj = objects.get_object(name)
    point = primitive_wrenches(obj, mu=0.6, n_edges=5, n_layers=2)
    soft = primitive_wrenches(obj, mu=0.6, n_edges=5, n_layers=2, contact="soft", mu_torsion=0.0)
    assert np.array_equal(point.wrenches, soft.wrenches) and np.array_equal(point.forces, soft.forces)
    # the omitted torsion primitives at zero torsion are convex combinations of the point's own
    # primitives (so they would change no hull): checked by an LP per point
    extra = torsion_primitives(obj.points, obj.normals, obj.center, obj.rho, 0.6, 0.0)
    for p in range(0, obj.n_points, max(1, obj.n_points // 20)):
        P = point.wrenches[p]
        for w in extra[p]:
            A_eq = np.vstack([P.T, np.ones(len(P))])
            res = linprog(np.zeros(len(P)), A_eq=A_eq, b_eq=np.r_[w, 1.0], bounds=(0, None), method="highs")
            assert res.status == 0


def test_torsion_primitives_are_the_normal_force_with_a_moment_about_the_normal():
    obj = objects.bottle()
    mu, mt = 0.6, 0.004
    ws = primitive_wrenches(obj, mu=mu, contact="soft", mu_torsion=mt)
    assert ws.n_per_point == 6 + 2
    c = 1 / np.sqrt(1 + mu**2)
    f = ws.wrenches[:, -2:, :3]
    assert np.allclose(f, -c * obj.normals[:, None, :])
    # moment about the contact point (not the centre), in newton-metres per unit of force scale
    tau = ws.wrenches[:, -2:, 3:] * obj.rho - np.cross((obj.points - obj.center)[:, None, :], f)
    assert np.allclose(tau[:, 0], c * mt * obj.normals) and np.allclose(tau[:, 1], -c * mt * obj.normals)
    # the point primitives are untouched
    assert np.array_equal(ws.wrenches[:, :6], primitive_wrenches(obj, mu=mu).wrenches)
    # normal ray: the torsion pair sits on the unit normal force
    wsn = primitive_wrenches(obj, mu=mu, normal_ray=True, contact="soft", mu_torsion=mt)
    assert np.allclose(wsn.forces[:, -2:], -obj.normals[:, None, :])


def test_quality_grows_with_torsion(sphere):
    obj = objects.bottle()
    grids = np.array([0.0, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05])
    sets = [primitive_wrenches(obj, mu=0.6, contact="soft", mu_torsion=m) for m in grids]
    rng = np.random.default_rng(3)
    for n in (2, 3):
        g = random_grasp(sets[3], n, seed=int(rng.integers(1 << 30)))
        q = np.array([grasp_quality(s.of(g)) for s in sets])
        assert np.all(np.diff(q) >= -1e-12), q  # supersets of wrenches: never smaller
        if n == 2:
            assert q[0] <= 1e-9 < q[1] < q[2] < q[3]  # torsion is what holds a 2-finger grasp
    i, j, _ = _pair_at_angle(sphere, np.pi)
    qs = [grasp_quality(primitive_wrenches(sphere, mu=MU, contact="soft", mu_torsion=m).of([i, j]))
          for m in (0.0005, 0.001, 0.002, 0.004)]
    assert np.all(np.diff(qs) > 0)


@pytest.mark.parametrize("name,n", [("bottle", 2), ("sphere", 2), ("bottle", 3)])
def test_lp_force_closure_agrees_with_qhull_on_soft_sets(name, n):
    obj = objects.get_object(name)
    ws = primitive_wrenches(obj, mu=0.6, contact="soft", mu_torsion=0.005)
    rng = np.random.default_rng(7)
    grasps = np.array([rng.choice(obj.n_points, n, replace=False) for _ in range(300)])
    # half random (mostly not force closure), half drawn force closure
    fcs = [random_grasp(ws, n, seed=s) for s in range(40)]
    grasps = np.vstack([grasps, fcs])
    W = ws.wrenches[grasps].reshape(len(grasps), -1, 6)
    q = np.array([grasp_quality(x) for x in W])
    lp, _ = lp_force_closure(W)
    clear = np.abs(q) > 1e-7  # leave out the numerically borderline ones
    assert clear.sum() > 0.9 * len(q)
    assert np.array_equal(lp[clear], q[clear] > 0)
    assert lp.sum() >= 40 and (~lp).sum() >= 40


@pytest.mark.parametrize("test", ["vertex", "convex"])
@pytest.mark.parametrize("n", [2, 3])
def test_soft_regions_audit_at_100_percent(test, n):
    obj = objects.bottle()
    ws = primitive_wrenches(obj, mu=0.6, contact="soft", mu_torsion=0.005)
    volumes = []
    for seed in range(2):
        icr = compute_icr(ws, random_grasp(ws, n, seed=seed), alpha=0.5, test=test)
        volumes.append(icr.volume)
        a = icr.audit(samples=400, seed=seed)  # the audit takes the icr's own (soft) wrench set
        assert a.fc_fraction == 1.0 and a.quality_fraction == 1.0 and a.lp_disagreements == 0
    assert max(volumes) > 100  # regions that grew, not only the initial contacts


def test_soft_regions_contain_the_point_regions_of_the_same_grasp():
    obj = objects.bottle()
    point = primitive_wrenches(obj, mu=0.6)
    soft = primitive_wrenches(obj, mu=0.6, contact="soft", mu_torsion=0.005)
    g = random_grasp(point, 3, seed=1)
    a, b = compute_icr(point, g), compute_icr(soft, g)
    # not a theorem (Q0 grows too, and so does alpha*Q0), so only the audit is asserted for
    # both; the sizes are printed by the benchmark. Here: both sound, same grasp.
    assert a.audit(samples=200).quality_fraction == 1.0
    assert b.audit(samples=200).quality_fraction == 1.0
    assert b.quality >= a.quality - 1e-12


@pytest.mark.parametrize(
    "kw,dim",
    [(dict(contact="hard"), 3), (dict(contact="soft", mu_torsion=-0.01), 3),
     (dict(contact="soft", mu_torsion=float("nan")), 3), (dict(contact="soft", mu_torsion="x"), 3),
     (dict(contact="soft", mu_torsion=True), 3), (dict(contact="point", mu_torsion=0.01), 3),
     (dict(contact="soft"), 2)],
)
def test_bad_contact_models_raise_one_error_type(kw, dim):
    with pytest.raises(errors.InvalidParameterError):
        check_contact_model(dim=dim, **kw)


def test_contact_model_defaults():
    assert check_contact_model() == ("point", 0.0)
    kind, mt = check_contact_model("soft")
    assert kind == "soft" and mt > 0
    with pytest.raises(errors.InvalidParameterError, match="planar"):
        primitive_wrenches(objects.ellipse(), contact="soft")


def test_database_parameter_hash_records_the_contact_model():
    point = plan_parameters()
    assert "contact" not in point and "mu_torsion" not in point  # hashes of stored runs unchanged
    assert plan_parameters(contact="point") == point
    soft = plan_parameters(contact="soft")
    assert soft["contact"] == "soft" and soft["mu_torsion"] == check_contact_model("soft")[1]
    assert plan_parameters(contact="soft", mu_torsion=soft["mu_torsion"]) == soft
    assert plan_parameters(contact="soft", mu_torsion=0.01) != soft
    with pytest.raises(errors.InvalidParameterError):
        plan_parameters(contact="soft", mu_torsion=-1)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "reach_icr", *args], capture_output=True, text=True, timeout=600)


def test_cli_soft_contacts_are_recorded_in_the_json(tmp_path):
    out = tmp_path / "icr.json"
    r = _cli("icr", "bottle", "--random-grasp", "--fingers", "2", "--contact", "soft", "--mu-torsion", "0.004",
             "--audit", "200", "--json", str(out))
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    assert d["contact_model"]["contact"] == "soft" and d["contact_model"]["mu_torsion"] == 0.004
    assert d["audit"]["quality_fraction"] == 1.0
    obj = tmp_path / "obj.json"
    r = _cli("object", "sphere", "--wrenches", "--contact", "soft", "--json", str(obj))
    assert r.returncode == 0, r.stderr
    d = json.loads(obj.read_text())
    assert np.asarray(d["wrenches"]).shape[1] == 8 and d["contact"] == "soft"


@pytest.mark.parametrize(
    "args,match",
    [(("icr", "bottle", "--random-grasp", "--mu-torsion", "0.01"), "soft contacts only"),
     (("optimal", "ellipse", "--random-grasp", "--fingers", "2", "--contact", "soft"), "planar"),
     (("icr", "bottle", "--random-grasp", "--contact", "soft", "--mu-torsion", "-1"), "mu_torsion"),
     (("icr", "bottle", "--random-grasp", "--fingers", "2"), "--contact soft")],
)
def test_cli_contact_errors_are_one_line(args, match):
    r = _cli(*args)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and match in r.stderr
