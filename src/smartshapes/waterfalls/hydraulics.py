"""The hydraulic graph G and its flows (thesis 4.2.2.2, Eqs. 4.1-4.2, Fig. 4.5).

Nodes ``beta_j`` are the extremities of contact and free-fall controllers (points attached to a
pool merge into that pool's node) and the pools; arcs ``a_j = (origin, end, flow)`` are the
contact and free-fall controllers. Node types:

* ``pool`` for pools;
* ``source``: no incoming arc; ``well``: no outgoing arc;
* ``branch``: incoming and outgoing arcs (a junction of several controllers).

The thesis calls *branch* every extremity shared by several controllers and *well* every other
extremity with a predecessor; a shared extremity without outflow (two rivers ending at one
point) or without inflow (a split at a spring) is typed here by its flow role, well or source,
so that "incoming flow equals outgoing flow" holds at every branch.

Flows are set in a topological order from the sources:

* an arc leaving a source (or a pool nothing flows into) carries its controller's ``flow``, or
  ``params.source_flow``;
* at a branch the incoming flows are shared by Eqs. 4.1-4.2,
  ``w_jk = 1 + u_j . v_k``, ``w~_jk = w_jk / sum_l w_jl``, ``gamma_k = sum_j gamma_j w~_jk``,
  with ``u_j``, ``v_k`` the unit **top-view** directions of the incoming / outgoing arcs at the
  node (a vertical free fall has no top-view direction and counts as ``w = 1``); a controller's
  ``strength`` multiplies its ``w_jk`` (all 1 by default, which is Eq. 4.1 exactly); if every
  ``w_jk`` of an inflow vanishes (a single outflow pointing straight back) it is shared equally;
* a pool shares its total inflow equally among its outflows, or in proportion to their
  ``strength`` when the user set one (unset strengths count 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smartshapes.waterfalls.slope import CorrectedNetwork, node_key

__all__ = ["HydraulicNode", "HydraulicArc", "HydraulicGraph", "build_hydraulic_graph", "NODE_TYPES"]

NODE_TYPES = ("source", "well", "branch", "pool")


@dataclass
class HydraulicNode:
    """``id`` (point id, or ``pool:<id>``), ``type`` in :data:`NODE_TYPES`, position ``xyz``,
    ``inflow`` (total incoming flow, m^3/s), arcs in and out (indices into ``HydraulicGraph.arcs``)."""

    id: str
    type: str
    xyz: np.ndarray
    pool: str | None = None
    arcs_in: list[int] = field(default_factory=list)
    arcs_out: list[int] = field(default_factory=list)
    inflow: float = 0.0


@dataclass
class HydraulicArc:
    """An arc: its ``controller`` id and ``kind`` (contact / free_fall), ``origin`` and ``end``
    node ids, ``flow`` (m^3/s), and top-view unit directions at both ends (zero when vertical)."""

    controller: str
    kind: str
    origin: str
    end: str
    flow: float = 0.0
    dir_start: np.ndarray = field(default_factory=lambda: np.zeros(2))
    dir_end: np.ndarray = field(default_factory=lambda: np.zeros(2))


@dataclass
class HydraulicGraph:
    """Nodes (by id, in topological order) and arcs (in controller order)."""

    nodes: dict[str, HydraulicNode]
    arcs: list[HydraulicArc]

    def arc_of(self, controller: str) -> HydraulicArc:
        for a in self.arcs:
            if a.controller == controller:
                return a
        raise KeyError(controller)

    def conservation_errors(self) -> dict[str, float]:
        """|sum of inflows - sum of outflows| (m^3/s) at every branch and fed pool with outflows.

        Measured by the core check ``controller_network.flow_conservation`` of
        :mod:`smartshapes.waterfalls.complex_object` (thesis 3.1.2) on this graph's nodes.
        """
        from smartshapes.waterfalls.complex_object import conservation, graph_object

        return {nid: abs(fin - fout) for nid, fin, fout in conservation(graph_object(self))}

    def to_dict(self) -> dict:
        """``nodes`` (id, type, xyz, inflow) and ``arcs`` (origin, end, flow, controller, kind)."""
        return {
            "nodes": [{"id": n.id, "type": n.type, "xyz": n.xyz.tolist(), "inflow": n.inflow} for n in self.nodes.values()],
            "arcs": [{"origin": a.origin, "end": a.end, "flow": a.flow, "controller": a.controller, "kind": a.kind} for a in self.arcs],
        }


def _unit2(v: np.ndarray) -> np.ndarray:
    n = float(np.hypot(v[0], v[1]))
    return v[:2] / n if n > 1e-9 else np.zeros(2)


def build_hydraulic_graph(corrected: CorrectedNetwork) -> HydraulicGraph:
    """Build G from the corrected network and compute every arc's flow (Eqs. 4.1-4.2)."""
    net, xyz, attach = corrected.network, corrected.xyz, corrected.attach
    params = net.params
    arcs: list[HydraulicArc] = []
    nodes: dict[str, HydraulicNode] = {}

    def node(pid: str) -> HydraulicNode:
        key = node_key(pid, attach)
        if key not in nodes:
            if key.startswith("pool:"):
                pool = key[5:]
                contour = net.pool_contour(pool, xyz)
                c = contour.mean(axis=0)
                nodes[key] = HydraulicNode(key, "pool", np.array([c[0], c[1], corrected.levels[pool]]), pool=pool)
            else:
                nodes[key] = HydraulicNode(key, "branch", xyz[pid].copy())
        return nodes[key]

    for c in net.controllers.values():
        if c.type == "pool":
            continue
        a, b = node(c.points[0]), node(c.points[-1])
        P = np.array([xyz[p] for p in c.points])
        arc = HydraulicArc(c.id, c.type, a.id, b.id, dir_start=_unit2(P[1] - P[0]), dir_end=_unit2(P[-1] - P[-2]))
        a.arcs_out.append(len(arcs))
        b.arcs_in.append(len(arcs))
        arcs.append(arc)
    for c in net.controllers.values():  # pools with no attached arc are still nodes of G
        if c.type == "pool" and f"pool:{c.id}" not in nodes:
            contour = net.pool_contour(c.id, xyz)
            m = contour.mean(axis=0)
            nodes[f"pool:{c.id}"] = HydraulicNode(f"pool:{c.id}", "pool", np.array([m[0], m[1], corrected.levels[c.id]]), pool=c.id)
    for n in nodes.values():
        if n.type == "pool":
            continue
        n.type = "source" if not n.arcs_in else ("well" if not n.arcs_out else "branch")
    ctrl = net.controllers
    rank = {k: i for i, k in enumerate(corrected.order)}
    for n in sorted(nodes.values(), key=lambda n: rank.get(n.id, len(rank))):
        inflow = sum(arcs[i].flow for i in n.arcs_in)
        n.inflow = inflow
        outs = n.arcs_out
        if not outs:
            continue
        if not n.arcs_in:
            for i in outs:
                f = ctrl[arcs[i].controller].flow
                arcs[i].flow = float(f if f is not None else params.source_flow)
            continue
        strength = np.array([ctrl[arcs[i].controller].strength or 1.0 for i in outs])
        if n.type == "pool":
            share = strength / strength.sum()
            for i, s in zip(outs, share):
                arcs[i].flow = float(inflow * s)
            continue
        flows = np.zeros(len(outs))
        V = np.array([arcs[i].dir_start for i in outs])
        for j in n.arcs_in:
            u = arcs[j].dir_end
            w = (1.0 + V @ u) * strength  # Eq. 4.1
            if np.linalg.norm(u) == 0:
                w = strength.copy()
            tot = w.sum()
            wbar = w / tot if tot > 1e-12 else np.full(len(outs), 1.0 / len(outs))
            flows += arcs[j].flow * wbar  # Eq. 4.2
        for i, f in zip(outs, flows):
            arcs[i].flow = float(f)
    return HydraulicGraph(nodes, arcs)
