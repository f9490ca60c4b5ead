"""Holdout objects for issue 11: example-robot-data link meshes the project never developed with.

``python3 tools/holdout.py OUT_DIR`` writes 14 STL files scaled to a 9 cm largest extent and prints
their sources. The choice: every mesh file under example-robot-data's ``robots/``, sorted, shuffled
with seed 20261220; allegro and panda files skipped (the hands we plan with), and so are flat parts
(smallest extent under 20% of the largest) and files trimesh cannot read as one triangle mesh; the
first 14 kept. Then ``reach-icr bench objects --objects OUT_DIR`` (docs/objects.md).

``--second`` writes the second holdout (session 6): the same rules with seed 20261222, skipping
every file named like one of the first holdout (names start with ``h2-``), 20 files, each scaled
to a largest extent drawn uniformly in 5-12 cm (seeded), so that sizes differ too. It is planned
only on a final tree, never developed with.

``--third DIR`` writes the third holdout (session 7) from pybullet's data, which a user gets with
``python3 -m pip download pybullet --no-deps`` (unzip the wheel; DIR is its ``pybullet_data``):
16 of the 1000 procedurally generated grasping objects in ``random_urdfs`` (seeded choice, seed
20261223), each a union of 4-8 overlapping convex pieces of 200-400 vertices, at the scale their
URDF gives (9-12 cm); and pybullet's duck (convex pieces), teddy (15 convex pieces), bunny and
lego brick, each scaled to a seeded largest extent of 5-12 cm. Names start with ``h3-``; files are
``.obj`` as pybullet ships them. Planned only on the session's starting and final trees.
"""

import argparse
import glob
import os
import random
import re

import numpy as np
import trimesh

from reach_icr.hand.description import example_robot_data_dir


def _candidates(seed: int) -> list:
    root = str(example_robot_data_dir() / "robots")
    files = sorted(f for ext in ("stl", "STL", "dae", "obj") for f in glob.glob(f"{root}/**/*.{ext}", recursive=True))
    files = [f for f in files if "allegro" not in f.lower() and "panda" not in f.lower()]
    random.Random(seed).shuffle(files)
    return files


def _readable(f: str):
    try:
        m = trimesh.load(f, force="mesh", process=False)
    except Exception:  # trimesh raises many types for files it cannot read
        return None
    if not hasattr(m, "faces") or len(m.faces) < 12:
        return None
    ext = np.ptp(m.vertices, axis=0)
    return m if ext.max() > 0 and ext.min() >= 0.2 * ext.max() else None


def _stem(f: str) -> str:
    return os.path.splitext(os.path.basename(f))[0].lower().replace(" ", "_")


def select(seed: int, count: int, skip: frozenset = frozenset(), prefix: str = "ho-") -> list:
    """``[(name, path, mesh)]``: the first ``count`` usable files in the seeded order whose file
    stem is not in ``skip`` (names are unique)."""
    kept: list = []
    for f in _candidates(seed):
        name = prefix + _stem(f)
        if _stem(f) in skip or any(k[0] == name for k in kept):
            continue
        m = _readable(f)
        if m is None:
            continue
        kept.append((name, f, m))
        if len(kept) == count:
            break
    return kept


def third(data: str) -> list:
    """``[(name, source, mesh)]`` of the third holdout (module docstring), scaled."""
    rng = np.random.default_rng(20261223)
    blobs = sorted(glob.glob(os.path.join(data, "random_urdfs", "*", "*.obj")))
    kept = []
    for f in [blobs[i] for i in sorted(rng.choice(len(blobs), 16, replace=False))]:
        scale = float(re.search(r'scale="([0-9.eE+-]+)', open(f[:-4] + ".urdf").read()).group(1))
        m = trimesh.load(f, force="mesh", process=False)
        m.apply_scale(scale)
        kept.append(("h3-blob" + _stem(f), os.path.relpath(f, data), m))
    named = ["duck_vhacd.obj", "teddy2_VHACD_CHs.obj", "bunny.obj", "lego/lego.obj"]
    for f, size in zip(named, rng.uniform(0.05, 0.12, len(named))):
        m = trimesh.load(os.path.join(data, f), force="mesh", process=False)
        m.apply_scale(size / np.ptp(m.vertices, axis=0).max())
        kept.append(("h3-" + _stem(f), f, m))
    return kept


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="holdout")
    ap.add_argument("--second", action="store_true", help="the second holdout (20 files, 5-12 cm)")
    ap.add_argument("--third", metavar="PYBULLET_DATA", help="the third holdout, from pybullet's data")
    a = ap.parse_args()
    if a.third:
        os.makedirs(a.out, exist_ok=True)
        for name, f, m in third(a.third):
            m.export(os.path.join(a.out, name + ".obj"))
            print(name, f, len(m.vertices), f"{100 * np.ptp(m.vertices, axis=0).max():.1f} cm")
        return
    first = select(20261220, 14)
    if a.second:
        kept = select(20261222, 20, frozenset(_stem(k[1]) for k in first), prefix="h2-")
        sizes = np.random.default_rng(20261222).uniform(0.05, 0.12, len(kept))
    else:
        kept, sizes = first, np.full(len(first), 0.09)
    os.makedirs(a.out, exist_ok=True)
    root = str(example_robot_data_dir() / "robots")
    for (name, f, m), size in zip(kept, sizes):
        m.apply_scale(size / np.ptp(m.vertices, axis=0).max())
        m.export(os.path.join(a.out, name + ".stl"))
        print(name, os.path.relpath(f, root), len(m.vertices), f"{100 * size:.1f} cm")


if __name__ == "__main__":
    main()
