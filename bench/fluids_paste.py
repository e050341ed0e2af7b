"""Benchmark of one paste per frame (thesis 4.3.4.2) and of copy (4.3.4.1).

Run: ``PYTHONPATH=src python bench/fluids_paste.py`` (``--help`` for the options)

``paste_frame_ms``: inserting one texture frame of the splash's crown (Eq. 4.24 nearest vertex, Π
grown in the footprint box, harmonic Π', texture projection, rot(norm0, norm(Π')), displacement)
into one target frame already in memory, adjacency included. Targets: a 128 x 128 ocean and a
35k-vertex drop_splash frame; target < 50 ms. Baseline in the same run: the same steps with the
per-vertex work (texture lookup, rotation, displacement) as a straightforward Python loop.
``paste_frame_refined_ms``: the same paste with ``refine=True`` (Π refined to the texel size
first, :mod:`smartshapes.fluids.refine`), with the peak pasted displacement over the source's
(``peak_ratio``, 1 = the crown's highest texel is kept) with and without refinement;
``paste_frame_refined_worst_ms``: the slowest refined paste over every texture frame of the
crown at scale 1.3 into the ocean (the test's second paste). ``paste_sequence_s``: pasting the
crown twice into a 60-frame ocean, I/O excluded, without and with refinement.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from smartshapes.core.mesh import vertex_normals
from smartshapes.core.sequence import MeshSequence
from smartshapes.examples.liquid import tessendorf_ocean
from smartshapes.fluids.extraction import extract_features
from smartshapes.fluids.insertion import TargetFrame, insert_frame
from smartshapes.fluids.patch import grow_part, part_border, smooth_part
from smartshapes.fluids.tools import SpaceTimeTransform, copy_feature, paste_frames, placement_for


def shared_fluids() -> Path:
    env = os.environ.get("SMARTSHAPES_SHARED")
    root = Path(env) if env else Path(__file__).resolve().parents[2] / "shared"
    return (root.parent if root.name == "data" else root) / "data" / "fluids"


def python_loop_insert(V, F, rep, k, pl):
    """The same insertion with the per-vertex part written as a plain Python loop."""
    ip_ix = TargetFrame.from_arrays(V, F)
    f = rep.frames[k]
    c = f.centre + rep.offsets[k]
    p = pl.to_world(np.array([c[0], c[1], f.base]))
    n0 = int(np.argmin(np.einsum("ij,ij->i", V - p, V - p)))
    half = pl.scale * f.half_size
    inside = grow_part(V, ip_ix.indptr, ip_ix.indices, n0, p, pl.rotation.T, np.array([half, half, pl.scale * max(f.half_size, f.height)]))
    ids = np.flatnonzero(inside)
    fixed = part_border(ip_ix.indptr, ip_ix.indices, inside, ip_ix.mesh_boundary)
    Pp = smooth_part(V, ip_ix.indptr, ip_ix.indices, ids, fixed, solver="relax", iterations=20)
    Vp = V.copy()
    Vp[ids] = Pp
    nrm = vertex_normals(Vp, F[inside[F].any(axis=1)])[ids]
    out = V.copy()
    R = pl.rotation
    lo = f.lo
    step = f.step
    Rn = f.size
    for a, v in enumerate(ids.tolist()):
        if fixed[v]:
            continue
        q = (Pp[a] - pl.position) @ R / pl.scale + pl.anchor
        x = (q[0] - lo[0]) / step - 0.5
        y = (q[1] - lo[1]) / step - 0.5
        j0, i0 = int(np.floor(x)), int(np.floor(y))
        fx, fy = x - j0, y - i0
        d = np.zeros(3)
        nn = np.zeros(3)
        for di, wy in ((0, 1 - fy), (1, fy)):
            for dj, wx in ((0, 1 - fx), (1, fx)):
                i, j = i0 + di, j0 + dj
                if 0 <= i < Rn and 0 <= j < Rn:
                    d += wx * wy * f.disp[i, j]
                    nn += wx * wy * f.normal[i, j]
        dw, nw = R @ d, R @ nn
        a_, b_ = nw / (np.linalg.norm(nw) or 1), nrm[a] / (np.linalg.norm(nrm[a]) or 1)
        axis = np.cross(a_, b_)
        s, cth = np.linalg.norm(axis), float(a_ @ b_)
        if s > 1e-12:
            axis /= s
            K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            dw = (np.eye(3) + s * K + (1 - cth) * K @ K) @ dw
        out[v] += pl.scale * dw
    return out


def best(fn, repeat=7):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def peak_ratio(res, rep, k, scale) -> float:
    """Largest pasted displacement over the source's largest texel (1 = the peak is kept)."""
    return float(np.linalg.norm(res.displacement, axis=1).max() / (scale * rep.frames[k].max_displacement()))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="Figures: one line each, see the module docstring.")
    ap.add_argument("--repeat", type=int, default=7, help="timing repeats, the best is kept (default 7)")
    ap.add_argument("--no-sequence", action="store_true", help="skip the 60-frame sequence timings")
    args = ap.parse_args(argv)
    src = shared_fluids() / "drop_splash"
    if not src.exists():
        print(f"paste skipped: {src} missing (set SMARTSHAPES_SHARED)")
        return
    fs = extract_features(src, workers=2, show_progress=False)
    c = [
        ff
        for ff in fs.frame_features[16]
        if not ff.closed and ff.n_vertices > 300 and ff.centroid[1] > 0.07 and np.hypot(ff.centroid[0], ff.centroid[2]) < 0.1
    ][0]
    fid = fs.feature_of(16, c.index)
    t = time.perf_counter()
    rep = copy_feature(src, fs, fid)
    tc = time.perf_counter() - t
    print(f"copy_s feature=crown frames={len(rep)} ours={tc:.2f} per_frame_ms={tc / len(rep) * 1e3:.0f}")
    k = max(range(len(rep)), key=lambda i: rep.frames[i].size if rep.frames[i].kind == "texture" else 0)
    ocean = tessendorf_ocean(frames=60, resolution=128)
    splash = MeshSequence(src)[40]
    targets = [("ocean128x128", *ocean.frames[10]), ("splash_frame40", splash.vertices, splash.faces)]
    for name, V, F in targets:
        tf = TargetFrame.from_arrays(V, F)
        at = (0.5, 0.0, 0.3) if name.startswith("ocean") else (0.2, 0.05, 0.2)
        pl = placement_for(rep, SpaceTimeTransform(at), tf)
        res = insert_frame(tf, rep, k, pl)
        res_r = insert_frame(tf, rep, k, pl, refine=True)

        def ours(refine=False):
            t2 = TargetFrame.from_arrays(V, F)
            insert_frame(t2, rep, k, pl, refine=refine)

        t_ours = best(ours, args.repeat)
        t_ref = best(lambda: ours(True), args.repeat)
        t_py = best(lambda: python_loop_insert(V, F, rep, k, pl), 2)
        ref = python_loop_insert(V, F, rep, k, pl)
        err = float(np.abs(ref - res.vertices).max())
        print(
            f"paste_frame_ms target={name} vertices={len(V)} moved={len(res.moved)} texture={rep.frames[k].size} ours={t_ours * 1e3:.1f} "
            f"baseline_python_loop={t_py * 1e3:.1f} ratio={t_py / t_ours:.1f} max_diff={err:.1e} target=50 met={t_ours < 0.05}"
        )
        print(
            f"paste_frame_refined_ms target={name} moved={len(res_r.moved)} added={res_r.added} "
            f"levels={res_r.refinement.levels if res_r.refinement else 0} ours={t_ref * 1e3:.1f} unrefined={t_ours * 1e3:.1f} "
            f"peak_ratio_refined={peak_ratio(res_r, rep, k, 1.0):.3f} peak_ratio_unrefined={peak_ratio(res, rep, k, 1.0):.3f} "
            f"target=50 met={t_ref < 0.05}"
        )
    V, F = ocean.frames[10]
    tf = TargetFrame.from_arrays(V, F)
    pl = placement_for(rep, SpaceTimeTransform((0.9, 0.0, 0.7), rotation=(0, 45, 0), scale=1.3), tf)
    worst, wk, wres = 0.0, -1, None
    for kk in (i for i in range(len(rep)) if rep.frames[i].kind == "texture"):
        tk = best(lambda: insert_frame(TargetFrame.from_arrays(V, F), rep, kk, pl, refine=True), max(2, args.repeat // 2))
        if tk > worst:
            worst, wk, wres = tk, kk, insert_frame(tf, rep, kk, pl, refine=True)
    print(
        f"paste_frame_refined_worst_ms target=ocean128x128 scale=1.3 frame={wk} added={wres.added} ours={worst * 1e3:.1f} "
        f"target=50 met={worst < 0.05}"
    )
    if args.no_sequence:
        return
    from smartshapes.fluids.store import FrameStore

    seq = FrameStore(ocean.frames, name="ocean")  # in memory: time the pasting, not the file decompression
    pastes = [
        (rep, SpaceTimeTransform((-0.8, 0.0, -0.6), start_frame=2, time_scale=2.0, fade_out=8)),
        (rep, SpaceTimeTransform((0.9, 0.0, 0.7), rotation=(0, 45, 0), scale=1.3, start_frame=15, fade_in=4)),
    ]
    times = {}
    for refine in (False, True):
        t = time.perf_counter()
        n = sum(1 for _ in paste_frames(seq, pastes, refine=refine))
        times[refine] = time.perf_counter() - t
    print(
        f"paste_sequence_s target=ocean128x128 frames={n} pastes=2 ours={times[False]:.2f} per_frame_ms={times[False] / n * 1e3:.1f} "
        f"refined={times[True]:.2f} refined_per_frame_ms={times[True] / n * 1e3:.1f}"
    )


if __name__ == "__main__":
    main()
