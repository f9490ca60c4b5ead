"""Certified pairwise finger clearance over whole regions (python-fcl, with a margin).

What is certified
-----------------
A plan gives each finger ``i`` a region ``R_i`` and, for each point ``p`` of it, a joint
configuration ``q_i(p)``. Every placement ``(p_1 in R_1, ..., p_n in R_n)`` is free of
finger-finger and finger-palm contact exactly when, for every pair of fingers ``(i, j)`` and
every pair of points ``(p in R_i, q in R_j)``, finger ``i`` at ``q_i(p)`` and finger ``j`` at
``q_j(q)`` stay apart, and every finger at every ``q_i(p)`` stays apart from the palm and the
resting fingers: a finger's links move with its own joints only, so contact is a property of
pairs. That is ``sum_{i<j} |R_i| |R_j|`` pair checks (plus ``sum_i |R_i|`` static ones), not
``prod_i |R_i|``. Fingers coupled by a mimic joint (they share an actuated joint, as the
Franka hand's two fingers do) hold two points together only at one value of the shared joint:
a pair at different values is a conflict too, so resolved coupled regions are jointly
attainable as well. "Apart" means the FCL distance between the URDF collision geometries (not
eroded) is at least ``margin`` (:data:`~reach_icr.defaults.FINGER_CLEARANCE`, 0.5 mm).

The modules, in the order of the data
-------------------------------------
- :mod:`.model`: the hand's collision elements per finger, the exact ``fcl.distance`` of two,
  the element pairs in contact by design (:class:`ClearanceModel`, :func:`clearance_model`);
- :mod:`.bounds`: swept boxes per element over a region, per-configuration spheres and boxes:
  the point pairs that need no exact test;
- :mod:`.check`: the certified check, bounds then exact pairs (:func:`check_clearance` ->
  :class:`ClearanceCheck`);
- :mod:`.resolution`: other IK solutions, then greedy removal that keeps the initial contacts
  and each region's connectivity (:func:`resolve_conflicts` -> :class:`ClearedRegions`).

``docs/clearance.md`` gives the argument in full.
"""

from __future__ import annotations

from .check import ClearanceCheck, ClearanceCounts, check_clearance
from .model import ClearanceModel, clearance_model
from .resolution import ClearedRegions, ik_alternatives, resolve_conflicts

__all__ = [
    "ClearanceCheck",
    "ClearanceCounts",
    "ClearanceModel",
    "ClearedRegions",
    "check_clearance",
    "clearance_model",
    "ik_alternatives",
    "resolve_conflicts",
]
