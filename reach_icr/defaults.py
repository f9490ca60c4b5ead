"""Defaults and tolerances, in one place.

Every public function takes these as keyword arguments with the values below as defaults, so a
caller can override any one of them per call. Nothing else in the package hard-codes a tolerance.
"""

from __future__ import annotations

from .icr.choices import CRITERIA, INCLUSION_TESTS
from .icr.choices import EXTENSION_METHODS as _EXTENSION_METHODS

#: Coulomb friction coefficient [-].
MU: float = 0.5
#: Edges of the linearized friction cone (3D) or rays over the cone (2D).
N_EDGES: int = 6
#: Layers of the linearized friction cone (3D only); layer ``l`` has tangential part ``mu*l/n_l``.
N_LAYERS: int = 1
#: Contact models known to :func:`reach_icr.geometry.wrenches.primitive_wrenches`
#: (``docs/contact-models.md``): hard point contacts with friction, or soft-finger contacts.
CONTACT_KINDS: tuple[str, ...] = ("point", "soft")
#: Default contact model.
CONTACT: str = "point"
#: Torsional friction of a soft contact [m]: the largest moment about the contact normal per
#: newton of normal force. 0.005 m is MuJoCo's default torsional coefficient, and what a pad with a
#: contact patch of about 1 cm radius resists at mu 0.5-0.75 (``(2/3) mu a`` for uniform pressure,
#: Howe and Cutkosky 1996). Benchmarks run in MuJoCo often use 0.02 m beside mu 0.6.
MU_TORSION: float = 0.005
#: Minimum quality of the regions as a fraction of the initial quality, in (0, 1].
ALPHA: float = 0.5
#: Default inclusion test: a sound one.
TEST: str = "vertex"
#: Inclusion tests known to :func:`reach_icr.icr.regions.compute_icr` (the registry
#: :data:`reach_icr.icr.choices.INCLUSION_TESTS` is the one source of the names).
TESTS: tuple[str, ...] = INCLUSION_TESTS.names

#: A point lies on a hull facet when its signed distance to the facet plane is within this
#: tolerance, relative to the largest wrench norm.
FACET_TOL: float = 1e-9
#: Largest point count for which a 5D+ hull is first built without facet merging and verified
#: (:func:`reach_icr.geometry.closure.convex_hull`); above it the verification costs more than it saves.
UNMERGED_HULL_MAX_POINTS: int = 400
#: Relative slack when comparing a quality against ``alpha * Q0`` in audits.
QUALITY_RTOL: float = 1e-9
#: A linear-programming force-closure margin above this counts as force closure.
LP_FC_TOL: float = 1e-9
#: Combination count up to which an audit enumerates every placement.
AUDIT_EXHAUSTIVE_LIMIT: int = 2000
#: Placements sampled by an audit when the combinations exceed the limit.
AUDIT_SAMPLES: int = 1000
#: Counterexamples kept in an audit report.
AUDIT_MAX_COUNTEREXAMPLES: int = 5
#: Random draws tried when looking for a random force-closure initial grasp.
RANDOM_GRASP_TRIES: int = 2000
#: Seed used where the caller gives none.
SEED: int = 0

# --- surfaces from meshes (reach_icr.geometry.repair, reach_icr.geometry.sampling) -----------------
#: Surface models a mesh can give: ``sampled`` (a blue-noise sample of the surface, independent of
#: the tessellation) or ``vertices`` (the file's own vertices, in file order; the paper's).
SURFACES: tuple[str, ...] = ("sampled", "vertices")
#: Surface of mesh files when none is asked for, outside the planner (built-ins always use their
#: vertices); ``reach-icr object`` and ``icr`` follow it.
MESH_SURFACE: str = "vertices"
#: Surface of mesh files in the planner when none is asked for: the sampled one, independent of
#: the tessellation (``docs/objects.md``).
PLAN_MESH_SURFACE: str = "sampled"

