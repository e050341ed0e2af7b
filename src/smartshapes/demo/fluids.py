"""The fluids part of ``smartshapes demo``: detect, copy, paste with a time scale and fades (thesis 4.3).

Importing this module registers the section. Steps, each with a contact sheet:

1. the analytic bump animation (:func:`smartshapes.examples.liquid.bump_animation`) and its
   space-time features (detection, segmentation, aggregation), compared with the known tracks;
2. one feature copied (``.stf`` file);
3. a procedural Tessendorf ocean;
4. the feature pasted into the ocean, slowed down 1.5 times, scaled 1.5 times, faded in and out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from smartshapes.demo import DemoItem, register_section

__all__ = ["fluids_section"]


def fluids_section(out_dir: Path, seed: int) -> list[DemoItem]:
    from smartshapes.examples.liquid import bump_animation, tessendorf_ocean
    from smartshapes.fluids.extraction import extract_features
    from smartshapes.fluids.fileformat import save_feature
    from smartshapes.fluids.render import default_camera, render_sequence, save_png
    from smartshapes.fluids.temporality import classify_descriptors, frame_descriptors
    from smartshapes.fluids.tools import PasteReport, SpaceTimeTransform, copy_feature, paste_frames

    out_dir = Path(out_dir)
    items: list[DemoItem] = []
    ex = bump_animation(frames=40, resolution=128)
    from smartshapes.fluids.store import FrameStore

    # the sequences stay in memory (writing them would dominate the demo's time): only results are saved
    bumps = FrameStore(ex.frames, name="bumps")
    fs = extract_features(bumps, workers=1, show_progress=False)
    fs.save(out_dir / "bump_features.json")
    truth = ex.truth["bumps"]
    errs = []
    for b in truth:
        first = min(fs.frame_features[b["first"]], key=lambda f: np.hypot(*(f.centroid[[0, 2]] - b["centres"][0][[0, 2]])))
        feat = fs.feature(fs.feature_of(b["first"], first.index))
        errs.append(
            max(np.hypot(*(fs.frame_feature(t, k).centroid[[0, 2]] - b["centres"][i][[0, 2]])) / b["radius"] for i, (t, k) in enumerate(feat.nodes))
        )
    seq = bumps
    cam = default_camera(np.array([[-1.0, 0.0, -1.0], [1.0, 0.1, 1.0]]), elevation=40)
    sheet = render_sequence(seq, list(range(0, 40, 5)), features=fs, size=(240, 170), columns=4, camera=cam)
    items.append(
        DemoItem(
            "1. Space-time features of moving bumps",
            save_png(sheet, out_dir / "1_bump_features.png"),
            f"Analytic animation: {len(truth)} bumps with known tracks over 40 frames. Detection (2H > 8 /m after 10 diffusion "
            f"steps, closure 3), segmentation and aggregation (Eq. 4.22, Algorithm 3) find {len(fs.features)} space-time features, "
            f"one per bump (one colour each), worst centroid error {max(errs) * 100:.1f}% of the bump radius.",
            {"bumps": len(truth), "space_time_features": len(fs.features), "worst_centroid_error_radius_fraction": round(max(errs), 4)},
        )
    )
    items.append(
        DemoItem(
            "Features (FEATURES.json)",
            out_dir / "bump_features.json",
            "Per feature: first and last frame, and per frame its centroid, area, volume (null: open) and vertex count.",
            {"features": len(fs.features)},
        )
    )
    rep = copy_feature(bumps, fs, 1)
    stf = save_feature(rep, out_dir / "bump_feature1.stf")
    items.append(
        DemoItem(
            "2. Copied feature (.stf)",
            stf,
            f"Feature 1 as {len(rep)} displacement/normal texture frames ({rep.frames[0].size}x{rep.frames[0].size} "
            f"texels), largest displacement {rep.max_displacements().max() * 100:.1f} cm.",
            {"frames": len(rep), "max_displacement_m": round(float(rep.max_displacements().max()), 5)},
        )
    )
    ocean = tessendorf_ocean(frames=60, resolution=96, size=3.0, fps=30.0, seed=seed)
    oseq = FrameStore(ocean.frames, name="ocean")
    ocam = default_camera(np.array([[-1.5, -0.05, -1.5], [1.5, 0.15, 1.5]]), elevation=35)
    frames = list(range(0, 60, 8))
    save_png(render_sequence(oseq, frames, size=(240, 170), columns=4, camera=ocam), out_dir / "3_ocean.png")
    t_ocean = classify_descriptors(np.array([frame_descriptors(V, F) for V, F in ocean.frames]))
    items.append(
        DemoItem(
            "3. Procedural ocean (Tessendorf FFT)",
            out_dir / "3_ocean.png",
            f"Phillips spectrum, 96x96 FFT, 3 m patch, RMS height 2 cm, seed {seed}; temporality over this 2 s clip: "
            f"{t_ocean.kind} (drift {t_ocean.trend:.2f}).",
            {"vertices": len(ocean.frames[0][0]), "frames": len(ocean)},
        )
    )
    tr = SpaceTimeTransform((0.2, 0.0, 0.1), scale=2.0, start_frame=2, time_scale=1.5, fade_in=6, fade_out=6)
    report = PasteReport()
    pseq = FrameStore(list(paste_frames(oseq, [(rep, tr)], report=report)), name="pasted")
    from smartshapes.fluids.render import WATER, contact_sheet, render_frame

    zoom = default_camera(np.array([[-1.0, -0.05, -1.0], [1.0, 0.2, 1.0]]), elevation=30)
    tiles = []
    for t in frames:
        P, O = pseq[t].vertices, oseq[t].vertices
        O = np.concatenate([O, P[len(O) :]])  # vertices the refinement added: compared with themselves (not moved)
        moved = np.clip(np.linalg.norm(P - O, axis=1) / 0.03, 0, 1)[:, None]  # orange where the paste moved the ocean
        col = (WATER * (1 - moved) + np.array([240, 140, 40]) * moved).astype(np.uint8)
        tiles.append(render_frame(P, pseq[t].faces, zoom, colors=col, size=(240, 170)))
    save_png(contact_sheet(tiles, columns=4, labels=[f"frame {t}" for t in frames]), out_dir / "4_pasted.png")
    touched = [e["target_frame"] for e in report.entries]
    weights = [round(e["weight"], 3) for e in report.entries]
    peak = max(e["max_displacement"] for e in report.entries)
    items.append(
        DemoItem(
            "4. Pasted into the ocean: time scale 1.5, scale 2, fades",
            out_dir / "4_pasted.png",
            f"The bump's {len(rep)} frames span target frames {touched[0]}..{touched[-1]} ({len(touched)} frames, resampled in time), "
            f"fading in over 6 frames and out over 6; largest pasted displacement {peak * 100:.1f} cm "
            f"(2 x the source's {rep.max_displacements().max() * 100:.1f} cm); orange: where the paste moved the ocean.",
            {"first_frame": touched[0], "last_frame": touched[-1], "fade_weights_first": weights[:7], "max_pasted_displacement_m": round(peak, 5)},
        )
    )
    return items


register_section("fluids", "Fluid sculpting: space-time features copied and pasted into an ocean (thesis 4.3)", fluids_section)
