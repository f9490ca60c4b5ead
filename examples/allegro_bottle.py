"""Reachable independent contact regions of the bottle for the Allegro hand.

Plans the top 3 palm poses (all four fingers), prints each one's regions and timing, writes
the JSON, a PNG and an offline HTML viewer of the best pose to the repository's ``out/``
folder (git-ignored).

    python3 examples/allegro_bottle.py
"""

import json
import sys
from pathlib import Path

from reach_icr.geometry.objects import get_object
from reach_icr.hand.model import load_hand
from reach_icr.planning.planner import plan

OUT = Path(__file__).resolve().parent.parent / "out"


def main():
    res = plan("bottle", "allegro", top=3, seed=0, progress=sys.stderr)
    if res.empty:
        print(f"nothing found: {res.reason}")
        return 3
    for r in res.results:
        print(f"#{r.rank}: grasp {r.grasp.tolist()}, Q0 = {r.quality:.4g}, reachable sizes "
              f"{list(r.sizes)} (before IK/collision {r.icr_volume}), palm at "
              f"{[round(x, 4) for x in r.position.tolist()]} in the object frame")
    print("time per stage [s]: " + ", ".join(f"{k} {v:.2f}" for k, v in res.timing_s.items()))
    OUT.mkdir(exist_ok=True)
    (OUT / "allegro_bottle.json").write_text(json.dumps(res.to_dict()))
    try:
        from reach_icr.viz.html import plot_plan_png, write_plan_html

        obj, hand = get_object("bottle"), load_hand("allegro")
        write_plan_html(res, obj, hand, OUT / "allegro_bottle.html")
        plot_plan_png(res, obj, hand, OUT / "allegro_bottle.png")
        print(f"pictures in {OUT}")
    except ImportError as exc:  # matplotlib missing: the HTML is still written
        print(f"no PNG: {exc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
