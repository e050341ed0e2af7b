"""Benchmark: terrain adaptation (thesis 4.2.2.4) and its constrained Poisson solve.

Run: ``PYTHONPATH=src python bench/waterfalls_terrain.py [--sizes 512,1024,2048] [--no-pyamg]``

For each grid size, a procedural scene is built up to its maps, then:

* ``terrain_adapt_ms``: :func:`smartshapes.waterfalls.adapt_terrain` (constraints from the maps,
  the multigrid solve, the overhang displacement), against the 0.5 s target at 2048 and the
  paper's GTX 660 figures (677-1115 ms, Table 4.2);
* ``poisson_ms``: the same constrained system (riverbeds, banks and far field fixed, the band
  free) solved to the same relative residual 1e-4 by ours (setup + solve), by scipy's
  conjugate gradients (unpreconditioned, assembly not timed) and by pyamg's Ruge-Stuben AMG as a
  CG preconditioner (setup + solve), with ``ratio = baseline / ours`` and the largest difference
  between the solutions (metres).

pyamg is a benchmark-only dependency (``pip install pyamg``); without it its columns are skipped.
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from waterfalls_common import load_note, scene, timed
from smartshapes.waterfalls import adapt_terrain, build_scene
from smartshapes.waterfalls.poisson import PoissonHierarchy
from smartshapes.waterfalls.terrain import _constraints

CONTROLLERS = {512: (8, 1), 1024: (14, 2), 2048: (26, 3)}


def assemble(value, free, valid):
    """The free-cell system A u = b of the 5-point constrained Laplacian (A SPD)."""
    rows, cols = free.shape
    idx = -np.ones(free.shape, dtype=np.int64)
    nfree = int(free.sum())
    idx[free] = np.arange(nfree)
    diag = np.zeros(nfree)
    b = np.zeros(nfree)
    I, J = [], []
    fr, fc = np.nonzero(free)
    me = idx[fr, fc]
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        rr, cc = fr + dr, fc + dc
        inside = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
        ok = inside.copy()
        ok[inside] = valid[rr[inside], cc[inside]]
        diag += ok
        nb_free = ok.copy()
        nb_free[ok] = free[rr[ok], cc[ok]]
        I.append(me[nb_free])
        J.append(idx[rr[nb_free], cc[nb_free]])
        fixed_nb = ok & ~nb_free
        np.add.at(b, me[fixed_nb], value[rr[fixed_nb], cc[fixed_nb]])
    I = np.concatenate(I + [np.arange(nfree)])
    J = np.concatenate(J + [np.arange(nfree)])
    V = np.concatenate([-np.ones(I.size - nfree), diag])
    return sp.csr_matrix((V, (I, J)), shape=(nfree, nfree)), b


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="512,1024,2048")
    ap.add_argument("--no-pyamg", action="store_true")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    try:
        import pyamg
    except ImportError:
        pyamg = None
    for n in [int(s) for s in args.sizes.split(",")]:
        nc, nf = CONTROLLERS.get(n, (8, 1))
        T, net = scene(n, controllers=nc, falls=nf)
        R = build_scene(net, T)
        p = net.params
        med, best, A = timed(lambda: adapt_terrain(T, R.maps, R.waterfall, p), repeat=args.repeat)
        extra = " target=500 paper_gpu=677-1115" if n == 2048 else ""
        print(
            f"terrain_adapt_ms n={n} controllers={len(net.controllers)} free_cells={A.info.free_cells} ours={1000 * med:.0f} (min {1000 * best:.0f}){extra} {load_note()}",
            flush=True,
        )
        m = R.maps
        sizes = p.metres(T.cell)
        value, water, bank, free, _, _ = _constraints(
            T.z, T.valid, m.water, m.surface, m.halfwidth, m.depth, T.hm.cell_size, p, sizes, bed=m.bed, coverage=m.coverage, kind=m.kind
        )
        valid = T.valid
        fixed = valid & ~free

        def ours():
            x = np.where(fixed, value, 0).astype(np.float32)
            PoissonHierarchy(valid, fixed).solve(x, tol=1e-4)
            return x

        med_o, best_o, x_o = timed(ours, repeat=args.repeat)
        line = f"poisson_ms n={n} free_cells={int(free.sum())} ours={1000 * med_o:.0f}"
        if n <= 1024:
            Amat, b = assemble(value, free, valid)
            med_c, _, u = timed(lambda: spla.cg(Amat, b, rtol=1e-4, maxiter=20000)[0], repeat=max(1, args.repeat // 2), warmup=0)
            diff = float(np.abs(u - x_o[free]).max())
            line += f" scipy_cg={1000 * med_c:.0f} ratio={med_c / med_o:.1f} maxdiff_m={diff:.2g}"
            if pyamg is not None and not args.no_pyamg:

                def amg():
                    ml = pyamg.ruge_stuben_solver(Amat)
                    return ml.solve(b, tol=1e-4, accel="cg", maxiter=200)

                med_a, _, ua = timed(amg, repeat=max(1, args.repeat // 2), warmup=0)
                line += f" pyamg_rs={1000 * med_a:.0f} ratio={med_a / med_o:.1f} maxdiff_m={float(np.abs(ua - x_o[free]).max()):.2g}"
        print(line + f" {load_note()}", flush=True)


if __name__ == "__main__":
    main()
