"""``smartshapes demo`` section ``parts``: ball tracks and castles varied in each mode (thesis 3.2.4).

For two procedural ball tracks and two castles (:mod:`smartshapes.examples.assemblies`, seeds
``seed`` and ``seed + 1``): one cross-object swap shown with its boundary frames, then
:func:`smartshapes.parts.vary` in the three modes (cross, in-object, structural), each result
checked against the rules learned from the inputs and the global validators. Writes a PNG
gallery per kind, a GLB + graph JSON pair per variation, and ``parts_report.json`` with the
counts. Everything is a function of the seed (no time budget), so ``demo.json`` is reproducible.
"""

from __future__ import annotations

import json
from pathlib import Path

from smartshapes.demo import DemoItem, register_section

__all__: list[str] = []

_VALIDATORS = {"ball_track": ("connected", "entry-exit"), "castle": ("connected", "no-collision")}
_MAX_DISTORTION = 0.6  # swaps that stretch parts more (or leave them far from their frames) are rejected


def _section(out_dir: Path, seed: int) -> list[DemoItem]:
    from smartshapes.core.io import write_bytes_atomic
    from smartshapes.examples.assemblies import ball_track, castle
    from smartshapes.parts.assembly import save_assembly
    from smartshapes.parts.matching import matching_cuts
    from smartshapes.parts.render import render_assembly, render_gallery, save_png
    from smartshapes.parts.shape_graph import check
    from smartshapes.parts.substitute import swap
    from smartshapes.parts.variation import vary

    items: list[DemoItem] = []
    report: dict = {"seed": seed, "kinds": {}}
    for kind, make, size in (("ball_track", ball_track, 8), ("castle", castle, 4)):
        a, b = make(seed, size), make(seed + 1, size)
        a.graph.name, b.graph.name = f"{kind}_A", f"{kind}_B"
        # one swap, with its boundary frames
        search = matching_cuts(a.graph, b.graph, q=1, max_length=8)
        # show a substantial swap that fits well: the lowest distortion among cuts moving 4+ parts
        best = None
        for c in search.cuts[:300]:
            if len(c.s1) + len(c.s2) < 4 or len(c.s1) > a.n // 2:
                continue
            r, _ = swap(a, b, c)
            if best is None or r.distortion["score"] < best[1].distortion["score"]:
                best = (c, r)
        cut, ra = best if best is not None else (search.cuts[0], swap(a, b, search.cuts[0])[0])
        png = save_png(
            render_assembly(
                ra.assembly,
                size=520,
                highlight=ra.inserted,
                frames=ra.frames_host,
                title=f"{kind}: A with S2 of B inserted (coloured), host boundary frames",
            ),
            out_dir / f"{kind}_swap.png",
        )
        e = ra.errors["mapped"]
        items.append(
            DemoItem(
                f"{kind}: one cross-object swap",
                png,
                f"{len(search.cuts)} matching cuts between A ({a.n} parts) and B ({b.n}) with q = 1. This cut crosses {cut.length} connections; "
                f"S1 has {len(cut.s1)} parts, S2 {len(cut.s2)}. The inserted parts' frames land within {e['origin_max']:.2g} m of the host's; distortion {ra.distortion['score']:.3f}.",
                {
                    "cuts": len(search.cuts),
                    "cut_length": cut.length,
                    "s1_parts": len(cut.s1),
                    "s2_parts": len(cut.s2),
                    "frame_landing_m": e["origin_max"],
                    "distortion": ra.distortion["score"],
                },
            )
        )
        per_mode = {}
        gallery = [(a, f"input A ({a.n} parts)"), (b, f"input B ({b.n} parts)")]
        for mode in ("cross", "in", "structural"):
            rep = vary(
                a,
                None if mode == "in" else b,
                mode=mode,
                count=4,
                seed=seed,
                q=1,
                rounds=2,
                validators=_VALIDATORS[kind],
                max_cuts_per_pair=60,
                max_distortion=_MAX_DISTORTION,
            )
            folder = out_dir / f"{kind}_{mode}"
            folder.mkdir(exist_ok=True)
            names = []
            for v in rep.variations:
                assert not check(v.assembly.graph, rep.rules)
                glb, _ = save_assembly(v.assembly, folder / v.assembly.name)
                names.append(glb.name)
                gallery.append((v.assembly, f"{mode}: {v.assembly.name} ({v.assembly.n}p, d={v.distortion:.2f})"))
            per_mode[mode] = {
                "variations": len(rep.variations),
                "tried": rep.counts["tried"],
                "duplicates": rep.counts["duplicates"],
                "rejected": rep.counts["invalid"] + rep.counts["too_distorted"],
                "files": names,
            }
            if rep.variations:
                best = rep.variations[0]
                items.append(
                    DemoItem(
                        f"{kind}: best {mode} variation (GLB)",
                        folder / f"{best.assembly.name}.glb",
                        f"{len(rep.variations)} distinct valid {mode} variations ({rep.counts['tried']} swaps tried, {rep.counts['duplicates']} duplicates); "
                        f"this one has {best.assembly.n} parts and distortion {best.distortion:.3f}. Its graph JSON sits beside it.",
                        {"variations": len(rep.variations), "parts": best.assembly.n, "distortion": best.distortion},
                    )
                )
        gal = save_png(render_gallery(gallery, columns=4, cell=240), out_dir / f"{kind}_gallery.png")
        total = sum(m["variations"] for m in per_mode.values())
        items.insert(
            len(items) - sum(1 for m in per_mode.values() if m["variations"]),
            DemoItem(
                f"{kind}: variations in each mode",
                gal,
                "Inputs, then cross-object, in-object and structural variations (thesis Figs 3.12-3.15), each passing the rules learned from the inputs"
                f" and the {', '.join(_VALIDATORS[kind])} validators, with distortion at most {_MAX_DISTORTION}: {total} in all.",
                {f"{m}_variations": per_mode[m]["variations"] for m in per_mode},
            ),
        )
        report["kinds"][kind] = {"inputs": [a.n, b.n], "cuts_q1": len(search.cuts), "modes": per_mode}
    path = write_bytes_atomic(out_dir / "parts_report.json", (json.dumps(report, indent=1) + "\n").encode("utf-8"))
    items.append(DemoItem("Variation counts (JSON)", path, "Per kind and mode: variations kept, swaps tried, duplicates removed, rejected.", {}))
    return items


