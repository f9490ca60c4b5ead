"""reach-icr: independent contact regions for grasp planning, certified and hand-aware.

The curated public API; everything else lives in the modules named after its concept
(``objects``, ``wrenches``, ``closure``, ``regions``, ...).
"""

from __future__ import annotations

__version__ = "0.1.0"

from . import logs as _logs  # noqa: F401  (the reach_icr logger's NullHandler)
from .database.store import GraspDatabase, open_database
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
from .geometry.closure import GraspHull, grasp_hull, grasp_quality, lp_force_closure
from .geometry.objects import SurfaceModel, get_object, load_mesh
from .geometry.wrenches import WrenchSet, primitive_wrenches
from .hand.model import Hand, load_hand
from .icr.extension import ExtensionResult, extend_icr
from .icr.grasp_space import OptimalICR, optimal_icr
from .icr.regions import Audit, ICRResult, audit_regions, compute_icr, random_grasp
from .planning.planner import FingerResult, PlannedGrasp, PlanResult, plan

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
