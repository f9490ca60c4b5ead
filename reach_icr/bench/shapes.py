"""Seeded test shapes of 4-15 cm: the objects the planner has never seen, made on demand.

:func:`generate_shapes` draws ``per_kind`` shapes of each kind below with one seeded generator
(dimensions, proportions, orientation), so a seed names a fixed set. Every shape's largest
extent lies in [``MIN_SIZE``, ``MAX_SIZE``]. The kinds cover what users bring:

=================  ==========================================================================
kind               shape
=================  ==========================================================================
``box``            a cuboid, sides in proportion 1 : 0.3-1 : 0.3-1
``cylinder``       radius 1.5-4 cm, 64 sections
``sphere``         an icosphere (4 subdivisions)
``ellipsoid``      semi-axes in proportion 1 : 0.45-1 : 0.3-0.8
``capsule``        a cylinder with hemispherical caps
``torus``          a ring, tube radius 9-16 mm
``lshape``         two boxes in an L, extruded (one closed body)
``tshape``         two boxes in a T, extruded (one closed body)
``plate``          a thin plate, 2-6 mm thick
``lowpoly``        a cylinder of 6-10 sections or an icosphere of 1 subdivision (< 200 vertices)
``multipart``      overlapping or touching parts given as separate bodies (a mug-like cylinder
                   with a box handle, two crossing boxes, a sphere on a cylinder, a U of three
                   touching boxes); the planner must unite them
=================  ==========================================================================

Each is randomly rotated so no face is aligned with the hand's approach directions; sizes are
measured in the shape's own frame, before the rotation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["KINDS", "MAX_SIZE", "MIN_SIZE", "generate_shapes", "write_shapes"]

KINDS = ("box", "cylinder", "sphere", "ellipsoid", "capsule", "torus", "lshape", "tshape", "plate",
         "lowpoly", "multipart")
#: Largest extent of a generated shape [m].
MIN_SIZE, MAX_SIZE = 0.04, 0.15


def _box(sx, sy, sz, at=(0.0, 0.0, 0.0)):
    import trimesh

    m = trimesh.creation.box((sx, sy, sz))
    m.apply_translation(at)
    return m


def _profile_solid(rects, depth):
    """One closed body: the union (manifold3d) of 2D rectangles ``(x0, y0, x1, y1)`` extruded by ``depth``."""
    import trimesh

    boxes = [_box(x1 - x0, y1 - y0, depth, at=((x0 + x1) / 2, (y0 + y1) / 2, 0)) for x0, y0, x1, y1 in rects]
    return trimesh.boolean.union(boxes, engine="manifold")


def _make(kind: str, size: float, rng, k: int):
    import trimesh

    u = rng.uniform
    if kind == "box":
        return _box(size, size * u(0.3, 1.0), size * u(0.3, 1.0))
    if kind == "cylinder":
        r = min(u(0.015, 0.04), 0.5 * size)
        return trimesh.creation.cylinder(radius=r, height=max(size, 2 * r) if size > 2 * r else size, sections=64)
    if kind == "sphere":
        return trimesh.creation.icosphere(4, radius=size / 2)
    if kind == "ellipsoid":
        m = trimesh.creation.icosphere(4, radius=1.0)
        m.apply_scale([size / 2, size / 2 * u(0.45, 1.0), size / 2 * u(0.3, 0.8)])
        return m
    if kind == "capsule":
        r = min(u(0.012, 0.035), 0.35 * size)
        return trimesh.creation.capsule(height=size - 2 * r, radius=r, count=[32, 32])
    if kind == "torus":
        tube = min(u(0.009, 0.016), 0.2 * size)
        return trimesh.creation.torus(major_radius=size / 2 - tube, minor_radius=tube, major_sections=64,
                                      minor_sections=24)
    if kind in ("lshape", "tshape"):
        w = size * u(0.25, 0.4)
        depth = size * u(0.2, 0.45)
        if kind == "lshape":
            rects = [(0, 0, size, w), (0, 0, w, size * u(0.6, 1.0))]
        else:
            rects = [(0, size - w, size, size), (size / 2 - w / 2, 0, size / 2 + w / 2, size)]
        return _profile_solid(rects, depth)
    if kind == "plate":
        return _box(size, size * u(0.5, 0.9), u(0.002, 0.006))
    if kind == "lowpoly":
        if rng.random() < 0.5:
            r = min(u(0.02, 0.04), 0.5 * size)
            return trimesh.creation.cylinder(radius=r, height=size, sections=int(rng.integers(6, 11)))
        return trimesh.creation.icosphere(1, radius=size / 2)
    return _multipart(size, rng, k % 4)


def _multipart(size: float, rng, pick: int):
    import trimesh

    u = rng.uniform
    if pick == 0:  # a mug-like cylinder with a box handle that overlaps its side
        r = size * 0.3
        body = trimesh.creation.cylinder(radius=r, height=size * 0.8, sections=64)
        handle = _box(size * 0.3, size * 0.08, size * 0.5, at=(r + size * 0.1, 0, 0))
        parts = [body, handle]
    elif pick == 1:  # two crossing boxes
        a = _box(size, size * u(0.25, 0.4), size * u(0.25, 0.4))
        b = _box(size * u(0.25, 0.4), size * u(0.6, 1.0), size * u(0.25, 0.4))
        parts = [a, b]
    elif pick == 2:  # a sphere resting in a cylinder's top
        r = size * 0.25
        cyl = trimesh.creation.cylinder(radius=r, height=size * 0.55, sections=64)
        ball = trimesh.creation.icosphere(3, radius=r * 1.1)
        ball.apply_translation([0, 0, size * 0.55 / 2 + r * 0.7])
        parts = [cyl, ball]
    else:  # a U of three boxes that touch face to face (a convex decomposition)
        t = size * u(0.2, 0.3)
        h = size * u(0.5, 0.9)
        d = size * u(0.25, 0.45)
        parts = [_box(size, t, d, at=(0, 0, 0)),
                 _box(t, h, d, at=(-size / 2 + t / 2, t / 2 + h / 2, 0)),
                 _box(t, h, d, at=(size / 2 - t / 2, t / 2 + h / 2, 0))]
    return trimesh.util.concatenate(parts)


def generate_shapes(per_kind: int = 4, seed: int = 0, kinds=KINDS) -> list:
    """``per_kind`` shapes of each kind: ``[(name, trimesh.Trimesh)]``, centred, randomly rotated,
    largest extent (in the shape's own frame, before the rotation) in [``MIN_SIZE``, ``MAX_SIZE``]
    [m]. Deterministic for a seed; multi-part shapes cycle through their four variants."""
    import trimesh

    rng = np.random.default_rng(seed)
    out = []
    for kind in kinds:
        for k in range(per_kind):
            size = float(rng.uniform(MIN_SIZE, MAX_SIZE))
            m = _make(kind, size, rng, k)
            ext = float(np.ptp(m.vertices, axis=0).max())  # before the rotation
            if ext > MAX_SIZE:  # proportions may push one extent past the range
                m.apply_scale(MAX_SIZE / ext)
            m.apply_translation(-m.bounds.mean(axis=0))
            m.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
            out.append((f"{kind}-{k:02d}", m))
    return out


def write_shapes(folder, per_kind: int = 4, seed: int = 0, kinds=KINDS) -> list[Path]:
    """Write :func:`generate_shapes` as STL files into ``folder``; returns their paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, mesh in generate_shapes(per_kind, seed, kinds):
        p = folder / f"{name}.stl"
        mesh.export(p)
        paths.append(p)
    return paths
