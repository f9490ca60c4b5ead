"""Holdout objects for issue 11: example-robot-data link meshes the project never developed with.

``python3 tools/holdout.py OUT_DIR`` writes 14 STL files scaled to a 9 cm largest extent and prints
their sources. The choice: every mesh file under example-robot-data's ``robots/``, sorted, shuffled
with seed 20261220; allegro and panda files skipped (the hands we plan with), and so are flat parts
(smallest extent under 20% of the largest) and files trimesh cannot read as one triangle mesh; the
first 14 kept. Then ``reach-icr bench objects --objects OUT_DIR`` (docs/objects.md).
"""

import glob
import os
import random
import sys

import numpy as np
import trimesh

from reach_icr.hand.description import example_robot_data_dir


def main(out: str, count: int = 14) -> None:
    root = str(example_robot_data_dir() / "robots")
    files = sorted(f for ext in ("stl", "STL", "dae", "obj") for f in glob.glob(f"{root}/**/*.{ext}", recursive=True))
    files = [f for f in files if "allegro" not in f.lower() and "panda" not in f.lower()]
    random.Random(20261220).shuffle(files)
    os.makedirs(out, exist_ok=True)
    kept: list = []
    for f in files:
        try:
            m = trimesh.load(f, force="mesh", process=False)
        except Exception:  # trimesh raises many types for files it cannot read
            continue
        if not hasattr(m, "faces") or len(m.faces) < 12:
            continue
        ext = np.ptp(m.vertices, axis=0)
        name = "ho-" + os.path.splitext(os.path.basename(f))[0].lower().replace(" ", "_")
        if ext.max() <= 0 or ext.min() < 0.2 * ext.max() or any(k[0] == name for k in kept):
            continue
        m.apply_scale(0.09 / ext.max())
        m.export(os.path.join(out, name + ".stl"))
        kept.append((name, os.path.relpath(f, root), len(m.vertices)))
        if len(kept) == count:
            break
    for k in kept:
        print(*k)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "holdout")
