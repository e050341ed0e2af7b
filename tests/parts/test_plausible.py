"""Issue 12: variations of the shared LEGO sets that a builder would accept, measured on their geometry.

Every result is judged here by measurements made independently of ``vary``'s own bookkeeping:
the swapped sets from the cut the result records, mating connectors found again between the
inserted parts and the host parts S1 was attached to, solids overlapping, pieces counted, the
rule table checked, and the result compared with its input part by part.
"""

from __future__ import annotations

import numpy as np
import pytest

from parts.helpers import model_path
from shared_data import require_shared

from smartshapes.parts.assembly import load_assembly
from smartshapes.parts.connectors import Connectors, find_mates
from smartshapes.parts.plausibility import interpenetrations, looks_same
from smartshapes.parts.shape_graph import check
from smartshapes.parts.variation import vary

_CONNECTOR_KINDS = {"stud", "pin", "axle", "wheelpin", "bar"}


@pytest.fixture(scope="module")
def sets():
    return {k: load_assembly(model_path(k)) for k in ("tractor", "eb", "truck", "crossing")}


@pytest.fixture(scope="module")
def in_truck(sets):
    return vary(sets["truck"], mode="in", count=5, seed=0)


@pytest.fixture(scope="module")
def in_crossing(sets):
    return vary(sets["crossing"], mode="in", count=5, seed=0)


@pytest.fixture(scope="module")
def cross_tractors(sets):
    return vary(sets["tractor"], sets["eb"], mode="cross", count=5, seed=0)


def _attachment_errors(host, res, v) -> list[str]:
    """Host parts S1 was attached to through connectors that no inserted part mates (1 LDU, 2 degrees)."""
    g, gr = host.graph, res.graph
    s1 = {g.index(i) for i in v.swap.removed}
    inserted = {gr.index(i) for i in v.swap.inserted}
    need = {}
    for (a, b), k in zip(g.edges.tolist(), g.kinds):
        if (a in s1) != (b in s1):
            o = b if a in s1 else a
            need.setdefault(g.ids[o], set()).add(k)
    problems = []
    for pid, kinds in need.items():
        r = gr.index(pid)
        items = [res.connectors[r].transformed(np.eye(4), owner=r)] + [res.connectors[k].transformed(np.eye(4), owner=k) for k in inserted]
        C = Connectors.concat(items)
        m, f, pe, ae = find_mates(C, pos_tol=1.0, angle_tol=2.0)
        cross = (C.owner[m] == r) != (C.owner[f] == r)
        if kinds & _CONNECTOR_KINDS:
            if not cross.any():
                problems.append(f"{pid} is not clipped to the inserted parts")
        elif not any((a == r and b in inserted) or (b == r and a in inserted) for a, b in gr.edges.tolist()):
            problems.append(f"{pid} does not touch the inserted parts")
    return problems


def _judge(rep, hosts: dict[str, object]) -> list[dict]:
    """Per variation: its measured figures (all must hold for a plausible result)."""
    out = []
    hosts = dict(hosts)
    for v in rep.variations:  # a later round may vary an earlier result
        hosts.setdefault(v.assembly.name, v.assembly)
    for v in rep.variations:
        host = hosts[v.parents[0]]
        res = v.assembly
        s1 = set(v.swap.removed)
        s2 = set(v.cut["s2"] if v.cut.get("host") == "a" else v.cut["s1"])
        g = host.graph
        inserted = [res.graph.index(i) for i in v.swap.inserted]
        out.append(
            {
                "name": res.name,
                "disjoint": not (s1 & s2) if v.mode == "in" else True,
                "at_most_half": len(s1) <= g.n / 2 and len(v.swap.inserted) <= hosts[v.parents[1]].graph.n / 2,
                "part_count_ok": abs(res.n / g.n - 1) <= 0.3,
                "new_interpenetrations": len(interpenetrations(res, np.array(inserted), inputs=list(hosts.values()))),
                "unattached": _attachment_errors(host, res, v),
                "pieces_ok": res.graph.n_components() <= g.n_components(),
                "rules_ok": check(res.graph, rep.rules) == [],
                "changed": not looks_same(res, host),
                "types": (len(set(v.cut["s1_types"])), len(set(v.cut["s2_types"]))),
            }
        )
    return out


def _plausible(f: dict) -> bool:
    return (
        f["disjoint"]
        and f["at_most_half"]
        and f["part_count_ok"]
        and f["new_interpenetrations"] == 0
        and not f["unattached"]
        and f["pieces_ok"]
        and f["rules_ok"]
        and f["changed"]
    )


