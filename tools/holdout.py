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
"""

import argparse
import glob
import os
import random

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="holdout")
    ap.add_argument("--second", action="store_true", help="the second holdout (20 files, 5-12 cm)")
    a = ap.parse_args()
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