# --- point clouds (reach_icr.geometry.point_cloud) ------------------------------------------------
#: Neighbours per point in a cloud's neighbour graph (made symmetric).
CLOUD_NEIGHBOURS: int = 8
#: Nearest points averaged in the cloud's signed distance (Hoppe's tangent planes).
CLOUD_SDF_NEIGHBOURS: int = 4
#: Most grid nodes of the cloud's reconstruction (the automatic edge grows until it fits).
CLOUD_MAX_GRID_NODES: int = 300_000
#: A cloud whose data covers at least this fraction of its reconstruction counts as complete.
CLOUD_FULL_COVERAGE: float = 0.98
#: Sample count the automatic spacing aims at (the spacing follows from the object's area).
SURFACE_TARGET_POINTS: int = 4000
#: The automatic spacing never exceeds this fraction of the smallest fingertip radius, when the
#: hand is known, unless that would give more than ``SURFACE_MAX_AUTO_POINTS`` samples.
SURFACE_TIP_SPACING_FRACTION: float = 0.25
#: Most samples the automatic spacing gives (large objects with a small fingertip).
SURFACE_MAX_AUTO_POINTS: int = 8000
#: Most samples an explicit spacing may ask for (a guard against a spacing in the wrong unit).
SURFACE_MAX_POINTS: int = 200000
#: Candidate pool of the blue-noise sample: uniform surface points per spacing squared of area.
SURFACE_POOL_DENSITY: float = 8.0
#: Neighbour graph: sample pairs closer than this many spacings are candidate neighbours.
SURFACE_GRAPH_RADIUS: float = 2.2
#: Neighbour graph and sample conflicts: two samples whose normals differ by more than this are
#: on different sides of a wall and never neighbours [deg].
SURFACE_MAX_NORMAL_ANGLE_DEG: float = 120.0
#: Neighbour graph: pairs whose normals (or chord and a tangent plane) differ by more than this
#: are checked for a short path on the surface [deg].
SURFACE_PLAIN_ANGLE_DEG: float = 25.0
#: Neighbour graph: a checked pair is kept when the surface path is at most this times its chord.
SURFACE_DETOUR: float = 2.0
#: The pool's own graph (the stand-in for surface paths) joins pool points this many spacings apart.
SURFACE_POOL_GRAPH_RADIUS: float = 0.7
#: Sample normals are interpolated over their face from the faces around each corner that are
#: within this angle of it; sharper edges stay sharp (a 10-sided prism reads as a cylinder, a box
#: as a box) [deg].
SURFACE_CREASE_ANGLE_DEG: float = 40.0
#: Parts that stay separate after the union must be within this fraction of the object's largest
#: extent of each other; farther parts are an error (:class:`~reach_icr.errors.SeparatePartsError`).
PART_GAP_FRACTION: float = 0.02
#: A far-off piece under this fraction of the surface area is debris: dropped with a warning.
DEBRIS_AREA_FRACTION: float = 0.01
#: Plausible largest extent of a graspable object [m]; outside, a warning names --object-scale.
SCALE_MIN: float = 0.005
SCALE_MAX: float = 3.0

