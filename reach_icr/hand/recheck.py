"""An independent finger-clearance re-check: coal through Pinocchio's GeometryModel.

:mod:`reach_icr.hand.clearance` certifies regions with python-fcl, its own URDF reading
(yourdfpy), swept bounds and a sampled list of pairs in contact by design. This module shares
none of that: Pinocchio parses the URDF's collision geometry (``buildGeomFromUrdf``), places it
(``updateGeometryPlacements``) and coal computes the distances (``computeDistance``), with no
broad phase and no bounds. Pairs skipped here are those of a link and its parent link in the
kinematic tree (adjacent links, the usual SRDF default), read from Pinocchio's frame tree.

Used by the audit of plans and by the tests, as the second opinion the issue asks for.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["CoalRecheck"]


class CoalRecheck:
    """Distances between a hand's fingers, the palm and the resting fingers (coal).

    Args:
        hand: a loaded hand; its selected fingers move, the others rest.
        skip_adjacent: skip the pairs of a link and its parent link (in contact by design in
            most hands); ``False`` checks them too.
    """

    def __init__(self, hand, skip_adjacent: bool = True):
        import pinocchio as pin

        self.hand = hand
        self._pin = pin
        model = hand.model
        geom = pin.buildGeomFromUrdf(
            model, str(hand.urdf_path), pin.GeometryType.COLLISION, package_dirs=[str(d) for d in hand.package_dirs]
        )
        palm = model.getFrameId(hand.palm_frame)
        owner = {j: f.name for f in hand.all_fingers for j in f.joint_ids}
        keep, group, link = [], [], []
        for k, o in enumerate(geom.geometryObjects):
            if not self._below(model, o.parentFrame, palm):
                continue
            keep.append(k)
            group.append(owner.get(int(o.parentJoint)))  # None: the palm and links fixed to it
            link.append(model.frames[o.parentFrame].name)
        parent = {
            model.frames[o.parentFrame].name: self._parent_link(model, o.parentFrame) for o in geom.geometryObjects
        }
        selected = set(hand.finger_names)
        self.pairs: dict[tuple, list[int]] = {}
        """``{(group a, group b): [collision pair index]}``; a group is a selected finger's name or
        ``None`` (palm and resting fingers)."""
        for a, b in itertools.combinations(range(len(keep)), 2):
            ga = group[a] if group[a] in selected else None
            gb = group[b] if group[b] in selected else None
            adjacent = parent.get(link[a]) == link[b] or parent.get(link[b]) == link[a]
            if ga == gb or (skip_adjacent and adjacent):
                continue
            key = tuple(sorted((ga, gb), key=lambda g: (g is None, g or "")))
            self.pairs.setdefault(key, []).append(len(geom.collisionPairs))
            geom.addCollisionPair(pin.CollisionPair(keep[a], keep[b]))
        self.geom = geom
        self.gdata = pin.GeometryData(geom)
        self.data = model.createData()
        self.n_distances = 0
        """Coal distance calls so far."""

    @staticmethod
    def _ancestors(model, frame: int):
        """The frame and its ancestors, nearest first. A frame that is its own parent ends the
        chain (a reduced model's locked joints are: the Franka hand's arm joints)."""
        seen = set()
        while frame not in seen:
            seen.add(frame)
            yield frame
            frame = int(model.frames[frame].parentFrame)

    @classmethod
    def _below(cls, model, frame: int, palm: int) -> bool:
        return any(f == palm for f in cls._ancestors(model, frame))

    @classmethod
    def _parent_link(cls, model, frame: int) -> str | None:
        import pinocchio as pin

        for f in cls._ancestors(model, int(model.frames[frame].parentFrame)):  # from the joint (or fixed joint) frame
            if f > 0 and model.frames[f].type == pin.BODY:
                return model.frames[f].name
        return None

    def min_distance(self, finger_q: dict, static: bool = True) -> float:
        """Smallest distance between the given fingers, and between them and the palm and the
        resting fingers [m] (negative: overlap). Selected fingers not given are left out.

        Args:
            finger_q: ``{finger name: (k,) joint values}``.
            static: include the palm and the resting fingers.
        """
        pin = self._pin
        q = self.hand.configuration(finger_q)
        pin.updateGeometryPlacements(self.hand.model, self.data, self.geom, self.gdata, q)
        names = list(finger_q)
        groups = [*names, None] if static else names
        best = np.inf
        for a, b in itertools.combinations(groups, 2):
            key = tuple(sorted((a, b), key=lambda g: (g is None, g or "")))
            for k in self.pairs.get(key, ()):
                self.n_distances += 1
                best = min(best, float(pin.computeDistance(self.geom, self.gdata, k).min_distance))
        return best
