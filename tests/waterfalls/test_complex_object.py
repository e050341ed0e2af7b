"""The controller network of 4.2 as a complex object of 3.1 (Element hierarchy + core CoherencyChecks).

On the network ``smartshapes waterfalls example`` writes on the shared Zion DEM: its hierarchy is
coherent (every control point under a controller that uses it, in its order), its flows are
conserved at every node as a core check that passes, and broken copies (a flow not conserved, a
point off the terrain) are reported by the core check runner with the old checks' messages.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from shared_data import require_shared
from smartshapes.cli import main
from smartshapes.core.io import describe
from smartshapes.errors import BadInput
from smartshapes.waterfalls.complex_object import NETWORK_CHECKS
from smartshapes.waterfalls.controllers import load_scene
from smartshapes.waterfalls.export import network_json
from smartshapes.waterfalls.hydraulics import build_hydraulic_graph
from smartshapes.waterfalls.network import build_waterfall_network
from smartshapes.waterfalls.pipeline import check_scene, scene_object
from smartshapes.waterfalls.slope import correct_slopes
from waterfalls.waterfall_scenes import DEMS


@pytest.fixture(scope="module")
def zion_scene(tmp_path_factory, dem):
    """(terrain, SCENE.json path, network) of ``smartshapes waterfalls example`` on Zion."""
    tif = require_shared("terrain", DEMS["zion"])
    out = tmp_path_factory.mktemp("zion") / "scene.json"
    assert main(["-q", "waterfalls", "example", "--terrain", str(tif), "-o", str(out), "--seed", "0", "--falls", "1"]) == 0
    return dem("zion"), out, load_scene(out)


@pytest.fixture(scope="module")
def zion_built(zion_scene):
    T, _, net = zion_scene
    corrected = correct_slopes(net, T)
    graph = build_hydraulic_graph(corrected)
    return corrected, graph, build_waterfall_network(corrected, graph, T)


def test_zion_network_is_a_coherent_hierarchy_of_controllers_and_points(zion_scene):
    T, _, net = zion_scene
    root = net.as_complex_object(T)
    assert root.type == "controller_network" and root.parent is None
    ctrls = [e for e in root.children if e.type == "controller"]
    assert [e.id for e in ctrls] == list(net.controllers)
    for e in ctrls:
        c = net.controllers[e.id]
        assert e.params["kind"] == c.type
        kids = [k for k in e.children]
        assert [k.params["point"] for k in kids] == list(c.points)  # in the controller's (upstream first) order
        for k in kids:
            assert k.type == "control_point" and k.parent is e and k.is_simple
            np.testing.assert_array_equal(k.params["xy"], net.points[k.params["point"]].xy)
    used = {k.params["point"] for k in root.of_type("control_point")}
    assert used == set(net.used_points())
    assert NETWORK_CHECKS.violations(root) == []  # on the terrain, over data, (heights as written) downhill


def test_flow_is_conserved_at_every_zion_node_as_a_core_check(zion_built):
    corrected, graph, W = zion_built
    root = scene_object(corrected, graph, W)
    nodes = root.of_type("node")
    assert {n.params["node"] for n in nodes} == set(graph.nodes)
    inner = [n for n in graph.nodes.values() if n.arcs_in and n.arcs_out]
    assert inner, "the example network has junctions"
    measured = NETWORK_CHECKS.measure(root)
    assert measured["controller_network.flow_conservation"] <= 1e-9 * max(n.inflow for n in graph.nodes.values())
    # the check measures what the arcs carry: recompute the balances from G directly
    for n in inner:
        fin, fout = sum(graph.arcs[i].flow for i in n.arcs_in), sum(graph.arcs[i].flow for i in n.arcs_out)
        assert abs(fin - fout) <= 1e-9 * max(1.0, fin)
    assert not [v for v in NETWORK_CHECKS.violations(root) if v.check == "controller_network.flow_conservation"]


def test_a_flow_not_conserved_is_reported_by_the_core_runner(zion_built):
    corrected, graph, W = zion_built
    graph = build_hydraulic_graph(corrected)  # a private copy to break
    node = next(n for n in graph.nodes.values() if n.arcs_in and n.arcs_out)
    fin = sum(graph.arcs[i].flow for i in node.arcs_in)
    graph.arcs[node.arcs_out[0]].flow += 0.25
    fout = sum(graph.arcs[i].flow for i in node.arcs_out)
    v = [x for x in NETWORK_CHECKS.violations(scene_object(corrected, graph, W)) if x.check == "controller_network.flow_conservation"]
    assert len(v) == 1 and v[0].magnitude == pytest.approx(0.25, abs=1e-12) and v[0].unit == " m^3/s"
    assert v[0].detail == f"node {node.id!r}: {fin:.6g} m^3/s in, {fout:.6g} m^3/s out; flow is not conserved"
    # the old entry points read the same numbers
    assert graph.conservation_errors()[node.id] == pytest.approx(0.25, abs=1e-12)
    rep = check_scene(corrected, graph, W)
    assert rep["conservation"]["worst_m3s"] == pytest.approx(0.25, abs=1e-12) and not rep["ok"]


def test_a_point_off_the_terrain_is_reported_with_the_old_message(zion_scene):
    T, _, net = zion_scene
    broken = net.copy()
    pid = broken.used_points()[3]
    xs, ys = T.hm.cell_centers()
    x, y = float(xs[-1]) + 400.0, float(broken.points[pid].xy[1])
    broken.move_point(pid, (x, y))
    old = (
        f"point {pid!r} at ({x:.2f}, {y:.2f}) is off the terrain "
        f"(x {xs[0]:.2f}..{xs[-1]:.2f}, y {ys[-1]:.2f}..{ys[0]:.2f}); coordinates are terrain metres"
    )
    with pytest.raises(BadInput) as e:
        broken.validate_on(T)
    assert str(e.value) == old
    v = [x for x in NETWORK_CHECKS.violations(broken.as_complex_object(T)) if x.check == "control_point.on_terrain"]
    users = [c.id for c in broken.controllers.values() if pid in c.points]
    assert [x.element_id for x in v] == [f"{c}/{pid}" for c in users]  # once per controller meeting at it
    assert all(x.detail == old and x.magnitude == pytest.approx(400.0) for x in v)
    # the curves through it leave the terrain too
    curve = {x.element_id for x in NETWORK_CHECKS.violations(broken.as_complex_object(T)) if x.check == "controller.on_terrain"}
    assert curve == set(users)


def test_info_reports_the_hierarchy_and_violations_of_scene_and_network_files(zion_scene, zion_built, tmp_path, capsys):
    T, scene, net = zion_scene
    d = describe(scene)
    co = d["complex_object"]
    assert d["kind"] == "waterfall scene" and co["types"]["controller"] == len(net.controllers)
    assert co["types"]["control_point"] == sum(len(c.points) for c in net.controllers.values())
    assert co["coherency"]["violations"] == 0

    corrected, graph, W = zion_built
    p = tmp_path / "network.json"
    doc = network_json(SimpleNamespace(graph=graph, waterfall=W, corrected=corrected))
    p.write_text(json.dumps(doc))
    assert main(["info", "--json", str(p)]) == 0
    d = json.loads(capsys.readouterr().out)
    co = d["complex_object"]
    assert (
        d["kind"] == "waterfall network"
        and co["types"]["node"] == len(graph.nodes)
        and co["types"]["controller"] == len(graph.arcs) + sum(c.type == "pool" for c in corrected.network.controllers.values())
    )
    assert "controller_network.flow_conservation" not in co["coherency"]["by_check"]
    assert co["coherency"]["by_check"].get("controller.plausible_types", 0) == len(W.implausible_segments())

    node = next(n for n in graph.nodes.values() if n.arcs_in and n.arcs_out)
    arc = doc["arcs"][node.arcs_out[0]]
    arc["flow"] += 0.25
    p.write_text(json.dumps(doc))
    co = describe(p)["complex_object"]["coherency"]
    assert co["by_check"]["controller_network.flow_conservation"] == 1
    assert co["worst"]["controller_network.flow_conservation"] == pytest.approx(0.25, abs=1e-9)
    assert any(f"node {node.id!r}" in line for line in co["first"])


@pytest.mark.parametrize(
    "doc",
    [
        {
            "nodes": [{"id": "hidden_1", "type": "source", "xyz": [0, 0, 0], "inflow": 0}],
            "arcs": [{"origin": "hidden_1", "end": "hidden_2", "flow": 1, "controller": "c1", "kind": "contact"}],
        },
        {"nodes": "hidden_text"},
        {"points": {"p1": ["hidden_x", 1, 2]}},
    ],
)
def test_a_malformed_network_file_is_one_error_naming_the_file_not_its_contents(tmp_path, doc):
    from smartshapes.errors import BadFile

    p = tmp_path / "network.json"
    p.write_text(json.dumps({"format": "smartshapes.waterfalls.network", "version": 1, **doc}))
    with pytest.raises(BadFile) as e:
        describe(p)
    assert str(p) in str(e.value) and "hidden" not in str(e.value)


def test_a_controller_over_nodata_is_reported_with_the_old_message(dem):
    """hugo_site has 2028 nodata cells: a contact drawn across the first row holding one."""
    from smartshapes.waterfalls.controllers import Controller, ControllerNetwork, cardinal_spline

    T = dem("hugo")
    xs, ys = T.hm.cell_centers()

    def holed(r):  # a row with nodata between two finite cells
        f = np.flatnonzero(np.isfinite(T.z[r]))
        return f.size > 2 and np.isnan(T.z[r, f[0] : f[-1]]).any()

    r = next(r for r in range(T.shape[0]) if holed(r))
    finite = np.flatnonzero(np.isfinite(T.z[r]))
    net = ControllerNetwork()
    net.params = net.params.with_(samples_per_span=4 * len(xs))  # a sample in every cell the chord crosses
    net.add_point("a", (xs[finite[0]], ys[r]))
    net.add_point("b", (xs[finite[-1]], ys[r]))
    net.add_controller(Controller("c", "contact", ("a", "b")))
    pts, _ = cardinal_spline(np.array([net.points["a"].xy, net.points["b"].xy]), net.params.samples_per_span, tension=net.params.tension)
    h = T.height(pts)
    k = int(np.argmin(np.isfinite(h)))
    assert not np.isfinite(h[k])
    old = f"controller 'c' crosses nodata (NaN terrain) near ({pts[k, 0]:.2f}, {pts[k, 1]:.2f}); water cannot be placed over missing terrain"
    with pytest.raises(BadInput) as e:
        net.validate_on(T)
    assert str(e.value) == old
    (v,) = [x for x in NETWORK_CHECKS.violations(net.as_complex_object(T)) if x.check == "controller.over_data"]
    assert v.element_id == "c" and v.detail == old and v.magnitude == float((~np.isfinite(h)).sum())