# --- hands: workspaces, reachability filter, IK, collision (reach_icr.hand.model ... collision) -----
#: Joint-space samples per finger for a fingertip workspace (scrambled Sobol).
WORKSPACE_SAMPLES: int = 20000
#: Low-discrepancy sequence used to sample joint space: ``"sobol"`` or ``"halton"``.
WORKSPACE_SAMPLER: str = "sobol"
#: Filter: a tip target counts as reachable within this distance of a workspace sample [m].
#: A hand description can override it (``[tolerances] reach``), e.g. for the unitless planar hand.
REACH_TOLERANCE: float = 0.005
#: Filter: workspace samples looked at around each tip target (nearest first) for the pad test.
REACH_NEIGHBOURS: int = 32
#: Pad cone half-angle when a finger gives none [deg].
PAD_HALF_ANGLE_DEG: float = 60.0
#: IK: a solution is accepted when the tip is within this distance of its target [m].
IK_TOLERANCE: float = 1e-4
#: IK: maximum damped-least-squares iterations per seed.
IK_MAX_ITERATIONS: int = 100
#: IK: damping of the damped least squares [m] (lambda in ``J^T (J J^T + lambda^2 I)^-1``).
IK_DAMPING: float = 1e-3
#: IK: seeds (nearest workspace samples passing the pad test) tried per point.
IK_SEEDS: int = 3
#: IK: largest joint step per iteration [rad or m].
IK_MAX_STEP: float = 0.2
#: Collision: a link other than the touching fingertip may penetrate the object this deep [m].
LINK_PENETRATION_TOL: float = 0.001
#: Collision: the touching fingertip may penetrate the object this deep [m].
TIP_PENETRATION_TOL: float = 0.002
#: Collision: pairs of links of different fingers (or a finger and the palm) that collide in
#: at least this fraction of random hand configurations are treated as always in contact by
#: design and skipped, like the "always colliding" pairs of an SRDF.
ALWAYS_COLLIDING_FRACTION: float = 0.95
#: Collision: random hand configurations used to find always-colliding pairs.
ALWAYS_COLLIDING_SAMPLES: int = 64
#: Clearance (reach_icr.hand.clearance): the collision geometries (URDF, not eroded) of two
#: fingers, or of a finger and the palm or a resting finger, stay at least this far apart [m].
FINGER_CLEARANCE: float = 0.0005
#: Clearance: other IK solutions tried per conflicting region point before removing points.
CLEARANCE_IK_ALTERNATIVES: int = 4

# --- extension (reach_icr.icr.extension) ---------------------------------------------------------
#: Extension methods known to :func:`reach_icr.icr.extension.extend_icr` (from the registry
#: :data:`reach_icr.icr.choices.EXTENSION_METHODS`).
EXTENSION_METHODS: tuple[str, ...] = _EXTENSION_METHODS.names
#: Default extension method: the certified one.
EXTENSION_METHOD: str = "certified"
#: Promises an extension can keep: ``quality`` (``Q >= alpha*Q0``) or ``fc`` (``Q > 0``).
EXTENSION_CRITERIA: tuple[str, ...] = CRITERIA.names  # from :data:`reach_icr.icr.choices.CRITERIA`
#: Default promise of an extension.
EXTENSION_CRITERION: str = "quality"
#: Cone/plane membership tolerance of the paper method, relative to the wrench scale.
EXT_CONE_TOL: float = 1e-9
#: Under the ``fc`` criterion the certified method proves ``Q >= EXT_FC_MARGIN * Q0``.
EXT_FC_MARGIN: float = 1e-3
#: Certified method: passes over the fingers.
EXT_ROUNDS: int = 3
#: Certified method: hand-off/refinement attempts per finger and pass.
EXT_MAX_ATTEMPTS: int = 6
#: Certified method: refinement depth of a cone of the cover.
EXT_MAX_DEPTH: int = 2
#: Certified method: cap on the number of cones of the cover.
EXT_MAX_CONES: int = 3000
#: Certified exact phase: largest product of the other regions checked per candidate.
EXT_EXACT_LIMIT: int = 3000
#: Certified exact phase: candidates checked exhaustively at most (per extension).
EXT_EXACT_MAX_TESTS: int = 400
#: Certified exact phase: sampled directions for the quick rejection (3D wrench space).
EXT_DIRECTIONS: int = 2000
#: Certified exact phase: wall-clock budget per extension [s] (split between its two variants).
EXT_EXACT_TIME_BUDGET: float = 2.0
#: Certified method: only cones with at most this many generators are refined.
EXT_SPLIT_MAX_GENERATORS: int = 16
#: Paper method: random directions (besides the hull normals) of the exact quick rejection.
EXT_REJECT_DIRECTIONS: int = 256
#: Paper method: directions picking the points of the inner hull used for quick acceptance.
EXT_HREP_DIRECTIONS: int = 36

