"""The hull-case combination test of the ``paper`` method, decided fast and exactly: the gauge of
``CH(V)`` (:class:`_HullGauge`), its batched dense simplex (:func:`_gauge_simplex`) and the
reference V-representation LP (:func:`_lp_relint`). Interpretation 9 of :mod:`.paper` says why.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ... import defaults
from ...jit import frozen, numba_enabled
from .cones import _origin_weights
from .highs import solve_blocks

#: Hull-case decisions of :class:`_HullGauge` keep this relative distance from the boundary
#: (gauge ``1``); closer candidates go to the reference LP :func:`_lp_relint`.
_GAUGE_MARGIN = defaults.EXT_GAUGE_MARGIN
#: Certificates are accepted at ``t >= _GAUGE_DEPTH_FACTOR * tol`` (the reference LP's ``t > tol``).
_GAUGE_DEPTH_FACTOR = defaults.EXT_GAUGE_DEPTH_FACTOR
#: Bases of earlier solutions tried per candidate, and blocks per HiGHS solve.
_GAUGE_POOL = defaults.EXT_GAUGE_POOL
_GAUGE_CHUNK = defaults.EXT_GAUGE_CHUNK
#: Candidates of a wave solved first, whose bases are tried on the others before their LPs.
_GAUGE_PROBES = defaults.EXT_GAUGE_PROBES
#: Above this many points of ``V`` the gauge LPs are tried first on the points of ``V`` extreme in
#: the random rejection directions (a sub-problem whose solutions are full-problem certificates).
_GAUGE_SUB_ABOVE = defaults.EXT_GAUGE_SUB_ABOVE


class _HullGauge:
    """Fast exact decisions of the hull-case combination test ("some convex combination ``x`` of
    ``W_p`` has ``-x`` in the interior of ``CH(V)``"), for a full-dimensional ``V`` with the origin
    in its interior, with the same answers as :func:`_lp_relint` away from the boundary.

    With the gauge ``g_p = min {sum mu : W_p^T lam + V^T mu = 0, sum lam = 1, lam, mu >= 0}``:
    ``g_p < 1`` iff the test passes. A feasible ``(lam, mu)`` of value ``g`` gives the reference
    LP's margin ``t >= (1 - g) t0``, with ``t0 = max {min nu : V^T nu = 0, sum nu = 1}`` (add
    ``(1 - g) nu`` to ``mu``); ``g_p > 1`` means no ``e = 0`` point exists there. So a candidate is
    accepted when a feasible point has ``(1 - g) t0 >= _GAUGE_DEPTH_FACTOR * tol`` and ``g <= 1 -
    _GAUGE_MARGIN``, rejected when ``g_p >= 1 + _GAUGE_MARGIN``, and left to :func:`_lp_relint`
    otherwise.

    Feasible points come first from the optimal bases of earlier candidates (neighbouring surface
    points have nearly equal wrenches, so one ``(w+1)``-square solve per basis usually certifies),
    then from one block-diagonal HiGHS LP for the rest (``w + 1`` rows per candidate, against the
    ``k`` inequality rows per candidate of the reference LP). Every accepted point is re-solved from
    its basis and checked (``lam, mu >= 0``, residual), so the LP's tolerance never decides.
    """

    def __init__(self, V: np.ndarray, tol: float, directions=None):
        self.V = np.asarray(V, float)
        self.sub = None  # for a large V: its points extreme in the given directions
        if directions is not None and len(self.V) > _GAUGE_SUB_ABOVE:
            ext = np.unique((self.V @ directions.T).argmax(axis=0))
            if len(ext) < len(self.V) // 2:
                self.sub = ext
        self.tol = tol
        self.pool: list = []
        self._keys: set = set()
        k, w = self.V.shape
        self.t0 = 0.0
        if k > w and np.linalg.matrix_rank(self.V) == w:
            nu = _origin_weights(self.V)
            if nu is not None:
                self.t0 = float(nu.min())
        self.usable = self.t0 > 0
        self.accept_below = 1.0 - max(_GAUGE_MARGIN, _GAUGE_DEPTH_FACTOR * tol / self.t0) if self.usable else -1.0

    def _certify(self, Wc: np.ndarray, bases) -> np.ndarray:
        """Smallest checked gauge value over ``bases`` per candidate (inf where none is feasible);
        stops trying a candidate once it is below the acceptance level."""
        B, w = Wc.shape[0], Wc.shape[2]
        g = np.full(B, np.inf)
        rhs = np.zeros(w + 1)
        rhs[w] = 1.0
        for li, mi in bases:
            todo = np.flatnonzero(g > self.accept_below)
            if len(todo) == 0:
                break
            nl = len(li)
            M = np.zeros((len(todo), w + 1, nl + len(mi)))
            M[:, :w, :nl] = np.transpose(Wc[todo][:, li, :], (0, 2, 1))
            M[:, :w, nl:] = self.V[mi].T[None]
            M[:, w, :nl] = 1.0
            if M.shape[2] == w + 1:
                try:
                    x = np.linalg.solve(M, np.broadcast_to(rhs, (len(todo), w + 1))[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    x = np.einsum("bij,j->bi", np.linalg.pinv(M), rhs)
            else:
                x = np.einsum("bij,j->bi", np.linalg.pinv(M), rhs)
            with np.errstate(invalid="ignore"):
                resid = np.abs(np.einsum("bij,bj->bi", M, x) - rhs).max(axis=1)
                ok = np.isfinite(x).all(axis=1) & (x >= 0).all(axis=1) & (resid <= 1e-11)
            gv = x[:, nl:].sum(axis=1)
            g[todo[ok]] = np.minimum(g[todo[ok]], gv[ok])
        return g

    def _add(self, li, mi):
        key = (li.tobytes(), mi.tobytes())
        if key in self._keys:
            return
        self._keys.add(key)
        self.pool.append((li, mi))

    def _solve(self, Wc: np.ndarray, need: np.ndarray, g: np.ndarray, reject: np.ndarray, sub=None) -> None:
        """Gauge LPs of candidates ``need`` (block-diagonal HiGHS solves): sets ``reject``, adds the
        optimal bases to the pool and lowers ``g`` to the value re-solved from each basis.

        With ``sub`` (indices into ``V``) only those columns are used: every solution is still a
        feasible point of the full problem (a valid certificate), but no candidate is rejected."""
        m, w = Wc.shape[1], Wc.shape[2]
        V = self.V if sub is None else self.V[sub]
        k = len(V)
        rhs = np.zeros(w + 1)
        rhs[w] = 1.0
        for s0 in range(0, len(need), _GAUGE_CHUNK):
            idx = need[s0 : s0 + _GAUGE_CHUNK]
            R = len(idx)
            blk = np.zeros((R, w + 1, m + k))
            blk[:, :w, :m] = np.transpose(Wc[idx], (0, 2, 1))
            blk[:, :w, m:] = V.T
            blk[:, w, :m] = 1.0
            sol = solve_blocks(np.r_[np.zeros(m), np.ones(k)], A_eq=blk, b_eq=np.r_[np.zeros(w), 1.0], bounds=(0, None))
            if not sol.all_solved:  # blocks without a solution are left to the reference LP
                idx, blk = idx[sol.solved], blk[sol.solved]
            x = sol.x[sol.solved]
            if sub is None:
                reject[idx] = x[:, m:].sum(axis=1) >= 1.0 + _GAUGE_MARGIN
            supp = x > 0
            n_s = supp.sum(axis=1)
            col_of = np.r_[np.arange(m), m + (np.arange(k) if sub is None else sub)]  # columns of the full problem
            for t in np.flatnonzero(n_s <= w + 1):
                cols = col_of[np.flatnonzero(supp[t])]
                self._add(cols[cols < m], cols[cols >= m] - m)
            sq = np.flatnonzero(n_s == w + 1)  # square bases: one batched solve, then checked
            if len(sq):
                cols = np.nonzero(supp[sq])[1].reshape(len(sq), w + 1)
                M = np.take_along_axis(blk[sq], cols[:, None, :], axis=2)
                try:
                    y = np.linalg.solve(M, np.broadcast_to(rhs, (len(sq), w + 1))[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    y = np.einsum("bij,j->bi", np.linalg.pinv(M), rhs)
                with np.errstate(invalid="ignore"):
                    resid = np.abs(np.einsum("bij,bj->bi", M, y) - rhs).max(axis=1)
                    ok = np.isfinite(y).all(axis=1) & (y >= 0).all(axis=1) & (resid <= 1e-11)
                gv = np.where(cols >= m, y, 0.0).sum(axis=1)
                g[idx[sq[ok]]] = np.minimum(g[idx[sq[ok]]], gv[ok])
            for t in np.flatnonzero(n_s < w + 1):  # degenerate optimal vertices (rare)
                cols = col_of[np.flatnonzero(supp[t])]
                li, mi = cols[cols < m], cols[cols >= m] - m
                g[idx[t]] = min(g[idx[t]], self._certify(Wc[idx[t] : idx[t] + 1], [(li, mi)])[0])

    def quick(self, Wc: np.ndarray):
        """``(accepted (B,), rejected (B,))`` for candidates ``Wc (B, m, w)`` from the batched
        simplex :func:`_gauge_simplex`: accepted when a checked certificate has ``g <=``
        the acceptance level, rejected when the dual bound is ``>= 1 + _GAUGE_MARGIN`` (the same
        levels as :meth:`decide`); neither for the rest."""
        g, lb = _gauge_simplex(Wc, self.V)
        accept = g <= self.accept_below
        return accept, ~accept & (lb >= 1.0 + _GAUGE_MARGIN)

    def decide(self, Wc: np.ndarray):
        """``(accepted (B,), undecided (B,))`` for candidates ``Wc (B, m, w)``."""
        B = Wc.shape[0]
        g = self._certify(Wc, self.pool[::-1][:_GAUGE_POOL])
        reject = np.zeros(B, bool)
        need = np.flatnonzero(g > self.accept_below)
        if len(need) > 3 * _GAUGE_PROBES:  # solve a spread sample first; its bases certify most of the rest
            n_pool = len(self.pool)
            probe = need[np.unique(np.linspace(0, len(need) - 1, _GAUGE_PROBES).astype(np.int64))]
            self._solve(Wc, probe, g, reject)
            need = np.setdiff1d(need, probe)
            g[need] = np.minimum(g[need], self._certify(Wc[need], self.pool[n_pool:][::-1]))
            need = need[g[need] > self.accept_below]
        if self.sub is not None and len(need):  # few columns first: certificates only
            self._solve(Wc, need, g, reject, self.sub)
            need = need[g[need] > self.accept_below]
        self._solve(Wc, need, g, reject)
        accept = g <= self.accept_below
        reject &= ~accept
        band = np.flatnonzero(~accept & ~reject & (g < 1.0 - 1e-6))
        if len(band):  # inside, close to the boundary: the reference LP's own margin, computed directly
            accept[band] = self._depth(Wc[band]) >= _GAUGE_DEPTH_FACTOR * self.tol
        return accept, ~accept & ~reject

    def _depth(self, Wc: np.ndarray) -> np.ndarray:
        """Per candidate: ``max t`` with ``W^T lam + V^T mu = 0``, ``sum lam = sum mu = 1``,
        ``mu >= t`` (the reference LP's margin without its slack), as ``mu = t + s``, ``s >= 0``
        (``w + 2`` rows per candidate); 0 where the solve or the residual check fails. Only for
        candidates inside ``-CH(V)`` (the batch is feasible)."""
        B, m, w = Wc.shape
        k = len(self.V)
        out = np.zeros(B)
        nv = m + k + 1
        for s0 in range(0, B, _GAUGE_CHUNK):
            part = Wc[s0 : s0 + _GAUGE_CHUNK]
            R = len(part)
            blk = np.zeros((R, w + 2, nv))
            blk[:, :w, :m] = np.transpose(part, (0, 2, 1))
            blk[:, :w, m : m + k] = self.V.T
            blk[:, :w, m + k] = self.V.sum(axis=0)
            blk[:, w, :m] = 1.0
            blk[:, w + 1, m : m + k] = 1.0
            blk[:, w + 1, m + k] = float(k)
            c = np.zeros(nv)
            c[m + k] = -1.0
            bnd = np.array([[0.0, np.inf]] * (m + k) + [[0.0, 1.0]])
            sol = solve_blocks(c, A_eq=blk, b_eq=np.r_[np.zeros(w), 1.0, 1.0], bounds=bnd)
            x = np.clip(sol.x, 0.0, None)  # a block without a solution (NaN) gets depth 0 below
            rhs = np.r_[np.zeros(w), 1.0, 1.0]
            resid = np.abs(np.einsum("bij,bj->bi", blk, x) - rhs).max(axis=1)
            out[s0 : s0 + R] = np.where(resid <= 1e-9, x[:, m + k], 0.0)
        return out


def _gauge_simplex(Wc: np.ndarray, V: np.ndarray, max_iter: int = defaults.EXT_SIMPLEX_MAX_ITER):
    """:func:`_gauge_simplex_numpy`, compiled (:func:`.kernels.gauge_simplex`, one candidate at a
    time: the numpy form's per-pivot array operations on ``(B, 7, 7)`` stacks cost 20-30% of a
    bottle-3f extension) when numba runs."""
    if not numba_enabled():
        return _gauge_simplex_numpy(Wc, V, max_iter)
    from .kernels import gauge_simplex

    return gauge_simplex(frozen(Wc, float), frozen(V, float), int(max_iter), float(defaults.EXT_SIMPLEX_BIG_M))


def _gauge_simplex_numpy(Wc: np.ndarray, V: np.ndarray, max_iter: int = defaults.EXT_SIMPLEX_MAX_ITER,
                         chunk: int = defaults.EXT_SIMPLEX_CHUNK):
    """Bounds on the gauge ``g_p = min {sum mu : W_p^T lam + V^T mu = 0, sum lam = 1, lam, mu >= 0}``
    of each candidate ``Wc[b] (m, w)``, by a batched dense primal simplex (one ``(w+1)``-row
    tableau per candidate, big-M start from artificial columns, Dantzig pricing, at most
    ``max_iter`` pivots; warm starts from neighbours' optimal bases did not pay off).

    Returns ``(g (B,), lb (B,))``, both rigorous whatever the pivots did:

    * ``g``: ``sum mu`` of the final basis re-solved and checked (``lam, mu >= 0`` after clearing
      degenerate values above ``-1e-14``; the equations' residual without the artificial columns
      ``<= 1e-11``, as in :meth:`_HullGauge._certify`), so ``g_p <= g``; ``inf`` where it fails.
    * ``lb``: the weak-duality bound ``-h_p(y) / h_V(y)`` of the final dual ``y`` (for every
      feasible point ``0 = y . (W^T lam + V^T mu)`` gives ``-h_p(y) <= h_V(y) sum mu``), so
      ``g_p >= lb``; ``-inf`` where ``h_V(y) <= 0``.
    """
    B, m, w = Wc.shape
    k = len(V)
    g = np.full(B, np.inf)
    lb = np.full(B, -np.inf)
    nr, big = w + 1, defaults.EXT_SIMPLEX_BIG_M
    if B == 0 or k == 0:
        return g, lb
    nc = m + k + nr
    c = np.r_[np.zeros(m), np.ones(k), np.full(nr, big)]
    b = np.zeros(nr)
    b[w] = 1.0
    eye = np.eye(nr)
    chunk = max(1, min(chunk, defaults.EXT_SIMPLEX_ENTRIES // (nr * nc)))  # tableaux of bounded size
    for s0 in range(0, B, chunk):
        part = Wc[s0 : s0 + chunk]
        R = len(part)
        A = np.zeros((R, nr, nc))
        A[:, :w, :m] = np.transpose(part, (0, 2, 1))
        A[:, w, :m] = 1.0
        A[:, :w, m : m + k] = V.T
        A[:, :, m + k :] = eye
        basis = np.tile(np.arange(m + k, nc), (R, 1))
        Binv = np.tile(eye, (R, 1, 1))
        xB = np.tile(b, (R, 1))
        act = np.arange(R)
        for _ in range(max_iter):
            if len(act) == 0:
                break
            Bi = Binv[act]
            pi = np.matmul(c[basis[act]][:, None, :], Bi)[:, 0]  # duals (a, nr)
            red = np.empty((len(act), nc))  # reduced costs: lam, mu, artificial columns
            red[:, :m] = -np.matmul(part[act], pi[:, :w, None])[..., 0] - pi[:, w : w + 1]
            red[:, m : m + k] = 1.0 - pi[:, :w] @ V.T
            red[:, m + k :] = big - pi
            q = red.argmin(axis=1)
            moving = red[np.arange(len(act)), q] < -1e-10
            act, q, Bi = act[moving], q[moving], Bi[moving]
            if len(act) == 0:
                break
            d = np.matmul(Bi, A[act, :, q][..., None])[..., 0]  # entering column in the basis
            xb = xB[act]
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(d > 1e-9, xb / d, np.inf)
            lr = ratio.argmin(axis=1)
            ar = np.arange(len(act))
            theta = ratio[ar, lr]
            ok = np.isfinite(theta)  # the objective is bounded below: unbounded rays are round-off
            if not ok.all():
                act, q, Bi, d, xb, lr, theta = act[ok], q[ok], Bi[ok], d[ok], xb[ok], lr[ok], theta[ok]
                ar = np.arange(len(act))
            xb = xb - theta[:, None] * d
            xb[ar, lr] = theta
            rowp = Bi[ar, lr] / d[ar, lr][:, None]  # eta update of the basis inverse
            Bi = Bi - d[:, :, None] * rowp[:, None, :]
            Bi[ar, lr] = rowp
            Binv[act], xB[act] = Bi, xb
            basis[act, lr] = q
        Bm = np.take_along_axis(A, basis[:, None, :], axis=2)  # (R, nr, nr), re-solved from scratch
        try:
            x = np.linalg.solve(Bm, np.broadcast_to(b, (R, nr))[..., None])[..., 0]
            pi = np.linalg.solve(np.transpose(Bm, (0, 2, 1)), c[basis][..., None])[..., 0]
        except np.linalg.LinAlgError:
            P = np.linalg.pinv(Bm)
            x = np.einsum("bij,j->bi", P, b)
            pi = np.einsum("bi,bij->bj", c[basis], P)
        real = basis < m + k
        with np.errstate(invalid="ignore"):
            xr = np.where(real & (x < 0) & (x >= -1e-14), 0.0, x)
            xr = np.where(real, xr, 0.0)
            resid = np.abs(np.einsum("bij,bj->bi", Bm, xr) - b).max(axis=1)
            valid = np.isfinite(xr).all(axis=1) & (xr >= 0).all(axis=1) & (resid <= 1e-11)
            g[s0 : s0 + R] = np.where(valid, np.where(basis >= m, xr, 0.0).sum(axis=1), np.inf)
            y = pi[:, :w]
            hp = np.matmul(part, y[..., None])[..., 0].max(axis=1)
            hV = (y @ V.T).max(axis=1)
            lb[s0 : s0 + R] = np.where(np.isfinite(y).all(axis=1) & (hV > 0), -hp / np.where(hV > 0, hV, 1.0), -np.inf)
    return g, lb


def _lp_relint(Wc: np.ndarray, V: np.ndarray, hull: bool, tol: float, chunk: int = 256) -> np.ndarray:
    """Per candidate ``Wc[b] (m, w)``: is some convex combination ``x`` of its wrenches such that
    ``-x`` lies in the relative interior of ``CC(V)`` (``hull=False``) or ``CH(V)`` (``hull=True``)?

    V-representation LP, one block per candidate, all blocks in one HiGHS solve:
    ``max t - P |e|_1`` s.t. ``W^T lam + V^T mu + e = 0``, ``sum lam = 1`` (and ``sum mu = 1``
    for the hull), ``mu_k >= t``. The slack ``e`` keeps every block feasible; a candidate is
    accepted when ``t* > tol`` and ``|e| <= tol``: a combination with every ``mu_k > 0`` of a
    generating set lies in the relative interior.
    """
    B, m, w = Wc.shape
    k = len(V)
    out = np.zeros(B, bool)
    if B == 0 or k == 0:
        return out
    nv = m + k + 1 + 2 * w  # lam, mu, t, e+, e-
    ne = w + 1 + int(hull)
    It = np.eye(w)
    for s0 in range(0, B, chunk):
        part = Wc[s0 : s0 + chunk]
        R = len(part)
        blk = np.zeros((R, ne, nv))
        blk[:, :w, :m] = np.transpose(part, (0, 2, 1))
        blk[:, :w, m : m + k] = V.T
        blk[:, :w, m + k + 1 : m + k + 1 + w] = It
        blk[:, :w, m + k + 1 + w :] = -It
        blk[:, w, :m] = 1.0
        if hull:
            blk[:, w + 1, m : m + k] = 1.0
        ub = sp.hstack([sp.csr_matrix((k, m)), -sp.eye(k), sp.csr_matrix(np.ones((k, 1))), sp.csr_matrix((k, 2 * w))])
        c1 = np.zeros(nv)
        c1[m + k] = -1.0
        c1[m + k + 1 :] = 1e4
        mu_hi = 1.0 if hull else 1e3
        bnd1 = np.array([[0.0, 1.0]] * m + [[0.0, mu_hi]] * k + [[-1.0, 1.0]] + [[0.0, 10.0]] * (2 * w))
        sol = solve_blocks(c1, A_ub=[ub] * R, b_ub=np.zeros(k), A_eq=blk,
                           b_eq=np.r_[np.zeros(w), 1.0, [1.0] * int(hull)], bounds=bnd1)
        x = sol.x  # every block is feasible by construction; a block without a solution is not accepted
        out[s0 : s0 + R] = sol.solved & (x[:, m + k] > tol) & (np.abs(x[:, m + k + 1 :]).sum(axis=1) <= 1e-9)
    return out
