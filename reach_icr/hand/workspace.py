"""Fingertip workspaces: joint-space samples, tip points and pad normals in the palm frame.

Each finger's joint box ``[lower, upper]`` is sampled with a scrambled Sobol (or Halton)
sequence; Pinocchio forward kinematics gives the tip point and the pad normal of every sample
in the **palm frame**; a ``cKDTree`` indexes the tip points.

Disk cache
----------
Workspaces are cached as ``.npz`` files under, in this order of precedence: the ``cache_dir``
keyword, ``$REACH_ICR_CACHE_DIR``, ``$XDG_CACHE_HOME/reach-icr``, ``~/.cache/reach-icr`` (in a
``workspaces/`` subfolder). The key hashes the URDF bytes, the finger's chain (palm frame, tip
frame, tip offset, pad direction, joint names and limits), the sample count, sampler, seed and
the cache format version. Each file stores a JSON header with the key and a SHA-256 checksum of
the arrays. A file that is unreadable, has another key, a wrong checksum, wrong shapes or
non-finite values is rebuilt (with a :class:`~reach_icr.errors.ReachICRWarning`), never trusted.
Files are written atomically (temporary file + rename).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial import cKDTree
from scipy.stats import qmc

from .. import defaults
from ..errors import InvalidParameterError, ReachICRWarning
from .model import Finger, Hand

__all__ = [
    "CACHE_FORMAT_VERSION",
    "FingerWorkspace",
    "HandWorkspace",
    "build_workspace",
    "cache_root",
    "finger_workspace",
    "sample_joint_space",
]

CACHE_FORMAT_VERSION = 1


@dataclass(frozen=True, eq=False)
class FingerWorkspace:
    """Sampled fingertip workspace of one finger, in the palm frame."""

    finger: str
    """Finger name."""
    q: np.ndarray
    """``(M, k)`` float [rad or m]: joint samples, within the joint limits."""
    tip_in_palm: np.ndarray
    """``(M, 3)`` float [m]: tip point of each sample, palm frame."""
    pad_in_palm: np.ndarray
    """``(M, 3)`` float [-]: unit pad normal of each sample, palm frame."""
    tree: cKDTree
    """KD-tree over :attr:`tip_in_palm`."""
    spacing: float
    """Median distance from a tip sample to its nearest other sample [m] (a guide for the
    filter tolerance)."""
    key: str
    """Cache key (hex SHA-256)."""
    from_cache: bool
    """Whether the samples were loaded from the disk cache."""
    time_s: float
    """Time to build (sample + FK) or to load from the cache [s]."""

    @property
    def n_samples(self) -> int:
        """Number of samples ``M``."""
        return int(self.q.shape[0])

    @functools.cached_property
    def tip_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``((3,), (3,))`` float [m]: the tip samples' bounding box (lower, upper corner), palm frame."""
        return self.tip_in_palm.min(axis=0), self.tip_in_palm.max(axis=0)


@dataclass(frozen=True, eq=False)
class HandWorkspace:
    """Workspaces of a hand's selected fingers."""

    hand: str
    """Hand name."""
    fingers: tuple[FingerWorkspace, ...]
    """One workspace per selected finger, in the hand's finger order."""
    center_in_palm: np.ndarray
    """``(3,)`` float [m]: mean tip point over all fingers' samples, palm frame (where an
    object could sit; a hint for palm-pose generation)."""
    time_s: float
    """Total build/load time [s]."""

    def of(self, finger: str | Finger) -> FingerWorkspace:
        """Workspace of the finger called ``finger``."""
        name = finger.name if isinstance(finger, Finger) else finger
        for w in self.fingers:
            if w.finger == name:
                return w
        raise KeyError(
            f"no workspace for finger '{name}' (have {[w.finger for w in self.fingers]})"
        )


def cache_root(cache_dir=None) -> Path:
    """Folder of the workspace cache (see the module docstring for the precedence)."""
    if cache_dir is not None:
        base = Path(cache_dir)
    elif os.environ.get("REACH_ICR_CACHE_DIR"):
        base = Path(os.environ["REACH_ICR_CACHE_DIR"])
    elif os.environ.get("XDG_CACHE_HOME"):
        base = Path(os.environ["XDG_CACHE_HOME"]) / "reach-icr"
    else:
        base = Path.home() / ".cache" / "reach-icr"
    return base / "workspaces"


