"""Cases the compiled kernels are checked on against the numpy reference (one list for every kernel test)."""

from reach_icr.bench.icr import CELLS as _BENCH_CELLS

#: The four cells of issue 13 as ``bench icr`` runs them: object, mu, fingers (7 wrenches per contact).
CELLS = [(name, mu, n) for _, name, mu, n in _BENCH_CELLS]
#: Planar objects: object, mu, fingers.
PLANAR = [("ellipse", 0.45, 2), ("ellipse", 0.45, 3), ("polar", 0.45, 3), ("polar", 0.45, 4), ("circle", 0.3, 3)]


def gauge_lp_value(Wb, V) -> float:
    """HiGHS's gauge optimum of one candidate ``Wb (m, w)`` against ``V (k, w)`` (``linprog``): the
    independent value the extension's gauge simplex must bracket."""
    import numpy as np
    from scipy.optimize import linprog

    m, w = Wb.shape
    k = len(V)
    A = np.zeros((w + 1, m + k))
    A[:w, :m], A[:w, m:], A[w, :m] = Wb.T, V.T, 1.0
    res = linprog(np.r_[np.zeros(m), np.ones(k)], A_eq=A, b_eq=np.r_[np.zeros(w), 1.0], bounds=(0, None),
                  method="highs")
    assert res.status == 0
    return float(res.fun)
