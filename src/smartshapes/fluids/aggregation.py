"""Aggregation of frame features into space-time features (thesis 4.3.3.4, Eq. 4.22, Algorithm 3).

The graph ``G`` has one node per frame feature and one oriented edge ``e_ij`` for every pair
``(C_i^t, C_j^{t+1})`` of consecutive frames, with the matching cost of Eq. 4.22::

    ω_ij = ω_d (d_ij / l)² + ω_s (s_ij / l²)² + ω_v (v_ij / l³)²

``d`` the distance between centres of mass, ``s`` the difference of areas, ``v`` the difference of
volumes (only when both features are closed; the term is 0 otherwise), ``l = L(M)`` the diagonal
of the bounding box of the whole sequence, weights (0.6, 0.2, 0.2).

Decisions (tested in ``tests/fluids/test_aggregation.py``):

* **Threshold.** Edges whose cost is *above* ``epsilon`` are dropped (the reading of the caption of
  Fig. 4.25; the text's "below" would keep only bad matches). The thesis's ``ε = 0.3 × l`` mixes a
  length with a dimensionless cost; the default here is ``epsilon = 0.01``, the cost of a jump of
  about 13 % of the scene's diagonal between two frames at equal area. ``epsilon="thesis"`` (CLI
  ``--thesis-threshold``) takes the thesis's value literally, the number ``0.3 × l`` (0.48 on the
  shared drop splash: it lets a frame feature link to one up to ~90 % of the scene away, so fewer,
  longer features, some of them jumping between unrelated droplets). Both readings are compared on
  the shared sequences in BENCHMARKS.md (``bench/fluids_aggregation.py``).
* **Path cover.** Algorithm 3 adds edges by increasing cost when "both endpoints have fewer than two
  neighbours"; with undirected degrees a feature could link to two features of the next frame
  (a path t+1 <- t -> t+1). Here an edge is added when its tail has **no successor yet** and its
  head **no predecessor yet**, which makes every component of the output a path going forward in
  time (a greedy minimum-cost matching between consecutive frames). Ties are broken by the order
  of the nodes, so the result is deterministic.
* **Merges.** A space-time feature may mix closed and open frame features (4.3.4: "an isolated drop
  falling into a larger body of water and becoming a detail of this larger surface"; Fig. 4.29's
  crown feature "combines both the fall of a drop and the resulting splash"), so by default edges
  between a closed and an open frame feature are kept. ``link_closed_open=False`` drops them: a
  drop's feature then ends when it touches the surface and the splash starts a feature of its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.fluids.segmentation import FrameFeature

__all__ = [
    "DEFAULT_WEIGHTS",
    "DEFAULT_EPSILON",
    "THESIS_EPSILON_FACTOR",
    "resolve_epsilon",
    "SpaceTimeFeature",
    "edge_costs",
    "path_cover",
    "aggregate",
]

DEFAULT_WEIGHTS = (0.6, 0.2, 0.2)
DEFAULT_EPSILON = 0.01
#: The thesis's threshold "0.3 x l" (4.3.3.4), read literally: epsilon = THESIS_EPSILON_FACTOR * L(M).
THESIS_EPSILON_FACTOR = 0.3


def resolve_epsilon(epsilon: float | str, l: float) -> float:
    """The aggregation threshold as a number: ``epsilon`` itself, or ``0.3 * l`` for ``"thesis"`` (module docstring)."""
    if isinstance(epsilon, str):
        if epsilon == "thesis":
            return THESIS_EPSILON_FACTOR * float(l)
        if epsilon == "default":
            return DEFAULT_EPSILON
        raise BadInput(f"aggregation threshold must be a number, 'thesis' or 'default', got {epsilon!r}")
    if isinstance(epsilon, bool) or not isinstance(epsilon, (int, float, np.floating, np.integer)) or not np.isfinite(epsilon) or epsilon < 0:
        raise BadInput(f"the aggregation threshold epsilon must be a non-negative number, got {epsilon!r}")
    return float(epsilon)


@dataclass(frozen=True)
class SpaceTimeFeature:
    """A path of frame features in consecutive frames (thesis: ``F_i = (F_i^t)``).

    Attributes
    ----------
    id : int
        Stable identifier in its feature set (ordered by first frame, then by first frame feature).
    nodes : tuple of (frame, index)
        The frame features, one per frame from ``first_frame`` to ``last_frame``.
    """

    id: int
    nodes: tuple[tuple[int, int], ...]

    @property
    def first_frame(self) -> int:
        return self.nodes[0][0]

    @property
    def last_frame(self) -> int:
        return self.nodes[-1][0]

    @property
    def frames(self) -> list[int]:
        return [t for t, _ in self.nodes]

    def __len__(self) -> int:
        return len(self.nodes)

    def index_at(self, frame: int) -> int | None:
        """The frame-feature index at ``frame``, or None outside the feature's lifetime."""
        if not self.first_frame <= frame <= self.last_frame:
            return None
        return self.nodes[frame - self.first_frame][1]


def _check_weights(weights: Sequence[float]) -> tuple[float, float, float]:
    try:
        w = tuple(float(x) for x in weights)
    except (TypeError, ValueError):
        raise BadInput(f"cost weights must be three numbers (w_d, w_s, w_v), got {weights!r}") from None
    if len(w) != 3 or not all(np.isfinite(x) and x >= 0 for x in w):
        raise BadInput(f"cost weights must be three finite non-negative numbers (w_d, w_s, w_v), got {weights!r}")
    return w  # type: ignore[return-value]