register_section("parts", "Replaceable substructures: ball tracks and castles varied in each mode (thesis 3.2)", _section)


# --- the shared LEGO sets (issue 12) ---------------------------------------------------------------
def _shared_ldraw() -> Path | None:
    """The shared LDraw bundle (``$SMARTSHAPES_SHARED/data/ldraw`` or ``<repo>/../shared/data/ldraw``), if present."""
    import os

    env = os.environ.get("SMARTSHAPES_SHARED")
    roots = [Path(env)] if env else []
    roots.append(Path(__file__).resolve().parents[3].parent / "shared")
    for r in roots:
        for cand in (r / "data" / "ldraw", r / "ldraw"):
            if (cand / "models").is_dir() and (cand / "parts").is_dir():
                return cand
    return None


_LEGO_RUNS = (
    ("truck", "in", ("10156-1 - LEGO Truck.mpd",)),
    ("crossing", "in", ("6071 - Forestmens Crossing.mpd",)),
    ("tractors", "cross", ("tractor.mpd", "4096 - Micro Wheels - EB Tractor and Trailer.mpd")),
)


def _lego_section(out_dir: Path, seed: int) -> list[DemoItem]:
    """Each shared LEGO set beside its plausible variations (inserted parts outlined), as PNG, GLB and MPD."""
    from smartshapes.parts.assembly import load_assembly, save_assembly
    from smartshapes.parts.ldraw_write import save_mpd
    from smartshapes.parts.render import render_gallery, save_png
    from smartshapes.parts.variation import vary

    root = _shared_ldraw()
    if root is None:
        return []
    items: list[DemoItem] = []
    for key, mode, files in _LEGO_RUNS:
        inputs = [load_assembly(root / "models" / f) for f in files]
        rep = vary(inputs[0], inputs[1] if len(inputs) > 1 else None, mode=mode, count=3, seed=seed, rounds=1, max_cuts_per_pair=80)
        folder = out_dir / key
        folder.mkdir(exist_ok=True)
        gallery = [(a, f"input: {a.name[:28]} ({a.n} parts)") for a in inputs]
        outlines: list = [None] * len(inputs)
        for v in rep.variations:
            save_assembly(
                v.assembly,
                folder / v.assembly.name,
                extra={"swap": {"inserted": list(v.swap.inserted), "removed": list(v.swap.removed), "mode": v.mode}},
            )
            save_mpd(v.assembly, folder / f"{v.assembly.name}.mpd")
            t1, t2 = v.cut.get("s1_types", {}), v.cut.get("s2_types", {})
            gallery.append((v.assembly, f"{v.assembly.name}: {sum(t1.values())} -> {sum(t2.values())} parts ({v.cut.get('level')})"))
            outlines.append(list(v.swap.inserted))
        png = save_png(render_gallery(gallery, columns=3, cell=260, outlines=outlines), out_dir / f"lego_{key}.png")
        fig = [v.swap.info.get("plausibility", {}) for v in rep.variations]
        items.append(
            DemoItem(
                f"LEGO {key}: {mode}-object variations beside the input{'s' if len(inputs) > 1 else ''}",
                png,
                f"{len(rep.variations)} plausible variations ({rep.counts['tried']} swaps tried, {rep.counts['implausible']} implausible, "
                f"{rep.counts['rule_violations']} against the rules); inserted parts outlined in magenta. Each is also an .mpd in {key}/ (opens in LeoCAD, LDView, Studio).",
                {
                    "variations": len(rep.variations),
                    "tried": rep.counts["tried"],
                    "implausible": rep.counts["implausible"],
                    "new_interpenetrations": sum(int(f.get("interpenetrations", 0)) for f in fig),
                    "unrealised_attachments": sum(
                        int(f.get("attachments", {}).get("needed", 0)) - int(f.get("attachments", {}).get("realised", 0)) for f in fig
                    ),
                },
            )
        )
    return items


register_section(
    "parts-lego", "Replaceable substructures on the shared LEGO sets: plausible variations beside their inputs (issue 12)", _lego_section
)
