"""Cases the compiled kernels are checked on against the numpy reference (one list for every kernel test)."""

from reach_icr.bench.icr import CELLS as _BENCH_CELLS

#: The four cells of issue 13 as ``bench icr`` runs them: object, mu, fingers (7 wrenches per contact).
CELLS = [(name, mu, n) for _, name, mu, n in _BENCH_CELLS]
#: Planar objects: object, mu, fingers.
PLANAR = [("ellipse", 0.45, 2), ("ellipse", 0.45, 3), ("polar", 0.45, 3), ("polar", 0.45, 4), ("circle", 0.3, 3)]
