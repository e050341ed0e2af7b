"""Benchmark of fluids detection (thesis 4.3.3.2-4.3.3.3) per frame, and of slider updates.

Run: ``PYTHONPATH=src python bench/fluids_detection.py [--quick]``

Workloads (targets of issue 6):

* ``detect_frame_ms``: curvature (Eq. 4.18) + beta = 10 diffusion steps (4.19) + threshold (4.20) +
  closure of order 3 + segmentation (4.21) with centroids, areas, volumes, on one frame already in
  memory. Frames: the largest drop_splash frame (35.6k vertices) and a 200 x 200 = 40k-vertex ocean.
  Target: < 100 ms. Baselines in the same run: the same steps with ``core.mesh``'s sparse
  operators built from scratch (scipy), and a straightforward per-vertex Python loop (curvature
  from each vertex's faces, diffusion over its neighbours) timed on the same frame.
* ``slider_update_ms``: a beta or gamma change on a frame whose operators are cached
  (:class:`FrameDetector`): diffusion, threshold, morphology and segmentation only. Target < 50 ms.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from smartshapes.core import mesh as M
from smartshapes.core import morphology as MO
from smartshapes.core.sequence import MeshSequence
from smartshapes.examples.liquid import tessendorf_ocean
from smartshapes.fluids.detection import DetectionParams, FrameDetector
from smartshapes.fluids.segmentation import segment

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "fluids"


def best(fn, repeat=5):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def ours(V, F, params):
    det = FrameDetector.from_arrays(V, F)
    R = det.detect(params)
    return segment(
        det.vertices,
        det.faces,
        R,
        frame=0,
        indptr=det.indptr,
        indices=det.indices,
        mesh_boundary=det.mesh_boundary,
        adjacency=det.adjacency,
        min_vertices=params.min_vertices,
    )


def sparse_baseline(V, F, params):
    """The same pipeline from core.mesh's scipy operators (what a straightforward vectorised port does)."""
    L = M.cotangent_laplacian(V, F)
    m = M.mass_matrix(V, F).diagonal()
    N = M.vertex_normals(V, F)
    inv = np.divide(1.0, m, out=np.zeros_like(m), where=m > 0)
    c = -np.einsum("ij,ij->i", N, (L @ V) * inv[:, None])
    A = M.vertex_adjacency(F, len(V))
    deg = np.asarray(A.sum(axis=1)).ravel()
    P = (A.astype(float).multiply(1.0 / np.maximum(deg, 1)[:, None])).tocsr()
    for _ in range(params.beta):
        c = P @ c
    R = MO.closure(A, c > params.gamma, 3)
    from scipy.sparse.csgraph import connected_components

    k, lab = connected_components(A[R][:, R], directed=False)
    return k


