"""Benchmark of fluids feature extraction of a long sequence on Dask (issue 8; thesis 4.3.3).

Run: ``PYTHONPATH=src python bench/distributed_fluids.py [--frames 1000] [--keep DIR]``

The sequence: the shared 60-frame drop splash repeated to ``--frames`` frames, every frame's
vertices perturbed by Gaussian noise of 0.1 mm (edges are ~9 mm), written as uncompressed NPZ
frames to a temporary folder (about 1.1 MB a frame). Timed, on the same folder, in this process:

* ``local_1_process``: :func:`extract_features` with ``workers=1`` (the baseline);
* ``local_pool_2``: the same with its process pool of 2 workers;
* ``dask_1`` / ``dask_2``: :func:`extract_features` with ``executor=`` a DaskExecutor on a
  LocalCluster of 1 and 2 worker processes (started and warmed up before the clock starts), frames read from storage by
  the workers, with the default batching (about 16 tasks per worker) and with one frame per task;

and ``speedup = dask_1 / dask_2`` (bounded by 2 on this 2-core machine, where the scheduler and
the client share the cores with the workers), the scheduler overhead per frame
``(dask_1 - local_1_process) / frames``, and the round trip of an empty task. Every run's
features are checked equal (FEATURES.json text and vertex ids) to the baseline's: ``same=True``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from smartshapes.core.sequence import MeshSequence  # noqa: E402
from smartshapes.distributed import DaskExecutor, dask_client, run_tasks  # noqa: E402
from smartshapes.fluids import extract_features  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "fluids" / "drop_splash"


def make_sequence(folder: Path, frames: int, seed: int = 0) -> Path:
    """``frames`` frames: the splash repeated, each frame jittered by N(0, 0.1 mm)."""
    src = MeshSequence(SHARED, cache_size=0)
    base = [(np.asarray(f.vertices, dtype=np.float32), np.asarray(f.faces, dtype=np.int32)) for f in src]
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    for t in range(frames):
        V, F = base[t % len(base)]
        np.savez(folder / f"frame_{t:05d}.npz", vertices=(V + rng.normal(0.0, 1e-4, V.shape)).astype(np.float32), faces=F)
    return folder


def same(a, b) -> bool:
    if json.dumps(a.to_dict()) != json.dumps(b.to_dict()):
        return False
    return all(np.array_equal(x.vertex_ids, y.vertex_ids) for fa, fb in zip(a.frame_features, b.frame_features) for x, y in zip(fa, fb))


def _noop(i):
    return i


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--keep", type=Path, default=None, help="write the sequence here and keep it")
    args = ap.parse_args()
    if not SHARED.exists():
        print(f"dask_fluids skipped: {SHARED} missing")
        return
    tmp = Path(tempfile.mkdtemp(prefix="smartshapes-bench-")) if args.keep is None else args.keep
    try:
        t = time.perf_counter()
        seq = make_sequence(tmp / "seq" if args.keep is None else tmp, args.frames)
        T = args.frames
        print(f"dask_fluids_sequence frames={T} vertices_per_frame~31.8k written_s={time.perf_counter() - t:.1f} folder={seq}", flush=True)
        extract_features(MeshSequence(SHARED)[:2], workers=1, show_progress=False)  # numba caches warm in this process
        t = time.perf_counter()
        base = extract_features(seq, workers=1, show_progress=False)
        t_local = time.perf_counter() - t
        print(f"dask_fluids_local_1_process frames={T} seconds={t_local:.2f} ms_per_frame={t_local / T * 1e3:.1f}", flush=True)
        t = time.perf_counter()
        pool = extract_features(seq, workers=2, show_progress=False)
        t_pool = time.perf_counter() - t
        print(f"dask_fluids_local_pool_2 frames={T} seconds={t_pool:.2f} same={same(pool, base)}", flush=True)
        times = {}
        for n in (1, 2):
            t = time.perf_counter()
            with dask_client("local", n, memory_limit="3GiB") as client, DaskExecutor(client) as ex:
                t_start = time.perf_counter() - t
                extract_features(MeshSequence(seq)[: 2 * n], executor=ex, show_progress=False)  # warm every worker
                t = time.perf_counter()
                fs = extract_features(seq, executor=ex, show_progress=False)
                times[n] = time.perf_counter() - t
                t = time.perf_counter()
                fs1 = extract_features(seq, executor=ex, frames_per_task=1, show_progress=False)
                times[(n, 1)] = time.perf_counter() - t
                t = time.perf_counter()
                for _ in run_tasks(client, _noop, [(i,) for i in range(T)], show_progress=False):
                    pass
                t_noop = time.perf_counter() - t
            print(
                f"dask_fluids_dask_{n} frames={T} workers={n} seconds={times[n]:.2f} ms_per_frame={times[n] / T * 1e3:.1f} "
                f"one_frame_per_task_s={times[(n, 1)]:.2f} cluster_start_s={t_start:.1f} empty_task_ms={t_noop / T * 1e3:.2f} "
                f"same={same(fs, base) and same(fs1, base)}",
                flush=True,
            )
        print(f"dask_fluids_speedup frames={T} ours_dask_2={times[2]:.2f} baseline_dask_1={times[1]:.2f} ratio={times[1] / times[2]:.2f} bound=2")
        print(
            f"dask_fluids_vs_local frames={T} ours_dask_2={times[2]:.2f} baseline_local_1_process={t_local:.2f} ratio={t_local / times[2]:.2f} "
            f"local_pool_2={t_pool:.2f}"
        )
        print(
            f"dask_fluids_overhead_ms_per_frame frames={T} ours={(times[1] - t_local) / T * 1e3:.2f} "
            f"one_frame_per_task={(times[(1, 1)] - t_local) / T * 1e3:.2f} (dask_1 - local_1_process, per frame; "
            f"detection itself {t_local / T * 1e3:.1f} ms)"
        )
    finally:
        if args.keep is None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
