"""Writing a built scene to an output folder, all at once or not at all.

``OUTDIR`` receives:

* ``network.json`` -- ``nodes`` (``id``, ``type`` in source / well / branch / pool, ``inflow``,
  ``depth``), ``arcs`` (``origin``, ``end``, ``flow``, ``controller``, ``kind``), ``segments``
  (``type``, ``slope``, ``angle``, ``flow``, ``speed``, ``width``, ``depth``, ``implausible``,
  ``controller``, ``index``, ``p0``, ``p1``), the corrected control points, the corrected
  ``controllers`` (as in SCENE.json) and the ``params``, so that ``smartshapes info`` rebuilds the
  network as a complex object and runs its coherency checks (:mod:`.complex_object`);
* ``water.glb`` -- the integration mesh with glTF custom vertex attributes ``_TYPE``, ``_FLOW``,
  ``_SPEED``, ``_VELOCITY_X/_Y``, ``_FOAM``, ``_ROCKS``, ``_WAVES``, ``_PARTICLES``, ``_HALFWIDTH``,
  ``_DEPTH``;
* ``splashes.json`` -- the splash emitters at the free-fall ends (thesis 4.2.4): ``emitters``
  with ``controller``, ``type``, ``position`` (m), ``velocity`` (incoming, m/s), ``rate``
  (flow x Particles of the type) and ``flow``;
* ``terrain.npy``, ``terrain.png`` (16-bit, metric range in its text chunk), ``terrain.asc`` --
  the carved terrain on the input's grid and cell size (degrees stay degrees), NaN nodata kept;
* ``maps/`` -- ``water.png``, ``foam.png``, ``rocks.png``, ``waves.png``, ``particles.png`` (8-bit, value x 255),
  ``types.png`` (colours of :data:`TYPE_COLORS`), ``speed.png`` (R, G = x, y velocity mapped from
  ``[-vmax, vmax]``, B = water), ``speed_magnitude.png``, ``overhang.png`` and ``maps.npz`` with
  every map as float arrays (``vmax`` included);
* ``render.png`` -- an oblique 3D view of the carved terrain with the water mesh coloured by
  type, with foam (:mod:`~smartshapes.waterfalls.render3d`; the thesis's Figs. 4.19-4.21);
* ``report.json`` -- per-stage ``timings`` (Table 4.2 names), the coherency check, the slope
  report, counts, the terrain's cell-size decision and the parameters.

Everything is written into a hidden temporary folder next to ``OUTDIR`` and renamed into place
at the end; on any error the temporary folder is removed and an existing ``OUTDIR`` is left as
it was.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np

from smartshapes.core.folders import atomic_folder
from smartshapes.core.heightmap import Heightmap
from smartshapes.errors import BadFile
from smartshapes.waterfalls.classification import POOL_TYPE, TYPES

__all__ = ["write_outputs", "TYPE_COLORS", "type_image", "network_json"]

#: RGB per type (Fig. 4.21b style: cool falls, warm rapids, blue calm water), then pool
TYPE_COLORS = np.array(
    [
        [180, 220, 255],  # ribbon
        [90, 160, 255],  # plunge
        [40, 90, 220],  # ledge
        [20, 30, 140],  # cataract
        [120, 220, 120],  # stream
        [30, 150, 60],  # river
        [250, 200, 40],  # rapid
        [250, 120, 200],  # horsetail
        [240, 90, 30],  # cascade
        [160, 30, 30],  # block
        [60, 200, 210],  # pool
    ],
    dtype=np.uint8,
)


def _png(arr: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="PNG")
    return buf.getvalue()


def _grey(a: np.ndarray) -> np.ndarray:
    return np.round(np.clip(np.nan_to_num(a), 0, 1) * 255).astype(np.uint8)


def type_image(maps) -> np.ndarray:
    """(rows, cols, 3) uint8: type colours on water, black elsewhere."""
    t = maps.type
    img = np.zeros(t.shape + (3,), np.uint8)
    wet = (t >= 0) & maps.water
    img[wet] = TYPE_COLORS[np.clip(t[wet], 0, POOL_TYPE)]
    return img


def network_json(result) -> dict:
    """The content of network.json."""
    g = result.graph
    W = result.waterfall
    return {
        "format": "smartshapes.waterfalls.network",
        "version": 1,
        "nodes": [
            {"id": n.id, "type": n.type, "inflow": n.inflow, "depth": W.nodes[n.id].depth, "xyz": [float(v) for v in n.xyz]} for n in g.nodes.values()
        ],
        "arcs": [{"origin": a.origin, "end": a.end, "flow": a.flow, "controller": a.controller, "kind": a.kind} for a in g.arcs],
        "segments": W.to_json_segments(),
        "points": {pid: [float(v) for v in p] for pid, p in result.corrected.xyz.items()},
        "pool_levels": result.corrected.levels,
        "controllers": [c.to_dict() for c in result.corrected.network.controllers.values()],
        "params": result.corrected.network.params.to_dict(),
    }


def write_outputs(result, outdir: str | os.PathLike[str], *, extra_report: dict | None = None, timings: bool = True, render: bool = True) -> Path:
    """Write everything listed in the module docstring to ``outdir`` atomically; returns it.

    ``timings=False`` leaves the timings out of report.json, so that the same scene gives the
    same bytes (``smartshapes demo``); ``render=False`` skips render.png.
    """
    from smartshapes.core.io import save_heightmap

    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise BadFile(out, "exists and is not a folder", "give a folder path for -o")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise BadFile(out, f"cannot be created: folder {str(parent)!r} does not exist", "create the parent folder first")
    # the whole folder is built beside OUT and swapped in by one atomic rename (core.folders)
    with atomic_folder(out) as tmp:
        (tmp / "maps").mkdir()
        (tmp / "network.json").write_text(json.dumps(network_json(result), indent=1), encoding="utf-8")
        result.mesh.trimesh().export(tmp / "water.glb")
        src = result.terrain.source_hm
        carved = Heightmap(result.adaptation.carved, cell_size=src.cell_size, origin=src.origin, source=f"carved {src.source}", meta=dict(src.meta))
        for ext in ("npy", "png", "asc"):
            save_heightmap(carved, tmp / f"terrain.{ext}")
        m = result.maps
        (tmp / "maps" / "water.png").write_bytes(_png(m.water.astype(np.uint8) * 255))
        (tmp / "splashes.json").write_text(
            json.dumps({"format": "smartshapes.waterfalls.splashes", "version": 1, "emitters": result.mesh.emitters.to_json()}, indent=1),
            encoding="utf-8",
        )
        for name in ("foam", "rocks", "waves", "particles"):
            (tmp / "maps" / f"{name}.png").write_bytes(_png(_grey(getattr(m, name))))
        (tmp / "maps" / "types.png").write_bytes(_png(type_image(m)))
        sp = m.speed
        mag = np.hypot(sp[0], sp[1])
        vmax = float(mag.max()) if mag.size and mag.max() > 0 else 1.0
        rgb = np.stack([_grey(0.5 + 0.5 * sp[0] / vmax), _grey(0.5 + 0.5 * sp[1] / vmax), m.water.astype(np.uint8) * 255], axis=-1)
        (tmp / "maps" / "speed.png").write_bytes(_png(rgb))
        (tmp / "maps" / "speed_magnitude.png").write_bytes(_png(_grey(mag / vmax)))
        disp = result.adaptation.displacement
        dmag = np.hypot(disp[0], disp[1])
        (tmp / "maps" / "overhang.png").write_bytes(_png(_grey(dmag / max(float(dmag.max()), 1e-12))))
        np.savez_compressed(
            tmp / "maps" / "maps.npz",
            water=m.water,
            surface=m.surface,
            type=m.type,
            foam=m.foam,
            rocks=m.rocks,
            waves=m.waves,
            particles=m.particles,
            speed=m.speed,
            vmax=np.float64(vmax),
            deformation=result.adaptation.deformation,
            displacement=disp,
        )
        render_stats = None
        if render:
            from smartshapes.waterfalls.render3d import write_render

            _, render_stats = write_render(result, tmp / "render.png")
        check = result.check()
        report = {
            "format": "smartshapes.waterfalls.report",
            "version": 1,
            "timings": {k: float(v) for k, v in result.timings.items()} if timings else {},
            "terrain": {
                "source": str(src.source),
                "shape": list(src.shape),
                "cell_size_m": list(result.terrain.hm.cell_size),
                "note": result.terrain.note,
            },
            "counts": {
                "controllers": len(result.corrected.network.controllers),
                "nodes": len(result.graph.nodes),
                "arcs": len(result.graph.arcs),
                "segments": int(sum(a.segments for a in result.waterfall.arcs.values())),
                "mesh_vertices": int(result.mesh.vertices.shape[0]),
                "mesh_faces": int(result.mesh.faces.shape[0]),
                "splash_emitters": len(result.mesh.emitters),
                "water_cells": int(m.water.sum()),
                "poisson_iterations": int(result.adaptation.info.iterations) if result.adaptation.info else 0,
            },
            "check": check,
            "joins": result.mesh.joins,
            "render": render_stats,
            "types": list(TYPES) + ["pool"],
            "params": result.network.params.to_dict(),
        }
        if extra_report:
            report.update(extra_report)
        (tmp / "report.json").write_text(json.dumps(report, indent=1, default=float), encoding="utf-8")
    return out
