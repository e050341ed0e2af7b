"""The controller network as a complex object of thesis 3.1 (Element hierarchy + CoherencyChecks).

Thesis 3.1 means its framework of typed elements and measured coherency to cover every tool;
4.2 is no exception. The editing structures stay what the pipeline needs
(:class:`~smartshapes.waterfalls.controllers.ControllerNetwork`: dicts of points and
controllers, the hydraulic graph G, the waterfall network W); **this module projects them onto
an** :class:`~smartshapes.core.element.Element` **hierarchy** on demand
(:meth:`ControllerNetwork.as_complex_object`, :meth:`SceneResult.as_complex_object`,
:func:`network_object`), and the network's validity checks live here, once, as core
:class:`~smartshapes.core.coherency.CoherencyChecks` (:data:`NETWORK_CHECKS`). The old entry
points call through them: :meth:`ControllerNetwork.validate_on` raises the first violation's
message, :meth:`HydraulicGraph.conservation_errors` and
:func:`~smartshapes.waterfalls.pipeline.check_scene` read their numbers from the checks. We
chose a projection over making the network *be* an Element tree because a control point is
shared by the controllers meeting at it (a graph, 4.2.2.1), which a tree of unique parents cannot
hold without changing every stage of the pipeline.

The hierarchy (ids are stable: controller and point ids of SCENE.json)::

    controller_network                      root; params: min_slope, min_drop (m/m, m),
    |                                         terrain_extent [x0, x1, y0, y1] (m, cell centres) when known
    +-- controller  (id = controller id)    params: kind (contact / free_fall / pool), points (ids, upstream first),
    |   |                                     flow (m^3/s; the arc's flow in G when known), strength, level (m),
    |   |                                     curve (m, 2) and curve_height (m,) on the terrain, implausible segments
    |   +-- control_point (id = "<controller>/<point>")
    |                                         params: point (id), xy (2,) m, z / offset (m), xyz (3,) m when resolved
    +-- node  (id = "node:<node id>")       params: node (id), kind (source / well / branch / pool), inflow (m^3/s),
                                              arcs_in, arcs_out (controller ids), xyz (3,) m

A point shared by several controllers (a junction) appears once under each of them, so every
control point's parent is a controller it belongs to. Nodes (the hydraulic graph G, 4.2.2.2) are
present once the flows are known (a built scene, or network.json).

Checks (each Violation's ``detail`` is the message the old check gave):

* ``controller_network.has_controllers`` -- the scene has at least one controller;
* ``controller_network.flow_conservation`` (hierarchical, m^3/s) -- at every node with arcs in and
  out, ``|sum in - sum out|`` over its arcs' flows (Eqs. 4.1-4.2 conserve it exactly);
* ``control_point.on_terrain`` (m) -- how far a used point lies outside the terrain's cell-centre
  rectangle;
* ``controller.on_terrain`` (m) / ``controller.over_data`` (samples) -- how far the sampled
  cardinal spline leaves the terrain, how many of its samples lie over nodata;
* ``controller.downhill`` (hierarchical, m) -- per span of consecutive points, the slope deficit
  ``max(min_slope d, min_drop) - (z_a - z_b)`` (4.2.2.1);
* ``controller.plausible_types`` (segments) -- segments whose slope-flow type is of the other
  category than their controller (Table 4.1).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element
from smartshapes.errors import BadInput
from smartshapes.waterfalls.controllers import Controller, ControlPoint, cardinal_spline
from smartshapes.waterfalls.params import WaterfallParams

__all__ = ["NETWORK_CHECKS", "network_object", "graph_object", "conservation", "network_object_from_json", "TERRAIN_CHECKS"]

NETWORK_CHECKS = CoherencyChecks()

#: the checks :meth:`ControllerNetwork.validate_on` raises on (in this order of precedence)
TERRAIN_CHECKS = ("controller_network.has_controllers", "control_point.on_terrain", "controller.on_terrain", "controller.over_data")


# ==========================================================================================
# Building the hierarchy
# ==========================================================================================


def _f(v: Any) -> float | None:
    return None if v is None else float(v)


def _controller_element(c: Controller, points: Mapping[str, ControlPoint], xyz: Mapping[str, np.ndarray] | None) -> Element:
    e = Element(
        "controller", {"kind": c.type, "points": list(c.points), "flow": _f(c.flow), "strength": _f(c.strength), "level": _f(c.level)}, id=c.id
    )
    for pid in c.points:
        p = points.get(pid)
        params: dict[str, Any] = {"point": pid}
        if p is not None:
            params.update(xy=np.asarray(p.xy, dtype=np.float64).copy(), z=_f(p.z), offset=_f(p.offset))
        if xyz is not None and pid in xyz:
            params["xyz"] = np.asarray(xyz[pid], dtype=np.float64).copy()
        e.add_child(Element("control_point", params, id=f"{c.id}/{pid}"))
    return e


def _add_graph(root: Element, graph) -> None:
    """Arc flows onto the controller elements and one ``node`` element per node of G."""
    by_id = {e.id: e for e in root.children if e.type == "controller"}
    for a in graph.arcs:
        ce = by_id.get(a.controller)
        if ce is None:
            ce = root.add_child(Element("controller", {"kind": a.kind, "points": [], "flow": None, "strength": None, "level": None}, id=a.controller))
            by_id[a.controller] = ce
        ce.params["flow"] = float(a.flow)
    for n in graph.nodes.values():
        root.add_child(
            Element(
                "node",
                {
                    "node": n.id,
                    "kind": n.type,
                    "inflow": float(n.inflow),
                    "xyz": np.asarray(n.xyz, dtype=np.float64).copy(),
                    "arcs_in": [graph.arcs[i].controller for i in n.arcs_in],
                    "arcs_out": [graph.arcs[i].controller for i in n.arcs_out],
                },
                id=f"node:{n.id}",
            )
        )


def network_object(
    controllers: Iterable[Controller],
    points: Mapping[str, ControlPoint],
    params: WaterfallParams | None = None,
    *,
    terrain=None,
    xyz: Mapping[str, np.ndarray] | None = None,
    graph=None,
    implausible: Iterable[Mapping[str, Any]] = (),
) -> Element:
    """The hierarchy of the module docstring.

    Parameters
    ----------
    controllers, points : the controllers (creation order) and the control points they use
    params : WaterfallParams (its ``min_slope``, ``min_drop`` and spline sampling are read)
    terrain : TerrainGrid, optional
        Adds the terrain extent, each controller's sampled curve and the terrain height under it.
    xyz : point id -> (3,) m, optional
        Resolved (or corrected) point positions, for the downhill check.
    graph : HydraulicGraph, optional
        Adds arc flows and the nodes (flow conservation).
    implausible : records of :meth:`WaterfallNetwork.implausible_segments` (controller, segment, type, angle, flow)
    """
    params = params if params is not None else WaterfallParams()
    root = Element("controller_network", {"min_slope": float(params.min_slope), "min_drop": float(params.min_drop)}, id="network")
    controllers = list(controllers)
    if terrain is not None:
        xs, ys = terrain.hm.cell_centers()
        root.params["terrain_extent"] = [float(xs[0]), float(xs[-1]), float(ys[-1]), float(ys[0])]
    for c in controllers:
        ce = root.add_child(_controller_element(c, points, xyz))
        if terrain is not None and all(p in points for p in c.points):
            P = np.array([points[p].xy for p in c.points], dtype=np.float64)
            curve, _ = cardinal_spline(P, params.samples_per_span, tension=params.tension, closed=c.type == "pool")
            ce.params["curve"] = curve
            ce.params["curve_height"] = np.asarray(terrain.height(curve), dtype=np.float64)
    by_ctrl: dict[str, list[dict]] = {}
    for rec in implausible:
        by_ctrl.setdefault(str(rec["controller"]), []).append({k: rec[k] for k in ("segment", "type", "angle", "flow")})
    for ce in root.children:
        ce.params["implausible"] = by_ctrl.get(ce.id, [])
    if graph is not None:
        _add_graph(root, graph)
    return root


def graph_object(graph) -> Element:
    """The flows and nodes of a hydraulic graph alone (what :meth:`HydraulicGraph.conservation_errors` checks)."""
    root = Element("controller_network", {}, id="network")
    _add_graph(root, graph)
    return root


def network_object_from_json(d: Mapping[str, Any], *, where: str = "network.json") -> Element:
    """The hierarchy of a built network (``network.json`` of ``smartshapes waterfalls build``).

    Flows and nodes come from its ``arcs`` and ``nodes``, corrected positions from ``points``,
    implausible segments from ``segments``; controllers and their points from ``controllers``
    (files written before it existed give controllers without points).
    """
    from smartshapes.waterfalls.hydraulics import HydraulicArc, HydraulicGraph, HydraulicNode

    try:
        params = WaterfallParams.from_dict(d.get("params"), where=f"{where}: params")
        xyz = {str(k): np.asarray(v, dtype=np.float64).reshape(3) for k, v in dict(d.get("points", {})).items()}
        pts = {k: ControlPoint(k, v[:2].copy(), float(v[2])) for k, v in xyz.items()}
        ctrls = [
            Controller(str(c["id"]), str(c["type"]), tuple(str(p) for p in c["points"]), c.get("flow"), c.get("strength"), c.get("level"))
            for c in d.get("controllers", [])
        ]
        nodes = {
            str(n["id"]): HydraulicNode(str(n["id"]), str(n["type"]), np.asarray(n["xyz"], dtype=np.float64).reshape(3), inflow=float(n["inflow"]))
            for n in d.get("nodes", [])
        }
        arcs = []
        for i, a in enumerate(d.get("arcs", [])):
            arc = HydraulicArc(str(a["controller"]), str(a["kind"]), str(a["origin"]), str(a["end"]), float(a["flow"]))
            for key, side in ((arc.origin, "arcs_out"), (arc.end, "arcs_in")):
                if key not in nodes:
                    raise BadInput(
                        f"{where}: arc {i} starts or ends at a node the file does not list; write it again with 'smartshapes waterfalls build'"
                    )
                getattr(nodes[key], side).append(i)
            arcs.append(arc)
        bad = [
            {"controller": s["controller"], "segment": int(s["index"]), "type": s["type"], "angle": float(s["angle"]), "flow": float(s["flow"])}
            for s in d.get("segments", [])
            if s.get("implausible")
        ]
    except BadInput:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise BadInput(f"{where}: missing or malformed field ({type(exc).__name__}); write it again with 'smartshapes waterfalls build'") from None
    return network_object(ctrls, pts, params, xyz=xyz, graph=HydraulicGraph(nodes, arcs), implausible=bad)


# ==========================================================================================
# The checks
# ==========================================================================================


def _controllers(root: Element) -> dict[str, Element]:
    return {e.id: e for e in root.children if e.type == "controller"}


def conservation(root: Element) -> Iterator[tuple[str, float, float]]:
    """``(node id, sum of inflows, sum of outflows)`` (m^3/s) at every node with arcs in and out."""
    ctrl = _controllers(root)
    for n in root.children:
        if n.type != "node" or not n.params["arcs_in"] or not n.params["arcs_out"]:
            continue
        fin = sum(float(ctrl[c].params["flow"] or 0.0) for c in n.params["arcs_in"])
        fout = sum(float(ctrl[c].params["flow"] or 0.0) for c in n.params["arcs_out"])
        yield n.params["node"], fin, fout


@NETWORK_CHECKS.internal("controller_network", name="controller_network.has_controllers", tolerance=0.0, unit=" controllers missing")
def _has_controllers(e: Element):
    """A scene needs at least one contact, free-fall or pool controller."""
    if any(c.type == "controller" for c in e.children):
        return 0.0
    return [("the scene has no controller; add contact, free_fall or pool controllers", 1.0)]


@NETWORK_CHECKS.hierarchical("controller_network", name="controller_network.flow_conservation", tolerance=1e-9, unit=" m^3/s")
def _flow_conservation(e: Element):
    """Incoming flow equals outgoing flow at every branch and fed pool (Eqs. 4.1-4.2)."""
    return [(f"node {nid!r}: {fin:.6g} m^3/s in, {fout:.6g} m^3/s out; flow is not conserved", abs(fin - fout)) for nid, fin, fout in conservation(e)]


def _outside(extent: list[float], xy: np.ndarray) -> np.ndarray:
    """(n,) distance (m) of points (n, 2) outside the rectangle ``[x0, x1, y0, y1]``; 0 inside or on it."""
    x0, x1, y0, y1 = extent
    xy = np.atleast_2d(xy)
    dx = np.maximum(np.maximum(x0 - xy[:, 0], xy[:, 0] - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - xy[:, 1], xy[:, 1] - y1), 0.0)
    return np.hypot(dx, dy)


@NETWORK_CHECKS.internal("control_point", name="control_point.on_terrain", tolerance=0.0, unit=" m")
def _point_on_terrain(e: Element):
    """A control point lies on the terrain (its horizontal position inside the grid's cell centres)."""
    ext = e.root.params.get("terrain_extent")
    if ext is None or "xy" not in e.params:
        return 0.0
    x, y = (float(v) for v in e.params["xy"])
    d = float(_outside(ext, np.array([x, y]))[0])
    msg = (
        f"point {e.params['point']!r} at ({x:.2f}, {y:.2f}) is off the terrain "
        f"(x {ext[0]:.2f}..{ext[1]:.2f}, y {ext[2]:.2f}..{ext[3]:.2f}); coordinates are terrain metres"
    )
    return [(msg, d)]


@NETWORK_CHECKS.internal("controller", name="controller.on_terrain", tolerance=0.0, unit=" m")
def _controller_on_terrain(e: Element):
    """The controller's cardinal spline stays on the terrain between its points."""
    ext = e.root.params.get("terrain_extent")
    if ext is None or "curve" not in e.params:
        return 0.0
    d = float(_outside(ext, e.params["curve"]).max())
    return [(f"controller {e.id!r} leaves the terrain between its points; move its points inwards", d)]


@NETWORK_CHECKS.internal("controller", name="controller.over_data", tolerance=0.0, unit=" samples")
def _controller_over_data(e: Element):
    """The controller's cardinal spline never crosses nodata (no water over missing terrain)."""
    h = e.params.get("curve_height")
    if h is None:
        return 0.0
    bad = ~np.isfinite(np.asarray(h))
    if not bad.any():
        return 0.0
    k = int(np.argmax(bad))
    pts = e.params["curve"]
    return [
        (
            f"controller {e.id!r} crosses nodata (NaN terrain) near ({pts[k, 0]:.2f}, {pts[k, 1]:.2f}); water cannot be placed over missing terrain",
            float(bad.sum()),
        )
    ]


@NETWORK_CHECKS.hierarchical("controller", name="controller.downhill", tolerance=1e-9, unit=" m")
def _downhill(e: Element):
    """Every span of a contact or free fall drops at least ``max(min_slope d, min_drop)`` (4.2.2.1)."""
    if e.params["kind"] == "pool":
        return 0.0
    P = [c for c in e.children if "xyz" in c.params]
    if len(P) < len(e.children) or len(P) < 2:
        return 0.0
    root = e.root.params
    out = []
    for a, b in zip(P, P[1:]):
        pa, pb = a.params["xyz"], b.params["xyz"]
        d = float(np.hypot(*(pb[:2] - pa[:2])))
        need = max(root["min_slope"] * d, root["min_drop"])
        drop = float(pa[2] - pb[2])
        out.append((f"{a.params['point']} -> {b.params['point']}: drops {drop:.4g} m over {d:.4g} m, needs {need:.4g} m", need - drop))
    return out


@NETWORK_CHECKS.internal("controller", name="controller.plausible_types", tolerance=0.0, unit=" segments")
def _plausible(e: Element):
    """Every segment's slope-flow type is of its controller's category (contact / free fall, Table 4.1)."""
    other = "contact" if e.params["kind"] == "free_fall" else "free-fall"
    return [
        (
            f"segment {r['segment']} ({r['type']} at {r['angle']:.1f} deg, {r['flow']:.4g} m^3/s) is nearer a {other} archetype than any of its own category",
            1.0,
        )
        for r in e.params.get("implausible", [])
    ] or 0.0
