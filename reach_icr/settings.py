"""Settings: one frozen object for everything the planner takes, with defaults, units and validation.

:class:`PlanSettings` groups the planner's settings by concern (:class:`ContactModel`,
:class:`ICRSettings`, :class:`ExtensionTuning`, :class:`WorkspaceSettings`, :class:`ReachSettings`,
:class:`IKSettings`, :class:`CollisionSettings`, :class:`PoseSearch`, :class:`GraspSearch`). Every
setting is declared once, by :func:`setting`: its default (from :mod:`reach_icr.defaults`, the
constants' home), its unit, a one-line description and its check. Validation happens here, when a
settings object is built, and nowhere else.

Every setting also has a **flat key**, unique over the whole object (``mu``, ``alpha``,
``ik_tolerance``...). The flat dict (:meth:`PlanSettings.to_dict`) is what the plan JSON records
under ``parameters``, what the database hashes, and what the CLI's flags and ``--setting KEY=VALUE``
fill in; :meth:`PlanSettings.from_dict` reads it back, so a plan re-runs exactly from its JSON.

Adding a setting: add a :func:`setting` field to the group it belongs to (a new group is a frozen
dataclass with such fields, added as a field of :class:`PlanSettings`). Nothing else needs listing.
The checks, :func:`setting` and the flat view are defined in :mod:`reach_icr.setting_fields`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import defaults
from .geometry.contact import check_contact_model
from .setting_fields import (
    FlatSettings,
    SettingsGroup,
    count_or_values,
    finger_names,
    flag,
    integer,
    one_of,
    optional,
    positive,
    real,
    setting,
    values,
)

__all__ = [
    "CollisionSettings",
    "ContactModel",
    "ExtensionTuning",
    "GraspSearch",
    "ICRSettings",
    "IKSettings",
    "PlanSettings",
    "PoseSearch",
    "ReachSettings",
    "SurfaceSettings",
    "WorkspaceSettings",
    "setting",
    "setting_info",
]


@dataclass(frozen=True)
class ContactModel(SettingsGroup):
    """The contact model: point or soft-finger contacts with Coulomb friction, linearized
    (:func:`~reach_icr.geometry.wrenches.primitive_wrenches`, ``docs/contact-models.md``)."""

    kind: str = setting(defaults.CONTACT, "-", "contact model: point (hard finger) or soft",
                        one_of(defaults.CONTACT_KINDS, "contact model"), "contact")
    mu: float = setting(defaults.MU, "-", "Coulomb friction coefficient", real(0.0))
    edges: int = setting(defaults.N_EDGES, "count", "edges of the linearized friction cone", integer(1))
    layers: int = setting(defaults.N_LAYERS, "count", "layers of the linearized friction cone (3D)", integer(1))
    normal_ray: bool = setting(False, "-", "add the normal force as a primitive wrench", flag)
    mu_torsion: float | None = setting(None, "m", f"soft contacts: torsional friction (none: {defaults.MU_TORSION})",
                                       optional(real(0.0)), "mu_torsion")

    def __post_init__(self):
        super().__post_init__()
        check_contact_model(self.kind, self.mu_torsion)  # the pair: a torsion only for soft contacts

    @property
    def resolved_mu_torsion(self) -> float:
        """Torsional friction used [m]: ``0`` for point contacts, the default when ``None``."""
        return check_contact_model(self.kind, self.mu_torsion)[1]


@dataclass(frozen=True)
class ICRSettings(SettingsGroup):
    """The regions' guarantee: growth test, quality fraction, optional extension and its promise."""

    alpha: float = setting(defaults.ALPHA, "-", "regions keep Q >= alpha * Q0", real(0.0, 1.0, lo_open=True))
    test: str = setting(defaults.TEST, "-", "inclusion test", one_of(defaults.TESTS, "inclusion test"))
    extend: str | None = setting(None, "-", "extension method (none: the initial regions)",
                                 optional(one_of(defaults.EXTENSION_METHODS, "extension method")))
    criterion: str = setting(defaults.EXTENSION_CRITERION, "-", "promise of the extension: quality or fc",
                             one_of(defaults.EXTENSION_CRITERIA, "extension criterion"))


