"""Plan on a point cloud: ``plan((points, normals), hand)``.

A depth camera or a scan gives oriented points, not a mesh. Here the cloud is sampled from the
built-in bottle (trimesh), the way a complete scan would see it; the planner builds a
k-nearest-neighbour graph over the points and a closed collision mesh from them (manifold3d's
level set, docs/point-clouds.md), and the regions index the cloud's own rows.

    python3 examples/plan_point_cloud.py
"""

import numpy as np
import trimesh

from reach_icr.geometry.objects import get_object
from reach_icr.geometry.point_cloud import from_point_cloud
from reach_icr.planning.planner import plan


def main():
    mesh = get_object("bottle").to_trimesh()
    points, face = trimesh.sample.sample_surface_even(mesh, 2500, seed=0)
    normals = mesh.face_normals[face]
    cloud = from_point_cloud(points, normals, name="bottle_scan")
    rec = cloud.to_trimesh()
    print(f"cloud: {cloud.n_points} points; reconstruction {len(rec.faces)} faces, volume "
          f"{rec.volume * 1e6:.1f} cm^3 (mesh {mesh.volume * 1e6:.1f} cm^3), complete: {cloud.watertight}")
    result = plan(cloud, "allegro", fingers="thumb,index,middle", directions=6, rolls=4, pose_budget=3, top=1)
    if result.empty:
        print("no grasp:", result.reason)
        return
    best = result.best
    for f in best.fingers:
        p = points[f.initial_contact]
        print(f"{f.name}: {len(f.region)} cloud points, initial contact row {f.initial_contact} at "
              f"{np.round(p * 1e3, 1).tolist()} mm")


if __name__ == "__main__":
    main()
