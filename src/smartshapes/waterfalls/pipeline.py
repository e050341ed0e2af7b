"""The whole pipeline of Fig. 4.2, and its incremental form for interactive editing (4.2.4).

:func:`build_scene` runs U -> (slope correction) -> G -> W -> M -> maps -> terrain and times each
stage under the names of Table 4.2 (``G``, ``W``, ``M``, ``terrain``, ``speed``, ``maps``).

:class:`WaterfallScene` keeps the last result and, when the controller network changes (a point
moved), recomputes only what the change reaches -- "the obvious optimisation" the thesis left
out (4.2.4: "each time an element is modified by the user, we run all computations again"):

* the slope correction and the hydraulic graph are rebuilt (they are tiny and global: moving
  one point can change flows downstream);
* fine paths are reused for every arc whose corrected control points and flow are unchanged
  (a cache keyed by both);
* the mesh is reassembled and compared part by part with the previous one; the union of the
  footprints of the parts that changed, before and after, is the **dirty window**;
* the maps are re-rasterised in the dirty window only (grown so that every pool or branch it
  touches is whole, plus the filter's reach), and pasted into the previous maps;
* the terrain is re-solved in the dirty window grown by two influence distances, with the
  previous deformation on the window's frame and as the warm start (a change of the
  constraints decays along a band of width ``influence`` like ``exp(-pi x / influence)``, so
  two widths leave about 0.2 % of it at the frame: millimetres for metre-scale edits), and
  overhangs are recomputed only for the falls whose geometry changed.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field

import numpy as np

from smartshapes.waterfalls.controllers import ControllerNetwork
from smartshapes.waterfalls.hydraulics import HydraulicGraph, build_hydraulic_graph
from smartshapes.waterfalls.maps import ParameterMaps, build_maps
from smartshapes.waterfalls.mesh import IntegrationMesh, build_integration_mesh
from smartshapes.waterfalls.network import WaterfallNetwork, build_waterfall_network
from smartshapes.waterfalls.slope import CorrectedNetwork, correct_slopes
from smartshapes.waterfalls.terrain import TerrainAdaptation, adapt_terrain

__all__ = ["SceneResult", "build_scene", "WaterfallScene", "check_scene", "scene_object"]

STAGES = ("G", "W", "M", "terrain", "speed", "maps")


@dataclass
class SceneResult:
    """Everything the pipeline produced, and the seconds each stage took (``timings``)."""

    terrain: object
    network: ControllerNetwork
    corrected: CorrectedNetwork
    graph: HydraulicGraph
    waterfall: WaterfallNetwork
    mesh: IntegrationMesh
    maps: ParameterMaps
    adaptation: TerrainAdaptation
    timings: dict = field(default_factory=dict)
    dirty: tuple[int, int, int, int] | None = None

    @property
    def emitters(self):
        """The splash emitters at the free-fall ends (:class:`~smartshapes.waterfalls.mesh.SplashEmitters`, 4.2.4)."""
        return self.mesh.emitters

    def check(self) -> dict:
        """The coherency report: downhill, loops, flow conservation, implausible segments."""
        return check_scene(self.corrected, self.graph, self.waterfall)

    def as_complex_object(self):
        """The built network as a complex object (thesis 3.1): the corrected controllers and
        points on the terrain, the flows and nodes of G and the implausible segments of W; see
        :mod:`smartshapes.waterfalls.complex_object`."""
        return scene_object(self.corrected, self.graph, self.waterfall, terrain=self.terrain)


def scene_object(corrected: CorrectedNetwork, graph: HydraulicGraph | None = None, W: WaterfallNetwork | None = None, *, terrain=None):
    """:func:`~smartshapes.waterfalls.complex_object.network_object` of a corrected network with its graph and W."""
    from smartshapes.waterfalls.complex_object import network_object

    net = corrected.network
    return network_object(
        net.controllers.values(),
        net.points,
        net.params,
        terrain=terrain,
        xyz=corrected.xyz,
        graph=graph,
        implausible=W.implausible_segments() if W is not None else (),
    )


def check_scene(corrected: CorrectedNetwork, graph: HydraulicGraph, W: WaterfallNetwork | None = None, *, tol: float = 1e-9) -> dict:
    """Measured coherency of a network (``smartshapes waterfalls check``).

    Returns a dict with ``downhill`` (worst slope deficit over corrected arcs, metres, and the
    points the correction lowered), ``loops`` (removed), ``conservation`` (worst
    ``|in - out|``, m^3/s, per node; the points the least-change correction raised are under
    ``raised_points`` / ``raised_pools``), ``implausible`` (segments outside their category) and
    ``ok`` (nothing to report: no lowering needed, no loop, conserved, nothing implausible).
    """
    from smartshapes.waterfalls.complex_object import NETWORK_CHECKS

    worst = NETWORK_CHECKS.measure(scene_object(corrected)).get("controller.downhill", 0.0)  # core check (thesis 3.1.2)
    cons = graph.conservation_errors()
    worst_c = max(cons.values(), default=0.0)
    implausible = W.implausible_segments() if W is not None else []
    rep = corrected.report
    return {
        "ok": not rep.changed
        and worst_c <= tol * max(1.0, max((n.inflow for n in graph.nodes.values()), default=1.0))
        and not implausible
        and worst <= 1e-9,
        "downhill": {
            "worst_deficit_m": worst,
            "lowered_points": rep.lowered,
            "lowered_pools": rep.pools_lowered,
            "raised_points": rep.raised,
            "raised_pools": rep.pools_raised,
        },
        "loops": rep.loops,
        "conservation": {"worst_m3s": worst_c, "per_node": cons},
        "implausible": implausible,
        "notes": rep.notes,
    }


def _min_halfwidth(terrain, params) -> float:
    return params.metres(terrain.cell)["min_width"] / 2


def build_scene(network: ControllerNetwork, terrain, *, cache: dict | None = None) -> SceneResult:
    """Run the whole pipeline on a terrain (see the module docstring).

    Parameters
    ----------
    network : ControllerNetwork
    terrain : TerrainGrid
        From :func:`~smartshapes.waterfalls.grid.metric_terrain`.
    cache : dict, optional
        Fine-path cache shared between calls.

    Raises
    ------
    BadInput
        A controller is off the terrain or over nodata, or the network is empty.
    """
    t = {}
    network.validate_on(terrain)
    t0 = time.perf_counter()
    corrected = correct_slopes(network, terrain)
    graph = build_hydraulic_graph(corrected)
    t["G"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    W = build_waterfall_network(corrected, graph, terrain, cache=cache)
    t["W"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    M = build_integration_mesh(corrected, W, min_halfwidth=_min_halfwidth(terrain, network.params))
    t["M"] = time.perf_counter() - t0
    maps = build_maps(M, W, terrain, network.params)
    t["speed"] = maps.timings["speed"]
    t["maps"] = maps.timings["raster"] + maps.timings["maps"]
    t0 = time.perf_counter()
    ad = adapt_terrain(terrain, maps, W, network.params)
    t["terrain"] = time.perf_counter() - t0
    t["total"] = sum(t[k] for k in STAGES)
    return SceneResult(terrain, network, corrected, graph, W, M, maps, ad, t)


# ==========================================================================================
# Incremental
# ==========================================================================================


def _part_signatures(M: IntegrationMesh) -> dict[tuple[str, str], tuple[str, np.ndarray]]:
    """Per part: a digest of its vertices and attributes, and its top-view bbox (xmin, xmax, ymin, ymax)."""
    out = {}
    for pi, (name, kind) in enumerate(M.parts):
        F = M.faces[M.face_part == pi]
        if F.size == 0:
            continue
        ids = np.unique(F)
        h = hashlib.blake2b(digest_size=16)
        h.update(np.ascontiguousarray(np.round(M.vertices[ids], 6)).tobytes())
        h.update(np.ascontiguousarray(F - ids.min()).tobytes())
        for k in ("type", "speed", "halfwidth", "depth", "foam"):
            h.update(np.ascontiguousarray(np.round(M.attributes[k][ids], 6)).tobytes())
        V = M.vertices[ids]
        out[(name, kind)] = (h.hexdigest(), np.array([V[:, 0].min(), V[:, 0].max(), V[:, 1].min(), V[:, 1].max()]))
    return out


class WaterfallScene:
    """A terrain and a controller network, kept up to date incrementally.

    Parameters
    ----------
    terrain : TerrainGrid
    network : ControllerNetwork
    """

    def __init__(self, terrain, network: ControllerNetwork):
        self.terrain = terrain
        self.cache: dict = {}
        self.result: SceneResult = build_scene(network, terrain, cache=self.cache)
        self._sig = _part_signatures(self.result.mesh)

    @property
    def network(self) -> ControllerNetwork:
        return self.result.network

    def _bbox_cells(self, bb: np.ndarray, grow: float) -> tuple[int, int, int, int]:
        T = self.terrain
        rr, cc = T.cell_of(np.array([[bb[0] - grow, bb[3] + grow], [bb[1] + grow, bb[2] - grow]]))
        rows, cols = T.shape
        return (max(int(rr.min()), 0), min(int(rr.max()) + 1, rows), max(int(cc.min()), 0), min(int(cc.max()) + 1, cols))

    def move_point(self, pid: str, xy, *, z: float | None = None) -> SceneResult:
        """Move one control point and update the scene (see :meth:`update`)."""
        net = self.network.copy()
        net.move_point(pid, xy, z=z)
        return self.update(net)

    def update(self, network: ControllerNetwork) -> SceneResult:
        """Recompute for a new controller network, reusing what did not change.

        Returns the new :class:`SceneResult`; its ``dirty`` is the recomputed map window
        ``(r0, r1, c0, c1)`` (None when nothing changed) and ``timings`` has the same stage names
        as :func:`build_scene` plus ``window_cells``.
        """
        T = self.terrain
        prev = self.result
        params = network.params
        if params != prev.network.params:
            self.cache = {}
            self.result = build_scene(network, T, cache=self.cache)
            self._sig = _part_signatures(self.result.mesh)
            return self.result
        t = {}
        network.validate_on(T)
        t0 = time.perf_counter()
        corrected = correct_slopes(network, T)
        graph = build_hydraulic_graph(corrected)
        t["G"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        W = build_waterfall_network(corrected, graph, T, cache=self.cache)
        t["W"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        M = build_integration_mesh(corrected, W, min_halfwidth=_min_halfwidth(T, params))
        sig = _part_signatures(M)
        t["M"] = time.perf_counter() - t0
        if M.parts != prev.mesh.parts:  # topology changed (part numbering too): redo maps and terrain
            maps = build_maps(M, W, T, params)
            t["speed"] = maps.timings["speed"]
            t["maps"] = maps.timings["raster"] + maps.timings["maps"]
            t0 = time.perf_counter()
            ad = adapt_terrain(T, maps, W, params)
            t["terrain"] = time.perf_counter() - t0
            t["window_cells"] = T.shape[0] * T.shape[1]
            t["total"] = sum(t[k] for k in STAGES)
            self.result = SceneResult(T, network, corrected, graph, W, M, maps, ad, t, (0, T.shape[0], 0, T.shape[1]))
            self._sig = sig
            return self.result
        changed = [b for k, (h, b) in sig.items() if self._sig.get(k, (None,))[0] != h]
        changed += [b for k, (h, b) in self._sig.items() if sig.get(k, (None,))[0] != h]
        if not changed:
            t.update(terrain=0.0, speed=0.0, maps=0.0, window_cells=0)
            t["total"] = sum(t[k] for k in STAGES)
            self.result = SceneResult(T, network, corrected, graph, W, M, prev.maps, prev.adaptation, t, None)
            self._sig = sig
            return self.result
        bb = np.array([min(b[0] for b in changed), max(b[1] for b in changed), min(b[2] for b in changed), max(b[3] for b in changed)])
        cell = T.cell
        margin = (3.0 * params.filter_cells + 3.0) * cell
        win = self._bbox_cells(bb, margin)
        # grow the window until every pool / branch it touches lies inside it
        for _ in range(4):
            grown = win
            for (name, kind), (_, b) in list(sig.items()) + list(self._sig.items()):
                if kind not in ("pool", "branch"):
                    continue
                pw = self._bbox_cells(b, 2 * cell)
                if pw[0] < win[1] and pw[1] > win[0] and pw[2] < win[3] and pw[3] > win[2]:
                    grown = (min(grown[0], pw[0]), max(grown[1], pw[1]), min(grown[2], pw[2]), max(grown[3], pw[3]))
            if grown == win:
                break
            win = grown
        m = int(np.ceil(3.0 * params.filter_cells)) + 2
        rows, cols = T.shape
        outer = (max(win[0] - m, 0), min(win[1] + m, rows), max(win[2] - m, 0), min(win[3] + m, cols))
        local = build_maps(M, W, T, params, window=outer)
        maps = _paste_maps(prev.maps, local, win)
        t["speed"] = local.timings["speed"]
        t["maps"] = local.timings["raster"] + local.timings["maps"]
        t0 = time.perf_counter()
        infl = int(np.ceil(params.influence_cells)) * 2
        twin = (max(win[0] - infl, 0), min(win[1] + infl, rows), max(win[2] - infl, 0), min(win[3] + infl, cols))
        ad = adapt_terrain(T, maps, W, params, window=twin, previous=prev.adaptation)
        t["terrain"] = time.perf_counter() - t0
        t["window_cells"] = (twin[1] - twin[0]) * (twin[3] - twin[2])
        t["total"] = sum(t[k] for k in STAGES)
        self.result = SceneResult(T, network, corrected, graph, W, M, maps, ad, t, win)
        self._sig = sig
        return self.result


def _paste_maps(full: ParameterMaps, local: ParameterMaps, win: tuple[int, int, int, int]) -> ParameterMaps:
    """``full`` with the window ``win`` replaced by the matching part of ``local`` (computed on a larger window)."""
    r0, r1, c0, c1 = win
    o0, _, p0, _ = local.window
    sl_full = (slice(r0, r1), slice(c0, c1))
    sl_loc = (slice(r0 - o0, r1 - o0), slice(c0 - p0, c1 - p0))
    out = {}
    for k, v in full.as_dict().items():
        nv = v.copy()
        lv = getattr(local, k)
        if nv.ndim == 3:
            nv[(slice(None),) + sl_full] = lv[(slice(None),) + sl_loc]
        else:
            nv[sl_full] = lv[sl_loc]
        out[k] = nv
    return ParameterMaps(**out, window=full.window, timings=local.timings)