def edge_costs(a: Sequence[FrameFeature], b: Sequence[FrameFeature], l: float, weights: Sequence[float] = DEFAULT_WEIGHTS) -> np.ndarray:
    """Costs ω_ij (Eq. 4.22) of every edge from the features ``a`` of frame t to ``b`` of frame t+1.

    Parameters
    ----------
    a, b : frame features of two consecutive frames
    l : float, the characteristic length ``L(M)`` (> 0)
    weights : (ω_d, ω_s, ω_v)

    Returns
    -------
    (len(a), len(b)) float64 array, dimensionless.
    """
    wd, ws, wv = _check_weights(weights)
    if not np.isfinite(l) or l <= 0:
        raise BadInput(f"the characteristic length l must be positive, got {l!r}")
    if not a or not b:
        return np.zeros((len(a), len(b)))
    ca = np.array([f.centroid for f in a])
    cb = np.array([f.centroid for f in b])
    d = np.linalg.norm(ca[:, None, :] - cb[None, :, :], axis=2)  # d_ij
    s = np.abs(np.array([f.area for f in a])[:, None] - np.array([f.area for f in b])[None, :])  # s_ij
    closed = np.array([f.closed for f in a])[:, None] & np.array([f.closed for f in b])[None, :]
    va = np.array([f.volume if f.closed else 0.0 for f in a])
    vb = np.array([f.volume if f.closed else 0.0 for f in b])
    v = np.where(closed, np.abs(va[:, None] - vb[None, :]), 0.0)  # v_ij only when both are closed
    return wd * (d / l) ** 2 + ws * (s / l**2) ** 2 + wv * (v / l**3) ** 2  # Eq. 4.22


def path_cover(tails: np.ndarray, heads: np.ndarray, costs: np.ndarray, n_nodes: int) -> np.ndarray:
    """Greedy minimum-cost vertex-disjoint path cover (Algorithm 3, one successor / one predecessor).

    Parameters
    ----------
    tails, heads : (e,) int, edge endpoints (node ids in 0..n_nodes-1); every edge goes forward in time
    costs : (e,) float
    n_nodes : int

    Returns
    -------
    successor : (n_nodes,) int64, the next node on each node's path, -1 at the end of a path.
    """
    tails = np.asarray(tails, dtype=np.int64)
    heads = np.asarray(heads, dtype=np.int64)
    costs = np.asarray(costs, dtype=np.float64)
    if not (tails.shape == heads.shape == costs.shape) or tails.ndim != 1:
        raise BadInput("path_cover: tails, heads and costs must be 1-D arrays of the same length")
    if tails.size and (min(tails.min(), heads.min()) < 0 or max(tails.max(), heads.max()) >= n_nodes):
        raise BadInput(f"path_cover: edge endpoints must be node ids in 0..{n_nodes - 1}")
    order = np.lexsort((heads, tails, costs))  # sort(E_in): ascending cost, ties by node order
    successor = np.full(n_nodes, -1, dtype=np.int64)
    has_pred = np.zeros(n_nodes, dtype=bool)
    for e in order:  # Algorithm 3
        t, h = tails[e], heads[e]
        if successor[t] < 0 and not has_pred[h]:  # out-degree(tail) = 0 and in-degree(head) = 0
            successor[t] = h
            has_pred[h] = True
    return successor


def aggregate(
    frames: Sequence[Sequence[FrameFeature]],
    l: float,
    *,
    epsilon: float = DEFAULT_EPSILON,
    weights: Sequence[float] = DEFAULT_WEIGHTS,
    link_closed_open: bool = True,
) -> list[SpaceTimeFeature]:
    """Space-time features of a sequence's frame features (graph, Eq. 4.22 costs, Algorithm 3).

    Parameters
    ----------
    frames : for each frame t, its frame features (``frames[t][k].index == k``)
    l : float, ``L(M)``, the diagonal of the sequence's bounding box
    epsilon : float, edges whose cost is above it are dropped
    weights : (ω_d, ω_s, ω_v)
    link_closed_open : bool, keep edges between a closed and an open frame feature (module docstring)

    Returns
    -------
    list of SpaceTimeFeature, ordered by first frame then first frame-feature index, ids 0, 1, ...
    """
    if isinstance(epsilon, bool) or not np.isfinite(epsilon) or epsilon < 0:
        raise BadInput(f"the aggregation threshold epsilon must be a non-negative number, got {epsilon!r}")
    offsets = np.concatenate([[0], np.cumsum([len(f) for f in frames])]).astype(np.int64)
    n = int(offsets[-1])
    tails, heads, costs = [], [], []
    for t in range(len(frames) - 1):
        w = edge_costs(frames[t], frames[t + 1], l, weights)
        if not link_closed_open and len(w):
            ca = np.array([f.closed for f in frames[t]])
            cb = np.array([f.closed for f in frames[t + 1]])
            w = np.where(ca[:, None] != cb[None, :], np.inf, w)
        i, j = np.nonzero(w <= epsilon)  # edges with a cost above the threshold are discarded
        tails.append(offsets[t] + i)
        heads.append(offsets[t + 1] + j)
        costs.append(w[i, j])
    cat = lambda xs, dt: np.concatenate(xs).astype(dt) if xs else np.zeros(0, dt)
    succ = path_cover(cat(tails, np.int64), cat(heads, np.int64), cat(costs, np.float64), n)
    has_pred = np.zeros(n, dtype=bool)
    has_pred[succ[succ >= 0]] = True
    frame_of = np.repeat(np.arange(len(frames)), np.diff(offsets))
    local = np.arange(n) - offsets[frame_of]
    out: list[SpaceTimeFeature] = []
    for start in np.flatnonzero(~has_pred):  # node ids are ordered by (frame, index)
        nodes = []
        v = int(start)
        while v >= 0:
            nodes.append((int(frame_of[v]), int(local[v])))
            v = int(succ[v])
        out.append(SpaceTimeFeature(len(out), tuple(nodes)))
    return out
