"""Minimum-slope correction of the controller network (thesis 4.2.2.1, Fig. 4.4).

The network is a directed graph over *nodes*: every control point, except that all points
attached to a pool (contour points and arc ends on or inside the contour) are one node, the
pool, whose height is its plane level. Each arc controller adds an edge between consecutive
points, oriented downstream.

1. **Loops** are found (``networkx.find_cycle``) and broken by deleting, from each cycle, the
   controller created last (the latest in the scene's order); the report lists the cycle and
   the controller removed.
2. Every successor ``v`` of a node ``u`` must satisfy

       z_v <= z_u - max(min_slope * d_uv, min_drop)

   with ``d_uv`` the horizontal distance of the two points.

   **Our departure from 4.2.2.1** (issue 13): the thesis traverses the nodes in topological
   order and *lowers* every failing point. Across a pit of a real DEM that digs the river down
   to the pit's bottom and keeps it there (hundreds of metres on a 90 m DEM). We take instead
   the heights that meet every constraint and **change least**: the weighted isotonic
   regression of :mod:`~smartshapes.waterfalls.isotonic` (pool-adjacent-violators on a chain,
   its dual form on a network), which raises as well as lowers, so a pit is bridged at the
   level that changes least. The targets are the terrain under the points plus the user's
   ``offset`` s (a point's absolute ``z``, a pool's ``level`` or the mean of its contour), the
   weights the horizontal length of river each node stands for (half its adjacent spans; a
   pool adds half its perimeter). A network that already goes downhill is left exactly as it
   is, so a corrected scene written back (``waterfalls example``) corrects to itself.
   Points attached to a pool then take its level. The report lists every point and pool that
   moved, down (``lowered``) or up (``raised``), from the height the scene asked for.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from smartshapes.errors import BadInput
from smartshapes.waterfalls.controllers import ControllerNetwork
from smartshapes.waterfalls.isotonic import least_change_dag

__all__ = ["SlopeReport", "CorrectedNetwork", "correct_slopes", "node_key"]


def node_key(pid: str, attach: dict[str, str]) -> str:
    """Graph node of a point: ``pool:<id>`` for points attached to a pool, else the point id."""
    pool = attach.get(pid)
    return f"pool:{pool}" if pool is not None else pid


@dataclass
class SlopeReport:
    """What the correction changed.

    ``lowered`` / ``raised``: ``{"point", "from", "to"}`` per control point moved down / up
    from the height the scene asked for; ``pools_lowered`` / ``pools_raised``:
    ``{"pool", "from", "to"}``; ``loops``: ``{"cycle": [controller ids], "removed": id}``;
    ``notes``: junction cuts and similar remarks.
    """

    lowered: list[dict] = field(default_factory=list)
    pools_lowered: list[dict] = field(default_factory=list)
    raised: list[dict] = field(default_factory=list)
    pools_raised: list[dict] = field(default_factory=list)
    loops: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def changed(self) -> bool:
        return bool(self.lowered or self.pools_lowered or self.raised or self.pools_raised or self.loops)

    def to_dict(self) -> dict:
        return {
            "lowered": self.lowered,
            "pools_lowered": self.pools_lowered,
            "raised": self.raised,
            "pools_raised": self.pools_raised,
            "loops": self.loops,
            "notes": self.notes,
        }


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


def _least_change(
    net: ControllerNetwork, terrain, xyz: dict[str, np.ndarray], attach: dict[str, str], G: nx.MultiDiGraph, nodes: list[str], order: list[str]
) -> tuple[dict[str, float], dict[str, float]]:
    """(asked, corrected) height per graph node: the least-change downhill heights (module docstring)."""
    params = net.params
    idx = {n: i for i, n in enumerate(nodes)}
    n = len(nodes)
    levels = net.pool_levels(xyz)
    t = np.empty(n)
    off = np.zeros(n)
    w = np.zeros(n)
    base_levels = {}
    for c in net.controllers.values():
        if c.type == "pool":
            if c.level is not None:
                base_levels[c.id] = float(c.level)
            else:
                base_levels[c.id] = float(np.mean([xyz[p][2] - (net.points[p].offset or 0.0 if net.points[p].z is None else 0.0) for p in c.points]))
            if f"pool:{c.id}" in idx:
                Q = net.pool_contour(c.id, xyz)
                w[idx[f"pool:{c.id}"]] += 0.5 * float(np.hypot(*(np.roll(Q, -1, axis=0) - Q).T).sum())
    for node, i in idx.items():
        if node.startswith("pool:"):
            t[i] = base_levels[node[5:]]
            off[i] = levels[node[5:]] - base_levels[node[5:]]
        else:
            p = net.points[node]
            o = 0.0 if p.z is not None else float(p.offset or 0.0)
            t[i] = float(xyz[node][2]) - o
            off[i] = o
    pairs: list[tuple[int, int]] = []
    gap_list: list[float] = []
    for u, v, data in G.edges(data=True):
        d = data["dist"]
        pairs.append((idx[u], idx[v]))
        gap_list.append(max(params.min_slope * d, params.min_drop))
        w[idx[u]] += 0.5 * d
        w[idx[v]] += 0.5 * d
    w = np.maximum(w, 0.5 * terrain.cell if terrain is not None else 1.0)
    E = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    gaps = np.array(gap_list)
    order_i = np.array([idx[k] for k in order], dtype=np.int64)
    asked = t + off
    z, _ = least_change_dag(asked, w, E, gaps, order_i)
    return {k: float(asked[i]) for k, i in idx.items()}, {k: float(z[i]) for k, i in idx.items()}


def correct_slopes(network: ControllerNetwork, terrain) -> CorrectedNetwork:
    """Cut interior junctions, remove loops and move points to the minimum slope with the least change.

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
    nodes = list(G.nodes)
    first_use = {n: i for i, n in enumerate(node_key(p, attach) for p in net.used_points())}
    order = list(nx.lexicographical_topological_sort(G, key=lambda n: first_use.get(n, 0)))
    z0, z = _least_change(net, terrain, xyz, attach, G, nodes, order)
    for n in order:
        if abs(z[n] - z0[n]) <= 1e-9:
            continue
        rec = {"from": z0[n], "to": z[n]}
        if n.startswith("pool:"):
            (report.pools_lowered if z[n] < z0[n] else report.pools_raised).append({"pool": n[5:], **rec})
        else:
            (report.lowered if z[n] < z0[n] else report.raised).append({"point": n, **rec})
    levels = net.pool_levels(xyz)
    new_levels = {pid: z[f"pool:{pid}"] if f"pool:{pid}" in z else lev for pid, lev in levels.items()}
    out_xyz = {}
    for pid, p in xyz.items():
        q = p.copy()
        k = node_key(pid, attach)
        if k in z and (pid in attach or not k.startswith("pool:")):
            q[2] = z[k]
        out_xyz[pid] = q
    return CorrectedNetwork(net, out_xyz, new_levels, attach, order, report)
