"""Add a hand with a TOML description: the Allegro hand's thumb, index and middle fingers.

Writes the description next to the repository's ``out/`` folder (git-ignored), loads it, checks
it with the hand diagnostic, and plans a grasp on the bottle with it (see docs/hands.md).

    python3 examples/hand_from_toml.py
"""

from pathlib import Path

from reach_icr.hand.diagnostic import diagnose_hand
from reach_icr.hand.model import load_hand
from reach_icr.planning.planner import plan

OUT = Path(__file__).resolve().parent.parent / "out"

DESCRIPTION = """
name = "allegro3"
urdf = "example-robot-data:robots/allegro_hand_description/urdf/allegro_right_hand.urdf"
palm_frame = "palm_link"
approach_direction = [1.0, 0.0, 0.0]

[[fingers]]
name = "thumb"
tip_frame = "link_15.0_tip"
tip_radius = 0.012
pad_direction = [1.0, 0.0, 0.0]
pad_half_angle_deg = 60.0

[[fingers]]
name = "index"
tip_frame = "link_3.0_tip"
tip_radius = 0.012
pad_direction = [1.0, 0.0, 0.0]

[[fingers]]
name = "middle"
tip_frame = "link_7.0_tip"
tip_radius = 0.012
pad_direction = [1.0, 0.0, 0.0]
"""


def main():
    OUT.mkdir(exist_ok=True)
    path = OUT / "allegro3.toml"
    path.write_text(DESCRIPTION)
    hand = load_hand(path)
    print(diagnose_hand(hand).format())
    res = plan("bottle", hand, directions=4, rolls=4, pose_budget=2, top=1, seed=0)
    if res.empty:
        print(f"nothing found: {res.reason}")
        return 3
    print(f"bottle: grasp {res.best.grasp.tolist()}, reachable region sizes {list(res.best.sizes)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
