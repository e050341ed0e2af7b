"""Figures of the grammars results for BENCHMARKS.md: polygonal houses and a wall drag (Fig. 3.36), the flock squeeze (Fig. 3.39).

Run: ``PYTHONPATH=src python bench/grammars_figures.py [--out bench/figures]``

* ``house_footprints.png``: rectangle, L, T and U houses (one gable per roof wing).
* ``house_wall_drag.png``: an L house before / after dragging one wall out by 1.5 m (that wall and
  its windows move on every floor, its two neighbours lengthen, the roof is re-generated) and the
  same drag applied naively.
* ``flock_squeeze.png``: 200 birds before, squeezed by 0.5 (all kept, packed), by 0.35 (merged only
  where packing cannot fit), and the first version's cascade at 0.6 (12 birds, largest 4.5x).
Each figure prints one line of figures measured on it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from smartshapes.objects.flock import flock
from smartshapes.grammars.library.generators import house
from smartshapes.grammars import Scale, Translate, deform, get_grammar, naive_deform
from smartshapes.grammars.demo import _panels
from smartshapes.grammars.library.flock import flock_state, resolve_contacts


def _first_version_merge(P, H, S, r0):
    """The first flock rule, for the comparison panel: every connected group in contact merges at its summed volume, repeated."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from smartshapes.grammars.library.flock import contacts

    P, S = P.copy(), S.copy()
    alive = np.ones(len(P), dtype=bool)
    for _ in range(1000):
        idx = np.flatnonzero(alive)
        pr, _ = contacts(P[idx], r0 * S[idx])
        if not len(pr):
            break
        n = len(idx)
        A = coo_matrix((np.ones(len(pr)), (pr[:, 0], pr[:, 1])), shape=(n, n))
        _, lab = connected_components(A, directed=False)
        for c in np.unique(lab):
            g = idx[lab == c]
            if len(g) < 2:
                continue
            vol = S[g] ** 3
            P[g[0]] = (vol[:, None] * P[g]).sum(axis=0) / vol.sum()
            S[g[0]] = vol.sum() ** (1 / 3)
            alive[g[1:]] = False
    return P[alive], S[alive]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "figures")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    g = get_grammar("house")

    shapes = [house(seed=7, floors=2, footprint=s) for s in ("rect", "L", "T", "U")]
    _panels(
        args.out / "house_footprints.png",
        shapes,
        [f"{s}: {len(h.children[-1].params['wings'])} roof wing(s)" for s, h in zip(("rect", "L", "T", "U"), shapes)],
        size=320,
        elevation=30.0,
    )
    print(
        "house_footprints",
        ", ".join(
            f"{s}={len(next(c for c in h.children if c.type == 'floor').params['corners'])} walls" for s, h in zip(("rect", "L", "T", "U"), shapes)
        ),
        f"violations={sum(len(g.checks.violations(h)) for h in shapes)}",
    )

    h = house(seed=11, floors=3, footprint="L")
    f0 = next(c for c in h.children if c.type == "floor")
    wall = next(w for w in f0.children if w.id.endswith(".w2"))
    a, b = np.asarray(wall.params["start"]), np.asarray(wall.params["end"])
    e = b - a
    n = np.array([e[1], -e[0], 0.0]) / np.hypot(e[0], e[1])
    d = Translate(1.5 * n)
    out = deform(g, h, d, element=wall.id)
    naive = naive_deform(g, h, d, element=wall.id)
    _panels(
        args.out / "house_wall_drag.png",
        [h, out.root, naive],
        ["L house", f"wall drag 1.5 m: {len(g.checks.violations(out.root))} violations", f"naive: {len(g.checks.violations(naive))} violations"],
        size=380,
        elevation=28.0,
    )
    print(
        "house_wall_drag rules=" + ",".join(f"{k}:{v}" for k, v in sorted(out.rules_used.items())),
        f"naive_violations={len(g.checks.violations(naive))}",
    )

    fg = get_grammar("flock")
    f = flock(200, seed=1)
    _, P, H, S = flock_state(f)
    c = P.mean(axis=0)
    sq = {s: deform(fg, f, Scale([s] * 3, c)).root for s in (0.5, 0.35)}
    P6, S6 = _first_version_merge(c + 0.6 * (P - c), H, S, float(f.params["bird_radius"]))
    old = f.copy()
    for b_ in list(old.children)[len(P6) :]:
        b_.detach()
    for b_, p, s in zip(old.children, P6, S6):
        b_.params["position"], b_.params["size"] = p, float(s)
    sizes = {k: flock_state(v)[3] for k, v in sq.items()}
    _panels(
        args.out / "flock_squeeze.png",
        [f, sq[0.5], sq[0.35], old],
        [
            "200 birds",
            f"x0.5: {len(sizes[0.5])} birds, max/min {sizes[0.5].max() / sizes[0.5].min():.2f}",
            f"x0.35: {len(sizes[0.35])} birds, max/min {sizes[0.35].max() / sizes[0.35].min():.2f}",
            f"first version x0.6: {len(S6)} birds, max/med {S6.max() / np.median(S6):.1f}",
        ],
        size=320,
        elevation=20.0,
    )
    print(
        "flock_squeeze",
        " ".join(f"x{k}: n={len(v)} max/min={v.max() / v.min():.2f}" for k, v in sizes.items()),
        f"first_version_x0.6: n={len(S6)} max/median={S6.max() / np.median(S6):.2f}",
    )


if __name__ == "__main__":
    main()
