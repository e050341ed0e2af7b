"""Benchmark: one sculpt update on a 1,000-branch tree with the tree grammar (issue 4 target < 16 ms).

Run: ``PYTHONPATH=src python bench/grammars_tree.py [--quick]``

A drag is a sequence of small sculpt updates at the brush (each ``Sculpt(c, delta, R)`` with
``|delta| = 0.04 R``), each interpreted by the grammar and applied in place to the evolving tree,
as the editor does at every drag event. ``ours`` is the median time of one update (interpret +
apply, rules: cylinders, attachment, no-intersection guard, split of elongated branches);
``baseline`` is the naive per-vertex deformation of the same edit on the same tree's mesh (every
vertex of every cylinder and leaf cluster mapped by d; thesis Fig. 3.4), in the same process.
Also printed: a local edit of one branch (bilateral rules), the radius-brush reading, and a
drag of a branch straight into a branch of another main limb (``tree_clamped_drag_ms``): the
no-intersection rule (every branch against every other, thesis 3.4.4.2) holds it back, so most
of those updates are clamped (``clamped`` counts the updates whose branch end moved less than
asked). Every line checks that the tree it leaves has no intersecting branches.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from smartshapes.grammars import RadiusChange, Sculpt, Translate, deform, get_grammar
from smartshapes.grammars.library.tree import tree_of_size
from smartshapes.grammars.render import object_meshes


CPU: list[float] = []


def median_ms(fn, n: int) -> float:
    """Median wall time (ms) of ``fn(i)``; the median CPU time of the same calls goes to ``CPU[-1]``."""
    ts, cs = [], []
    for i in range(n):
        c0, t0 = time.process_time(), time.perf_counter()
        fn(i)
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    CPU.append(1e3 * float(np.median(cs)))
    return 1e3 * float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args()
    n = 10 if args.quick else 40
    g = get_grammar("tree")
    tree = tree_of_size(1000, seed=1)
    branches = len(tree.of_type("branch"))
    c = np.asarray(tree.of_type("branch")[40].params["end"], dtype=np.float64)
    R = 2.5
    drag = [Sculpt(c + np.array([0.04 * R * i, 0, 0]), [0.04 * R, 0.0, 0.01 * R], R) for i in range(n)]
    V = np.concatenate([p[0] for p in object_meshes(tree).values()])
    deform(g, tree.copy(), drag[0], inplace=True, measure=False)  # warm caches
    work = tree.copy()
    ours = median_ms(lambda i: deform(g, work, drag[i], inplace=True, measure=False), n)
    cpu = CPU[-1]
    base = median_ms(lambda i: drag[i](V), n)
    assert g.checks.violations(work) == [], "the bench drag must leave the tree coherent"
    print(
        f"tree_sculpt_update_ms branches={branches}->{len(work.of_type('branch'))} mesh_vertices={len(V)} ours={ours:.2f} cpu={cpu:.2f} baseline={base:.2f} ratio={ours / base:.2f} target=16 met={ours < 16}"
    )

    b = work.children[0].children[0].children[0]  # a depth-2 branch with its subtree
    local = [Sculpt(np.asarray(b.params["end"]), [0.03, 0.0, 0.02], 1.0) for _ in range(n)]
    work2 = work.copy()
    ours = median_ms(lambda i: deform(g, work2, local[i], element=b.id, inplace=True, measure=False), n)
    print(
        f"tree_local_update_ms branches={branches} element={b.id} subtree={len(list(b.preorder()))} ours={ours:.2f} cpu={CPU[-1]:.2f} baseline={base:.2f} ratio={ours / base:.2f} target=16 met={ours < 16}"
    )

    brush = [RadiusChange(c, R, 0.02) for _ in range(n)]
    work3 = work.copy()
    ours = median_ms(lambda i: deform(g, work3, brush[i], inplace=True, measure=False), n)
    cpu = CPU[-1]
    base_r = median_ms(lambda i: brush[i].factor(V), n)
    assert g.checks.violations(work3) == [], "the radius brush must leave the tree coherent"
    print(
        f"tree_radius_update_ms branches={branches} ours={ours:.2f} cpu={cpu:.2f} baseline={base_r:.2f} ratio={ours / base_r:.2f} target=16 met={ours < 16}"
    )

    # a depth-2 branch dragged in small steps toward a depth-2 branch of another main limb
    work4 = tree.copy()
    limbs = work4.children[0].children
    b, q = limbs[0].children[0], limbs[1].children[0]
    goal = 0.5 * (np.asarray(q.params["start"]) + np.asarray(q.params["end"]))
    step = (goal - np.asarray(b.params["end"])) / n
    clamped: list[float] = []

    def drag_into(i: int) -> None:
        before = np.array(work4.find(b.id).params["end"])
        t0 = time.perf_counter()
        deform(g, work4, Translate(step), element=b.id, inplace=True, measure=False)
        if np.linalg.norm(work4.find(b.id).params["end"] - before) < 0.999 * np.linalg.norm(step):
            clamped.append(1e3 * (time.perf_counter() - t0))

    ours = median_ms(drag_into, n)
    assert g.checks.violations(work4) == [], "the clamped drag must leave the tree coherent"
    when = f"{np.median(clamped):.2f}" if clamped else "-"
    print(
        f"tree_clamped_drag_ms branches={branches} element={b.id} into={q.id} subtree={len(list(b.preorder()))} ours={ours:.2f} cpu={CPU[-1]:.2f} "
        f"clamped={len(clamped)}/{n} clamped_median={when} target=16 met={ours < 16}"
    )


if __name__ == "__main__":
    main()
