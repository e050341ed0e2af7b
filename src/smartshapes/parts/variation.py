"""Many variations from one or two assemblies: iterated substitution, judged, deduplicated, ranked.

:func:`vary` runs the three modes of thesis 3.2.4 repeatedly, feeding results back as inputs
("Once a given cross-model replacement has been performed, two output objects are generated,
which can in turn be used as input", 3.2.4.1; in-object growth when S1 lies in S2, 3.2.4.2):

1. the rule table R is learned from the inputs;
2. each round takes the assemblies found so far and walks the candidate pairs (S1, S2) of
   :func:`~smartshapes.parts.candidates.candidates` (cross: between pairs, in and
   structural-without-B: within each): whole substructures of one class, matching cuts of the
   substructure level graphs, substructures hanging by one or two connections, and the
   brick-level matching cuts of Algorithm 1, the levels taking turns;
   (candidates whose S1 overlaps what a kept result already replaced come last: the results
   spread over the model);
3. the cheap plausibility checks (:func:`~smartshapes.parts.plausibility.precheck`: disjoint,
   size, part count, box fit) drop a candidate before anything moves;
4. the substitution: for parts with connection geometry (LDraw), S2 is placed rigidly where its
   connectors clip onto the host's (:mod:`.docking`) and its connections to the host are found
   again from geometry (:func:`~smartshapes.parts.substitute.docked_substitution`); a candidate
   whose S1 clips on and whose S2 cannot is dropped. Other meshes are fitted along the cut by
   boundary frames and skinning (:func:`~smartshapes.parts.substitute.replace_substructure`);
5. a result is kept only if it passes ``check`` against R, does not look like an input or an
   earlier result (:func:`~smartshapes.parts.plausibility.geometry_key` and
   :func:`~smartshapes.parts.plausibility.looks_same`; plain meshes also by typed-graph
   isomorphism), passes the distortion threshold, every plausibility check
   (:func:`~smartshapes.parts.plausibility.assess`, its figures go into the variation's summary
   and ``vary.json``), the global validators (a result may not show a problem that none of the
   inputs shows) and the user's constraints (parts that must stay, parts of which one must
   change). For LDraw results the whole connection graph is then found again, as reading the
   result's ``.mpd`` would find it;
6. results are returned ranked by distortion score (best fit first; for docked results, the
   share of S1's docking sites that S2 does not land on).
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
from smartshapes.parts.plausibility import Bounds
from smartshapes.parts.validators import get_validators, run_validators

__all__ = ["MODES", "Variation", "VariationReport", "vary", "IsomorphismIndex", "Bounds"]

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
        return {
            "count": len(self.variations),
            "counts": dict(self.counts),
            "seconds": round(self.seconds, 3),
            "variations": [v.summary() for v in self.variations],
        }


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


def _allowed(s1: np.ndarray, host_ids: list[str], keep: set[str], change: set[str]) -> bool:
    s = {host_ids[i] for i in np.asarray(s1).tolist()}
    if keep and s & keep:
        return False
    if change and not (s & change):
        return False
    return True


def _cut_summary(g1, g2, cand) -> dict[str, Any]:
    """What ``vary.json`` says about a candidate: its level, S1 and S2 (ids and types), the cut."""
    if cand.cut is not None:
        d = cand.cut.to_dict(g1, g2)
    else:
        d = {
            "s1": [g1.ids[i] for i in cand.s1.tolist()],
            "s2": [g2.ids[i] for i in cand.s2.tolist()],
            "s1_types": _hist(g1, cand.s1),
            "s2_types": _hist(g2, cand.s2),
        }
    d["level"] = cand.level
    d.update({k: v for k, v in cand.info.items() if k not in d})
    return d


def _hist(g, nodes) -> dict[str, int]:
    out: dict[str, int] = {}
    for i in np.asarray(nodes).tolist():
        out[g.types[i]] = out.get(g.types[i], 0) + 1
    return dict(sorted(out.items()))


def _centre_transform(host: Assembly, s1: np.ndarray, donor: Assembly, s2: np.ndarray) -> np.ndarray:
    """The translation taking S2's box centre to S1's (placement when no connector docks)."""
    c1 = host.graph.bboxes[s1].reshape(-1, 3)
    c2 = donor.graph.bboxes[s2].reshape(-1, 3)
    T = np.eye(4)
    T[:3, 3] = 0.5 * (c1.min(axis=0) + c1.max(axis=0)) - 0.5 * (c2.min(axis=0) + c2.max(axis=0))
    return T


def _correspondence(host: Assembly, s1: np.ndarray, donor: Assembly, s2: np.ndarray):
    """(in_host, out_host, in_donor, out_donor) for a candidate without a matching cut: the boundary
    connections of S1 and of S2 paired by (inside type, outside type, kind), or None."""
    from smartshapes.parts.substructures import boundary_edges

    def sides(g, s):
        inside = np.zeros(g.n, dtype=bool)
        inside[s] = True
        rows = []
        for e in boundary_edges(g, s).tolist():
            a, b = g.edges[e]
            i, o = (a, b) if inside[a] else (b, a)
            rows.append(((g.types[i], g.types[o], g.kinds[e]), i, o))
        return sorted(rows)

    r1, r2 = sides(host.graph, s1), sides(donor.graph, s2)
    if not r1 or [x[0] for x in r1] != [x[0] for x in r2]:
        return None
    return (np.array([x[1] for x in r1]), np.array([x[2] for x in r1]), np.array([x[1] for x in r2]), np.array([x[2] for x in r2]))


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
    bounds: Bounds | None = None,
    levels: Iterable[str] | None = None,
) -> VariationReport:
    """Up to ``count`` distinct plausible variations of ``a`` (and ``b``) in one of the three modes.

    Parameters
    ----------
    a, b : Assembly
        Inputs; ``cross`` needs ``b``; ``in`` varies each input on its own; ``structural``
        swaps between ``a`` and ``b`` when ``b`` is given, within ``a`` otherwise.
    mode : "cross", "in" or "structural"
    count : int
        Most variations returned.
    seed : int
        Seed of the order in which candidates are tried (same seed, same results).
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
        Candidates tried per pair of assemblies (in the order of :func:`~smartshapes.parts.candidates.candidates`).
    time_budget : float, optional
        Stop after this many seconds (results so far are returned).
    progress : bool
        Progress bar per round (stderr).
    bounds : Bounds, optional
        The plausibility checks and their bounds (:mod:`.plausibility`; on by default: disjoint
        swaps, S1 and S2 at most half their model, part count within +-30 %, no new
        interpenetration, every attachment realised, one piece). ``Bounds(checks=())`` turns them off.
    levels : iterable of str, optional
        Candidate levels (:data:`~smartshapes.parts.candidates.LEVELS`); default all of them for
        assemblies with connection geometry (LDraw, tried with the most part types first),
        ``("cut", "bridge")`` for the others (tried with S1 and S2 of different sizes first).
    """
    from smartshapes.parts.candidates import LEVELS, candidates
    from smartshapes.parts.docking import dock
    from smartshapes.parts.plausibility import assess, geometry_key, looks_same, precheck
    from smartshapes.parts.substitute import docked_substitution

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
    bounds = bounds if bounds is not None else Bounds()
    keep, change = set(map(str, keep)), set(map(str, change))
    unknown = (keep | change) - set(a.graph.ids)
    if unknown:
        raise BadInput(f"part(s) {', '.join(sorted(unknown)[:5])} are not in {a.name}; --keep/--change take part ids of A")
    if keep & change:
        raise BadInput(f"part(s) {', '.join(sorted(keep & change)[:5])} cannot both stay and change")
    inputs = [a] + ([b] if b is not None else [])
    lego = all(x.has_connectors for x in inputs)
    if levels is None:
        levels = LEVELS if lego and mode != "structural" else ("cut", "bridge")
    cand_order = "types" if lego else "size"
    levels = tuple(levels)
    bad_levels = set(levels) - set(LEVELS)
    if bad_levels:
        raise BadInput(f"unknown candidate level(s) {', '.join(sorted(bad_levels))}; known: {', '.join(LEVELS)}")
    R = rules if rules is not None else learn_rules([x.graph for x in inputs])
    rng = np.random.default_rng(seed)
    seen_geo: dict[str, list[Assembly]] = {}
    for x in inputs:
        seen_geo.setdefault(geometry_key(x), []).append(x)
    seen_graph = IsomorphismIndex() if not lego else None
    if seen_graph is not None:
        for x in inputs:
            seen_graph.add(x.graph)
    baseline = set()
    for x in inputs:
        baseline |= set(run_validators(x, vals))
    counts: dict[str, int] = {
        "cuts": 0,
        "tried": 0,
        "duplicates": 0,
        "rule_violations": 0,
        "invalid": 0,
        "too_distorted": 0,
        "constrained": 0,
        "implausible": 0,
        **{f"rejected_{c}": 0 for c in bounds.checks},
    }
    results: list[Variation] = []
    origin = {id(a): "a"}
    if b is not None:
        origin[id(b)] = "b"
    pool: list[Assembly] = list(inputs)
    lineage: dict[int, str] = {id(x): origin[id(x)] for x in inputs}
    structural = mode == "structural"
    constrained = bool(keep or change)
    done = False
    last_new: set[int] = set()
    replaced: dict[int, set[int]] = {}  # host -> its parts already swapped out by a kept result
    from smartshapes.core.progress import progress as _bar

    y: Assembly | None  # a job's second object (None: a structural variation of one object)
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
        for j in _bar(order.tolist(), desc=f"vary {mode} round {rnd + 1}", enabled=progress, unit="pair"):
            if done or (time_budget is not None and time.perf_counter() - t0 > time_budget):
                done = True
                break
            x, y = jobs[int(j)]
            if y is not None and lineage[id(x)] == "b" and lineage[id(y)] == "a":
                x, y = y, x
            tried_here = 0
            gen = candidates(
                x.graph,
                None if y is None else y.graph,
                q=q,
                max_length=max_length,
                seed=int(rng.integers(2**31)),
                levels=levels,
                max_cuts=max_cuts_per_pair,
                order=cand_order,
                max_size_ratio=bounds.max_size_ratio if "fit" in bounds.checks else None,
            )
            for cand in _spread(gen, replaced, id(x)):
                if done or tried_here >= max_cuts_per_pair:
                    break
                if time_budget is not None and time.perf_counter() - t0 > time_budget:
                    done = True
                    break
                tried_here += 1
                counts["cuts"] += 1
                if constrained and lineage[id(x)] == "a" and not _allowed(cand.s1, x.graph.ids, keep, change):
                    counts["constrained"] += 1
                    continue
                donor = x if y is None else y
                sides = [(x, cand.s1, donor, cand.s2, "b")]
                if y is not None:
                    sides.append((y, cand.s2, x, cand.s1, "a"))
                for side, (host, sh, dn, sd, tag) in enumerate(sides):
                    if constrained and lineage[id(host)] != "a":
                        continue
                    counts["tried"] += 1
                    early = precheck(host, sh, dn, sd, in_object=y is None, bounds=bounds)
                    if early:
                        counts["implausible"] += 1
                        for k in early:
                            counts[f"rejected_{k}"] += 1
                        continue
                    res = _substitute(
                        host,
                        sh,
                        dn,
                        sd,
                        cand,
                        side,
                        lego=lego,
                        structural=structural,
                        tag=tag if y is not None else f"c{rnd + 1}",
                        mode=mode,
                        dock=dock,
                        docked=docked_substitution,
                    )
                    if res is None:
                        counts["invalid"] += 1
                        continue
                    g0 = res.assembly.graph
                    if check(g0, R):
                        counts["rule_violations"] += 1
                        continue
                    gk = geometry_key(res.assembly)
                    if any(looks_same(res.assembly, o) for o in seen_geo.get(gk, ())) or (seen_graph is not None and seen_graph.contains(g0)):
                        counts["duplicates"] += 1
                        continue
                    if max_distortion is not None and res.distortion["score"] > max_distortion:
                        counts["too_distorted"] += 1
                        continue
                    problems, figures = assess(host, sh, dn, sd, res.assembly, in_object=y is None, bounds=bounds, inputs=inputs, stop_early=True)
                    if problems:
                        counts["implausible"] += 1
                        for k in problems:
                            counts[f"rejected_{k}"] += 1
                        continue
                    if lego and not structural:
                        # the connections of the kept result: found again over the whole model, as
                        # loading its .mpd would find them (the search used the boundary only)
                        _reconnect(res.assembly)
                        if check(res.assembly.graph, R):
                            counts["rule_violations"] += 1
                            continue
                    if set(run_validators(res.assembly, vals)) - baseline or res.assembly.graph.n_components() > host.graph.n_components():
                        counts["invalid"] += 1
                        continue
                    seen_geo.setdefault(gk, []).append(res.assembly)
                    replaced.setdefault(id(host), set()).update(np.asarray(sh).tolist())
                    if seen_graph is not None:
                        seen_graph.add(g0)
                    n_kept = len(results) + 1
                    res.assembly.graph.name = f"{mode}_{n_kept:03d}"
                    res.info["plausibility"] = figures
                    lineage[id(res.assembly)] = lineage[id(host)]
                    summary = _cut_summary(x.graph, (y or x).graph, cand)
                    summary["host"] = "a" if host is x else "b"
                    results.append(Variation(res.assembly, mode, (host.name, dn.name), summary, res, rnd + 1))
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


def _spread(gen, replaced: dict[int, set[int]], host: int):
    """The candidates of ``gen``, those whose S1 overlaps parts a kept result already replaced in
    this host put off to the end: the first results then change different places of the model."""
    later = []
    for c in gen:
        if replaced.get(host) and not replaced[host].isdisjoint(np.asarray(c.s1).tolist()):
            later.append(c)
            continue
        yield c
    yield from later


def _reconnect(asm: Assembly) -> None:
    """Replace the graph's connections by those :func:`~smartshapes.parts.connections.ldraw_connections` finds."""
    from smartshapes.parts.connections import ldraw_connections

    g = asm.graph
    if asm.connectors is None:  # ldraw_connections would fail on None anyway: say why
        raise BadInput(f"{asm.name}: the connections are found from the parts' connectors, and this assembly has none")
    assert g.names is not None  # by construction: ShapeGraph.__post_init__ fills in the names
    desc = asm.meta.get("descriptions", {})
    E, K, stats = ldraw_connections(
        asm.connectors,
        asm.vertices,
        asm.faces,
        [desc.get(n, t) for n, t in zip(g.names, g.types)],
        contact_tol=float(asm.meta.get("contact_tol", 0.02)),
        local=asm.local,
        poses=g.poses if asm.local is not None else None,
    )
    g.edges, g.kinds = E, K
    g.__post_init__()
    asm.meta["connections"] = stats