@pytest.mark.parametrize("key", ["truck", "crossing"])
def test_in_object_variations_of_the_truck_and_the_crossing_are_plausible(key, sets, in_truck, in_crossing):
    rep = in_truck if key == "truck" else in_crossing
    host = sets[key]
    figures = _judge(rep, {host.name: host})
    assert len(figures) >= 3, rep.counts
    bad = [f for f in figures if not _plausible(f)]
    assert not bad, bad
    # at least one swaps a substructure of two or more part types for another
    assert any(min(f["types"]) >= 2 for f in figures), [f["types"] for f in figures]
    # the results differ from each other too, part by part
    vs = rep.variations
    assert not any(looks_same(vs[i].assembly, vs[j].assembly) for i in range(len(vs)) for j in range(i + 1, len(vs)))


def test_cross_object_variations_between_the_tractors_are_plausible(sets, cross_tractors):
    a, b = sets["tractor"], sets["eb"]
    figures = _judge(cross_tractors, {a.name: a, b.name: b})
    assert len(figures) >= 3, cross_tractors.counts
    bad = [f for f in figures if not _plausible(f)]
    assert not bad, bad


def test_the_figures_in_vary_json_are_reported_for_every_variation(in_truck):
    d = in_truck.to_dict()
    for v in d["variations"]:
        p = v["plausibility"]
        assert p["disjoint"] and p["interpenetrations"] == 0 and p["attachments"]["realised"] == p["attachments"]["needed"]
        assert p["attachments"]["max_position_error"] <= 1.0 and p["attachments"]["max_angle_error"] <= 2.0
        assert {"s1_fraction", "s2_fraction", "part_count_change", "size_ratio", "pieces"} <= set(p)
        assert v["cut"]["level"] in ("substructure", "level", "bridge", "cut")
    assert d["counts"]["implausible"] >= 0 and any(k.startswith("rejected_") for k in d["counts"])


def test_without_the_checks_the_absurd_swaps_of_the_issue_come_back(sets):
    """The checks are what removes them: off, some swap replaces more than half the model or
    leaves parts interpenetrating or unattached."""
    from smartshapes.parts.plausibility import Bounds, assess

    host = sets["crossing"]
    rep = vary(host, mode="in", count=6, seed=0, bounds=Bounds(checks=()), levels=("cut",), max_cuts_per_pair=60)
    judged = []
    for v in rep.variations:
        s1 = np.array([host.graph.index(i) for i in v.swap.removed])
        s2 = np.array([host.graph.index(i) for i in (v.cut["s2"] if v.cut.get("host") == "a" else v.cut["s1"])])
        problems, _ = assess(host, s1, host, s2, v.assembly, in_object=True, inputs=[host])
        judged.append(problems)
    assert rep.variations and any(judged), "with the checks off, some result should be implausible"


def test_the_mpd_of_a_variation_reads_back_to_the_same_graph(in_crossing, tmp_path):
    from smartshapes.parts.ldraw_write import save_mpd

    lib = require_shared("ldraw")
    for v in in_crossing.variations[:2]:
        g = v.assembly.graph
        p = save_mpd(v.assembly, tmp_path / f"{g.name}.mpd")
        back = load_assembly(p, library=lib).graph

        def key(h, i):
            return (h.names[i].lower(), int(h.codes[i]), tuple(np.round(h.poses[i], 3).ravel().tolist()))

        ka = sorted(key(g, i) for i in range(g.n))
        kb = sorted(key(back, i) for i in range(back.n))
        assert ka == kb
        ea = sorted(tuple(sorted((key(g, a), key(g, b)))) + (k,) for (a, b), k in zip(g.edges.tolist(), g.kinds))
        eb = sorted(tuple(sorted((key(back, a), key(back, b)))) + (k,) for (a, b), k in zip(back.edges.tolist(), back.kinds))
        assert ea == eb
        # the sub-model tree is kept: the swapped minifig is still a sub-model
        assert len(back.substructures) == len(g.substructures)


@pytest.mark.parametrize("seed", [1, 2])
def test_other_seeds_give_plausible_variations_too(sets, seed):
    for key in ("truck", "crossing"):
        host = sets[key]
        figures = _judge(vary(host, mode="in", count=3, seed=seed), {host.name: host})
        assert len(figures) >= 3 and all(_plausible(f) for f in figures), (key, figures)
    a, b = sets["tractor"], sets["eb"]
    figures = _judge(vary(a, b, mode="cross", count=3, seed=seed), {a.name: a, b.name: b})
    assert len(figures) >= 3 and all(_plausible(f) for f in figures), figures
