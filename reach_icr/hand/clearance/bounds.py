"""Bounds of the swept links: which point pairs of two regions need no exact test.

An element ``g`` lies in a box of half extents ``h_g`` about its origin (its own frame) and in a
sphere of radius ``r_g`` (:class:`~reach_icr.hand.clearance.model.ClearanceModel`). At a
configuration with pose ``(R_g, c_g)`` in the palm frame it lies in the axis-aligned box
``c_g +- |R_g| h_g`` and in the sphere of radius ``r_g`` about ``c_g``. The union of those boxes
over a region's configurations is the element's **swept box**.

- Two regions are **cleared by region bounds** when no pair of their elements has swept boxes
  closer than ``margin``: none of their ``|R_i| |R_j|`` point pairs is tested.
- Otherwise, for each element pair whose swept boxes meet (an **active** pair), the
  ``|R_i| x |R_j|`` matrices of centre distances and box gaps are computed at once; a point pair
  whose spheres or boxes are apart by ``margin`` for every active pair is **cleared by link
  bounds**.
- The remaining point pairs, and for each the element pairs whose bounds meet, go to the exact
  test (:mod:`.check`).

Every bound holds its element, so a pair cleared here is clear: the bounds never hide a conflict.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LinkBounds", "link_bounds", "near_pairs", "swept_boxes"]


@dataclass(frozen=True, eq=False)
class LinkBounds:
    """Bounds of one finger's (or the palm's) elements over a list of configurations."""

    centres: np.ndarray
    """``(n, G, 3)`` [m]: element origins in the palm frame, per configuration."""
    half: np.ndarray
    """``(n, G, 3)`` [m]: half sizes ``|R| h`` of the elements' palm-frame axis-aligned boxes."""
    radii: np.ndarray
    """``(G,)`` [m]: bounding sphere radii."""
    lower: np.ndarray
    """``(G, 3)`` [m]: lower corners of the swept boxes (over the ``n`` configurations)."""
    upper: np.ndarray
    """``(G, 3)`` [m]: upper corners of the swept boxes."""


def swept_boxes(centres: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(G, 3)`` lower and upper corners holding every pose of each element: the union of the
    per-configuration boxes ``c +- |R| h`` (``centres``, ``half``: ``(n, G, 3)``)."""
    return (centres - half).min(axis=0), (centres + half).max(axis=0)


def link_bounds(poses: np.ndarray, elements) -> LinkBounds:
    """The :class:`LinkBounds` of elements at palm-frame poses ``(n, G, 4, 4)``."""
    h = np.array([e.half_extents for e in elements]).reshape(len(elements), 3)
    half = np.einsum("ngij,gj->ngi", np.abs(poses[:, :, :3, :3]), h)
    centres = poses[:, :, :3, 3]
    lo, hi = swept_boxes(centres, half)
    return LinkBounds(centres, half, np.array([e.radius for e in elements]).reshape(-1), lo, hi)


def active_pairs(a: LinkBounds, b: LinkBounds, margin: float, skipped) -> list[tuple[int, int]]:
    """Element pairs ``(ga, gb)`` whose swept boxes, grown by ``margin``, meet (and which
    ``skipped(ga, gb)`` does not exempt); empty: the regions are cleared by region bounds."""
    gap = np.maximum(a.lower[:, None, :] - b.upper[None, :, :], b.lower[None, :, :] - a.upper[:, None, :])
    meet = np.all(gap < margin, axis=2)  # (Ga, Gb), every pair at once
    return [(int(ga), int(gb)) for ga, gb in zip(*np.nonzero(meet), strict=True) if not skipped(int(ga), int(gb))]


def near_pairs(a: LinkBounds, b: LinkBounds, active, margin: float) -> list[tuple[int, int, np.ndarray]]:
    """Per active element pair, the ``(n_a, n_b)`` bool mask of point pairs whose spheres and
    boxes both come within ``margin``: the only ones the exact test needs. Pairs with an empty
    mask are left out."""
    out = []
    for ga, gb in active:
        delta = a.centres[:, ga, None, :] - b.centres[None, :, gb, :]  # (na, nb, 3)
        mask = np.linalg.norm(delta, axis=2) < a.radii[ga] + b.radii[gb] + margin
        mask &= np.all(np.abs(delta) < a.half[:, ga, None, :] + b.half[None, :, gb, :] + margin, axis=2)
        if mask.any():
            out.append((ga, gb, mask))
    return out
