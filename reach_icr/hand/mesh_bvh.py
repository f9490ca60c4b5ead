"""Box-against-mesh tests on a bounding-volume tree that is cheap to build (numpy) and to query (numba).

FCL decides whether a hand link's box meets the object from a BVH of the object's triangles, and
building that BVH (python-fcl's ``BVHModel``, oriented boxes fitted to every node) is the one cost
of a plan that grows with the face count: 3.4 s of CPU for the 498k-face ellipsoid (2.6 s of it
in ``endModel``), against 0.02
s for its 4.9k-face twin. The hand's links cover the whole object over a plan (every part of a
partition of the surface is reached by some link's box), so building it in parts, lazily, saves
nothing.

:class:`MeshBVH` is a linear BVH instead: the faces sorted by the Morton code of their centroids,
cut into leaves of :data:`LEAF` consecutive faces, and a complete binary tree of axis-aligned
boxes over the leaves (each node's box holds its leaves' triangles); built with a sort and a few
vectorised reductions (about 0.2 s for the 498k faces). :meth:`MeshBVH.box_hits` walks it in a
compiled kernel: a node is skipped when a separating axis (the three world axes or the box's
three) parts its box from the link's; a leaf's triangles get the exact separating-axis test
(:func:`~reach_icr.hand.sphere_probe.triangles_meet_box`, the same in the kernel). The answer is
FCL's, up to rounding at exact tangency (``tests/test_collision.py`` compares them).

The kernel runs only when :func:`reach_icr.jit.numba_enabled` says so; otherwise
:class:`~reach_icr.hand.collision.CollisionChecker` builds FCL's BVH as before.
"""

from __future__ import annotations

import numba
import numpy as np

from ..errors import InvalidParameterError

__all__ = ["LEAF", "MeshBVH", "box_hits_kernel", "sphere_hits_kernel", "warm_up"]

#: Faces per leaf of the tree.
LEAF: int = 8


def _spread(x: np.ndarray) -> np.ndarray:
    """10-bit integers with two zero bits put after each bit (the "magic bits" of a Morton code)."""
    x = (x | (x << 16)) & 0x030000FF
    x = (x | (x << 8)) & 0x0300F00F
    x = (x | (x << 4)) & 0x030C30C3
    return (x | (x << 2)) & 0x09249249


def _morton(p: np.ndarray) -> np.ndarray:
    """30-bit Morton codes of points ``p`` ``(n, 3)`` in their bounding box."""
    lo, hi = p.min(axis=0), p.max(axis=0)
    q = np.clip(((p - lo) / np.maximum(hi - lo, 1e-300) * 1023.0).astype(np.int64), 0, 1023)
    return _spread(q[:, 0]) | (_spread(q[:, 1]) << 1) | (_spread(q[:, 2]) << 2)


