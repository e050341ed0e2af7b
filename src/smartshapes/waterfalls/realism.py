"""How plausible a built scene is on real terrain: the measurements of issue 13, one function.

:func:`measure_scene` reads a :class:`~smartshapes.waterfalls.pipeline.SceneResult` and returns
plain numbers; :data:`TARGETS` holds the thresholds the issue's "Done when" asks for and
:func:`failures` lists the ones a measurement misses. The tests on the shared DEMs and
``bench/waterfalls_realism.py`` both use them, so the figures in BENCHMARKS.md are the tested ones.

Measurements (heights in metres; ``d = carved - z`` is the terrain change, NaN on nodata):

* ``deepest_carve_m``: ``max(-d)``, how far below the original terrain the carving goes;
* ``deepest_bed_m``: the deepest riverbed of the scene, the largest segment depth ``zeta`` or
  pool depth; ``carve_over_bed`` is their ratio;
* ``p95_change_m``: 95th percentile of ``|d|`` over the changed cells (``|d| > 1 mm``);
* ``raised_pct``: percent of the valid cells raised by more than ``raise_tol`` (1 m);
* ``water_gap_m``: over every water cell, how far the water column ``surface - carved`` lies
  outside ``[0, depth]`` (``depth`` the riverbed depth the maps give that cell): 0 when the
  surface is between the bed and the bed plus the depth, positive when the water floats above
  its bed or is buried under the terrain;
* ``surface_vs_terrain_m``: ``(min, max)`` of ``surface - z`` on water cells (the water against
  the original terrain, for the record);
* ``spearman_flow_width``: Spearman's rank correlation of flow and width over all segments
  (contacts and falls; NaN when every flow is the same);
* ``controllers_over_nodata``: controllers with a point of their sampled curve (or pool
  contour) over a nodata cell or off the grid; ``mesh_vertices_over_nodata`` the same for the
  vertices of the contact, branch and pool parts of the water mesh;
* ``water_cells``, ``changed_cells``, ``valid_cells``: counts.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["TARGETS", "measure_scene", "failures", "with_nodata_patches"]

#: the "Done when" thresholds of issue 13 (name -> (comparison, value))
TARGETS: dict[str, tuple[str, float]] = {
    "deepest_carve_m": ("<=", 30.0),
    "carve_over_bed": ("<=", 3.0),
    "p95_change_m": ("<=", 10.0),
    "raised_pct": ("<=", 1.0),
    "water_gap_m": ("<=", 2.0),
    "spearman_flow_width": (">=", 0.5),
    "controllers_over_nodata": ("<=", 0),
}


def _controllers_over_nodata(result, samples: int = 16) -> int:
    from smartshapes.waterfalls.controllers import cardinal_spline

    T = result.terrain
    net = result.network
    xyz = {pid: np.array([p.xy[0], p.xy[1]]) for pid, p in net.points.items()}
    bad = 0
    for c in net.controllers.values():
        P = np.array([xyz[p] for p in c.points])
        if P.shape[0] < (3 if c.type == "pool" else 2):
            continue
        pts, _ = cardinal_spline(P, samples, tension=net.params.tension, closed=c.type == "pool")
        if not T.inside(pts).all():
            bad += 1
            continue
        r, cc = T.cell_of(pts)
        if not T.valid[r, cc].all() or not np.isfinite(T.height(pts)).all():
            bad += 1
    return bad


def measure_scene(result, *, raise_tol: float = 1.0, change_tol: float = 1e-3) -> dict:
    """The issue-13 measurements of a built scene (see the module docstring).

    Parameters
    ----------
    result : SceneResult
        From :func:`~smartshapes.waterfalls.pipeline.build_scene`.
    raise_tol : float
        Metres above the original terrain that count as "raised".
    change_tol : float
        Metres of change below which a cell counts as unchanged.

    Returns
    -------
    dict of floats and ints (JSON-ready).
    """
    from scipy.stats import spearmanr

    T = result.terrain
    z = T.z
    valid = T.valid
    A = result.adaptation
    m = result.maps
    d = A.carved - z
    dv = d[valid]
    changed = np.abs(dv) > change_tol
    W = result.waterfall
    depths = [float(np.max(a.depth)) for a in W.arcs.values() if a.depth.size]
    depths += [float(v) for v in W.pool_depth.values()]
    water = m.water & valid
    if water.any():
        depths.append(float(np.max(m.depth[water])))
    deepest_bed = max(depths, default=0.0)
    deepest_carve = float(max(0.0, -np.min(dv))) if dv.size else 0.0
    col = (m.surface - A.carved)[water]
    zeta = m.depth[water]
    gap = np.maximum(np.maximum(col - zeta, -col), 0.0)
    sv = (m.surface - z)[water]
    tab = W.segment_table()
    rho = math.nan
    if tab:
        flow, width = np.asarray(tab["flow"], float), np.asarray(tab["width"], float)
        if flow.size > 2 and np.ptp(flow) > 0 and np.ptp(width) > 0:
            rho = float(spearmanr(flow, width).statistic)
    M = result.mesh
    over = 0
    if M.faces.size:
        kinds = np.array([k for _, k in M.parts])
        flat = np.unique(M.faces[kinds[M.face_part] != "free_fall"])
        if flat.size:
            V = M.vertices[flat, :2]
            x0, x1, y0, y1 = T.hm.extent  # cell edges: a bank vertex may lie beyond the last cell centre
            inside = (V[:, 0] >= x0) & (V[:, 0] <= x1) & (V[:, 1] >= y0) & (V[:, 1] <= y1)
            r, c = T.cell_of(V)
            over = int((~inside | ~valid[r, c]).sum())
    return {
        "deepest_carve_m": deepest_carve,
        "deepest_bed_m": deepest_bed,
        "carve_over_bed": deepest_carve / deepest_bed if deepest_bed > 0 else (0.0 if deepest_carve == 0 else math.inf),
        "p95_change_m": float(np.percentile(np.abs(dv[changed]), 95)) if changed.any() else 0.0,
        "raised_pct": 100.0 * float((dv > raise_tol).sum()) / max(int(valid.sum()), 1),
        "water_gap_m": float(gap.max()) if gap.size else 0.0,
        "surface_vs_terrain_m": [float(sv.min()), float(sv.max())] if sv.size else [0.0, 0.0],
        "spearman_flow_width": rho,
        "controllers_over_nodata": _controllers_over_nodata(result),
        "mesh_vertices_over_nodata": over,
        "water_cells": int(water.sum()),
        "changed_cells": int(changed.sum()),
        "valid_cells": int(valid.sum()),
    }


def failures(measures: dict, targets: dict | None = None) -> list[str]:
    """The targets a measurement misses, as readable lines (empty when all are met; NaN misses)."""
    out = []
    for name, (op, val) in (targets or TARGETS).items():
        v = measures[name]
        ok = (v <= val) if op == "<=" else (v >= val)
        if not ok or (isinstance(v, float) and math.isnan(v)):
            out.append(f"{name} = {v:.4g} (target {op} {val:g})")
    return out


def with_nodata_patches(hm, *, seed: int = 0, patches: int = 6, radius_cells: float = 6.0):
    """A copy of a heightmap with ``patches`` round nodata (NaN) holes masked in.

    The holes (radius ``radius_cells`` cells, centres drawn with ``numpy.random.default_rng(seed)``
    over the valid cells, some on the main valleys: half the centres are drawn among the lowest
    quarter of the cells) stand for the voids of a lidar or stereo DEM. Returns a new
    :class:`~smartshapes.core.heightmap.Heightmap`; ``meta["nodata_patches"]`` lists the centres.
    """
    from smartshapes.core.heightmap import Heightmap

    rng = np.random.default_rng(seed)
    z = np.array(hm.z, dtype=np.float64, copy=True)
    rows, cols = z.shape
    ok = np.isfinite(z)
    flat = np.flatnonzero(ok)
    low = flat[z.flat[flat] <= np.percentile(z.flat[flat], 25)]
    centres = []
    R, C = np.mgrid[0:rows, 0:cols]
    for k in range(patches):
        pool = low if k % 2 == 0 and low.size else flat
        q = int(rng.choice(pool))
        r, c = divmod(q, cols)
        centres.append((r, c))
        z[(R - r) ** 2 + (C - c) ** 2 <= radius_cells**2] = np.nan
    meta = dict(hm.meta)
    meta["nodata_patches"] = centres
    return Heightmap(z, cell_size=hm.cell_size, origin=hm.origin, source=f"{hm.source} (+{patches} nodata patches)", meta=meta)