def _substitute(
    host, s_host, donor, s_donor, cand, side: int, *, lego: bool, structural: bool, tag: str, mode: str, dock, docked
) -> SwapResult | None:
    """One substitution: docked rigidly for LDraw parts, skinned along the cut for meshes."""
    if lego and not structural:
        from smartshapes.parts.docking import docking_sites

        d = dock(host, s_host, donor, s_donor)
        if d is None:
            if len(docking_sites(host, s_host)[0]):
                return None  # S1 clips on through connectors, and S2 cannot clip on there
            T = _centre_transform(host, s_host, donor, s_donor)  # contact-only boundary: no site to dock at
        else:
            T = d.transform
        return docked(host, s_host, donor, s_donor, T, tag=tag, name=f"{host.name}'", mode=mode, docking=d)
    if cand.cut is not None:
        c = cand.cut
        if side == 0:
            ih, oh, idn, odn = c.inside1, c.outside1, c.inside2, c.outside2
        else:
            ih, oh, idn, odn = c.inside2, c.outside2, c.inside1, c.outside1
    else:
        corr = _correspondence(host, s_host, donor, s_donor)
        if corr is None:
            return None
        ih, oh, idn, odn = corr
    return replace_substructure(
        host,
        s_host,
        ih,
        oh,
        donor,
        s_donor,
        idn,
        odn,
        structural=structural,
        tag=tag,
        name=f"{host.name}'",
        mode=mode if mode != "cross" else "cross",
    )
