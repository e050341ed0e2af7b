"""Benchmark of the whole feature extraction of the 60-frame drop splash (thesis 4.3.3).

Run: ``PYTHONPATH=src python bench/fluids_extraction.py``

``extract_s``: loading (LZMA NPZ), detection, segmentation of every frame, then aggregation, wall
clock, in a process pool of 2 workers (the target machine has 2 cores; target < 10 s) against the
same run in one process (baseline). Also reports per-frame time and the aggregation alone.
"""

from __future__ import annotations

import time
from pathlib import Path

from smartshapes.fluids.aggregation import aggregate
from smartshapes.fluids.extraction import extract_features

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "fluids"


def main() -> None:
    src = SHARED / "drop_splash"
    if not src.exists():
        print(f"extract_s skipped: {src} missing")
        return
    extract_features(src, workers=1, show_progress=False)  # warm the numba cache and the file cache
    t = time.perf_counter()
    fs = extract_features(src, workers=2, show_progress=False)
    t2 = time.perf_counter() - t
    t = time.perf_counter()
    extract_features(src, workers=1, show_progress=False)
    t1 = time.perf_counter() - t
    T = fs.n_frames
    print(
        f"extract_s sequence=drop_splash frames={T} workers=2 ours={t2:.2f} baseline_1_process={t1:.2f} ratio={t1 / t2:.2f} target=10 met={t2 < 10}"
    )
    print(f"extract_ms_per_frame sequence=drop_splash ours={t2 / T * 1e3:.0f} baseline_1_process={t1 / T * 1e3:.0f}")
    t = time.perf_counter()
    for _ in range(10):
        aggregate(fs.frame_features, fs.characteristic_length, epsilon=fs.epsilon)
    ta = (time.perf_counter() - t) / 10
    n = sum(len(f) for f in fs.frame_features)
    print(f"aggregate_ms sequence=drop_splash frame_features={n} space_time_features={len(fs.features)} ours={ta * 1e3:.1f}")


if __name__ == "__main__":
    main()
