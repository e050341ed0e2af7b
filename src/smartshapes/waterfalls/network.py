"""The waterfall network W (thesis 4.2.2.3): typed fine segments with flow, speed, width and depth.

Every arc of the hydraulic graph becomes a fine trajectory: contacts by the cost-driven
subdivision of :mod:`~smartshapes.waterfalls.refinement`, free falls by their ballistic curve.
A fine segment ``S_i = (s_i, gamma_i, kappa_i, delta_i, epsilon_i, zeta_i)`` has the flow of its
arc, a slope ``s`` (drop per unit length; for classification and width the mean over
``params.slope_window`` neighbouring segments of the same arc), its type by the slope-flow
classification, and its width, depth and speed from
:func:`~smartshapes.waterfalls.classification.segment_hydraulics` (hydraulic geometry and
Eq. 4.6 by default, the thesis's literal ``delta = k s``, ``f_d = gamma / 2`` with
``params.hydraulics = "eq46"``). A free fall
is one segment (its chord) for the classification: its slope is the fall's overall inclination.
Consecutive segments of an arc meet at implicit one-in one-out branch nodes; arcs meet at the
nodes ``B_j = (mu_j, gamma_j, zeta_j)`` of the hydraulic graph (type, inflow, depth = deepest
adjacent segment; pools ``pool_depth_factor`` times that, or the depth of the terrain under the
pool's plane when that is deeper: a pool filling a depression is as deep as the depression).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smartshapes.waterfalls.classification import TYPES, classify, segment_hydraulics
from smartshapes.waterfalls.hydraulics import HydraulicGraph
from smartshapes.waterfalls.refinement import fall_curve, refine_contact
from smartshapes.waterfalls.slope import CorrectedNetwork

__all__ = ["ArcPath", "WaterfallNode", "WaterfallNetwork", "build_waterfall_network"]


@dataclass
class ArcPath:
    """The fine trajectory of one arc and its segments.

    Attributes
    ----------
    controller, kind : str
        Controller id and ``"contact"`` / ``"free_fall"``.
    origin, end : str
        Hydraulic node ids.
    flow : float
    xyz : (m, 3) float
        Fine path (free falls: the sampled fall curve).
    slope, angle, speed, width, depth : (k,) float
        Per segment (k = m - 1 for contacts, 1 for free falls).
    kappa : (k,) int
        Type index into :data:`~smartshapes.waterfalls.classification.TYPES`.
    implausible : (k,) bool
    """

    controller: str
    kind: str
    origin: str
    end: str
    flow: float
    xyz: np.ndarray
    slope: np.ndarray
    angle: np.ndarray
    kappa: np.ndarray
    implausible: np.ndarray
    speed: np.ndarray
    width: np.ndarray
    depth: np.ndarray

    @property
    def segments(self) -> int:
        return int(self.slope.size)

    def vertex_width(self) -> np.ndarray:
        """(m,) width at each path vertex (mean of the adjacent segments)."""
        m = self.xyz.shape[0]
        if self.kind == "free_fall":
            return np.full(m, float(self.width[0]))
        w = np.empty(m)
        w[0], w[-1] = self.width[0], self.width[-1]
        w[1:-1] = 0.5 * (self.width[:-1] + self.width[1:])
        return w

    def vertex_segment(self) -> np.ndarray:
        """(m,) index of a segment owning each vertex (free falls: 0)."""
        m = self.xyz.shape[0]
        if self.kind == "free_fall":
            return np.zeros(m, dtype=np.int64)
        return np.minimum(np.arange(m), self.segments - 1)


@dataclass
class WaterfallNode:
    """``B_j``: id, type (source / well / branch / pool), inflow (m^3/s), depth (m), position."""

    id: str
    type: str
    inflow: float
    depth: float
    xyz: np.ndarray


@dataclass
class WaterfallNetwork:
    """W: the fine paths per arc (controller order) and the nodes.

    ``pool_depth``: per pool, its water depth (the deepest of ``pool_depth_factor`` times the
    deepest adjacent arc and the depression under its plane); ``pool_bed``: the depth of the
    riverbed profile the terrain adaptation carves into it (``pool_depth_factor`` times the
    deepest adjacent arc: a pool filling a natural depression is not dug to its full depth).
    """

    arcs: dict[str, ArcPath]
    nodes: dict[str, WaterfallNode]
    pool_depth: dict[str, float] = field(default_factory=dict)
    pool_bed: dict[str, float] = field(default_factory=dict)

    def segment_table(self) -> dict[str, np.ndarray]:
        """All segments as columns: controller, kind, type, slope, angle, flow, speed, width, depth, implausible, p0, p1."""
        rows = []
        for a in self.arcs.values():
            k = a.segments
            if a.kind == "free_fall":
                p0, p1 = a.xyz[:1], a.xyz[-1:]
            else:
                p0, p1 = a.xyz[:-1], a.xyz[1:]
            rows.append(
                (
                    np.full(k, a.controller, dtype=object),
                    np.full(k, a.kind, dtype=object),
                    a.kappa,
                    a.slope,
                    a.angle,
                    np.full(k, a.flow),
                    a.speed,
                    a.width,
                    a.depth,
                    a.implausible,
                    p0,
                    p1,
                )
            )
        if not rows:
            return {}
        names = ("controller", "kind", "kappa", "slope", "angle", "flow", "speed", "width", "depth", "implausible", "p0", "p1")
        return {n: np.concatenate([r[i] for r in rows]) for i, n in enumerate(names)}

    def implausible_segments(self) -> list[dict]:
        """One record per implausible segment (controller, index, type, slope angle, flow)."""
        out = []
        for a in self.arcs.values():
            for i in np.flatnonzero(a.implausible):
                out.append(
                    {"controller": a.controller, "segment": int(i), "type": TYPES[int(a.kappa[i])], "angle": float(a.angle[i]), "flow": a.flow}
                )
        return out

    def to_json_segments(self) -> list[dict]:
        """``segments`` of network.json: type, slope, flow, speed, width, depth, implausible (+ where)."""
        out = []
        for a in self.arcs.values():
            p0s, p1s = (a.xyz[:1], a.xyz[-1:]) if a.kind == "free_fall" else (a.xyz[:-1], a.xyz[1:])
            for i in range(a.segments):
                out.append(
                    {
                        "controller": a.controller,
                        "index": i,
                        "type": TYPES[int(a.kappa[i])],
                        "slope": float(a.slope[i]),
                        "angle": float(a.angle[i]),
                        "flow": float(a.flow),
                        "speed": float(a.speed[i]),
                        "width": float(a.width[i]),
                        "depth": float(a.depth[i]),
                        "implausible": bool(a.implausible[i]),
                        "p0": [round(float(v), 4) for v in p0s[i]],
                        "p1": [round(float(v), 4) for v in p1s[i]],
                    }
                )
        return out


def _smooth(s: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or s.size < 2:
        return s
    h = window // 2
    pad = np.pad(s, h, mode="edge")
    c = np.cumsum(np.concatenate([[0.0], pad]))
    return (c[window:] - c[:-window]) / window


def _segments(xyz: np.ndarray) -> np.ndarray:
    d = np.diff(xyz, axis=0)
    L = np.linalg.norm(d, axis=1)
    drop = -d[:, 2]
    return np.clip(np.where(L > 0, drop / np.maximum(L, 1e-12), 0.0), 1e-6, 1.0)


def _depression_depth(terrain, contour: np.ndarray, level: float) -> float:
    """How deep the terrain lies under a pool's plane: ``level - min(terrain)`` over the cells
    whose centre is inside the contour (0 when the terrain is above the level everywhere)."""
    from smartshapes.waterfalls.controllers import polygon_contains

    xs, ys = terrain.hm.cell_centers()
    x0, x1 = float(contour[:, 0].min()), float(contour[:, 0].max())
    y0, y1 = float(contour[:, 1].min()), float(contour[:, 1].max())
    cs = np.flatnonzero((xs >= x0) & (xs <= x1))
    rs = np.flatnonzero((ys >= y0) & (ys <= y1))
    if cs.size == 0 or rs.size == 0:
        return 0.0
    X, Y = np.meshgrid(xs[cs], ys[rs])
    inside = polygon_contains(contour, np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    zz = terrain.z[np.ix_(rs, cs)][inside]
    zz = zz[np.isfinite(zz)]
    return float(max(0.0, level - zz.min())) if zz.size else 0.0


def arc_cache_key(ctrl_xyz: np.ndarray, flow: float, kind: str) -> tuple:
    """Cache key of an arc's fine path: its corrected control points, flow and kind."""
    return (kind, np.round(np.asarray(ctrl_xyz, dtype=np.float64), 9).tobytes(), round(float(flow), 12))


