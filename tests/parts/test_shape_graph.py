"""Shape graphs and the rule table R (Fig. 3.10): learning, checking, JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from parts.helpers import fig1_toy_pair

from smartshapes.errors import BadFile, BadInput
from smartshapes.parts.shape_graph import RuleTable, ShapeGraph, check, graph_from_dict, graph_to_dict, learn_rules, load_rules, save_rules


def test_rules_are_the_union_of_the_type_pairs_seen_and_the_matrix_is_symmetric():
    g1, g2 = fig1_toy_pair()
    R = learn_rules([g1, g2])
    types, M = R.matrix()
    assert np.array_equal(M, M.T)
    assert R.allows("A", "Hub") and R.allows("Hub", "A") and R.allows("A", "B") and R.allows("Frame", "A")
    assert not R.allows("Hub", "Frame") and not R.allows("A", "C")
    assert set(types) == {"Hub", "A", "B", "C", "D", "E", "Frame"}
    assert R.sources == ["wheel", "spokes"]


def test_inputs_pass_their_own_rules_and_violations_are_found():
    g1, g2 = fig1_toy_pair()
    R = learn_rules([g1, g2])
    assert check(g1, R) == [] and check(g2, R) == []
    # a forbidden connection (Hub-Frame) is a rule violation and changes two docking signatures
    bad = ShapeGraph(g2.ids, g2.types, g2.bboxes, np.vstack([g2.edges, [[0, 6]]]), name="bad")
    kinds = sorted(v["kind"] for v in check(bad, R))
    assert kinds.count("rule") == 1 and kinds.count("dangling") == 2
    # removing a connection leaves two docking sites open
    open_ = ShapeGraph(g1.ids, g1.types, g1.bboxes, g1.edges[1:], name="open")
    v = check(open_, R)
    assert {x["kind"] for x in v} == {"dangling"} and any("open docking site" in x["message"] for x in v)
    unknown = ShapeGraph(g1.ids, ["Zeppelin"] + g1.types[1:], g1.bboxes, g1.edges, name="u")
    assert any(x["kind"] == "unknown-type" for x in check(unknown, R))


def test_graph_and_rules_round_trip_through_json(tmp_path):
    g1, g2 = fig1_toy_pair()
    d = json.loads(json.dumps(graph_to_dict(g1)))
    h = graph_from_dict(d)
    assert h.ids == g1.ids and h.types == g1.types and np.array_equal(h.edges, g1.edges) and np.allclose(h.bboxes, g1.bboxes)
    R = learn_rules([g1, g2])
    p = save_rules(R, tmp_path / "rules.json")
    R2 = load_rules(p)
    assert R2.pairs == R.pairs and R2.signatures == R.signatures


def test_malformed_graphs_and_rules_name_the_field():
    g1, _ = fig1_toy_pair()
    d = graph_to_dict(g1)
    d["nodes"][1]["id"] = d["nodes"][0]["id"]
    with pytest.raises(BadFile, match="used by two nodes"):
        graph_from_dict(d, where="g.json")
    d = graph_to_dict(g1)
    d["nodes"][2]["bbox"] = [[1, 1, 1], [0, 0, 0]]
    with pytest.raises(BadFile, match=r"nodes\[2\].*min <= max"):
        graph_from_dict(d, where="g.json")
    with pytest.raises(BadFile, match="not a shape graph"):
        graph_from_dict({"format": "other"}, where="g.json")
    with pytest.raises(BadFile, match=r"pairs\[0\]"):
        RuleTable.from_dict({"format": "smartshapes.parts.rules", "version": 1, "pairs": [["A"]]}, where="r.json")
    with pytest.raises(BadInput, match="used twice"):
        ShapeGraph(["a", "a"], ["T", "T"], np.zeros((2, 2, 3)), np.zeros((0, 2)))
