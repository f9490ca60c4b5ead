"""Add a hand from a MuJoCo MJCF file: ``examples/hands/three_finger.xml``.

Pinocchio's MJCF parser reads it; reach-icr writes the same tree as a URDF into its cache (for the
collision checks and the viewer), derives the fingertips from the geometry, and plans a grasp on the
sphere (see docs/hands.md).

    python3 examples/hand_from_mjcf.py
"""

from pathlib import Path

import numpy as np

from reach_icr.hand.model import Hand
from reach_icr.planning.planner import plan

MJCF = Path(__file__).resolve().parent / "hands" / "three_finger.xml"


def main():
    hand = Hand.from_urdf(MJCF, palm="palm", fingers={f"f{i}": f"f{i}_tip_site" for i in range(3)})
    print(f"{hand.name}: URDF written to {hand.urdf_path}")
    for f in hand.fingers:
        print(f"{f.name}: joints {', '.join(f.joint_names)}; tip radius {f.tip_radius * 1e3:.1f} mm, pad "
              f"{np.round(f.pad_direction, 3).tolist()} in the tip frame, cone {np.degrees(f.pad_half_angle):.0f} deg")
    res = plan("sphere", hand, directions=8, rolls=4, top=1, seed=0)
    if res.empty:
        print(f"nothing found: {res.reason}")
        return 3
    print(f"sphere: grasp {res.best.grasp.tolist()}, reachable region sizes {list(res.best.sizes)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
