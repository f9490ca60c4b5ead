"""Fingertip workspaces: samples within limits, agreement with FK, and the disk cache."""

from __future__ import annotations

import numpy as np
import pytest

from reach_icr.errors import ReachICRWarning
from reach_icr.hand.model import load_hand
from reach_icr.hand.workspace import build_workspace, cache_root, finger_workspace

N = 2048


@pytest.fixture(scope="module")
def allegro():
    return load_hand("allegro")


def test_samples_within_limits_and_match_fk(allegro, tmp_path):
    ws = build_workspace(allegro, n_samples=N, cache_dir=tmp_path)
    rng = np.random.default_rng(1)
    for f, w in zip(allegro.fingers, ws.fingers, strict=True):
        assert w.q.shape == (N, 4) and w.tip_in_palm.shape == (N, 3)
        assert np.all(w.q >= f.lower) and np.all(w.q <= f.upper)
        # covers the joint box (low discrepancy): every coordinate spans most of its range
        span = (w.q.max(0) - w.q.min(0)) / (f.upper - f.lower)
        assert np.all(span > 0.99)
        for i in rng.choice(N, 10, replace=False):
            tip, pad = allegro.tip_in_palm(f, w.q[i])
            np.testing.assert_allclose(w.tip_in_palm[i], tip, atol=1e-12)
            np.testing.assert_allclose(w.pad_in_palm[i], pad, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(w.pad_in_palm, axis=1), 1.0, atol=1e-12)
        d, j = w.tree.query(w.tip_in_palm[:5])
        assert np.all(d == 0) and np.all(j == np.arange(5))


def test_cache_roundtrip_and_determinism(allegro, tmp_path):
    a = finger_workspace(allegro, "index", n_samples=N, cache_dir=tmp_path)
    b = finger_workspace(allegro, "index", n_samples=N, cache_dir=tmp_path)
    assert not a.from_cache and b.from_cache
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tip_in_palm, b.tip_in_palm)
    c = finger_workspace(allegro, "index", n_samples=N, use_cache=False)
    np.testing.assert_array_equal(a.q, c.q)  # same seed, same samples
    d = finger_workspace(allegro, "index", n_samples=N, seed=5, cache_dir=tmp_path)
    assert not d.from_cache and d.key != a.key and not np.array_equal(a.q, d.q)


def _cache_file(tmp_path, finger):
    files = sorted(cache_root(tmp_path).glob(f"allegro-{finger}-*.npz"))
    assert len(files) == 1
    return files[0]


def test_corrupt_cache_is_rebuilt(allegro, tmp_path):
    a = finger_workspace(allegro, "middle", n_samples=N, cache_dir=tmp_path)
    path = _cache_file(tmp_path, "middle")
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2 : len(raw) // 2 + 64] = b"\x00" * 64  # garbage in the middle
    path.write_bytes(bytes(raw))
    with pytest.warns(ReachICRWarning, match="rebuilding"):
        b = finger_workspace(allegro, "middle", n_samples=N, cache_dir=tmp_path)
    assert not b.from_cache
    np.testing.assert_array_equal(a.tip_in_palm, b.tip_in_palm)
    assert finger_workspace(allegro, "middle", n_samples=N, cache_dir=tmp_path).from_cache


def test_tampered_cache_is_rebuilt(allegro, tmp_path):
    """A well-formed file whose arrays do not match its checksum is not trusted."""
    a = finger_workspace(allegro, "ring", n_samples=N, cache_dir=tmp_path)
    path = _cache_file(tmp_path, "ring")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["tip_in_palm"] = arrays["tip_in_palm"] + 1.0
    np.savez(path, **arrays)
    with pytest.warns(ReachICRWarning, match="checksum"):
        b = finger_workspace(allegro, "ring", n_samples=N, cache_dir=tmp_path)
    np.testing.assert_array_equal(a.tip_in_palm, b.tip_in_palm)


def test_env_cache_dir(allegro, tmp_path, monkeypatch):
    monkeypatch.setenv("REACH_ICR_CACHE_DIR", str(tmp_path / "env"))
    assert cache_root() == tmp_path / "env" / "workspaces"
    finger_workspace(allegro, "thumb", n_samples=64)
    assert list((tmp_path / "env" / "workspaces").glob("allegro-thumb-*.npz"))


def test_prismatic_workspace_is_a_segment(tmp_path):
    panda = load_hand("panda_hand")
    w = finger_workspace(panda, "left", n_samples=256, cache_dir=tmp_path)
    np.testing.assert_allclose(w.tip_in_palm[:, [0, 2]], [[0.0, 0.10365]] * 256, atol=1e-9)
    np.testing.assert_allclose(w.tip_in_palm[:, 1], w.q[:, 0] + 0.00758, atol=1e-12)


@pytest.mark.slow
def test_default_size_workspace(allegro, tmp_path):
    ws = build_workspace(allegro, cache_dir=tmp_path)
    assert all(w.n_samples == 20000 for w in ws.fingers)
