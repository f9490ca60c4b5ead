"""Exact sphere-against-mesh tests whose cost does not grow with the mesh's face count.

FCL tests a sphere against a triangle mesh by its BVH, whose bounding volumes are compared with
the sphere's bounding box: every triangle whose box meets the sphere's box is tested. Near a
finely tessellated surface that is thousands of triangles even when the sphere misses: a 10 mm
sphere 0.5 mm off an ellipsoid takes 45 us on 4.9k faces and 2.3 ms on 498k (measured, see the
commit). The fingertip's eroded sphere is in that position at every contact the planner checks.

:class:`SphereProbe` decides the same question from the mesh's vertices:

- every point of a triangle lies within ``2/3`` of its longest edge of one of its vertices (the
  vertex with the largest barycentric weight ``l >= 1/3``: ``|p - v| <= (1 - l) * longest``),
  so with ``rho = 2/3 * (longest edge of the mesh)`` the distance from a centre ``c`` to the
  surface lies in ``[d_v - rho, d_v]``, ``d_v`` the distance to the nearest vertex (a k-d tree);
- no vertex within ``r + rho`` (a k-d tree ball, the common case at a fingertip's contact): it
  misses;
- a vertex within ``r``: it meets the surface;
- otherwise a face can come within ``r`` of ``c`` only if one of its vertices lies within
  ``r + rho_face`` (the same bound with the face's own longest edge); the exact distances of
  those faces (:func:`closest_points`, the closest point of each triangle) decide.

So the answer is FCL's up to rounding at exact tangency (``tests/test_collision.py`` compares
them on thousands of spheres). :class:`~reach_icr.hand.collision.CollisionChecker` uses it for
spherical hand geometry against meshes of at least :data:`MIN_FACES` faces.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["MIN_FACES", "SphereProbe", "closest_points", "triangles_meet_box"]

#: Meshes with fewer faces keep FCL's sphere test (it is as fast there, and their plans stay bit for bit).
MIN_FACES: int = 20_000


def closest_points(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """``(T, 3)``: the point of each triangle ``tri`` ``(T, 3, 3)`` nearest to ``p`` ``(3,)``
    (Ericson, Real-Time Collision Detection, 5.1.5: the Voronoi region of ``p``, vectorised; the
    regions are tested in Ericson's order, the first that holds wins)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        out = a + ab * (vb * denom)[:, None] + ac * (vc * denom)[:, None]  # inside the face
        e_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        out = np.where(e_bc[:, None], b + (c - b) * t_bc[:, None], out)
        e_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        out = np.where(e_ac[:, None], a + ac * (d2 / (d2 - d6))[:, None], out)
        out = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, out)
        e_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        out = np.where(e_ab[:, None], a + ab * (d1 / (d1 - d3))[:, None], out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, out)
    return np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, out)


def triangles_meet_box(tri: np.ndarray, half: np.ndarray) -> np.ndarray:
    """``(T,)`` bool: does each triangle ``tri`` ``(T, 3, 3)`` (box frame) meet the closed box
    ``|x| <= half`` ``(3,)``? The separating-axis test of Akenine-Moller (2001): the box's three
    axes, the triangle's normal and the nine cross products of a box axis with an edge; touching
    counts as meeting. The numpy reference of :mod:`reach_icr.hand.mesh_bvh`'s compiled test."""
    sep = (tri.min(axis=1) > half).any(axis=1) | (tri.max(axis=1) < -half).any(axis=1)
    edge = tri[:, [1, 2, 0]] - tri
    n = np.cross(edge[:, 0], edge[:, 1])
    pn, rn = np.einsum("ij,ikj->ik", n, tri), np.abs(n) @ half  # all three corners: exact for collinear ones
    sep |= (pn.min(axis=1) > rn) | (pn.max(axis=1) < -rn)
    for i in range(3):  # axis e_i x edge: zero on component i, (-e_k, e_j) on the other two (j, k)
        j, k = (i + 1) % 3, (i + 2) % 3
        for m in range(3):
            aj, ak = -edge[:, m, k], edge[:, m, j]
            proj = tri[:, :, j] * aj[:, None] + tri[:, :, k] * ak[:, None]
            r = np.abs(aj) * half[j] + np.abs(ak) * half[k]
            sep |= (proj.min(axis=1) > r) | (proj.max(axis=1) < -r)
    return ~sep


class SphereProbe:
    """Sphere-against-surface tests on one triangle mesh (see the module notes).

    Args:
        vertices: ``(V, 3)`` float [m].
        faces: ``(F, 3)`` int.
    """

    def __init__(self, vertices, faces):
        self.vertices = np.ascontiguousarray(vertices, dtype=float)
        faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        tri = self.vertices[faces]
        # a face of zero area (collinear corners) is covered by its edges' other faces on a closed
        # mesh, and the closest-point formula divides by its area: dropped; so is every vertex no
        # face uses (a stray vertex inside a ball is no surface point)
        keep = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) > 0
        self.faces, tri = faces[keep], tri[keep]
        self._face_rho = 2.0 / 3.0 * np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2).max(axis=1)
        """Per face: no point of it is farther than this from its nearest vertex [m]."""
        self._vertex_rho = np.zeros(len(self.vertices))
        for k in range(3):
            np.maximum.at(self._vertex_rho, self.faces[:, k], self._face_rho)
        self.rho = float(self._face_rho.max()) if len(self._face_rho) else 0.0
        """Bound on the distance from any surface point to its nearest vertex [m]."""
        self._used = np.unique(self.faces)
        """Vertices some face uses; the k-d tree holds these only."""
        self._tree = cKDTree(self.vertices[self._used], leafsize=32)
        order = np.argsort(self.faces.ravel(), kind="stable")
        self._face_of = order // 3  # vertex -> incident faces (CSR over the sorted corners)
        self._ptr = np.searchsorted(self.faces.ravel()[order], np.arange(len(self.vertices) + 1))

    def _incident_faces(self, vertices: np.ndarray) -> np.ndarray:
        """Indices of the faces using any of ``vertices`` (each once)."""
        start = self._ptr[vertices]
        count = self._ptr[vertices + 1] - start
        corner = np.repeat(start - np.cumsum(count) + count, count) + np.arange(int(count.sum()))
        return np.unique(self._face_of[corner])

    def sphere_hits(self, centre, radius: float) -> bool:
        """Whether the closed ball of ``radius`` [m] about ``centre`` ``(3,)`` meets the surface."""
        c = np.asarray(centre, dtype=float)
        near = self._used[np.asarray(self._tree.query_ball_point(c, radius + self.rho), dtype=np.int64)]
        if near.size == 0:
            return False  # no vertex within r + rho: every surface point is farther than r
        dv = np.linalg.norm(self.vertices[near] - c, axis=1)
        if dv.min() <= radius:
            return True  # a vertex inside the ball
        near = near[dv - self._vertex_rho[near] <= radius]  # the faces' own rho: only these can reach
        if near.size == 0:
            return False
        faces = self._incident_faces(near)
        tri = self.vertices[self.faces[faces]]
        reach = np.linalg.norm(tri - c, axis=2).min(axis=1) - self._face_rho[faces] <= radius
        if not reach.any():
            return False
        q = closest_points(c, tri[reach])
        return bool(np.min(np.einsum("ij,ij->i", q - c, q - c)) <= radius * radius)