def build_waterfall_network(corrected: CorrectedNetwork, graph: HydraulicGraph, terrain, *, cache: dict | None = None) -> WaterfallNetwork:
    """Refine every arc and compute its segments' types and hydraulics.

    Parameters
    ----------
    corrected, graph
        From :func:`~smartshapes.waterfalls.slope.correct_slopes` and
        :func:`~smartshapes.waterfalls.hydraulics.build_hydraulic_graph`.
    terrain : TerrainGrid
    cache : dict, optional
        Fine paths by :func:`arc_cache_key`; arcs whose control points and flow did not change
        reuse their path (the incremental editor passes the same dict each time).
    """
    net, xyz = corrected.network, corrected.xyz
    params = net.params
    sizes = params.metres(terrain.cell)
    arcs: dict[str, ArcPath] = {}
    for arc in graph.arcs:
        c = net.controllers[arc.controller]
        P = np.array([xyz[p] for p in c.points])
        key = arc_cache_key(P, arc.flow, c.type) + (params,)
        path = cache.get(key) if cache is not None else None
        if path is None:
            if c.type == "free_fall":
                path = fall_curve(P[0], P[-1], params.fall_samples)
            else:
                path, _ = refine_contact(terrain, P, arc.flow, params, min_detail=sizes["min_detail"])
            if cache is not None:
                cache[key] = path
        if c.type == "free_fall":
            chord = P[-1] - P[0]
            s_raw = np.array([np.clip(-chord[2] / max(np.linalg.norm(chord), 1e-12), 1e-6, 1.0)])
            s = s_raw
        else:
            s_raw = _segments(path)
            s = _smooth(s_raw, params.slope_window)
        angle = np.degrees(np.arcsin(s))
        kappa, bad = classify(angle, np.full(s.size, 100.0 * arc.flow / params.max_flow), c.type == "free_fall")
        speed, width, depth = segment_hydraulics(
            s,
            np.full(s.size, arc.flow),
            k=params.k_speed,
            width_range=(sizes["min_width"], sizes["max_width"]),
            model=params.hydraulics,
            geometry=(params.width_coef, params.width_exp, params.depth_coef, params.depth_exp),
            max_depth=params.max_depth,
        )
        arcs[c.id] = ArcPath(
            c.id, c.type, arc.origin, arc.end, arc.flow, path, s_raw if c.type == "free_fall" else s, angle, kappa, bad, speed, width, depth
        )
    nodes: dict[str, WaterfallNode] = {}
    pool_depth: dict[str, float] = {}
    pool_bed: dict[str, float] = {}
    for n in graph.nodes.values():
        adj = [graph.arcs[i].controller for i in n.arcs_in + n.arcs_out]
        deepest = max((float(arcs[a].depth.max()) for a in adj), default=params.source_flow / 2)
        node_depth = params.pool_depth_factor * deepest if n.type == "pool" else deepest
        if n.type == "pool":
            assert n.pool is not None  # by construction: build_hydraulic_graph names the pool of every pool node
            pool_bed[n.pool] = node_depth
            node_depth = max(node_depth, _depression_depth(terrain, net.pool_contour(n.pool, xyz), corrected.levels[n.pool]))
            pool_depth[n.pool] = node_depth
        nodes[n.id] = WaterfallNode(n.id, n.type, n.inflow, node_depth, n.xyz.copy())
    return WaterfallNetwork(arcs, nodes, pool_depth, pool_bed)