# --- grasp space and optimal ICRs (2D, reach_icr.icr.grasp_space) ----------------------------------
#: Validity criterion of a grasp-space cell: ``quality`` (Q >= alpha*Q0) or ``fc`` (Q > 0).
GRASP_SPACE_CRITERION: str = "quality"
#: Table I reproduction: friction and rays of the paper (Section IV).
TABLE1_MU: float = 0.45
TABLE1_EDGES: int = 6
#: Table I reproduction: alpha. The paper gives none; 0.5 is the library default and the one
#: the ICR modes use, so initial, extended and optimal regions carry the same guarantee.
TABLE1_ALPHA: float = 0.5

# --- planning: palm-pose search (reach_icr.planning.planner) ------------------------------------------
#: Poses returned by a plan (top K).
PLAN_TOP: int = 3
#: Approach directions (Fibonacci sphere; evenly spaced in the plane for a planar hand).
PLAN_DIRECTIONS: int = 12
#: Roll angles about the approach direction, evenly spaced in [0, 2 pi) (1 for planar hands).
PLAN_ROLLS: int = 4
#: Default stand-offs, as fractions of the fingertip workspace depth along the approach.
PLAN_STANDOFF_FRACTIONS: tuple[float, ...] = (0.3, 0.5)
#: Pose scores known to the planner; the default.
PLAN_SCORES: tuple[str, ...] = ("volume", "min_region", "quality", "tolerance")
#: The default, ``tolerance`` (the smallest finger tolerance [mm]), chose on the six YCB scans a
#: smallest-finger tolerance of median 1.81 mm against 0.86 mm for ``volume`` at the same median
#: CPU time (docs/objects.md); parallel-jaw plans rank it by ``volume``.
PLAN_SCORE: str = "tolerance"
#: Poses given the initial-grasp search at most (largest candidate-count bound first).
PLAN_POSE_BUDGET: int = 8
#: Beyond the pose budget, probed poses are searched (best first) while none has given a grasp
#: and the initial-grasp search has used less CPU time than this [s] (anytime search; the first
#: PLAN_POSE_BUDGET poses are always searched, so a plan that finds a grasp among them does not
#: depend on the machine).
PLAN_SEARCH_TIME: float = 30.0
#: Initial grasp: local-search starts per pose (best of PLAN_RANDOM_SAMPLES random grasps).
PLAN_RESTARTS: int = 8
#: Initial grasp: random grasps drawn per pose to pick the starts.
PLAN_RANDOM_SAMPLES: int = 512
#: Initial grasp: unit directions of the support-function approximation of Q.
PLAN_SEARCH_DIRECTIONS: int = 1024
#: Initial grasp: a local move goes to a candidate within this many neighbour-graph rings.
PLAN_LOCAL_RINGS: int = 2
#: Initial grasp: local-search moves at most per start.
PLAN_LOCAL_STEPS: int = 60
#: Initial grasp, fallback when the search's contacts keep failing IK/collision: candidates per
#: finger confirmed at once before searching among the confirmed points only.
PLAN_ATTAINED_POINTS: int = 32
#: Initial grasp: search among confirmed points only (planning/attained.py), skipping the search
#: over the filter's candidates.
PLAN_ATTAINED_FIRST: bool = False
#: Initial grasp: force-closure grasps per pose tried for IK/collision confirmation.
PLAN_GRASP_TRIES: int = 12
#: Size check: the object is too large when its thinnest part plus two tip radii exceeds
#: this factor times the largest fingertip span (generous: borderline objects are searched).
PLAN_SIZE_FACTOR: float = 1.5
#: Size check: surface points whose inward rays estimate the thinnest part.
PLAN_THICKNESS_SOURCES: int = 300
#: Coarse pass of the pose ranking: about this many surface points (evenly strided).
PLAN_COARSE_POINTS: int = 1000
#: Coarse pass: workspace samples examined per tip target.
PLAN_COARSE_NEIGHBOURS: int = 8
#: IK seeds per region point in planning (a colliding solution moves to the next seed).
PLAN_IK_SEEDS: int = 6
#: Attainability probe: poses (best coarse candidate count first) given the full filter and
#: the probe, and candidates per finger confirmed by IK + collision there.
PLAN_PROBE_POSES: int = 12
PLAN_PROBE_POINTS: int = 6

