"""The dual shape graph G* (thesis 3.2.2.2, Figs 3.7 and 3.8) and its dummy edges.

Nodes of G* are the edges (connections) of G; a dual node carries the type made of its two end
types (and the connection's connector kind, :mod:`.connectors`, when it has one). Two dual nodes are linked when their primal edges are incident on a node ``n`` **and**
consecutive in ``n``'s *local ordering*: the plane P fitted by PCA to the centres of ``n``'s
1-neighbourhood (``n`` and its neighbours), the edge centres projected onto P and sorted
clockwise around ``n`` (Fig. 3.8). A node of degree ``d >= 3`` links its ``d`` edges in a ring;
one of degree 2 links its two edges; so G* is a sub-graph of the line graph of G (the line graph
links *every* pair of incident edges).

Conventions (the thesis leaves them open):

* P's normal is oriented towards world up (+z; +y, then +x, when P is vertical); clockwise is
  seen from that side. The ring of consecutive pairs is the same either way, so G* does not
  depend on this choice.
* An edge centre that projects onto ``n``'s own centre (a wheel inside its tyre: both boxes
  share a centre) has no angle; such ties are broken by the neighbour's index, deterministically.

**Dummy edges** (3.2.2.2, "Robustness to real-world imperfections"): a potential dummy edge
joins every two dual nodes at graph distance two (not linked directly), whatever the types. A
matching cut may use up to ``q`` of them (each is one *violation* of the ordering).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from smartshapes.parts.shape_graph import ShapeGraph

__all__ = ["DualGraph", "dual_graph", "local_ordering", "dual_type_names"]


def local_ordering(centre: np.ndarray, neighbour_centres: np.ndarray) -> np.ndarray:
    """Clockwise order (indices) of a node's edges by the local ordering system of Fig. 3.8.

    Parameters
    ----------
    centre : (3,) the node's centre
    neighbour_centres : (d, 3) the centres of its neighbours

    Returns
    -------
    (d,) int array: positions into ``neighbour_centres``, clockwise seen from the PCA plane's
    up-facing normal.
    """
    d = len(neighbour_centres)
    if d <= 2:
        return np.arange(d)
    pts = np.vstack([centre[None, :], neighbour_centres])
    X = pts - pts.mean(axis=0)
    w, U = np.linalg.eigh(X.T @ X)  # ascending eigenvalues
    normal, e1 = U[:, 0], U[:, 2]
    for axis in (2, 1, 0):
        if abs(normal[axis]) > 1e-9:
            if normal[axis] < 0:
                normal = -normal
            break
    e2 = np.cross(normal, e1)
    mids = 0.5 * (centre[None, :] + neighbour_centres) - centre[None, :]
    x, y = mids @ e1, mids @ e2
    ang = np.arctan2(y, x)
    ang = np.where(np.hypot(x, y) < 1e-9 * (1.0 + np.abs(mids).max()), 0.0, ang)
    # clockwise seen from +normal: decreasing angle; ties by position (stable)
    return np.lexsort((np.arange(d), -np.round(ang, 12)))


@dataclass
class DualGraph:
    """The dual G* of a shape graph, as arrays.

    Attributes
    ----------
    primal : (m, 2) int array
        Dual node k is the primal edge ``primal[k]`` (node indices of G, i < j).
    type_pairs : list of (str, str)
        Sorted type pair of each dual node.
    links : (l, 3) int array
        Dual edges ``(k1, k2, pivot)``: k1 < k2 consecutive around primal node ``pivot``.
    dummy : (r, 2) int array
        Dummy edges: dual node pairs at distance two in G*.
    node_types : list of str
        Types of the primal nodes (the cut search colours them).
    """

    primal: np.ndarray
    type_pairs: list[tuple[str, str]]
    links: np.ndarray
    dummy: np.ndarray
    node_types: list[str]

    @property
    def n(self) -> int:
        return len(self.primal)

    def csr(self, *, with_dummy: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Adjacency in CSR form ``(indptr, indices, is_dummy)``, neighbours sorted by index."""
        m = self.n
        rows = [self.links[:, 0], self.links[:, 1]]
        cols = [self.links[:, 1], self.links[:, 0]]
        flags = [np.zeros(len(self.links), np.int8)] * 2
        if with_dummy and len(self.dummy):
            rows += [self.dummy[:, 0], self.dummy[:, 1]]
            cols += [self.dummy[:, 1], self.dummy[:, 0]]
            flags += [np.ones(len(self.dummy), np.int8)] * 2
        r, c, f = np.concatenate(rows), np.concatenate(cols), np.concatenate(flags)
        order = np.lexsort((c, r))
        r, c, f = r[order], c[order], f[order]
        indptr = np.zeros(m + 1, dtype=np.int64)
        np.add.at(indptr, r + 1, 1)
        return np.cumsum(indptr), c.astype(np.int64), f

    def to_networkx(self, *, with_dummy: bool = False):
        """``networkx.Graph`` on dual node indices, attribute ``type`` (pair) and ``dummy`` on edges."""
        import networkx as nx

        G = nx.Graph()
        for k, t in enumerate(self.type_pairs):
            G.add_node(k, type=t)
        G.add_edges_from(((int(a), int(b), {"dummy": False, "pivot": int(p)}) for a, b, p in self.links))
        if with_dummy:
            G.add_edges_from(((int(a), int(b), {"dummy": True}) for a, b in self.dummy))
        return G