def sample_joint_space(finger: Finger, n_samples: int, seed: int, sampler: str) -> np.ndarray:
    """Low-discrepancy joint samples of one finger, within its limits.

    Args:
        finger: the finger.
        n_samples: number of samples ``M``.
        seed: scrambling seed (mixed with the finger name, so fingers differ).
        sampler: ``"sobol"`` or ``"halton"``.

    Returns:
        ``(M, k)`` float [rad or m].
    """
    k = finger.n_joints
    mixed = int.from_bytes(hashlib.sha256(f"{seed}:{finger.name}".encode()).digest()[:8], "little")
    if sampler == "sobol":
        eng = qmc.Sobol(k, scramble=True, seed=mixed)
        u = eng.random_base2(max(0, math.ceil(math.log2(n_samples))))[:n_samples]
    elif sampler == "halton":
        u = qmc.Halton(k, scramble=True, seed=mixed).random(n_samples)
    else:
        raise InvalidParameterError(f"sampler must be 'sobol' or 'halton', got {sampler!r}")
    return (
        qmc.scale(u, finger.lower, finger.upper)
        if np.any(finger.upper > finger.lower)
        else (np.broadcast_to(finger.lower, (n_samples, k)).copy())
    )


def _fk_batch(hand: Hand, finger: Finger, q_finger: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip points and pad normals in the palm frame for ``(M, k)`` joint samples."""
    model = hand.model
    data = model.createData()
    q = hand.rest_configuration.copy()
    idx = finger.q_indices
    fid = finger.frame_id
    m = q_finger.shape[0]
    tips = np.empty((m, 3))
    rots = np.empty((m, 3, 3))
    fk, upd, oMf = pin.forwardKinematics, pin.updateFramePlacement, data.oMf
    for i in range(m):
        q[idx] = q_finger[i]
        fk(model, data, q)
        upd(model, data, fid)
        M = oMf[fid]
        tips[i] = M.translation
        rots[i] = M.rotation
    Rw, tw = hand.world_to_palm[:3, :3], hand.world_to_palm[:3, 3]
    tip_in_palm = tips @ Rw.T + tw
    pad_in_palm = (rots @ finger.pad_direction) @ Rw.T
    pad_in_palm /= np.linalg.norm(pad_in_palm, axis=1, keepdims=True)
    return tip_in_palm, pad_in_palm


def _key(hand: Hand, finger: Finger, n_samples: int, seed: int, sampler: str) -> str:
    spec = {
        "version": CACHE_FORMAT_VERSION,
        "urdf_sha256": hand.urdf_sha256,
        "palm_frame": hand.palm_frame,
        "tip_frame": finger.tip_frame,
        "tip_offset": [float(x) for x in finger.tip_offset],
        "pad_direction": [float(x) for x in finger.pad_direction],
        "joints": list(finger.joint_names),
        "lower": [float(x) for x in finger.lower],
        "upper": [float(x) for x in finger.upper],
        "finger": finger.name,
        "n_samples": int(n_samples),
        "seed": int(seed),
        "sampler": sampler,
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def _checksum(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a, dtype=np.float64)
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _load_cached(path: Path, key: str, n_samples: int, k: int):
    """Arrays from a cache file, or ``None`` (with a warning) when it cannot be trusted."""
    if not path.exists():
        return None
    why = None
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            q, tip, pad = (
                np.array(z[n], dtype=np.float64) for n in ("q", "tip_in_palm", "pad_in_palm")
            )
        if header.get("version") != CACHE_FORMAT_VERSION or header.get("key") != key:
            why = "stale (other key or format version)"
        elif (
            q.shape != (n_samples, k) or tip.shape != (n_samples, 3) or pad.shape != (n_samples, 3)
        ):
            why = "wrong array shapes"
        elif header.get("checksum") != _checksum(q, tip, pad):
            why = "checksum mismatch"
        elif not (np.all(np.isfinite(q)) and np.all(np.isfinite(tip)) and np.all(np.isfinite(pad))):
            why = "non-finite values"
    except Exception as exc:  # any unreadable file is rebuilt
        why = f"unreadable ({type(exc).__name__}: {exc})"
    if why is not None:
        warnings.warn(
            f"workspace cache {path} is {why}; rebuilding it", ReachICRWarning, stacklevel=3
        )
        return None
    return q, tip, pad


def _save(path: Path, key: str, q, tip, pad) -> None:
    header = json.dumps(
        {"version": CACHE_FORMAT_VERSION, "key": key, "checksum": _checksum(q, tip, pad)}
    )
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp.npz")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, header=np.array(header), q=q, tip_in_palm=tip, pad_in_palm=pad)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    except OSError as exc:
        warnings.warn(f"cannot write workspace cache {path}: {exc}", ReachICRWarning, stacklevel=3)


def finger_workspace(
    hand: Hand,
    finger: Finger | str,
    n_samples: int = defaults.WORKSPACE_SAMPLES,
    seed: int = defaults.SEED,
    sampler: str = defaults.WORKSPACE_SAMPLER,
    use_cache: bool = True,
    cache_dir=None,
) -> FingerWorkspace:
    """Build (or load from the disk cache) one finger's workspace.

    Args:
        hand: the hand.
        finger: one of its fingers (or its name).
        n_samples: joint samples ``M`` (>= 1).
        seed: scrambling seed of the sequence.
        sampler: ``"sobol"`` or ``"halton"``.
        use_cache: read and write the disk cache.
        cache_dir: cache folder override (see :func:`cache_root`).

    Returns:
        A frozen :class:`FingerWorkspace`.

    Raises:
        InvalidParameterError: ``n_samples`` < 1 or an unknown sampler.
    """
    f = hand.finger(finger) if isinstance(finger, str) else finger
    if isinstance(n_samples, bool) or int(n_samples) != n_samples or n_samples < 1:
        raise InvalidParameterError(f"n_samples must be a positive integer, got {n_samples!r}")
    if sampler not in ("sobol", "halton"):
        raise InvalidParameterError(f"sampler must be 'sobol' or 'halton', got {sampler!r}")
    n_samples = int(n_samples)
    t0 = time.perf_counter()
    key = _key(hand, f, n_samples, seed, sampler)
    path = cache_root(cache_dir) / f"{hand.name}-{f.name}-{key[:24]}.npz"
    got = _load_cached(path, key, n_samples, f.n_joints) if use_cache else None
    from_cache = got is not None
    if got is None:
        q = sample_joint_space(f, n_samples, seed, sampler)
        tip, pad = _fk_batch(hand, f, q)
        if use_cache:
            _save(path, key, q, tip, pad)
    else:
        q, tip, pad = got
    tree = cKDTree(tip)
    if n_samples > 1:
        d, _ = tree.query(tip, k=2)
        spacing = float(np.median(d[:, 1]))
    else:
        spacing = float("inf")
    for a in (q, tip, pad):
        a.setflags(write=False)
    return FingerWorkspace(
        finger=f.name,
        q=q,
        tip_in_palm=tip,
        pad_in_palm=pad,
        tree=tree,
        spacing=spacing,
        key=key,
        from_cache=from_cache,
        time_s=time.perf_counter() - t0,
    )


def build_workspace(
    hand: Hand,
    n_samples: int = defaults.WORKSPACE_SAMPLES,
    seed: int = defaults.SEED,
    sampler: str = defaults.WORKSPACE_SAMPLER,
    use_cache: bool = True,
    cache_dir=None,
) -> HandWorkspace:
    """Workspaces of every selected finger of ``hand`` (see :func:`finger_workspace`)."""
    t0 = time.perf_counter()
    ws = tuple(
        finger_workspace(hand, f, n_samples, seed, sampler, use_cache, cache_dir)
        for f in hand.fingers
    )
    center = np.mean(np.vstack([w.tip_in_palm for w in ws]), axis=0)
    center.setflags(write=False)
    return HandWorkspace(
        hand=hand.name, fingers=ws, center_in_palm=center, time_s=time.perf_counter() - t0
    )
