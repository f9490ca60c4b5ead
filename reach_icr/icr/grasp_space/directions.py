"""Directions of wrench space: icosahedral cones and certified lower bounds of supports on them.

:func:`icosahedron` and :func:`subdivide` give the cones (triangles of unit generators) that cover
direction space, refined four to one; :func:`sphere_directions` samples directions from them;
:func:`cone_lower_bounds` bounds every point's support from below over a whole cone.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["cone_lower_bounds", "icosahedron", "sphere_directions", "subdivide"]


# ---------------------------------------------------------------------------------------------
# directions and cones
_PHI = (1.0 + 5.0**0.5) / 2.0


@functools.lru_cache(maxsize=1)
def icosahedron() -> np.ndarray:
    """The 20 faces of the icosahedron as unit generator triples ``(20, 3, 3)``: their cones
    cover every direction of wrench space."""
    v = np.array([[-1, _PHI, 0], [1, _PHI, 0], [-1, -_PHI, 0], [1, -_PHI, 0],
                  [0, -1, _PHI], [0, 1, _PHI], [0, -1, -_PHI], [0, 1, -_PHI],
                  [_PHI, 0, -1], [_PHI, 0, 1], [-_PHI, 0, -1], [-_PHI, 0, 1]], float)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    out = v[np.array(f)]
    out.setflags(write=False)
    return out


def subdivide(G: np.ndarray) -> np.ndarray:
    """Split each cone ``(T, 3, 3)`` in four at its normalized edge midpoints: ``(4T, 3, 3)``.

    The children's cones cover the parent's (the midpoints lie in it)."""
    a, b, c = G[:, 0], G[:, 1], G[:, 2]

    def mid(x, y):
        s = x + y
        return s / np.linalg.norm(s, axis=1, keepdims=True)

    ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
    return np.concatenate([np.stack(t, axis=1)
                           for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])


@functools.lru_cache(maxsize=8)
def sphere_directions(levels: int) -> np.ndarray:
    """Unit directions: the vertices of the icosahedron subdivided ``levels`` times."""
    G = icosahedron()
    for _ in range(levels):
        G = subdivide(G)
    d = np.unique(np.round(G.reshape(-1, 3), 12), axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d.setflags(write=False)
    return d


def cone_lower_bounds(wrenches: np.ndarray, generators: np.ndarray, block: int = 512) -> np.ndarray:
    """Certified lower bounds of the support functions of points over direction cones.

    For a cone spanned by unit generators ``g_1, g_2, g_3`` and a point with primitive wrenches
    ``w_j``, ``L = max_j min_k g_k . w_j``. When ``L >= 0``, every ``u = sum_k l_k g_k`` of the
    cone (``l_k >= 0``) has ``h(u) >= u . w_j = sum_k l_k g_k . w_j >= L sum_k l_k >= L |u|``.

    Args:
        wrenches: ``(P, m, 3)`` primitive wrenches of ``P`` points.
        generators: ``(T, 3, 3)`` unit generators of ``T`` cones.
        block: cones per vectorized block.

    Returns:
        ``(P, T)`` float: ``L`` per point and cone.
    """
    P, m, _ = wrenches.shape
    out = np.empty((P, len(generators)))
    flat = wrenches.reshape(P * m, 3)
    for s in range(0, len(generators), block):
        g = generators[s : s + block]
        t = len(g)
        d = (flat @ g.transpose(1, 0, 2).reshape(-1, 3).T).reshape(P, m, 3, t)
        lo = np.minimum(np.minimum(d[:, :, 0], d[:, :, 1]), d[:, :, 2])  # (P, m, t)
        out[:, s : s + t] = lo.max(axis=1)
    return out
