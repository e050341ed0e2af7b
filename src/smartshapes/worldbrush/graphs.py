"""Painting graphs (thesis 3.3.1.1, Fig. 3.20): roads and rivers carried by a color, laid, cut, brushed and moved.

A world's graphs are typed polylines (:class:`~smartshapes.worldbrush.world.Graph`). Elements
relate to them through graph correlation functions (GCF, Fig. 3.17b), which synthesis uses as a
per-position factor. This module makes graphs paintable:

* the pipette keeps the pieces of graph inside its zone as the color's **stencil**
  (:func:`graph_stencil`, positions relative to the zone's bounding box);
* pasting lays the stencil into the new zone (:func:`lay_stencil`): the exemplar's box is
  repeated over the zone, every other copy mirrored across the shared side, so that a road
  leaving one copy enters the next one where it left (the network stays connected across copies),
  and clipped to the zone; graphs of the stencil's types already inside the zone are cut out
  first (:func:`cut_graphs`), as a paste replaces the elements of its types. The elements are then
  synthesised with the new graphs in place, so they follow the color's GCFs (Fig. 3.20: a village
  color pasted over a larger area brings its streets and houses along them);
* a brush stroke can lay its own path as a graph (:func:`stroke_graph`) before its dabs are painted;
* a move carries the pieces of graph inside the selection (:func:`clip_graphs`, :func:`translate_graphs`).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import LineString

from smartshapes.errors import BadInput
from smartshapes.worldbrush.world import Graph

__all__ = ["clip_graphs", "cut_graphs", "translate_graphs", "graph_stencil", "lay_stencil", "stroke_graph", "stencil_types"]


def _pieces(geom) -> list[np.ndarray]:
    """(m, 2) vertex arrays of the line parts of a shapely geometry (points and empty parts dropped)."""
    out: list[np.ndarray] = []
    if geom is None or geom.is_empty:
        return out
    if geom.geom_type == "LineString":
        c = np.asarray(geom.coords, dtype=np.float64)[:, :2]
        if len(c) >= 2 and np.ptp(c, axis=0).max() > 0:
            out.append(c)
    elif geom.geom_type == "LinearRing":
        out.extend(_pieces(LineString(geom.coords)))
    elif hasattr(geom, "geoms"):
        merged = shapely.line_merge(geom) if geom.geom_type == "MultiLineString" else geom
        parts = getattr(merged, "geoms", [merged])
        for g in parts:
            out.extend(_pieces(g))
    return out


def _line(g: Graph) -> LineString:
    P = g.points if not g.closed else np.vstack([g.points, g.points[:1]])
    return LineString(P)


def clip_graphs(graphs, zone, types=None) -> list[Graph]:
    """The parts of ``graphs`` (of ``types``, default all) inside ``zone``, as open polylines."""
    out = []
    for g in graphs:
        if types is not None and g.type not in types:
            continue
        for P in _pieces(shapely.intersection(_line(g), zone.geometry)):
            out.append(Graph(g.type, P))
    return out


def cut_graphs(graphs, zone, types=None) -> list[Graph]:
    """``graphs`` with the parts of ``types`` (default all) inside ``zone`` removed (the rest unchanged)."""
    out = []
    for g in graphs:
        if types is not None and g.type not in types:
            out.append(g.copy())
            continue
        line = _line(g)
        if not shapely.intersects(line, zone.geometry):
            out.append(g.copy())
            continue
        for P in _pieces(shapely.difference(line, zone.geometry)):
            out.append(Graph(g.type, P))
    return out


def translate_graphs(graphs, dx: float, dy: float) -> list[Graph]:
    return [Graph(g.type, g.points + [dx, dy], g.closed) for g in graphs]


def graph_stencil(world, zone) -> dict:
    """The color's graphs: pieces inside ``zone`` relative to its bounding box's lower corner.

    Returns ``{"size": [w, h], "graphs": [{"type", "points"}]}`` (empty ``graphs`` when none).
    """
    x0, x1, y0, y1 = zone.extent
    pieces = clip_graphs(world.graphs, zone)
    return {"size": [x1 - x0, y1 - y0], "graphs": [{"type": g.type, "points": (g.points - [x0, y0]).tolist()} for g in pieces]}


def graph_types_in(graphs, zone) -> set[str]:
    """The types of the graphs that cross ``zone``."""
    return {g.type for g in graphs if shapely.intersects(_line(g), zone.geometry)}


def stencil_types(stencil: dict | None) -> list[str]:
    out: list[str] = []
    for g in (stencil or {}).get("graphs", []):
        if g["type"] not in out:
            out.append(str(g["type"]))
    return out


def lay_stencil(stencil: dict, zone, *, max_copies: int = 4096) -> list[Graph]:
    """The stencil's graphs over ``zone``: mirror-repeated from its lower corner, clipped to it (see the module docstring)."""
    gs = (stencil or {}).get("graphs", [])
    if not gs:
        return []
    try:
        w, h = (float(v) for v in stencil["size"])
    except (KeyError, TypeError, ValueError):
        raise BadInput("a color's graph stencil needs its zone size [w, h]") from None
    if not (w > 0 and h > 0):
        raise BadInput(f"a color's graph stencil has an empty zone size {[w, h]}")
    x0, x1, y0, y1 = zone.extent
    nx, ny = int(math.ceil((x1 - x0) / w - 1e-9)), int(math.ceil((y1 - y0) / h - 1e-9))
    if nx * ny > max_copies:
        raise BadInput(f"the paste zone is {nx * ny} times the color's zone; its graphs would be laid {nx * ny} times (at most {max_copies})")
    lines = []
    for i in range(max(nx, 1)):
        for j in range(max(ny, 1)):
            for g in gs:
                P = np.asarray(g["points"], dtype=np.float64).reshape(-1, 2).copy()
                if i % 2:
                    P[:, 0] = w - P[:, 0]  # mirrored copy: the shared side matches its neighbour
                if j % 2:
                    P[:, 1] = h - P[:, 1]
                P += [x0 + i * w, y0 + j * h]
                lines.append((str(g["type"]), P))
    out = []
    for t, P in lines:
        for Q in _pieces(shapely.intersection(LineString(P), zone.geometry)):
            out.append(Graph(t, Q))
    return _merge(out)


def _merge(graphs: list[Graph], tol: float = 1e-9) -> list[Graph]:
    """Join the pieces of each type that share an end point (copies meeting at a mirrored side)."""
    out = []
    for t in dict.fromkeys(g.type for g in graphs):
        ml = shapely.MultiLineString([g.points for g in graphs if g.type == t])
        merged = shapely.line_merge(shapely.set_precision(ml, tol) if tol > 0 else ml)
        for P in _pieces(merged):
            out.append(Graph(t, P))
    return out


def stroke_graph(stroke, graph_type: str) -> Graph:
    """A brush stroke laid as a graph of ``graph_type`` (its points, consecutive duplicates dropped)."""
    P = np.asarray(stroke, dtype=np.float64).reshape(-1, 2)
    if not isinstance(graph_type, str) or not graph_type:
        raise BadInput(f"a painted graph needs a type name (road, river...), got {graph_type!r}")
    keep = np.concatenate([[True], np.any(np.diff(P, axis=0) != 0, axis=1)]) if len(P) else np.zeros(0, dtype=bool)
    P = P[keep]
    if len(P) < 2:
        raise BadInput("a painted graph needs a stroke of at least two distinct points")
    return Graph(graph_type, P)