# --- optimal-ICR search settings (reach_icr.icr.grasp_space) ---------------------------------------
#: Box check: settle a direction cone by evaluating its cells when at most this many can fail.
GS_CONE_CELL_LIMIT: int = 16
#: Box check: cone refinement levels before the remaining cones are settled by their cells.
GS_CONE_MAX_DEPTH: int = 20
#: Box check: boxes of at most this many cells (per finger count) are checked cell by cell.
GS_DIRECT_CELLS: dict = {2: 256, 3: 64, 4: 16}
#: Quality of cells with at least this many fingers is computed with Qhull, one call per cell.
GS_QHULL_FROM_FINGERS: int = 4
#: Optimal search, per finger count: initial witness directions (icosahedron vertices refined
#: this many times; -1 for none).
GS_SEED_DIRECTION_LEVELS: dict = {2: -1, 3: 3, 4: 3}
#: Optimal search, per finger count: also evaluate the lines through the grasp for witnesses.
GS_SEED_LINES: dict = {2: True, 3: False, 4: False}

# --- paper extension: performance settings (reach_icr.icr.extension; results do not depend on them
#     except EXT_GAUGE_MARGIN / EXT_GAUGE_DEPTH_FACTOR, which only route near-boundary cases to the
#     reference LP) ------------------------------------------------------------------------
#: Entries of the (candidates, wrenches, directions) block of the quick rejection evaluated at once.
EXT_REJECT_CHUNK: int = 200_000
#: Planes of Eq. 1 checked at once on the wrenches that passed the earlier ones.
EXT_M_SET_FIRST: int = 32
#: Facets of a cone tested against every row first (then 4x more per round, on the rows still inside).
EXT_CONTAINS_FIRST: int = 64
#: Hull-case decisions of :class:`_HullGauge` keep this relative distance from the boundary
#: (gauge ``1``); closer candidates go to the reference LP :func:`_lp_relint`.
EXT_GAUGE_MARGIN: float = 1e-4
#: Certificates are accepted at ``t >= _GAUGE_DEPTH_FACTOR * tol`` (the reference LP's ``t > tol``).
EXT_GAUGE_DEPTH_FACTOR: float = 100.0
#: Bases of earlier solutions tried per candidate, and blocks per HiGHS solve.
EXT_GAUGE_POOL: int = 64
EXT_GAUGE_CHUNK: int = 128
#: Candidates of a wave solved first, whose bases are tried on the others before their LPs.
EXT_GAUGE_PROBES: int = 8
#: Above this many points of ``V`` the gauge LPs are tried first on the points of ``V`` extreme in
#: the random rejection directions (a sub-problem whose solutions are full-problem certificates).
EXT_GAUGE_SUB_ABOVE: int = 200
#: Batched simplex of the hull-case gauge (checked certificates and dual bounds; candidates it
#: leaves open go to the basis certificates and HiGHS, so the answers do not depend on these):
#: pivot cap per candidate.
EXT_SIMPLEX_MAX_ITER: int = 60
#: Candidates per tableau batch, and at most this many tableau entries per batch
#: (candidates x (w + 1) x (m + |V| + w + 1) floats).
EXT_SIMPLEX_CHUNK: int = 256
EXT_SIMPLEX_ENTRIES: int = 4_000_000
#: Cost of the artificial start columns (big-M start).
EXT_SIMPLEX_BIG_M: float = 1e3
