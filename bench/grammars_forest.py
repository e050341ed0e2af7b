"""Benchmark: one sculpt update on a 10,000-tree forest with split/collapse (issue 4 target < 50 ms).

Run: ``PYTHONPATH=src python bench/grammars_forest.py [--quick]``

A drag through the forest: small sculpt updates (brush radius 12 m, 0.5 m per update) pushing
trees, so trees merge in front of the brush and new ones are inserted behind it (edge collapse and
split, thesis 3.4.4.4). ``ours``: median of one update (interpret + apply, in place), and the
number of trees merged / inserted over the drag; ``baseline``: the naive per-vertex deformation
of the same edit on the forest's mesh (every trunk and crown vertex mapped by d), same process.
"""

from __future__ import annotations

import argparse

import numpy as np

from smartshapes.grammars.library.generators import forest
from smartshapes.grammars import Sculpt, get_grammar
from smartshapes.grammars.render import object_meshes

from grammars_common import naive_ms, time_drag


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--trees", type=int, default=10_000, help="forest size (about)")
    args = ap.parse_args()
    n = 10 if args.quick else 40
    g = get_grammar("forest")
    f = forest(args.trees, seed=1)
    n0 = len(f.children)
    V = np.concatenate([p[0] for p in object_meshes(f).values()])
    R = 12.0
    drag = [Sculpt([0.5 * i - 10.0, 0.0, 0.0], [0.5, 0.0, 0.0], R) for i in range(n)]
    counts = {"merged": 0, "born": 0}
    seen: list[set] = []

    def tally() -> None:  # before an update: remember the ids; after it: count merged and inserted trees
        ids = {c.id for c in f.children}
        if seen:
            counts["merged"] += len(seen[0] - ids)
            counts["born"] += len(ids - seen[0])
            seen.clear()
        else:
            seen.append(ids)

    ts, cs = time_drag(g, f, drag, between=tally)
    merged, born = counts["merged"], counts["born"]
    ours = 1e3 * float(np.median(ts))
    base = naive_ms(drag, V)
    assert g.checks.violations(f) == [], "the bench drag must leave the forest coherent"
    print(
        f"forest_sculpt_update_ms trees={n0} mesh_vertices={len(V)} updates={n} merged={merged} inserted={born} ours={ours:.2f} cpu={1e3 * float(np.median(cs)):.2f} max={1e3 * max(ts):.2f} baseline={base:.2f} ratio={ours / base:.2f} target=50 met={ours < 50}"
    )


if __name__ == "__main__":
    main()