def python_loop_baseline(V, F, params):
    """Per-vertex Python loops: one-ring faces -> cotangent curvature, then neighbour averaging."""
    n = len(V)
    faces_of = [[] for _ in range(n)]
    for f, (a, b, c) in enumerate(F.tolist()):
        faces_of[a].append(f)
        faces_of[b].append(f)
        faces_of[c].append(f)
    Vl = V.tolist()
    Fl = F.tolist()
    curv = [0.0] * n
    nbrs = [set() for _ in range(n)]
    for v in range(n):
        lap = [0.0, 0.0, 0.0]
        nrm = [0.0, 0.0, 0.0]
        area = 0.0
        for f in faces_of[v]:
            tri = Fl[f]
            k = tri.index(v)
            i, j = tri[(k + 1) % 3], tri[(k + 2) % 3]
            nbrs[v].update((i, j))
            p, q, r = Vl[v], Vl[i], Vl[j]
            e1 = [q[d] - p[d] for d in range(3)]
            e2 = [r[d] - p[d] for d in range(3)]
            cr = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]]
            dbl = math.sqrt(sum(x * x for x in cr))
            if dbl == 0:
                continue
            for d in range(3):
                nrm[d] += cr[d]
            area += dbl / 6.0
            # cot of the angles at i and j (opposite the edges v-j and v-i)
            ui = [p[d] - q[d] for d in range(3)]
            wi = [r[d] - q[d] for d in range(3)]
            cot_i = sum(ui[d] * wi[d] for d in range(3)) / dbl
            uj = [p[d] - r[d] for d in range(3)]
            wj = [q[d] - r[d] for d in range(3)]
            cot_j = sum(uj[d] * wj[d] for d in range(3)) / dbl
            for d in range(3):
                lap[d] += 0.5 * cot_j * (q[d] - p[d]) + 0.5 * cot_i * (r[d] - p[d])
        ln = math.sqrt(sum(x * x for x in nrm)) or 1.0
        curv[v] = -sum(nrm[d] / ln * lap[d] for d in range(3)) / area if area > 0 else 0.0
    for _ in range(params.beta):
        curv = [sum(curv[u] for u in nbrs[v]) / len(nbrs[v]) if nbrs[v] else curv[v] for v in range(n)]
    return sum(1 for c in curv if c > params.gamma)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repeats, skip the Python-loop baseline")
    args = ap.parse_args()
    params = DetectionParams()
    frames = []
    if SHARED.exists():
        seq = MeshSequence(SHARED / "drop_splash")
        nv, _ = seq.counts()
        t = int(np.argmax(nv))
        fr = seq[t]
        frames.append((f"splash_frame{t}", fr.vertices, fr.faces))
    oc = tessendorf_ocean(frames=1, resolution=200)
    frames.append(("ocean200x200", *oc.frames[0]))
    rep = 3 if args.quick else 7
    for name, V, F in frames:
        ours(V, F, params)  # compile / warm the caches
        t_ours = best(lambda: ours(V, F, params), rep)
        t_sparse = best(lambda: sparse_baseline(V, F, params), 3)
        print(
            f"detect_frame_ms frame={name} vertices={len(V)} ours={t_ours * 1e3:.1f} baseline_scipy={t_sparse * 1e3:.1f} "
            f"ratio={t_sparse / t_ours:.1f} target=100 met={t_ours < 0.1}"
        )
        if not args.quick:
            t_py = best(lambda: python_loop_baseline(V, F, params), 1)
            print(
                f"detect_frame_ms frame={name} vertices={len(V)} ours={t_ours * 1e3:.1f} baseline_python_loop={t_py * 1e3:.0f} "
                f"ratio={t_py / t_ours:.0f}"
            )
        det = FrameDetector.from_arrays(V, F)
        det.detect(params)
        betas = iter(range(1, 10000))

        def slider_beta():
            p = params.with_(beta=next(betas) % 30 + 1)
            R = det.detect(p)
            segment(
                det.vertices,
                det.faces,
                R,
                frame=0,
                indptr=det.indptr,
                indices=det.indices,
                mesh_boundary=det.mesh_boundary,
                adjacency=det.adjacency,
                min_vertices=p.min_vertices,
            )

        gammas = iter(np.linspace(4, 12, 10000))

        def slider_gamma():
            p = params.with_(gamma=float(next(gammas)))
            R = det.detect(p)
            segment(
                det.vertices,
                det.faces,
                R,
                frame=0,
                indptr=det.indptr,
                indices=det.indices,
                mesh_boundary=det.mesh_boundary,
                adjacency=det.adjacency,
                min_vertices=p.min_vertices,
            )

        tb, tg = best(slider_beta, rep), best(slider_gamma, rep)
        print(
            f"slider_update_ms frame={name} vertices={len(V)} slider=beta ours={tb * 1e3:.1f} baseline_recompute={t_sparse * 1e3:.1f} "
            f"ratio={t_sparse / tb:.1f} target=50 met={tb < 0.05}"
        )
        print(
            f"slider_update_ms frame={name} vertices={len(V)} slider=gamma ours={tg * 1e3:.1f} baseline_recompute={t_sparse * 1e3:.1f} "
            f"ratio={t_sparse / tg:.1f} target=50 met={tg < 0.05}"
        )


if __name__ == "__main__":
    main()
