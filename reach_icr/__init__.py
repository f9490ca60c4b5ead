"""reach-icr: independent contact regions for grasp planning, certified and hand-aware.

The curated public API; everything else lives in the modules named after its concept
(``objects``, ``wrenches``, ``closure``, ``regions``, ...).
"""

from __future__ import annotations

__version__ = "0.1.0"

from .closure import GraspHull, grasp_hull, grasp_quality, lp_force_closure
from .database import GraspDatabase, open_database
from .errors import (
    DatabaseError,
    DegenerateMeshError,
    GraspIndexError,
    InvalidParameterError,
    MeshLoadError,
    NoGraspFoundError,
    NonFiniteInputError,
    NotForceClosureError,
    NotWatertightError,
    ObjectTooLargeError,
    ReachICRError,
    ReachICRWarning,
    UnknownObjectError,
)
from .extension import ExtensionResult, extend_icr
from .grasp_space import OptimalICR, optimal_icr
from .hand import Hand, load_hand
from .objects import SurfaceModel, get_object, load_mesh
from .planner import FingerResult, PlannedGrasp, PlanResult, plan
from .regions import Audit, ICRResult, audit_regions, compute_icr, random_grasp
from .wrenches import WrenchSet, primitive_wrenches

__all__ = [
    "Audit",
    "DatabaseError",
    "DegenerateMeshError",
    "ExtensionResult",
    "FingerResult",
    "GraspDatabase",
    "GraspHull",
    "GraspIndexError",
    "Hand",
    "ICRResult",
    "InvalidParameterError",
    "MeshLoadError",
    "NoGraspFoundError",
    "NonFiniteInputError",
    "NotForceClosureError",
    "NotWatertightError",
    "ObjectTooLargeError",
    "OptimalICR",
    "PlanResult",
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