@dataclass(frozen=True)
class ExtensionTuning(SettingsGroup):
    """Tuning of :func:`~reach_icr.icr.extension.extend_icr` (used when ``extend`` is set)."""

    rounds: int = setting(defaults.EXT_ROUNDS, "count", "certified: passes over the fingers", integer(1),
                          "ext_rounds")
    max_depth: int = setting(defaults.EXT_MAX_DEPTH, "count", "certified: refinement depth of a cone",
                             integer(0), "ext_max_depth")
    max_cones: int = setting(defaults.EXT_MAX_CONES, "count", "certified: cap on the cones of the cover",
                             integer(1), "ext_max_cones")
    exact_limit: int = setting(defaults.EXT_EXACT_LIMIT, "count",
                               "certified exact phase: largest product of the other regions per candidate",
                               integer(0), "ext_exact_limit")
    exact_max_tests: int = setting(defaults.EXT_EXACT_MAX_TESTS, "count",
                                   "certified exact phase: candidates checked exhaustively at most",
                                   integer(0), "ext_exact_max_tests")
    directions: int = setting(defaults.EXT_DIRECTIONS, "count", "certified exact phase: sampled directions",
                              integer(1), "ext_directions")
    cone_tol: float = setting(defaults.EXT_CONE_TOL, "-", "paper: cone/plane tolerance (relative)",
                              real(0.0), "ext_cone_tol")


@dataclass(frozen=True)
class WorkspaceSettings(SettingsGroup):
    """Fingertip workspaces (:func:`~reach_icr.hand.workspace.build_workspace`)."""

    samples: int = setting(defaults.WORKSPACE_SAMPLES, "count", "joint-space samples per finger", integer(1),
                           "workspace_samples")
    sampler: str = setting(defaults.WORKSPACE_SAMPLER, "-", "low-discrepancy sequence",
                           one_of(("sobol", "halton"), "workspace sampler"), "workspace_sampler")
    seed: int = setting(defaults.SEED, "-", "seed of the scrambled sequence", integer(0), "workspace_seed")


@dataclass(frozen=True)
class ReachSettings(SettingsGroup):
    """The reachability filter (:func:`~reach_icr.hand.reach.candidate_mask`)."""

    tolerance: float | None = setting(None, "m", "tip target to workspace sample distance (none: the hand's)",
                                      optional(positive), "reach_tolerance")
    neighbours: int = setting(defaults.REACH_NEIGHBOURS, "count", "workspace samples examined per target",
                              integer(1), "reach_neighbours")


@dataclass(frozen=True)
class IKSettings(SettingsGroup):
    """Damped-least-squares IK of the fingertips (:func:`~reach_icr.hand.ik.solve_tip_ik`)."""

    seeds: int = setting(defaults.PLAN_IK_SEEDS, "count", "workspace seeds per region point", integer(1),
                         "ik_seeds")
    tolerance: float = setting(defaults.IK_TOLERANCE, "m", "accepted tip position error", positive,
                               "ik_tolerance")
    damping: float = setting(defaults.IK_DAMPING, "m", "damping lambda of the least squares", real(0.0),
                             "ik_damping")
    max_iterations: int = setting(defaults.IK_MAX_ITERATIONS, "count", "iterations per seed", integer(1),
                                  "ik_max_iterations")
    max_step: float = setting(defaults.IK_MAX_STEP, "rad or m", "largest joint step per iteration", positive,
                              "ik_max_step")