class MeshBVH:
    """A linear BVH of one triangle mesh (see the module notes).

    Args:
        vertices: ``(V, 3)`` float [m].
        faces: ``(F, 3)`` int, at least one. Faces should not be slivers (``clean_mesh`` drops
            those of doubled area under ``1e-14`` of the scale squared): the sphere test's
            closest point on a triangle narrower than about ``1e-14`` m can read far off.
    """

    def __init__(self, vertices, faces):
        v = np.asarray(vertices, dtype=float)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if len(f) == 0:
            raise InvalidParameterError("MeshBVH needs at least one face; give the object's triangles")
        tri = v[f]
        order = np.argsort(_morton(tri[:, 0] + tri[:, 1] + tri[:, 2]), kind="stable")  # by centroid
        self.triangles = tri = np.ascontiguousarray(tri[order])
        """``(F, 3, 3)`` float [m]: the triangles in leaf order."""
        n_leaves = -(-len(f) // LEAF)
        self.n_leaves = 1 << max(0, (n_leaves - 1).bit_length())
        """Leaves of the complete tree (a power of two; the last ones may be empty)."""
        starts = np.arange(0, len(f), LEAF)
        lo = np.full((2 * self.n_leaves - 1, 3), np.inf)
        hi = np.full((2 * self.n_leaves - 1, 3), -np.inf)
        first = self.n_leaves - 1  # heap layout: node k has children 2k + 1 and 2k + 2
        corner_lo = np.minimum(np.minimum(tri[:, 0], tri[:, 1]), tri[:, 2])  # not .min(axis=1): 10x faster
        corner_hi = np.maximum(np.maximum(tri[:, 0], tri[:, 1]), tri[:, 2])
        lo[first:first + n_leaves] = np.minimum.reduceat(corner_lo, starts)
        hi[first:first + n_leaves] = np.maximum.reduceat(corner_hi, starts)
        width = self.n_leaves
        while width > 1:
            first, width = first - width // 2, width // 2
            kids = 2 * np.arange(first, first + width) + 1
            lo[first:first + width] = np.minimum(lo[kids], lo[kids + 1])
            hi[first:first + width] = np.maximum(hi[kids], hi[kids + 1])
        self.lower, self.upper = lo, hi
        """``(2 L - 1, 3)`` float [m]: each node's axis-aligned box (empty nodes: +inf, -inf)."""

    def box_hits(self, rotation, centre, half) -> bool:
        """Whether the closed box of half-extents ``half`` ``(3,)`` [m] about ``centre`` ``(3,)``,
        its axes the columns of ``rotation`` ``(3, 3)``, meets a triangle of the mesh."""
        return bool(box_hits_kernel(self.lower, self.upper, self.triangles, self.n_leaves,
                                    np.ascontiguousarray(rotation, dtype=float),
                                    np.ascontiguousarray(centre, dtype=float),
                                    np.ascontiguousarray(half, dtype=float)))

    def sphere_hits(self, centre, radius: float) -> bool:
        """Whether the closed ball of ``radius`` [m] about ``centre`` ``(3,)`` meets a triangle."""
        return bool(sphere_hits_kernel(self.lower, self.upper, self.triangles, self.n_leaves,
                                       np.ascontiguousarray(centre, dtype=float), float(radius)))


@numba.njit(cache=True)
def _triangle_meets_box(t, h) -> bool:  # pragma: no cover - compiled
    """One triangle ``t`` ``(3, 3)`` (box frame) against the box ``|x| <= h``: the separating-axis
    test of :func:`~reach_icr.hand.sphere_probe.triangles_meet_box`."""
    for i in range(3):
        if min(t[0, i], t[1, i], t[2, i]) > h[i] or max(t[0, i], t[1, i], t[2, i]) < -h[i]:
            return False
    e = np.empty((3, 3))
    for m in range(3):
        for i in range(3):
            e[m, i] = t[(m + 1) % 3, i] - t[m, i]
    n0 = e[0, 1] * e[1, 2] - e[0, 2] * e[1, 1]
    n1 = e[0, 2] * e[1, 0] - e[0, 0] * e[1, 2]
    n2 = e[0, 0] * e[1, 1] - e[0, 1] * e[1, 0]
    rn = abs(n0) * h[0] + abs(n1) * h[1] + abs(n2) * h[2]
    q0 = n0 * t[0, 0] + n1 * t[0, 1] + n2 * t[0, 2]  # all three corners: a collinear triangle's
    q1 = n0 * t[1, 0] + n1 * t[1, 1] + n2 * t[1, 2]  # normal is rounding noise, and its corners
    q2 = n0 * t[2, 0] + n1 * t[2, 1] + n2 * t[2, 2]  # project apart
    if min(q0, q1, q2) > rn or max(q0, q1, q2) < -rn:
        return False
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        for m in range(3):
            aj, ak = -e[m, k], e[m, j]
            p0 = t[0, j] * aj + t[0, k] * ak
            p1 = t[1, j] * aj + t[1, k] * ak
            p2 = t[2, j] * aj + t[2, k] * ak
            r = abs(aj) * h[j] + abs(ak) * h[k]
            if min(p0, p1, p2) > r or max(p0, p1, p2) < -r:
                return False
    return True


@numba.njit(cache=True)
def _node_apart(lo, hi, R, c, h, ext) -> bool:  # pragma: no cover - compiled
    """Whether a separating axis among the world axes and the box's parts a node's box
    ``[lo, hi]`` from the oriented box (``ext``: the oriented box's world half-extents)."""
    a = np.empty(3)
    b = np.empty(3)
    for i in range(3):
        a[i] = 0.5 * (lo[i] + hi[i]) - c[i]
        b[i] = 0.5 * (hi[i] - lo[i])
        if abs(a[i]) > b[i] + ext[i]:
            return True
    for j in range(3):
        d = R[0, j] * a[0] + R[1, j] * a[1] + R[2, j] * a[2]
        r = abs(R[0, j]) * b[0] + abs(R[1, j]) * b[1] + abs(R[2, j]) * b[2]
        if abs(d) > h[j] + r:
            return True
    return False


@numba.njit(cache=True)
def box_hits_kernel(lower, upper, triangles, n_leaves, R, c, h) -> bool:  # pragma: no cover - compiled
    """:meth:`MeshBVH.box_hits` on the tree's arrays."""
    ext = np.empty(3)
    for i in range(3):
        ext[i] = abs(R[i, 0]) * h[0] + abs(R[i, 1]) * h[1] + abs(R[i, 2]) * h[2]
    n_tri = triangles.shape[0]
    first_leaf = n_leaves - 1
    stack = np.empty(128, dtype=np.int64)
    stack[0] = 0
    top = 1
    t = np.empty((3, 3))
    while top > 0:
        top -= 1
        k = stack[top]
        if lower[k, 0] > upper[k, 0] or _node_apart(lower[k], upper[k], R, c, h, ext):
            continue  # an empty node, or one apart from the box
        if k < first_leaf:
            stack[top] = 2 * k + 1
            stack[top + 1] = 2 * k + 2
            top += 2
            continue
        start = (k - first_leaf) * LEAF
        for f in range(start, min(start + LEAF, n_tri)):
            for p in range(3):  # the triangle in the box frame: R^T (v - c)
                for i in range(3):
                    t[p, i] = (R[0, i] * (triangles[f, p, 0] - c[0]) + R[1, i] * (triangles[f, p, 1] - c[1])
                               + R[2, i] * (triangles[f, p, 2] - c[2]))
            if _triangle_meets_box(t, h):
                return True
    return False


@numba.njit(cache=True)
def _closest_sq(p, a, b, c) -> float:  # pragma: no cover - compiled
    """Squared distance from ``p`` to the triangle ``abc``: the closest point of
    :func:`~reach_icr.hand.sphere_probe.closest_points` (Ericson 5.1.5, the regions in his order)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab @ ap, ac @ ap
    bp, cp = p - b, p - c
    d3, d4 = ab @ bp, ac @ bp
    d5, d6 = ab @ cp, ac @ cp
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    if d1 <= 0 and d2 <= 0:
        q = a
    elif d3 >= 0 and d4 <= d3:
        q = b
    elif vc <= 0 and d1 >= 0 and d3 <= 0:
        q = a + ab * (d1 / (d1 - d3))
    elif d6 >= 0 and d5 <= d6:
        q = c
    elif vb <= 0 and d2 >= 0 and d6 <= 0:
        q = a + ac * (d2 / (d2 - d6))
    elif va <= 0 and d4 - d3 >= 0 and d5 - d6 >= 0:
        q = b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
    elif va + vb + vc == 0.0:  # collinear corners: the nearest of the three edges
        return min(_segment_sq(p, a, b), _segment_sq(p, a, c), _segment_sq(p, b, c))
    else:
        denom = 1.0 / (va + vb + vc)
        q = a + ab * (vb * denom) + ac * (vc * denom)
    d = q - p
    return d @ d


@numba.njit(cache=True)
def _segment_sq(p, a, b) -> float:  # pragma: no cover - compiled
    """Squared distance from ``p`` to the segment ``ab``."""
    ab = b - a
    n = ab @ ab
    t = 0.0 if n == 0.0 else min(max((p - a) @ ab / n, 0.0), 1.0)
    d = a + ab * t - p
    return d @ d


@numba.njit(cache=True)
def sphere_hits_kernel(lower, upper, triangles, n_leaves, c, r) -> bool:  # pragma: no cover - compiled
    """:meth:`MeshBVH.sphere_hits` on the tree's arrays."""
    n_tri = triangles.shape[0]
    first_leaf = n_leaves - 1
    stack = np.empty(128, dtype=np.int64)
    stack[0] = 0
    top = 1
    r2 = r * r
    while top > 0:
        top -= 1
        k = stack[top]
        d2 = 0.0
        for i in range(3):
            g = max(lower[k, i] - c[i], c[i] - upper[k, i], 0.0)
            d2 += g * g
        if not d2 <= r2:  # apart, or an empty node (inf)
            continue
        if k < first_leaf:
            stack[top] = 2 * k + 1
            stack[top + 1] = 2 * k + 2
            top += 2
            continue
        start = (k - first_leaf) * LEAF
        for f in range(start, min(start + LEAF, n_tri)):
            if _closest_sq(c, triangles[f, 0], triangles[f, 1], triangles[f, 2]) <= r2:
                return True
    return False


def warm_up() -> None:
    """Compile :func:`box_hits_kernel` (or load it from numba's cache): one box against a tetrahedron."""
    tet = MeshBVH(np.eye(4, 3), np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]))
    tet.box_hits(np.eye(3), np.zeros(3), np.full(3, 0.1))
    tet.sphere_hits(np.zeros(3), 0.1)
