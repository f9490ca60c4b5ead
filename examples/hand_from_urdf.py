"""Add a hand straight from a URDF: ``Hand.from_urdf`` with frame names only.

The tip points, tip radii, pad directions and cones are derived from the tip links' geometry
(docs/hands.md); the example prints them beside the hand-written shipped description, saves the
derived description as TOML, and plans a grasp on the bottle.

    python3 examples/hand_from_urdf.py
"""

from pathlib import Path

import numpy as np

from reach_icr.hand.builder import description_toml
from reach_icr.hand.model import Hand, load_hand
from reach_icr.planning.planner import plan

OUT = Path(__file__).resolve().parent.parent / "out"
URDF = "example-robot-data:robots/allegro_hand_description/urdf/allegro_right_hand.urdf"


def main():
    hand, doc = Hand.from_urdf(URDF, palm="palm_link", return_description=True,
                               fingers={"thumb": "link_15.0_tip", "index": "link_3.0_tip", "middle": "link_7.0_tip"})
    shipped = load_hand("allegro")
    for f in hand.fingers:
        ref = shipped.finger(f.name)
        angle = np.degrees(np.arccos(np.clip(f.pad_direction @ ref.pad_direction, -1, 1)))
        print(f"{f.name}: tip radius {f.tip_radius * 1e3:.2f} mm (shipped {ref.tip_radius * 1e3:.1f}), tip offset "
              f"{np.round(f.tip_offset * 1e3, 2).tolist()} mm, pad {np.round(f.pad_direction, 3).tolist()} "
              f"({angle:.2f} deg from the shipped one), cone {np.degrees(f.pad_half_angle):.0f} deg")
    OUT.mkdir(exist_ok=True)
    (OUT / "allegro_derived.toml").write_text(description_toml(doc))
    res = plan("bottle", hand, directions=4, rolls=4, pose_budget=2, top=1, seed=0)
    if res.empty:
        print(f"nothing found: {res.reason}")
        return 3
    print(f"bottle: grasp {res.best.grasp.tolist()}, reachable region sizes {list(res.best.sizes)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
