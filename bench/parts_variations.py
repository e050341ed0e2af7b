"""How many distinct valid variations each mode produces, on the LDraw vehicles and the procedural assemblies.

Not a speed race: for each input pair and mode it runs ``smartshapes.parts.vary`` (count 30 by
default, 3 rounds, seed 0) and prints one line per run; it also writes a gallery PNG per input
(the inputs, then up to 8 results per mode) into ``--out``. The ``baseline`` column is the number
of swaps the run tried: the variations are what survives the rules, the validators and the
duplicate removal.

Run: ``PYTHONPATH=src python bench/parts_variations.py [--count 30] [--out test-artifacts/parts]``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=30)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "test-artifacts" / "parts")
    args = ap.parse_args()

    from smartshapes.examples.assemblies import ball_track, castle, playground, racetrack
    from smartshapes.parts.assembly import load_assembly
    from smartshapes.parts.render import render_gallery, save_png
    from smartshapes.parts.shape_graph import check
    from smartshapes.parts.variation import vary

    inputs = {}
    models = Path(__file__).resolve().parents[2] / "shared" / "data" / "ldraw" / "models"
    if (models / "tractor.mpd").is_file():
        inputs["ldraw_tractors"] = (
            load_assembly(models / "tractor.mpd"),
            load_assembly(models / "4096 - Micro Wheels - EB Tractor and Trailer.mpd"),
            1,
            ("connected",),
        )
        inputs["ldraw_truck"] = (load_assembly(models / "10156-1 - LEGO Truck.mpd", skip_types=["Minifig"]), None, 2, ("connected",))
    inputs.update(
        {
            "ball_track": (ball_track(0), ball_track(1), 1, ("connected", "entry-exit")),
            "racetrack": (racetrack(0), racetrack(1), 2, ("connected",)),
            "castle": (castle(0), castle(1), 1, ("connected", "no-collision")),
            "playground": (playground(0), playground(1), 2, ("connected",)),
        }
    )
    args.out.mkdir(parents=True, exist_ok=True)
    for name, (a, b, q, vals) in inputs.items():
        gallery = [(a, f"{name} A ({a.n} parts)")] + ([(b, f"{name} B ({b.n} parts)")] if b is not None else [])
        for mode in ("cross", "in", "structural"):
            if b is None and mode == "cross":
                continue
            t = time.perf_counter()
            rep = vary(
                a,
                None if mode == "in" else b,
                mode=mode,
                count=args.count,
                q=q,
                max_length=8,
                rounds=3,
                validators=vals,
                max_cuts_per_pair=150,
                time_budget=120,
            )
            dt = time.perf_counter() - t
            assert all(not check(v.assembly.graph, rep.rules) for v in rep.variations)
            c = rep.counts
            print(
                f"parts_variations input={name} mode={mode} q={q} ours={len(rep.variations)} baseline={c['tried']} duplicates={c['duplicates']} "
                f"rejected={c['invalid'] + c['too_distorted']} seconds={dt:.1f}",
                flush=True,
            )
            gallery += [(v.assembly, f"{mode} {v.assembly.name} d={v.distortion:.2f}") for v in rep.variations[:8]]
        save_png(render_gallery(gallery, columns=5, cell=220), args.out / f"{name}_variations.png")
    print(f"# galleries in {args.out}")


if __name__ == "__main__":
    main()