@dataclass(frozen=True)
class CollisionSettings(SettingsGroup):
    """FCL collision checks (:class:`~reach_icr.hand.collision.HandCollisionModel`)."""

    link_penetration: float | None = setting(None, "m", "allowed depth of links other than the touching tip "
                                             "(none: the hand's)", optional(real(0.0)), "link_penetration")
    tip_penetration: float | None = setting(None, "m", "allowed depth of the touching tip (none: the hand's)",
                                            optional(real(0.0)), "tip_penetration")
    always_colliding_fraction: float = setting(defaults.ALWAYS_COLLIDING_FRACTION, "-",
                                               "pairs colliding this often are skipped",
                                               real(0.0, 1.0, lo_open=True), "always_colliding_fraction")
    always_colliding_samples: int = setting(defaults.ALWAYS_COLLIDING_SAMPLES, "count",
                                            "random configurations finding those pairs", integer(1),
                                            "always_colliding_samples")
    finger_clearance: float = setting(defaults.FINGER_CLEARANCE, "m", "fingers, palm and resting fingers stay this "
                                      "far apart in every placement", real(0.0), "finger_clearance")
    clearance_ik_alternatives: int = setting(defaults.CLEARANCE_IK_ALTERNATIVES, "count",
                                             "other IK solutions tried per conflicting point", integer(0),
                                             "clearance_ik_alternatives")


@dataclass(frozen=True)
class SurfaceSettings(SettingsGroup):
    """The object's surface model (:mod:`reach_icr.geometry.surface`)."""

    kind: str | None = setting(None, "-", "points of a mesh file: sampled or vertices (none: vertices for "
                               f"built-ins, {defaults.PLAN_MESH_SURFACE} for mesh files)",
                               optional(one_of(defaults.SURFACES, "surface")), "surface")
    spacing: float | None = setting(None, "m", "sample spacing (none: from the object's area and the fingertips)",
                                    optional(positive), "spacing")
    seed: int = setting(defaults.SEED, "-", "seed of the surface sample", integer(0), "surface_seed")


@dataclass(frozen=True)
class PoseSearch(SettingsGroup):
    """Candidate palm poses and their ranking (:mod:`reach_icr.planning.poses`)."""

    directions: int | tuple = setting(defaults.PLAN_DIRECTIONS, "count or -", "approach directions: a count "
                              "(Fibonacci sphere) or 3-vectors", count_or_values(3, "non-zero 3-vectors"),
                              "directions")
    rolls: int | tuple = setting(defaults.PLAN_ROLLS, "count or rad", "roll angles: a count or angles",
                         count_or_values(None, "angles [rad]"), "rolls")
    standoffs: tuple | None = setting(None, "m", "stand-offs (none: fractions of the workspace depth)",
                                      optional(values(what="stand-offs [m]")), "standoffs")
    standoff_fractions: tuple = setting(defaults.PLAN_STANDOFF_FRACTIONS, "-",
                                        "default stand-offs as fractions of the workspace depth",
                                        values(0.0, "fractions"), "standoff_fractions")
    pose_budget: int = setting(defaults.PLAN_POSE_BUDGET, "count", "poses given the initial-grasp search",
                               integer(1), "pose_budget")
    probe_poses: int = setting(defaults.PLAN_PROBE_POSES, "count", "poses given the full filter and the probe",
                               integer(1), "probe_poses")
    search_time: float = setting(defaults.PLAN_SEARCH_TIME, "s", "beyond pose_budget, probed poses are searched "
                                 "while none gave a grasp and the search used less CPU time than this", real(0.0),
                                 "search_time")
    probe_points: int = setting(defaults.PLAN_PROBE_POINTS, "count", "candidates per finger the probe confirms",
                                integer(1), "probe_points")
    coarse_points: int = setting(defaults.PLAN_COARSE_POINTS, "count", "surface points of the coarse ranking",
                                 integer(1), "coarse_points")
    coarse_neighbours: int = setting(defaults.PLAN_COARSE_NEIGHBOURS, "count",
                                     "workspace samples per target in the coarse ranking", integer(1),
                                     "coarse_neighbours")