def dual_type_names(g: ShapeGraph) -> list[tuple[str, ...]]:
    """Type of every dual node: the sorted type pair of its primal edge, plus its connector kind
    when that is not ``contact`` (so a stud connection only matches a stud connection)."""
    return [tuple(sorted((g.types[a], g.types[b]))) + (() if k == "contact" else (k,)) for (a, b), k in zip(g.edges.tolist(), g.kinds)]  # type: ignore[arg-type, misc]


def dual_graph(g: ShapeGraph) -> DualGraph:
    """The dual shape graph G* of ``g`` with its dummy edges (see the module docstring)."""
    m = len(g.edges)
    centres = g.centres
    incident: list[list[tuple[int, int]]] = [[] for _ in range(g.n)]  # node -> [(neighbour, edge index)]
    for k, (a, b) in enumerate(g.edges.tolist()):
        incident[a].append((b, k))
        incident[b].append((a, k))
    links = []
    for v in range(g.n):
        inc = incident[v]
        d = len(inc)
        if d < 2:
            continue
        order = local_ordering(centres[v], centres[[u for u, _ in inc]])
        ring = [inc[i][1] for i in order]
        pairs = [(ring[0], ring[1])] if d == 2 else [(ring[i], ring[(i + 1) % d]) for i in range(d)]
        for a, b in pairs:
            links.append((min(a, b), max(a, b), v))
    L = np.asarray(links, dtype=np.int64).reshape(-1, 3)
    if len(L):  # two edges share at most one node, so a pair is linked at most once
        L = L[np.unique(L[:, :2], axis=0, return_index=True)[1]]
    if m and len(L):
        A = sp.coo_matrix((np.ones(len(L)), (L[:, 0], L[:, 1])), shape=(m, m)).tocsr()
        A = ((A + A.T) > 0).astype(np.int64)
        A2 = (A @ A) > 0
        A2 = A2 - A2.multiply(A > 0)  # not directly linked
        A2.setdiag(0)
        A2.eliminate_zeros()
        r, c = sp.triu(A2, k=1).nonzero()
        D = np.stack([r, c], axis=1).astype(np.int64)
        D = D[np.lexsort((D[:, 1], D[:, 0]))]
    else:
        D = np.zeros((0, 2), dtype=np.int64)
    return DualGraph(g.edges.copy(), dual_type_names(g), L, D, list(g.types))  # type: ignore[arg-type]
