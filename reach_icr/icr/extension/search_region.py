"""The search region of one finger in the ``paper`` method (Algorithm 5 and Eq. 4): ``E_i``, the
discard cones ``D_i`` of ``comb(f)``, or ``CH(M'_i)``, and the inclusion test of candidate points
(interpretations 3-7 and 9 of :mod:`.paper`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import QhullError

from ... import defaults
from .cones import _cached_cone, _hull, _unique_rows
from .gauge import _HullGauge, _lp_relint

#: Entries of the (candidates, wrenches, directions) block of the quick rejection evaluated at once.
_REJECT_CHUNK = defaults.EXT_REJECT_CHUNK


class _PaperRegion:
    """Search region of one finger: E_i, D_i (comb cones) or CH(M'_i), and its inclusion test."""

    def __init__(self, i, n, gens, cone_cache, tol, directions, memo=None):
        self.tol = tol
        others = [j for j in range(n) if j != i]
        Mp = np.vstack([gens[j] for j in others])
        owner = np.concatenate([np.full(len(gens[j]), j) for j in others])
        self.E = _cached_cone(cone_cache, frozenset(others), gens, tol, memo)
        self.D = []
        self.H = None
        self._H_pending = False
        self.Mp = _unique_rows(Mp, tol)
        self.directions = directions
        self.gauge = None
        self._hV = None
        if self.E.kind == "empty":
            self.case = "empty"
        elif self.E.kind == "full":
            self.case = "hull"  # O inside CH(M'_i): S = -CH(M'_i), kept as its points (V-rep)
            self._H_pending = True  # its inner hull: built when a candidate needs it (:meth:`_inner`)
        elif n == 2:
            self.case = "cone"  # S = -E_i
        else:
            self.case = "fingers3" if n == 3 else "fingers4+"
            Y = Mp @ self.E.basis.T
            scale = max(float(np.abs(Y).max()), 1.0)
            on = np.abs(Y @ self.E.normals.T) <= tol * scale * 10  # (k, F)
            regs = np.array(others)  # per facet, the set of regions with a point on it (as a bit mask)
            bits = np.zeros(on.shape[1], np.int64)
            for t, j in enumerate(regs):
                bits |= on[owner == j].any(axis=0).astype(np.int64) << t
            combs = {frozenset(regs[(code >> np.arange(len(regs))) & 1 == 1].tolist()) for code in np.unique(bits)}
            for cset in sorted(combs, key=sorted):
                if cset:
                    self.D.append(_cached_cone(cone_cache, cset, gens, tol, memo))
        self.n_comb = len(self.D)

    def _inner(self):
        """Inner approximation of ``CH(M'_i)`` for the exact quick acceptance: hull of the points
        of ``M'`` extreme in a few directions (a subset, so its hull lies inside), or None."""
        if self._H_pending:
            self._H_pending = False
            w = self.Mp.shape[1]
            D = np.vstack([np.eye(w), -np.eye(w), self.directions[: defaults.EXT_HREP_DIRECTIONS]])
            sub = self.Mp[np.unique((self.Mp @ D.T).argmax(axis=0))]
            try:
                self.H = _hull(sub, self.tol) if len(sub) > w else None
            except (QhullError, ValueError):
                self.H = None
        return self.H

    def _in_D(self, X):
        out = np.zeros(len(X), bool)
        for c in self.D:  # rows already in one comb cone need no other
            rest = np.flatnonzero(~out)
            if len(rest) == 0:
                break
            out[rest] = c.contains(X[rest], strict=False)
        return out

    def test(self, Wc: np.ndarray) -> np.ndarray:
        """Inclusion test of candidates with wrenches ``Wc (B, m, w)``."""
        B, m, w = Wc.shape
        if B == 0 or self.case == "empty":
            return np.zeros(B, bool)
        neg = -Wc.reshape(-1, w)
        if self.case in ("fingers3", "fingers4+"):
            inE = self.E.contains(neg, strict=True).reshape(B, m)
            # D only where it can change the answer: candidates with a wrench in E (3 fingers),
            # with all wrenches in E (4+)
            live = np.flatnonzero(inE.any(axis=1) if self.case == "fingers3" else inE.all(axis=1))
            inD = np.zeros((B, m), bool)
            if len(live):
                inD[live] = self._in_D(neg.reshape(B, m, w)[live].reshape(-1, w)).reshape(len(live), m)
            if self.case == "fingers3":
                return inE.any(axis=1) & ~inD.any(axis=1)
            return (inE & ~inD).all(axis=1)
        # no discard region: a convex combination of the wrenches inside S (relative interior)
        V = self.E.gens if self.case == "cone" else self.Mp
        hull = self.case == "hull"
        if hull and self.gauge is None:
            self.gauge = _HullGauge(V, self.tol, self.directions[-defaults.EXT_REJECT_DIRECTIONS :])
        if not (hull and self.gauge.usable):
            return self._test_combination(Wc, V, hull)
        # the gauge decides most candidates outright (batched simplex); a decided candidate gets
        # the answer every later stage would give (an accepted one has g_p < 1, so no direction
        # separates it and the LPs accept it; a rejected one has g_p > 1, so no inner point and no
        # LP accepts it), so only the open ones run through them
        out, reject = self.gauge.quick(Wc)
        rest = np.flatnonzero(~out & ~reject)
        if len(rest):
            out[rest] = self._test_combination(Wc[rest], V, hull)
        return out

    def _test_combination(self, Wc: np.ndarray, V: np.ndarray, hull: bool) -> np.ndarray:
        """Interpretation 4: exact quick rejection and acceptance, then the gauge and the LPs."""
        B, m, w = Wc.shape
        out = np.zeros(B, bool)
        # exact quick rejection: a direction u separating CH(W_p) from -S (h_p(u) + h_V(u) < 0)
        U = self.directions
        if self._hV is None:  # support of -S per direction, fixed for the region
            hV = (V @ U.T).max(axis=0)
            self._hV = hV if hull else np.where(hV > self.tol, np.inf, 0.0)
        hV = self._hV
        maybe = np.empty(B, bool)
        step = max(1, _REJECT_CHUNK // (m * len(U)))
        for s0 in range(0, B, step):  # (b, m, U) blocks that stay in cache
            hp = (Wc[s0 : s0 + step] @ U.T).max(axis=1)
            maybe[s0 : s0 + step] = ~((hp + hV[None]) < -self.tol).any(axis=1)
        # exact quick acceptance for the hull: a wrench or the centroid strictly inside -CH(V)
        if hull and self._inner() is not None:
            X = np.concatenate([Wc, Wc.mean(axis=1, keepdims=True)], axis=1)  # (B, m+1, w)
            Y = -X @ self.H.basis.T
            inside = (Y @ self.H.A.T < self.H.b - self.tol).all(axis=2).any(axis=1)
            if self.H.basis.shape[0] < w:
                inside &= False
            out |= inside & maybe
        rest = np.flatnonzero(maybe & ~out)
        if len(rest) and hull and self.gauge.usable:
            acc, undecided = self.gauge.decide(Wc[rest])
            out[rest] = acc
            rest = rest[undecided]
        if len(rest):
            out[rest] = _lp_relint(Wc[rest], V, hull=hull, tol=self.tol)
        return out
