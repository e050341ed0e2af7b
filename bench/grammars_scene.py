"""Benchmark: one sculpt update on a scene of all three (issue 4 target < 50 ms).

Run: ``PYTHONPATH=src python bench/grammars_scene.py [--quick]``

The scene grammar (thesis 3.4.4.6): a 10,000-tree forest with a village in a clearing and a
5,000-bird flock above, under one root; one gesture deforms all three (brush radius 25 m reaching
the trees, the houses and the birds), then the scene settles them (trees yield to houses, birds
fly clear). ``ours``: median of one update (interpret + apply, in place); ``baseline``: the naive
per-vertex deformation of the same edit on the whole scene's mesh, same process.
"""

from __future__ import annotations

import argparse

import numpy as np

from smartshapes.grammars.library.generators import scene
from smartshapes.grammars import Sculpt, get_grammar
from smartshapes.grammars.render import object_meshes

from grammars_common import naive_ms, time_drag


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--trees", type=int, default=10_000)
    ap.add_argument("--birds", type=int, default=5_000)
    ap.add_argument("--houses", type=int, default=30)
    args = ap.parse_args()
    n = 8 if args.quick else 30
    g = get_grammar("scene")
    s = scene(seed=1, trees=args.trees, houses=args.houses, birds=args.birds)
    counts = [len(c.children) for c in s.children]
    V = np.concatenate([p[0] for p in object_meshes(s).values()])
    houses = [h for h in s.children[1].children]
    hc = np.mean([h.params["origin"] for h in houses], axis=0)
    birds_z = float(np.mean([b.params["position"][2] for b in s.children[2].children]))
    c0 = np.array([hc[0] - 20.0, hc[1], 0.5 * birds_z])
    drag = [Sculpt(c0 + [0.4 * i, 0.0, 0.0], [0.4, 0.0, 0.0], 25.0) for i in range(n)]
    ts, cs = time_drag(g, s, drag)
    ours = 1e3 * float(np.median(ts))
    base = naive_ms(drag, V)
    assert g.checks.violations(s) == [], "the bench drag must leave the scene coherent"
    print(
        f"scene_sculpt_update_ms trees={counts[0]} houses={counts[1]} birds={counts[2]} mesh_vertices={len(V)} updates={n} ours={ours:.2f} cpu={1e3 * float(np.median(cs)):.2f} max={1e3 * max(ts):.2f} baseline={base:.2f} ratio={ours / base:.2f} target=50 met={ours < 50}"
    )


if __name__ == "__main__":
    main()
