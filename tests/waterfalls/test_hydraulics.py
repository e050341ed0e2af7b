"""The hydraulic graph G: node types and flows (Eqs. 4.1-4.2, pools), conserved everywhere."""

from __future__ import annotations

import numpy as np
import pytest

from waterfalls.waterfall_scenes import hugo_network, net_from, plane_terrain
from smartshapes.examples.waterfall_scene import example_network
from smartshapes.waterfalls.hydraulics import build_hydraulic_graph
from smartshapes.waterfalls.slope import correct_slopes


def _graph(net, T=None):
    return build_hydraulic_graph(correct_slopes(net, T or plane_terrain((80, 80), slope=(0, 0))))


def test_branch_repartition_follows_eq_4_1_and_4_2():
    # one inflow heading east, three outflows at 0, 90 and 180 - 45 degrees
    pts = {"s": (10, 40, 50.0), "j": (40, 40, 40.0), "e": (70, 40, 0.0), "n": (40, 70, 0.0), "w": (19, 61, 0.0)}
    net = net_from(
        pts,
        [
            ("in", "contact", ["s", "j"], {"flow": 3.0}),
            ("east", "contact", ["j", "e"]),
            ("north", "contact", ["j", "n"]),
            ("back", "contact", ["j", "w"]),
        ],
    )
    G = _graph(net)
    u = np.array([1.0, 0.0])
    v = {"east": np.array([1, 0.0]), "north": np.array([0, 1.0]), "back": np.array([-1, 1.0]) / np.sqrt(2)}
    w = {k: 1 + u @ d for k, d in v.items()}  # Eq. 4.1
    tot = sum(w.values())
    for k in v:
        assert G.arc_of(k).flow == pytest.approx(3.0 * w[k] / tot)  # Eq. 4.2
    assert G.nodes["j"].type == "branch" and G.nodes["s"].type == "source" and G.nodes["e"].type == "well"


def test_two_inflows_each_share_by_their_own_direction():
    pts = {"a": (10, 10, 50.0), "b": (10, 70, 50.0), "j": (40, 40, 40.0), "x": (70, 10, 0.0), "y": (70, 70, 0.0)}
    net = net_from(
        pts,
        [
            ("ia", "contact", ["a", "j"], {"flow": 2.0}),
            ("ib", "contact", ["b", "j"], {"flow": 1.0}),
            ("ox", "contact", ["j", "x"]),
            ("oy", "contact", ["j", "y"]),
        ],
    )
    G = _graph(net)
    s = 1 / np.sqrt(2)
    ua, ub = np.array([s, s]), np.array([s, -s])
    vx, vy = np.array([s, -s]), np.array([s, s])
    fx = 2.0 * (1 + ua @ vx) / ((1 + ua @ vx) + (1 + ua @ vy)) + 1.0 * (1 + ub @ vx) / ((1 + ub @ vx) + (1 + ub @ vy))
    assert G.arc_of("ox").flow == pytest.approx(fx)
    assert G.arc_of("ox").flow + G.arc_of("oy").flow == pytest.approx(3.0)


def test_pools_split_equally_unless_strengths_are_set():
    pts = {"a": (10, 40, 60.0), "c": (40, 40), "o1": (70, 60, 0.0), "o2": (70, 20, 0.0), "o3": (40, 75, 0.0)}
    for k in range(6):
        pts[f"q{k}"] = (40 + 8 * np.cos(k), 40 + 8 * np.sin(k), 30.0)
    pts["c"] = (40, 40, 30.0)
    base = [("in", "contact", ["a", "c"], {"flow": 6.0}), ("p", "pool", [f"q{k}" for k in range(6)])]
    outs = [("x1", "contact", ["q0", "o1"]), ("x2", "contact", ["q5", "o2"]), ("x3", "contact", ["q2", "o3"])]
    G = _graph(net_from(pts, base + outs))
    assert [G.arc_of(k).flow for k in ("x1", "x2", "x3")] == pytest.approx([2.0, 2.0, 2.0])
    outs[0] = ("x1", "contact", ["q0", "o1"], {"strength": 4.0})
    G = _graph(net_from(pts, base + outs))
    assert [G.arc_of(k).flow for k in ("x1", "x2", "x3")] == pytest.approx([4.0, 1.0, 1.0])
    assert G.nodes["pool:p"].type == "pool"


@pytest.mark.parametrize("name", ["hugo", "frontrange", "zion", "exploradores"])
def test_flow_is_conserved_at_every_node_on_real_terrains(dem, name):
    T = dem(name)
    net = hugo_network() if name == "hugo" else example_network(T, seed=2, max_controllers=15, falls=2)
    G = build_hydraulic_graph(correct_slopes(net, T))
    for n in G.nodes.values():
        fin = sum(G.arcs[i].flow for i in n.arcs_in)
        fout = sum(G.arcs[i].flow for i in n.arcs_out)
        if n.arcs_in and n.arcs_out:
            assert abs(fin - fout) <= 1e-9 * max(1.0, fin)
        assert all(G.arcs[i].flow > 0 for i in n.arcs_out)
    assert max(G.conservation_errors().values(), default=0.0) <= 1e-9
