"""reach-icr: independent contact regions for grasp planning, certified and hand-aware.

The curated public API; everything else lives in the modules named after its concept
(``objects``, ``wrenches``, ``closure``, ``regions``, ...).
"""

from __future__ import annotations

__version__ = "0.1.0"

from . import logs as _logs  # noqa: F401  (the reach_icr logger's NullHandler)

#: Where each public name lives; imported on first use, so that ``import reach_icr`` (and
#: ``reach-icr --version``) does not load SciPy, trimesh or Pinocchio.
_EXPORTS = {
    "Audit": ".icr.regions",
    "DatabaseError": ".errors",
    "DegenerateMeshError": ".errors",
    "ExtensionResult": ".icr.extension",
    "FingerResult": ".planning.planner",
    "GraspDatabase": ".database.store",
    "GraspHull": ".geometry.closure",
    "GraspIndexError": ".errors",
    "Hand": ".hand.model",
    "ICRResult": ".icr.regions",
    "InvalidParameterError": ".errors",
    "MeshLoadError": ".errors",
    "NoGraspFoundError": ".errors",
    "NonFiniteInputError": ".errors",
    "NotForceClosureError": ".errors",
    "NotWatertightError": ".errors",
    "ObjectTooLargeError": ".errors",
    "OptimalICR": ".icr.grasp_space",
    "PlanResult": ".planning.planner",
    "PlannedGrasp": ".planning.planner",
    "ReachICRError": ".errors",
    "ReachICRWarning": ".errors",
    "SurfaceModel": ".geometry.objects",
    "UnknownObjectError": ".errors",
    "WrenchSet": ".geometry.wrenches",
    "audit_regions": ".icr.regions",
    "compute_icr": ".icr.regions",
    "extend_icr": ".icr.extension",
    "get_object": ".geometry.objects",
    "grasp_hull": ".geometry.closure",
    "grasp_quality": ".geometry.closure",
    "load_hand": ".hand.model",
    "load_mesh": ".geometry.objects",
    "lp_force_closure": ".geometry.closure",
    "open_database": ".database.store",
    "optimal_icr": ".icr.grasp_space",
    "plan": ".planning.planner",
    "primitive_wrenches": ".geometry.wrenches",
    "random_grasp": ".icr.regions",
    "ContactModel": ".settings",
    "ICRSettings": ".settings",
    "PlanSettings": ".settings",
}

__all__ = [
    "Audit",
    "ContactModel",
    "DatabaseError",
    "DegenerateMeshError",
    "ExtensionResult",
    "FingerResult",
    "GraspDatabase",
    "GraspHull",
    "GraspIndexError",
    "Hand",
    "ICRResult",
    "ICRSettings",
    "InvalidParameterError",
    "MeshLoadError",
    "NoGraspFoundError",
    "NonFiniteInputError",
    "NotForceClosureError",
    "NotWatertightError",
    "ObjectTooLargeError",
    "OptimalICR",
    "PlanResult",
    "PlanSettings",
    "PlannedGrasp",
    "ReachICRError",
    "ReachICRWarning",
    "SurfaceModel",
    "UnknownObjectError",
    "WrenchSet",
    "__version__",
    "audit_regions",
    "compute_icr",
    "extend_icr",
    "get_object",
    "grasp_hull",
    "grasp_quality",
    "load_hand",
    "load_mesh",
    "lp_force_closure",
    "open_database",
    "optimal_icr",
    "plan",
    "primitive_wrenches",
    "random_grasp",
]


def __getattr__(name: str):
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module 'reach_icr' has no attribute '{name}'")
    import importlib

    value = getattr(importlib.import_module(mod, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
