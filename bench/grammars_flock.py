"""Benchmark: one sculpt update on a 5,000-bird flock (issue 4 target < 30 ms).

Run: ``PYTHONPATH=src python bench/grammars_flock.py [--quick]``

A drag squeezing part of the flock (brush radius 8 m, 0.3 m per update): birds move and turn with
the sculpt, contacts are found on a uniform grid (core.spatial) and touching birds merge (thesis
3.4.4.4). ``ours``: median of one update (interpret + apply, in place) and the merges over the
drag; ``baseline``: the naive per-vertex deformation of the same edit on the flock's mesh.
"""

from __future__ import annotations

import argparse

import numpy as np

from smartshapes.objects.flock import flock
from smartshapes.grammars import Sculpt, get_grammar
from smartshapes.grammars.render import object_meshes

from grammars_common import naive_ms, time_drag


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--birds", type=int, default=5000)
    args = ap.parse_args()
    n = 10 if args.quick else 40
    g = get_grammar("flock")
    f = flock(args.birds, seed=1)
    n0 = len(f.children)
    V = np.concatenate([p[0] for p in object_meshes(f).values()])
    c = np.mean([b.params["position"] for b in f.children], axis=0)
    drag = [Sculpt(c + [0.3 * i - 6.0, 0.0, 0.0], [0.3, 0.0, 0.0], 8.0) for i in range(n)]
    ts, cs = time_drag(g, f, drag)
    ours = 1e3 * float(np.median(ts))
    base = naive_ms(drag, V)
    assert g.checks.violations(f) == [], "the bench drag must leave the flock coherent"
    print(
        f"flock_sculpt_update_ms birds={n0} mesh_vertices={len(V)} updates={n} merged={n0 - len(f.children)} ours={ours:.2f} cpu={1e3 * float(np.median(cs)):.2f} max={1e3 * max(ts):.2f} baseline={base:.2f} ratio={ours / base:.2f} target=30 met={ours < 30}"
    )


if __name__ == "__main__":
    main()
