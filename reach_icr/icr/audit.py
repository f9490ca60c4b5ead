"""Audits of region sets: finger placements drawn from the regions (all of them when few enough),
their quality computed with Qhull, their force closure re-decided by linear programming, and the
fractions that keep the promise (``docs/soundness.md``, "Audits")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import defaults
from ..geometry.closure import grasp_quality, lp_force_closure
from ..geometry.wrenches import WrenchSet

__all__ = ["Audit", "audit_regions"]


@dataclass(frozen=True)
class Audit:
    """Soundness audit of a region set: finger placements checked against the guarantee."""

    n_checked: int
    """Placements checked."""
    n_combinations: int
    """Placements the regions allow (product of region sizes)."""
    exhaustive: bool
    """Whether every placement was checked (else a seeded random sample)."""
    threshold: float
    """The promised quality ``alpha * Q0`` (0 under the ``fc`` criterion)."""
    fc_fraction: float
    """Fraction of checked placements that are force closure (Qhull, ``Q > 0``)."""
    quality_fraction: float
    """Fraction with ``Q >= threshold`` (relative slack ``QUALITY_RTOL``)."""
    worst_quality: float
    """Lowest ``Q`` seen."""
    counterexamples: tuple
    """Up to 5 ``(placement, Q)`` pairs that break the guarantee, worst first."""
    lp_disagreements: int
    """Placements where Qhull and the LP force-closure test disagree."""
    seed: int
    """Seed of the sample."""

    @property
    def sound(self) -> bool:
        """True when every checked placement kept the guarantee."""
        return self.quality_fraction == 1.0 and self.fc_fraction == 1.0

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "n_checked": self.n_checked,
            "n_combinations": self.n_combinations,
            "exhaustive": self.exhaustive,
            "threshold": self.threshold,
            "fc_fraction": self.fc_fraction,
            "quality_fraction": self.quality_fraction,
            "worst_quality": self.worst_quality,
            "counterexamples": [{"grasp": list(g), "quality": q} for g, q in self.counterexamples],
            "lp_disagreements": self.lp_disagreements,
            "seed": self.seed,
        }


def audit_regions(
    wrench_set: WrenchSet,
    regions,
    threshold: float,
    samples: int = defaults.AUDIT_SAMPLES,
    seed: int = defaults.SEED,
    exhaustive_limit: int = defaults.AUDIT_EXHAUSTIVE_LIMIT,
    rtol: float = defaults.QUALITY_RTOL,
    lp_check: bool = True,
) -> Audit:
    """Audit finger placements drawn from ``regions`` (one index array per finger).

    Args:
        wrench_set: primitive wrenches of the object.
        regions: sequence of ``n`` int arrays.
        threshold: the promised quality (``alpha * Q0``; 0 for plain force closure).
        samples: placements drawn when there are more than ``exhaustive_limit``.
        seed: seed of the sample.
        exhaustive_limit: enumerate every placement up to this many.
        rtol: relative slack on ``threshold``.
        lp_check: also decide force closure by LP and count disagreements with Qhull.
    """
    regs = [np.asarray(r, np.int64) for r in regions]
    sizes = [len(r) for r in regs]
    total = int(np.prod([int(s) for s in sizes], dtype=object))
    rng = np.random.default_rng(seed)
    if total <= exhaustive_limit:
        grid = np.indices(sizes).reshape(len(sizes), -1).T
        exhaustive = True
    else:
        grid = np.column_stack([rng.integers(0, s, size=samples) for s in sizes])
        exhaustive = False
    combos = np.column_stack([regs[i][grid[:, i]] for i in range(len(regs))])
    ws = wrench_set.wrenches[combos].reshape(len(combos), -1, wrench_set.wrench_dim)
    q = np.array([grasp_quality(x) for x in ws])
    fc_hull = q > defaults.FACET_TOL
    disagreements = 0
    if lp_check and len(ws):
        chunk = 256
        fc_lp = np.concatenate([lp_force_closure(ws[s : s + chunk])[0] for s in range(0, len(ws), chunk)])
        # placements with coinciding fingers or |Q| at round-off are not counted as disagreements
        clear = np.abs(q) > 1e-7
        disagreements = int(np.sum((fc_lp != fc_hull) & clear))
    ok = q >= threshold * (1 - rtol) - 1e-12
    bad = np.flatnonzero(~ok)
    worst = bad[np.argsort(q[bad])][: defaults.AUDIT_MAX_COUNTEREXAMPLES]
    n = max(len(q), 1)
    return Audit(
        n_checked=len(q),
        n_combinations=total,
        exhaustive=exhaustive,
        threshold=float(threshold),
        fc_fraction=float(fc_hull.sum() / n),
        quality_fraction=float(ok.sum() / n),
        worst_quality=float(q.min()) if len(q) else float("nan"),
        counterexamples=tuple((tuple(int(x) for x in combos[j]), float(q[j])) for j in worst),
        lp_disagreements=disagreements,
        seed=int(seed),
    )
