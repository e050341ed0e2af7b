"""Benchmark: the two readings of the aggregation threshold on the shared sequences (thesis 4.3.3.4).

Run: ``PYTHONPATH=src python bench/fluids_aggregation.py [--sequences drop_splash dam_break]``

The thesis discards edges costing more than ``ε = 0.3 × l``; its cost (Eq. 4.22) is
dimensionless, so "0.3 × l" is either a typo for a number or a literal product. ``ours``: the
default ``ε = 0.01`` (a jump of ~13 % of the diagonal at equal area); ``thesis``: ``ε = 0.3 l``
(0.48 on the drop splash). Both aggregate the *same* frame features (default detection), so only
the threshold differs. Figures per reading: features, features of >= 5 frames, the longest,
links (consecutive frame features of one feature), links jumping more than 5 % of ``l`` between
two frames, the largest jump (in ``l``), and links joining a closed frame feature to an open one.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from smartshapes.fluids import extract_features
from smartshapes.fluids.aggregation import DEFAULT_EPSILON, THESIS_EPSILON_FACTOR

SHARED = "/work/shared/data/fluids"


def figures(fs) -> dict:
    l = fs.characteristic_length
    lengths = np.array([len(f) for f in fs.features])
    jumps, mixed = [], 0
    for f in fs.features:
        m = fs.members(f.id)
        for a, b in zip(m[:-1], m[1:]):
            jumps.append(np.linalg.norm(np.asarray(b.centroid) - np.asarray(a.centroid)) / l)
            mixed += a.closed != b.closed
    jumps = np.array(jumps) if jumps else np.zeros(1)
    return {
        "epsilon": fs.epsilon,
        "features": len(fs.features),
        "long": int((lengths >= 5).sum()),
        "longest": int(lengths.max()),
        "links": int(len(jumps)),
        "jumps>5%l": int((jumps > 0.05).sum()),
        "max_jump_l": float(jumps.max()),
        "closed_open": mixed,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequences", nargs="+", default=["drop_splash", "dam_break"])
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    for name in args.sequences:
        t0 = time.perf_counter()
        ours = extract_features(f"{SHARED}/{name}", epsilon=DEFAULT_EPSILON, workers=args.workers, show_progress=False)
        t1 = time.perf_counter()
        thesis = ours.reaggregate(epsilon=THESIS_EPSILON_FACTOR * ours.characteristic_length)
        t2 = time.perf_counter()
        frame_features = sum(len(x) for x in ours.frame_features)
        for label, fs in (("ours", ours), ("thesis", thesis)):
            f = figures(fs)
            print(
                f"aggregation seq={name} frames={fs.n_frames} frame_features={frame_features} reading={label} "
                + " ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in f.items())
            )
        print(f"aggregation_time seq={name} extraction_s={t1 - t0:.2f} reaggregate_ms={1e3 * (t2 - t1):.1f}")


if __name__ == "__main__":
    main()
