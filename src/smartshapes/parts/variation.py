"""Many variations from one or two assemblies: iterated substitution, validated, deduplicated, ranked.

:func:`vary` runs the three modes of thesis 3.2.4 repeatedly, feeding results back as inputs
("Once a given cross-model replacement has been performed, two output objects are generated,
which can in turn be used as input", 3.2.4.1; in-object growth when S1 lies in S2, 3.2.4.2):

1. the rule table R is learned from the inputs;
2. each round takes the assemblies found so far, searches matching cuts (cross: between pairs,
   in and structural-without-B: within each), and tries them in a seeded random order, those
   whose S1 and S2 differ in size first (they always change the graph);
3. each substitution is kept only if it passes ``check`` against R (always, by construction),
   every global validator (:mod:`.validators`; a result may not show a problem that none of the
   inputs shows, so a validator the inputs already fail, e.g. LEGO axles overlapping wheels for
   ``no-collision``, only judges what the swap adds), the distortion threshold, and the user's
   constraints (parts that must stay, parts of which one must change), and if its typed shape
   graph is not isomorphic to an input or an earlier result (networkx VF2 with type matching,
   bucketed by a Weisfeiler-Lehman hash). The graph tests run before the geometry is built;
4. results are returned ranked by distortion score (best fit first).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.parts.assembly import Assembly
from smartshapes.parts.matching import DEFAULT_MAX_LENGTH, MatchingCut, matching_cuts
from smartshapes.parts.shape_graph import RuleTable, check, learn_rules
from smartshapes.parts.substitute import SwapResult, replace_substructure, substituted_graph
from smartshapes.parts.validators import get_validators, run_validators

__all__ = ["MODES", "Variation", "VariationReport", "vary", "IsomorphismIndex"]

MODES = ("cross", "in", "structural")


@dataclass
class Variation:
    """A valid, distinct result of :func:`vary`."""

    assembly: Assembly
    mode: str
    parents: tuple[str, ...]
    cut: dict[str, Any]
    swap: SwapResult
    round: int

    @property
    def distortion(self) -> float:
        return float(self.swap.distortion["score"])

    def summary(self) -> dict[str, Any]:
        return {**self.swap.summary(), "parents": list(self.parents), "cut": self.cut, "round": self.round}


@dataclass
class VariationReport:
    """Results and counts of a :func:`vary` run."""

    variations: list[Variation]
    rules: RuleTable
    counts: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"count": len(self.variations), "counts": dict(self.counts), "seconds": round(self.seconds, 3), "variations": [v.summary() for v in self.variations]}


class IsomorphismIndex:
    """Typed shape graphs seen so far; ``add`` says whether a graph is new (up to isomorphism with types)."""

    def __init__(self) -> None:
        self._buckets: dict[str, list[Any]] = {}

    @staticmethod
    def _key(g: Any) -> tuple[Any, str]:
        import networkx as nx

        G = g.to_networkx()
        return G, nx.weisfeiler_lehman_graph_hash(G, node_attr="type", iterations=3)

    def contains(self, g: Any) -> bool:
        """True when a graph isomorphic to ``g`` (types matched) was added."""
        import networkx as nx
        from networkx.algorithms.isomorphism import categorical_node_match

        G, h = self._key(g)
        match = categorical_node_match("type", None)
        for H in self._buckets.get(h, ()):
            if H.number_of_nodes() == G.number_of_nodes() and H.number_of_edges() == G.number_of_edges() and nx.is_isomorphic(G, H, node_match=match):
                return True
        return False

    def add(self, g: Any) -> bool:
        """Add ``g``; False (and nothing added) when an isomorphic graph is already there."""
        if self.contains(g):
            return False
        G, h = self._key(g)
        self._buckets.setdefault(h, []).append(G)
        return True


def _allowed(cut: MatchingCut, host_ids: list[str], keep: set[str], change: set[str]) -> bool:
    s = {host_ids[i] for i in cut.s1.tolist()}
    if keep and s & keep:
        return False
    if change and not (s & change):
        return False
    return True


def vary(
    a: Assembly,
    b: Assembly | None = None,
    *,
    mode: str = "cross",
    count: int = 10,
    seed: int = 0,
    q: int = 1,
    max_length: int = DEFAULT_MAX_LENGTH,
    rounds: int = 3,
    validators: Iterable[str] = ("connected",),
    max_distortion: float | None = None,
    keep: Iterable[str] = (),
    change: Iterable[str] = (),
    rules: RuleTable | None = None,
    max_cuts_per_pair: int = 200,
    time_budget: float | None = None,
    progress: bool = False,
) -> VariationReport:
    """Up to ``count`` distinct valid variations of ``a`` (and ``b``) in one of the three modes.

    Parameters
    ----------
    a, b : Assembly
        Inputs; ``cross`` needs ``b``; ``in`` varies each input on its own; ``structural``
        swaps between ``a`` and ``b`` when ``b`` is given, within ``a`` otherwise.
    mode : "cross", "in" or "structural"
    count : int
        Most variations returned.
    seed : int
        Seed of the order in which cuts are tried (same seed, same results).
    q, max_length : int
        Matching-cut search parameters (:func:`~smartshapes.parts.matching.matching_cuts`).
    rounds : int
        Results feed the next round as inputs this many times at most.
    validators : iterable of str
        Global validators (names in :data:`~smartshapes.parts.validators.VALIDATORS`).
    max_distortion : float, optional
        Reject swaps whose distortion score exceeds this.
    keep, change : iterables of part ids of ``a``
        User control (3.2.5.4): parts that must stay; parts of which at least one must be
        replaced. Only results whose host descends from ``a`` are made when either is given.
    rules : RuleTable, optional
        Default: learned from the inputs.
    max_cuts_per_pair : int
        Cuts tried per pair of assemblies (a seeded random sample).
    time_budget : float, optional
        Stop after this many seconds (results so far are returned).
    progress : bool
        Progress bar per round (stderr).
    """
    t0 = time.perf_counter()
    if mode not in MODES:
        raise BadInput(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if mode == "cross" and b is None:
        raise BadInput("cross-object variation needs two assemblies (A and B)")
    if not isinstance(count, (int, np.integer)) or count < 1:
        raise BadInput(f"count must be a positive integer, got {count!r}")
    if not isinstance(rounds, (int, np.integer)) or rounds < 1:
        raise BadInput(f"rounds must be a positive integer, got {rounds!r}")
    vals = get_validators(validators)
    keep, change = set(map(str, keep)), set(map(str, change))
    unknown = (keep | change) - set(a.graph.ids)
    if unknown:
        raise BadInput(f"part(s) {', '.join(sorted(unknown)[:5])} are not in {a.name}; --keep/--change take part ids of A")
    if keep & change:
        raise BadInput(f"part(s) {', '.join(sorted(keep & change)[:5])} cannot both stay and change")
    inputs = [a] + ([b] if b is not None else [])
    R = rules if rules is not None else learn_rules([x.graph for x in inputs])
    rng = np.random.default_rng(seed)
    seen = IsomorphismIndex()
    for x in inputs:
        seen.add(x.graph)
    baseline = set()
    for x in inputs:
        baseline |= set(run_validators(x, vals))
    counts = {"cuts": 0, "tried": 0, "duplicates": 0, "rule_violations": 0, "invalid": 0, "too_distorted": 0, "constrained": 0}
    results: list[Variation] = []
    origin = {id(a): "a"}
    if b is not None:
        origin[id(b)] = "b"
    pool: list[Assembly] = list(inputs)
    lineage: dict[int, str] = {id(x): origin[id(x)] for x in inputs}  # which input each host descends from
    structural = mode == "structural"
    constrained = bool(keep or change)
    done = False
    last_new: set[int] = set()
    for rnd in range(int(rounds)):
        if done:
            break
        jobs: list[tuple[Assembly, Assembly | None]] = []
        if mode == "cross" or (structural and b is not None):
            for i, x in enumerate(pool):
                for y in pool[i + 1 :]:
                    fresh_pair = rnd == 0 or id(x) in last_new or id(y) in last_new
                    if fresh_pair and lineage[id(x)] != lineage[id(y)]:
                        jobs.append((x, y))
        else:
            jobs = [(x, None) for x in pool if rnd == 0 or id(x) in last_new]
        new_pool: list[Assembly] = []
        order = rng.permutation(len(jobs)) if len(jobs) else np.zeros(0, np.int64)
        from smartshapes.core.progress import progress as _bar

        for j in _bar(order.tolist(), desc=f"vary {mode} round {rnd + 1}", enabled=progress, unit="pair"):
            if done or (time_budget is not None and time.perf_counter() - t0 > time_budget):
                done = True
                break
            x, y = jobs[int(j)]
            if y is not None and lineage[id(x)] == "b" and lineage[id(y)] == "a":
                x, y = y, x
            search = matching_cuts(x.graph, y.graph if y is not None else None, q=q, max_length=max_length)
            cuts = search.cuts
            counts["cuts"] += len(cuts)
            # cuts whose two subgraphs differ in size change the graph for sure: try them first
            sz = cuts.sizes() if hasattr(cuts, "sizes") else np.array([[len(c.s1), len(c.s2)] for c in cuts]).reshape(-1, 2)
            differ = np.flatnonzero(sz[:, 0] != sz[:, 1]) if len(cuts) else np.zeros(0, np.int64)
            alike = np.flatnonzero(sz[:, 0] == sz[:, 1]) if len(cuts) else np.zeros(0, np.int64)
            picked = np.concatenate([rng.permutation(differ), rng.permutation(alike)])[:max_cuts_per_pair] if len(cuts) else []
            for ci in picked:
                if done:
                    break
                cut = cuts[int(ci)]
                if constrained and lineage[id(x)] == "a" and not _allowed(cut, x.graph.ids, keep, change):
                    counts["constrained"] += 1
                    continue
                donor = x if y is None else y
                sides = [(x, cut.s1, cut.inside1, cut.outside1, donor, cut.s2, cut.inside2, cut.outside2, "b")]
                if y is not None:
                    sides.append((y, cut.s2, cut.inside2, cut.outside2, x, cut.s1, cut.inside1, cut.outside1, "a"))
                for host, sh, ih, oh, dn, sd, idn, odn, tag in sides:
                    if constrained and lineage[id(host)] != "a":
                        continue
                    counts["tried"] += 1
                    g0 = substituted_graph(host.graph, sh, oh, dn.graph, sd, idn)
                    if check(g0, R):
                        counts["rule_violations"] += 1
                        continue
                    if seen.contains(g0):
                        counts["duplicates"] += 1
                        continue
                    res = replace_substructure(host, sh, ih, oh, dn, sd, idn, odn, structural=structural, tag=tag if y is not None else f"c{rnd + 1}",
                                               name=f"{host.name}'", mode=mode if mode != "cross" else "cross")
                    if max_distortion is not None and res.distortion["score"] > max_distortion:
                        counts["too_distorted"] += 1
                        continue
                    if set(run_validators(res.assembly, vals)) - baseline:
                        counts["invalid"] += 1
                        continue
                    seen.add(res.assembly.graph)
                    k = len(results) + 1
                    res.assembly.graph.name = f"{mode}_{k:03d}"
                    lineage[id(res.assembly)] = lineage[id(host)]
                    results.append(Variation(res.assembly, mode, (host.name, dn.name), cut.to_dict(x.graph, (y or x).graph), res, rnd + 1))
                    new_pool.append(res.assembly)
                    if len(results) >= count:
                        done = True
                        break
        pool = pool + new_pool
        last_new = {id(x) for x in new_pool}
        if not new_pool:
            break
    results.sort(key=lambda v: (v.distortion, v.assembly.name))
    counts["variations"] = len(results)
    return VariationReport(results, R, counts, time.perf_counter() - t0)