@dataclass(frozen=True)
class GraspSearch(SettingsGroup):
    """The initial-grasp search (:func:`~reach_icr.planning.grasps.search_grasps`)."""

    restarts: int = setting(defaults.PLAN_RESTARTS, "count", "local-search starts per pose", integer(1),
                            "restarts")
    random_samples: int = setting(defaults.PLAN_RANDOM_SAMPLES, "count", "random grasps drawn to pick the starts",
                                  integer(1), "random_samples")
    search_directions: int = setting(defaults.PLAN_SEARCH_DIRECTIONS, "count",
                                     "directions of the support-function bound of Q", integer(1),
                                     "search_directions")
    local_rings: int = setting(defaults.PLAN_LOCAL_RINGS, "count", "neighbour-graph rings of a local move",
                               integer(1), "local_rings")
    local_steps: int = setting(defaults.PLAN_LOCAL_STEPS, "count", "local-search moves per start", integer(0),
                               "local_steps")
    grasp_tries: int = setting(defaults.PLAN_GRASP_TRIES, "count",
                               "force-closure grasps per pose tried for confirmation", integer(1), "grasp_tries")
    attained_points: int = setting(defaults.PLAN_ATTAINED_POINTS, "count",
                                   "fallback search: candidates per finger confirmed at once", integer(1),
                                   "attained_points")
    attained_first: bool = setting(defaults.PLAN_ATTAINED_FIRST, "-", "search among confirmed points only "
                                   "(skip the search over the candidates)", flag, "attained_first")


@dataclass(frozen=True)
class PlanSettings(FlatSettings):
    """Everything :func:`~reach_icr.planning.planner.plan` takes that shapes its result.

    Execution options that do not change the result (``progress``, ``use_cache``, ``cache_dir``)
    are not settings; they stay arguments of :func:`~reach_icr.planning.planner.plan`.
    """

    contact: ContactModel = field(default_factory=ContactModel)
    """Contact model."""
    icr: ICRSettings = field(default_factory=ICRSettings)
    """Region growth and extension."""
    extension: ExtensionTuning = field(default_factory=ExtensionTuning)
    """Extension tuning."""
    workspace: WorkspaceSettings = field(default_factory=WorkspaceSettings)
    """Fingertip workspaces."""
    reach: ReachSettings = field(default_factory=ReachSettings)
    """Reachability filter."""
    ik: IKSettings = field(default_factory=IKSettings)
    """Inverse kinematics."""
    collision: CollisionSettings = field(default_factory=CollisionSettings)
    """Collision checks."""
    poses: PoseSearch = field(default_factory=PoseSearch)
    """Palm-pose search."""
    grasp: GraspSearch = field(default_factory=GraspSearch)
    """Initial-grasp search."""
    surface: SurfaceSettings = field(default_factory=SurfaceSettings)
    """The object's surface model."""
    fingers: tuple | None = setting(None, "-", "finger subset (none: all)", finger_names)
    object_scale: float = setting(1.0, "-", "uniform scale applied to the object first", positive)
    score: str = setting(defaults.PLAN_SCORE, "-", "pose score", one_of(defaults.PLAN_SCORES, "score"))
    top: int = setting(defaults.PLAN_TOP, "count", "poses returned", integer(1))
    seed: int = setting(defaults.SEED, "-", "seed of every random choice", integer(0))
    check_size: bool = setting(True, "-", "refuse objects far wider than the hand opens", flag)
    size_factor: float = setting(defaults.PLAN_SIZE_FACTOR, "-", "size check: allowed thickness / span", positive)
    thickness_sources: int = setting(defaults.PLAN_THICKNESS_SOURCES, "count",
                                     "size check: surface points estimating the thinnest part", integer(1))


#: Keys a plan's ``parameters`` record besides the settings (derived: pose count, ``gripper`` of a
#: parallel-jaw plan), ignored on reading.
RECORDED_KEYS: tuple[str, ...] = ("poses", "gripper")
PlanSettings._ignored_keys = RECORDED_KEYS


def setting_info() -> dict:
    """``{flat key: {"path": (group or None, field), "default", "unit", "doc", "check"}}`` for every setting."""
    return PlanSettings.flat_info()
