"""All matching cuts with q = 2 between two ~100-part assemblies (target: under 1 s), against brute force.

ours      ``smartshapes.parts.matching_cuts(g1, g2, q=2, max_length=L)`` (default ``join`` method:
          the cut-aware depth-first search of Algorithm 1 on each dual graph, joined on type
          sequences); best of 3 runs after one warm-up (numba compiled and cached).
lockstep  the same search run as Algorithm 1 in lockstep on both dual graphs (``method="dfs"``),
          only where it finishes in reasonable time (q <= 1 here).
baseline  brute force: every typed cycle of both dual graphs with dummy edges (networkx
          ``simple_cycles(length_bound=L)``), every equal-length pair compared under all
          alignments, then the same cut tests; stopped at a deadline (reported as timeout).

Run: ``PYTHONPATH=src python bench/parts_matching.py [--deadline 60]``. Each line:
``parts_matching pair=... parts=n1,n2 q=2 L=8 cuts=K ours=S baseline=S|timeout(D) ratio=R``.
"""

from __future__ import annotations

import argparse
import time


def _best(fn, repeat: int = 3) -> tuple[float, object]:
    out = fn()  # warm-up
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def _brute(g1, g2, q: int, L: int, deadline: float) -> tuple[str, float | None, int]:
    """Brute-force cut count (typed cycles of both duals, matched, then the same cut rules) or a timeout."""
    from smartshapes.parts.matching import brute_force_matching_cuts

    t0 = time.perf_counter()
    try:
        keys = brute_force_matching_cuts(g1, g2, q=q, max_length=L, deadline=t0 + deadline)
    except TimeoutError:
        return f"timeout({deadline:.0f}s)", None, -1
    dt = time.perf_counter() - t0
    return f"{dt:.3f}", dt, len(keys)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--deadline", type=float, default=60.0, help="seconds before the brute force is stopped (default 60)")
    ap.add_argument("--quick", action="store_true", help="only L=6 and two pairs")
    args = ap.parse_args()

    from smartshapes.examples.assemblies import ball_track, castle, playground, racetrack
    from smartshapes.parts.matching import matching_cuts

    pairs = [
        ("castle_13", castle(0, 13).graph, castle(1, 13).graph),
        ("ball_track_48", ball_track(0, 48).graph, ball_track(1, 48).graph),
        ("playground_20", playground(0, 20).graph, playground(1, 20).graph),
        ("racetrack_50", racetrack(0, 50).graph, racetrack(1, 50).graph),
    ]
    try:
        from smartshapes.parts.assembly import load_assembly

        root = __import__("pathlib").Path(__file__).resolve().parents[2] / "shared" / "data" / "ldraw" / "models"
        truck = load_assembly(root / "10156-1 - LEGO Truck.mpd", skip_types=["Minifig"]).graph
        pairs.append(("ldraw_truck_in_object", truck, None))
    except Exception as exc:  # the shared data may be absent
        print(f"# LDraw truck skipped: {exc}")
    if args.quick:
        pairs = pairs[:2]
    for L in (6,) if args.quick else (6, 8):
        for name, g1, g2 in pairs:
            ours, s = _best(lambda: matching_cuts(g1, g2, q=2, max_length=L))
            n = f"{g1.n},{(g2 or g1).n}"
            base, bt, bk = _brute(g1, g2, 2, L, args.deadline)
            ratio = f"{bt / ours:.0f}" if bt else (f">{args.deadline / ours:.0f}" if base.startswith("timeout") else "-")
            same = "" if bk < 0 else f" brute_cuts={bk}" + (" (same)" if bk == len(s.cuts) else " (DIFFERENT)")
            met = "met" if ours < 1.0 else "NOT met"
            print(
                f"parts_matching pair={name} parts={n} q=2 L={L} cuts={len(s.cuts)}{same} ours={ours:.3f} baseline={base} ratio={ratio} target<1s:{met}",
                flush=True,
            )
    # the lockstep Algorithm 1 where it is practical (q = 1)
    for name, g1, g2 in pairs[:2]:
        t_join, s = _best(lambda: matching_cuts(g1, g2, q=1, max_length=6), repeat=1)
        t_dfs, s2 = _best(lambda: matching_cuts(g1, g2, q=1, max_length=6, method="dfs"), repeat=1)
        assert {c.key() for c in s.cuts} == {c.key() for c in s2.cuts}
        print(
            f"parts_matching_lockstep pair={name} q=1 L=6 cuts={len(s.cuts)} ours={t_join:.3f} baseline={t_dfs:.3f} ratio={t_dfs / t_join:.0f} (baseline: Algorithm 1 in lockstep, same cuts)",
            flush=True,
        )


if __name__ == "__main__":
    main()
