"""Defaults and tolerances, in one place.

Every public function takes these as keyword arguments with the values below as defaults, so a
caller can override any one of them per call. Nothing else in the package hard-codes a tolerance.
"""

from __future__ import annotations

#: Coulomb friction coefficient [-].
MU: float = 0.5
#: Edges of the linearized friction cone (3D) or rays over the cone (2D).
N_EDGES: int = 6
#: Layers of the linearized friction cone (3D only); layer ``l`` has tangential part ``mu*l/n_l``.
N_LAYERS: int = 1
#: Minimum quality of the regions as a fraction of the initial quality, in (0, 1].
ALPHA: float = 0.5
#: Default inclusion test: a sound one.
TEST: str = "vertex"
#: Inclusion tests known to :func:`reach_icr.regions.compute_icr`.
TESTS: tuple[str, ...] = ("paper", "vertex", "convex")

#: A point lies on a hull facet when its signed distance to the facet plane is within this
#: tolerance, relative to the largest wrench norm.
FACET_TOL: float = 1e-9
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
