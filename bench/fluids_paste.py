"""Benchmark of one paste per frame (thesis 4.3.4.2) and of copy (4.3.4.1).

Run: ``PYTHONPATH=src python bench/fluids_paste.py``

``paste_frame_ms``: inserting one texture frame of the splash's crown (Eq. 4.24 nearest vertex, Π
grown in the footprint box, harmonic Π', texture projection, rot(norm0, norm(Π')), displacement)
into one target frame already in memory, adjacency included. Targets: a 128 x 128 ocean and a
35k-vertex drop_splash frame; target < 50 ms. Baseline in the same run: the same steps with the
per-vertex work (texture lookup, rotation, displacement) as a straightforward Python loop.
``paste_sequence_s``: pasting the crown twice into a 60-frame ocean, I/O excluded.
"""

from __future__ import annotations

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

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "fluids"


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


def main() -> None:
    src = SHARED / "drop_splash"
    if not src.exists():
        print(f"paste skipped: {src} missing")
        return
    fs = extract_features(src, workers=2, show_progress=False)
    c = [ff for ff in fs.frame_features[16] if not ff.closed and ff.n_vertices > 300 and ff.centroid[1] > 0.07
         and np.hypot(ff.centroid[0], ff.centroid[2]) < 0.1][0]
    fid = fs.feature_of(16, c.index)
    t = time.perf_counter()
    rep = copy_feature(src, fs, fid)
    tc = time.perf_counter() - t
    print(f"copy_s feature=crown frames={len(rep)} ours={tc:.2f} per_frame_ms={tc / len(rep) * 1e3:.0f}")
    k = max(range(len(rep)), key=lambda i: rep.frames[i].size if rep.frames[i].kind == "texture" else 0)
    ocean = tessendorf_ocean(frames=60, resolution=128)
    splash = MeshSequence(src)[40]
    targets = [("ocean128x128", *ocean.frames[10]), (f"splash_frame40", splash.vertices, splash.faces)]
    for name, V, F in targets:
        tf = TargetFrame.from_arrays(V, F)
        at = (0.5, 0.0, 0.3) if name.startswith("ocean") else (0.2, 0.05, 0.2)
        pl = placement_for(rep, SpaceTimeTransform(at), tf)
        res = insert_frame(tf, rep, k, pl)

        def ours():
            t2 = TargetFrame.from_arrays(V, F)
            insert_frame(t2, rep, k, pl)

        t_ours = best(ours)
        t_py = best(lambda: python_loop_insert(V, F, rep, k, pl), 2)
        ref = python_loop_insert(V, F, rep, k, pl)
        err = float(np.abs(ref - res.vertices).max())
        print(f"paste_frame_ms target={name} vertices={len(V)} moved={len(res.moved)} texture={rep.frames[k].size} ours={t_ours * 1e3:.1f} "
              f"baseline_python_loop={t_py * 1e3:.1f} ratio={t_py / t_ours:.1f} max_diff={err:.1e} target=50 met={t_ours < 0.05}")
    from smartshapes.fluids.store import FrameStore

    seq = FrameStore(ocean.frames, name="ocean")  # in memory: time the pasting, not the file decompression
    pastes = [(rep, SpaceTimeTransform((-0.8, 0.0, -0.6), start_frame=2, time_scale=2.0, fade_out=8)),
              (rep, SpaceTimeTransform((0.9, 0.0, 0.7), rotation=(0, 45, 0), scale=1.3, start_frame=15, fade_in=4))]
    t = time.perf_counter()
    n = sum(1 for _ in paste_frames(seq, pastes))
    tp = time.perf_counter() - t
    print(f"paste_sequence_s target=ocean128x128 frames={n} pastes=2 ours={tp:.2f} per_frame_ms={tp / n * 1e3:.1f}")


if __name__ == "__main__":
    main()
