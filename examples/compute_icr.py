"""Compute independent contact regions on the bottle, audit them, and print a summary.

Run: python examples/compute_icr.py
"""

import reach_icr as ri

bottle = ri.get_object("bottle")
wrenches = ri.primitive_wrenches(bottle, mu=0.6, n_edges=6, n_layers=1)
grasp = ri.random_grasp(wrenches, n_fingers=4, seed=0)
for test in ("paper", "vertex", "convex"):
    icr = ri.compute_icr(wrenches, grasp, alpha=0.5, test=test)
    audit = icr.audit(samples=300, seed=0)
    print(
        f"{test:7s} sizes {icr.sizes} volume {icr.volume:>10d}  {icr.timing_s['icr'] * 1e3:6.2f} ms  "
        f"audit: FC {audit.fc_fraction:.1%}, Q >= alpha*Q0 {audit.quality_fraction:.1%}"
    )
