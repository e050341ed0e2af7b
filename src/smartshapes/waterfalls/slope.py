"""Minimum-slope correction of the controller network (thesis 4.2.2.1, Fig. 4.4).

The network is a directed graph over *nodes*: every control point, except that all points
attached to a pool (contour points and arc ends on or inside the contour) are one node, the
pool, whose height is its plane level. Each arc controller adds an edge between consecutive
points, oriented downstream.

1. **Loops** are found (``networkx.find_cycle``) and broken by deleting, from each cycle, the
   controller created last (the latest in the scene's order); the report lists the cycle and
   the controller removed.
2. Traversing the nodes in a topological order from the sources (ties broken by first use),
   every successor ``v`` of a node ``u`` must satisfy

       z_v <= z_u - max(min_slope * d_uv, min_drop)

   with ``d_uv`` the horizontal distance of the two points. A failing ``v`` (a point, or a
   pool's plane, taking all incoming controllers into account because every predecessor is
   settled before ``v``) is lowered to meet it. Points attached to a pool then take its level.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from smartshapes.errors import BadInput
from smartshapes.waterfalls.controllers import ControllerNetwork

__all__ = ["SlopeReport", "CorrectedNetwork", "correct_slopes", "node_key"]


def node_key(pid: str, attach: dict[str, str]) -> str:
    """Graph node of a point: ``pool:<id>`` for points attached to a pool, else the point id."""
    pool = attach.get(pid)
    return f"pool:{pool}" if pool is not None else pid


@dataclass
class SlopeReport:
    """What the correction changed.

    ``lowered``: ``{"point", "from", "to"}`` per lowered control point; ``pools_lowered``:
    ``{"pool", "from", "to"}``; ``loops``: ``{"cycle": [controller ids], "removed": id}``;
    ``notes``: junction cuts and similar remarks.
    """

    lowered: list[dict] = field(default_factory=list)
    pools_lowered: list[dict] = field(default_factory=list)
    loops: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def changed(self) -> bool:
        return bool(self.lowered or self.pools_lowered or self.loops)

    def to_dict(self) -> dict:
        return {"lowered": self.lowered, "pools_lowered": self.pools_lowered, "loops": self.loops, "notes": self.notes}


@dataclass
class CorrectedNetwork:
    """The controller network after junction cuts, loop removal and minimum-slope lowering.

    Attributes
    ----------
    network : ControllerNetwork
        Normalised network with loop controllers removed (point heights are not rewritten here).
    xyz : dict point id -> (3,) array
        Corrected positions of every used point.
    levels : dict pool id -> float
        Corrected pool plane heights.
    attach : dict point id -> pool id
        Arc extremities attached to a pool.
    order : list of str
        Topological order of the graph nodes (points and ``pool:<id>``).
    report : SlopeReport
    """

    network: ControllerNetwork
    xyz: dict[str, np.ndarray]
    levels: dict[str, float]
    attach: dict[str, str]
    order: list[str]
    report: SlopeReport


def _arc_graph(net: ControllerNetwork, xyz: dict[str, np.ndarray], attach: dict[str, str]) -> nx.MultiDiGraph:
    G = nx.MultiDiGraph()
    for pid in net.used_points():
        G.add_node(node_key(pid, attach))
    for c in net.controllers.values():
        if not c.is_arc:
            continue
        pts = c.points
        for k in range(len(pts) - 1):
            a, b = pts[k], pts[k + 1]
            u, v = node_key(a, attach), node_key(b, attach)
            d = float(np.hypot(*(xyz[b][:2] - xyz[a][:2])))
            G.add_edge(u, v, key=(c.id, k), dist=d)
    return G


def correct_slopes(network: ControllerNetwork, terrain) -> CorrectedNetwork:
    """Cut interior junctions, remove loops and lower points to the minimum slope (Fig. 4.4).

    Parameters
    ----------
    network : ControllerNetwork
    terrain : TerrainGrid
        For points given as an offset above the terrain.

    Returns
    -------
    CorrectedNetwork
    """
    net, notes = network.normalized()
    params = net.params
    xyz = net.resolve(terrain)
    for pid, p in xyz.items():
        if not np.isfinite(p).all():
            raise BadInput(f"point {pid!r} has no height: it is over nodata and gives no 'z'")
    report = SlopeReport(notes=list(notes))
    order_of = {cid: i for i, cid in enumerate(net.controllers)}
    while True:
        attach = net.attachments(xyz)
        G = _arc_graph(net, xyz, attach)
        try:
            cycle = nx.find_cycle(G)
        except nx.NetworkXNoCycle:
            break
        cids = sorted({e[2][0] for e in cycle}, key=lambda c: order_of[c])
        removed = cids[-1]
        net.remove_controller(removed)
        report.loops.append({"cycle": cids, "removed": removed})
    levels = net.pool_levels(xyz)
    z: dict[str, float] = {}
    for n in G.nodes:
        z[n] = levels[n[5:]] if n.startswith("pool:") else float(xyz[n][2])
    first_use = {n: i for i, n in enumerate(node_key(p, attach) for p in net.used_points())}
    order = list(nx.lexicographical_topological_sort(G, key=lambda n: first_use.get(n, 0)))
    z0 = dict(z)
    for u in order:
        for _, v, data in G.out_edges(u, data=True):
            need = z[u] - max(params.min_slope * data["dist"], params.min_drop)
            if z[v] > need + 1e-9:  # tolerance: heights re-derived from offsets round differently
                z[v] = need
    for n in order:
        if z[n] < z0[n] - 1e-12:
            if n.startswith("pool:"):
                report.pools_lowered.append({"pool": n[5:], "from": z0[n], "to": z[n]})
            else:
                report.lowered.append({"point": n, "from": z0[n], "to": z[n]})
    new_levels = {pid: z[f"pool:{pid}"] if f"pool:{pid}" in z else lev for pid, lev in levels.items()}
    out_xyz = {}
    for pid, p in xyz.items():
        q = p.copy()
        k = node_key(pid, attach)
        if k in z and (pid in attach or not k.startswith("pool:")):
            q[2] = z[k]
        out_xyz[pid] = q
    return CorrectedNetwork(net, out_xyz, new_levels, attach, order, report)
