"""Figure of the fluids feature groups for BENCHMARKS.md (thesis Fig. 4.29): the crown splash copied as one group, pasted twice.

Run: ``PYTHONPATH=src python bench/fluids_figures.py [--out bench/figures]``

Top row: the shared drop splash, the group's members in colour (the crown grown from the drop, its
crater and the droplets; every other feature in water blue). Bottom rows: a flat 1.6 m pool into
which the group is pasted twice from one ``.stf`` -- once as is, once slowed down 1.5x, turned and
with the droplets' trajectory lifted by 12 cm at their apex (``--path`` with ``--path-features``)
and faded out. Prints the group's size and what landed in the pool.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from smartshapes.examples.liquid import bump_animation
from smartshapes.fluids import PasteReport, SpaceTimeTransform, extract_features, paste_frames
from smartshapes.fluids.fileformat import load_feature, save_feature
from smartshapes.fluids.groups import copy_group
from smartshapes.fluids.render import Camera, contact_sheet, feature_colors, render_frame, save_png, WATER

SPLASH = "/work/shared/data/fluids/drop_splash"


def splash_group_ids(fs):
    """The crown splash: the feature of the crown at frame 16 (grown from the drop), its crater, and the droplets above the pool."""
    crown = next(
        ff
        for ff in fs.frame_features[16]
        if not ff.closed and ff.n_vertices > 300 and ff.centroid[1] > 0.07 and np.hypot(ff.centroid[0], ff.centroid[2]) < 0.1
    )
    inner = [ff for ff in fs.frame_features[20] if not ff.closed and ff.n_vertices > 300 and np.hypot(ff.centroid[0], ff.centroid[2]) < 0.1]
    ids = [fs.feature_of(16, crown.index), fs.feature_of(20, min(inner, key=lambda ff: ff.centroid[1]).index)]
    for f in fs.features:
        m = fs.members(f.id)
        if all(x.closed for x in m) and 12 <= f.first_frame <= 35 and max(x.centroid[1] for x in m) > 0.1:
            ids.append(f.id)
    return ids


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "figures")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    from smartshapes.core.sequence import MeshSequence

    seq = MeshSequence(SPLASH)
    fs = extract_features(seq, workers=2, show_progress=False)
    ids = splash_group_ids(fs)
    group = copy_group(seq, fs, ids, fps=60.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = save_feature(group, Path(tmp) / "splash.stf")
        size_kb = path.stat().st_size / 1024
        group = load_feature(path)
        pool = bump_animation(bumps=(), frames=70, resolution=220, size=1.6)
        folder = pool.save(Path(tmp) / "pool")
        droplets = tuple(ids[2:])
        apex = 20
        pastes = [
            (group, SpaceTimeTransform((-0.33, 0.0, -0.12), start_frame=2)),
            (
                group,
                SpaceTimeTransform(
                    (0.36, 0.0, 0.3),
                    rotation=(0.0, 40.0, 0.0),
                    scale=0.9,
                    start_frame=6,
                    time_scale=1.5,
                    fade_out=12,
                    path=((6, (0.0, 0.0, 0.0)), (6 + int(apex * 1.5), (0.0, 0.12, 0.0))),
                    path_features=droplets,
                    path_relative=True,
                ),
            ),
        ]
        rp = PasteReport()
        out = list(paste_frames(folder, pastes, report=rp))
    frames_src = [4, 12, 18, 24, 32, 44]
    lo = np.array([-0.5, 0.0, -0.5])
    hi = np.array([0.5, 0.35, 0.5])
    cam_s = Camera(eye=(1.05, 0.9, 1.25), target=0.5 * (lo + hi) - [0, 0.05, 0], fov=40.0)
    tiles, labels = [], []
    keep = set(ids)
    for t in frames_src:
        V, F = seq[t].vertices, seq[t].faces
        lab = fs.frame_labels(t, len(V))
        lab = np.where(np.isin(lab, list(keep)), lab, -1)
        tiles.append(render_frame(V, F, cam_s, colors=feature_colors(lab), size=(280, 210)))
        labels.append(f"source {t}")
    cam_p = Camera(eye=(1.0, 0.75, 1.25), target=(0.0, 0.02, 0.05), fov=42.0)
    for t in [8, 14, 18, 22, 28, 34, 40, 48, 56, 62, 66, 69]:
        V, F = out[t]
        tiles.append(render_frame(V, F, cam_p, colors=np.tile(WATER, (len(V), 1)), size=(280, 210)))
        labels.append(f"pasted {t}")
    save_png(contact_sheet(tiles, columns=6, labels=labels), args.out / "fluids_group_paste.png")
    lifted = [e for e in rp.entries if e["paste"] == 1 and e["feature"] in droplets]
    print(
        f"fluids_group members={len(ids)} (crown, crater, {len(ids) - 2} droplets) frames={len(group)} stf_kb={size_kb:.0f} "
        f"pasted_frames={len({e['target_frame'] for e in rp.entries})} droplet_entries_lifted={len(lifted)}"
    )


if __name__ == "__main__":
    main()
