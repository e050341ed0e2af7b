"""Benchmark of the Worldbrush Metropolis-Hastings step (thesis 3.3.2.1, Algorithm 2, Eq. 3.4).

Run: ``PYTHONPATH=src python bench/worldbrush_mh.py [--quick]``

``mh_step_us``: time per proposal at |X| = 1k, 10k, 100k elements of one type in a square at
unit density, with a cells-like interaction table (hard core, peak, ->1; 50 bins up to
2.5 / sqrt(lambda), ~20 neighbours). Ours: the numba kernel ``mh.mh_run`` over the uniform grid,
for the default birth-death pair (two ratio evaluations per proposal) and the free birth/death
mode (one). Baseline: the *same* acceptance ratio evaluated by brute-force NumPy over every
element (distances to all, bin lookup, sum of log h), the same proposals, in this process. Both
compute identical log ratios (checked on the first proposals; ``same=True``).

Targets: <= 2 us per step at 10k (spatstat's C rmh: ~20 us per step at 900 points).

``rmh_step_us`` (only where ``Rscript`` with spatstat is installed, e.g. Debian's
``r-cran-spatstat``; not needed in CI): spatstat's ``rmh`` on the *same* lookup model
(``cif="lookup"``, the same table h and bin edges, beta = 1) in the same square, started from
the same number of uniform points; ``p=1`` (shift proposals only: a random point moved to a
uniform new location, our ``pair`` mode) and ``p=0`` (birth or death, our ``free`` mode). The
cost per step is the slope between a short and a long run, so R's start-up and rmh's set-up
are not counted against it.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from smartshapes.worldbrush import mh  # noqa: E402


def line(name, **kv):
    parts = []
    for k, v in kv.items():
        if isinstance(v, float):
            v = f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
        parts.append(f"{k}={v}")
    print(name, " ".join(parts), flush=True)


def table(lam: float, B: int = 50) -> tuple[float, np.ndarray]:
    w = 0.05 / math.sqrt(lam)
    r = (np.arange(B) + 0.5) * w * math.sqrt(lam)  # in units of the mean spacing
    h = np.where(r < 0.5, 0.0, 1.0 + 0.8 * np.exp(-((r - 0.9) ** 2) / 0.05) - 0.3 * np.exp(-((r - 1.4) ** 2) / 0.05))
    return w, h


def setup(n: int, rng):
    L = math.sqrt(n)  # unit density
    w, h = table(1.0)
    P = rng.random((n, 2)) * L
    cell = mh.grid_cell_size([w * len(h)], (0, L, 0, L))
    P = P[np.lexsort(((P[:, 1] // cell), (P[:, 0] // cell)))]  # ids in cell order: cache-friendly, as _run_type does
    grid = mh.layered_grid((0, L, 0, L), 1, cell, 4 * n + 16)
    ids = grid.insert_many(mh.layered_points(P, 0, cell))
    g = grid.arrays()
    with np.errstate(divide="ignore"):
        logH = np.log(h)[None, :]
    invw = np.array([1.0 / w])
    nb = np.array([len(h)], dtype=np.int64)
    mut = np.zeros(4 * n + 16, dtype=np.int64)
    mut[:n] = ids
    F, fgeo = np.zeros((1, 1)), np.array([0.0, 0.0, 1.0, 1.0])
    return dict(L=L, w=w, h=h, grid=grid, g=g, logH=logH, invw=invw, nb=nb, mut=mut, F=F, fgeo=fgeo, qr=w * len(h), P=P)


def run_ours(S, T, mode, rng, repeats=5):
    """Best of ``repeats`` runs of T/repeats proposals (the machine is shared: the minimum is the cost)."""
    best = math.inf
    state = np.array([len(S["P"]), 0, 0, 0], dtype=np.int64)
    lba = math.log(S["L"] ** 2)
    for _ in range(repeats):
        m = max(1, T // repeats)
        pick, acc = rng.random(m), rng.random(m)
        prop = rng.random((m, 2)) * S["L"]
        t0 = time.perf_counter()
        work = mh.saturation_work(S["g"].pos.shape[0])
        mh.mh_run(
            S["g"], 0, S["logH"], S["invw"], S["nb"], S["F"], S["fgeo"], S["mut"], state, mode, lba, pick, acc, prop, np.zeros(4), math.inf, *work
        )
        best = min(best, (time.perf_counter() - t0) / m * 1e6)
    return best


def brute_log_ratio(X, q, w, logH, skip):
    d = np.sqrt(((X - q) ** 2).sum(axis=1))
    k = (d / w).astype(np.int64)
    ok = k < logH.shape[0]
    if skip >= 0:
        ok[skip] = False
    return float(logH[k[ok]].sum())


def run_brute(S, T, rng, repeats=3):
    return min(_run_brute(S, max(1, T // repeats), rng) for _ in range(repeats))


def _run_brute(S, T, rng):
    """The same birth-death pair proposals with the ratio summed over every element in NumPy."""
    X = S["P"].copy()
    logH = S["logH"][0]
    w = S["w"]
    pick, acc = rng.random(T), rng.random(T)
    prop = rng.random((T, 2)) * S["L"]
    t0 = time.perf_counter()
    for s in range(T):
        i = min(int(pick[s] * len(X)), len(X) - 1)
        lnew = brute_log_ratio(X, prop[s], w, logH, i)
        lold = brute_log_ratio(X, X[i], w, logH, i)
        if lold == -np.inf or (lnew != -np.inf and (lnew >= lold or acc[s] < math.exp(lnew - lold))):
            X[i] = prop[s]
    return (time.perf_counter() - t0) / T * 1e6


def check_same(S, rng, k=200) -> bool:
    """Numba log ratios equal the brute-force NumPy ones at k random points."""
    Q = rng.random((k, 2)) * S["L"]
    ours = mh.log_ratio_at(S["g"], S["logH"], S["invw"], S["nb"], S["F"], S["fgeo"], Q, np.full(k, -1, dtype=np.int64))
    X = S["g"].pos[S["mut"][: len(S["P"])], :2]
    ref = np.array([brute_log_ratio(X, q, S["w"], S["logH"][0], -1) for q in Q])
    fin = np.isfinite(ref)
    return bool(np.array_equal(np.isfinite(ours), fin) and np.allclose(ours[fin], ref[fin], rtol=1e-12, atol=1e-9))


_RMH_SCRIPT = r"""
suppressMessages(library(spatstat))
a <- commandArgs(trailingOnly=TRUE)
n <- as.integer(a[1]); w <- as.numeric(a[2]); p <- as.numeric(a[3]); T <- as.integer(a[4])
h <- scan(a[5], quiet=TRUE)
L <- sqrt(n); W <- square(L)
set.seed(0)
X0 <- runifpoint(n, W)
mod <- rmhmodel(cif="lookup", par=list(beta=1, h=h, r=(seq_along(h))*w), w=W)
for (k in c(T %/% 20, T)) {
  t <- system.time(X <- rmh(mod, start=list(x.start=X0), control=list(nrep=k, p=p, expand=1), verbose=FALSE))
  cat(k, t[["elapsed"]], "\n")
}
"""


def run_rmh(n: int, w: float, h: np.ndarray, T: int, p: float) -> float | None:
    """spatstat ``rmh`` microseconds per step on the lookup model, or None without R/spatstat."""
    import shutil
    import subprocess
    import tempfile

    if shutil.which("Rscript") is None:
        return None
    with tempfile.TemporaryDirectory() as d:
        script, table_file = Path(d) / "rmh.R", Path(d) / "h.txt"
        script.write_text(_RMH_SCRIPT)
        table_file.write_text(" ".join(f"{x:.17g}" for x in h))
        try:
            out = subprocess.run(
                ["Rscript", str(script), str(n), repr(w), repr(p), str(T), str(table_file)], capture_output=True, text=True, timeout=900, check=True
            ).stdout.split()
        except (subprocess.SubprocessError, OSError) as exc:
            print(f"# rmh skipped: {exc}", flush=True)
            return None
    (k1, t1), (k2, t2) = (out[0:2], out[2:4])
    return (float(t2) - float(t1)) / (float(k2) - float(k1)) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps (a smoke run)")
    ap.add_argument("--no-rmh", action="store_true", help="do not run spatstat's rmh even where R is installed")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    import numba

    print(f"# numba {numba.__version__}, numpy {np.__version__}; single thread", flush=True)
    warm = setup(1000, rng)
    run_ours(warm, 1000, mh.MODE_PAIR_GM, rng), run_ours(warm, 1000, mh.MODE_FREE_GM, rng)  # compile / load
    for n in (1_000, 10_000, 100_000):
        S = setup(n, rng)
        same = check_same(S, rng)
        T = 50_000 if args.quick else 400_000
        ours = run_ours(S, T, mh.MODE_PAIR_GM, rng)
        S2 = setup(n, np.random.default_rng(1))
        ours_free = run_ours(S2, T, mh.MODE_FREE_GM, rng)
        S3 = setup(n, np.random.default_rng(2))
        Tb = max(50, (2000 if not args.quick else 300) * 1000 // n)
        brute = run_brute(S3, Tb, rng)
        neigh = math.pi * S["qr"] ** 2
        line("mh_step_us", n=n, neighbours=round(neigh, 1), mode="pair", ours=ours, brute_numpy=brute, ratio=brute / ours, same=same)
        line("mh_step_us", n=n, neighbours=round(neigh, 1), mode="free", ours=ours_free, brute_numpy=brute / 2, ratio=brute / 2 / ours_free)
        if n <= 10_000 and not args.no_rmh:
            Tr = (20_000 if args.quick else 200_000) if n <= 1000 else (10_000 if args.quick else 100_000)
            for mode, p, mine in (("pair", 1.0, ours), ("free", 0.0, ours_free)):
                r = run_rmh(n, S["w"], S["h"], Tr, p)
                if r is not None:
                    line("rmh_step_us", n=n, mode=mode, spatstat_rmh=r, ours=mine, ratio=r / mine)


if __name__ == "__main__":
    main()
