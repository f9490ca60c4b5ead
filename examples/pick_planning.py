"""Scripted pick planning: a bottle standing at a known pose in the world frame.

Plans reachable ICRs for the Allegro hand (thumb, index, middle) around the bottle, then turns
the best result into world-frame commands: the palm pose, the joint targets of every finger at
the initial grasp, and a pre-grasp palm pose backed off along the approach direction.

    python3 examples/pick_planning.py
"""

import numpy as np
from scipy.spatial.transform import Rotation

from reach_icr.planning.planner import plan

#: Where the object stands in the world: rotated 30 deg about the vertical, on a table.
OBJECT_IN_WORLD = np.eye(4)
OBJECT_IN_WORLD[:3, :3] = Rotation.from_euler("z", 30, degrees=True).as_matrix()
OBJECT_IN_WORLD[:3, 3] = [0.55, -0.10, 0.75]
#: How far the pre-grasp pose backs off along the approach direction [m].
BACK_OFF = 0.08


def pick(object_in_world=OBJECT_IN_WORLD, back_off=BACK_OFF, seed=0):
    """Plan a pick; returns a dict of world-frame commands (or raises if nothing is found)."""
    res = plan("bottle", "allegro", fingers="thumb,index,middle", top=1, seed=seed,
               directions=8, rolls=4, pose_budget=4)
    if res.empty:
        raise SystemExit(f"no grasp: {res.reason}")
    best = res.best
    palm_in_world = object_in_world @ best.palm_in_object
    approach_world = object_in_world[:3, :3] @ best.approach_direction  # palm -> object
    pre_grasp = palm_in_world.copy()
    pre_grasp[:3, 3] -= back_off * approach_world
    return {
        "palm_in_world": palm_in_world,
        "pre_grasp_in_world": pre_grasp,
        "approach_in_world": approach_world,
        "joint_targets": {f.name: dict(zip(f.joint_names, f.initial_configuration.tolist()))
                          for f in best.fingers},
        "contacts": best.grasp.tolist(),
        "region_sizes": list(best.sizes),
        "quality": best.quality,
    }


def main():
    out = pick()
    q = Rotation.from_matrix(out["palm_in_world"][:3, :3]).as_quat()
    print(f"palm position in world [m]: {np.round(out['palm_in_world'][:3, 3], 4).tolist()}")
    print(f"palm quaternion xyzw in world: {np.round(q, 4).tolist()}")
    print(f"pre-grasp position [m] ({BACK_OFF} m back along the approach): "
          f"{np.round(out['pre_grasp_in_world'][:3, 3], 4).tolist()}")
    for name, joints in out["joint_targets"].items():
        print(f"  {name}: " + ", ".join(f"{j} = {v:.3f}" for j, v in joints.items()))
    print(f"contacts {out['contacts']}, reachable region sizes {out['region_sizes']}, "
          f"Q0 = {out['quality']:.4g}")


if __name__ == "__main__":
    main()
