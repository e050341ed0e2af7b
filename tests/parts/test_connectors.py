"""Connection geometry (studs, anti-studs, pins, holes), the connection graph, sub-models, limits and bad input."""

from __future__ import annotations

import itertools
import json
import time

import networkx as nx
import numpy as np
import pytest

from parts.helpers import model_path
from shared_data import require_shared

from smartshapes.errors import BadFile, BadInput, SmartShapesError
from smartshapes.parts.assembly import load_assembly
from smartshapes.parts.connectors import KINDS, classify_primitive
from smartshapes.parts.ldraw import read_ldraw


def _kinds(part) -> dict[str, int]:
    c = part.mesh.connectors
    return {k: int((c.kinds == i).sum()) for i, k in enumerate(KINDS) if (c.kinds == i).any()}


def test_studs_and_anti_studs_of_common_bricks_and_plates():
    parts = {p.file.lower(): p for p in read_ldraw(model_path("tractor")).parts}
    # a 2 x 4 brick: 8 studs on top; 8 cells below plus the 3 tubes' hollows (a stud fits in a tube)
    assert _kinds(parts["3001.dat"]) == {"stud": 8, "antistud": 11}
    assert _kinds(parts["3023.dat"]) == {"stud": 2, "antistud": 2}  # 1 x 2 plate
    assert _kinds(parts["4600.dat"])["wheelpin"] == 2  # plate with wheel holders: anti-studs above its lowest point
    assert _kinds(parts["4600.dat"])["antistud"] >= 4
    # every anti-stud is on the part's underside, axis up (LDraw -y)
    c = parts["3001.dat"].mesh.connectors
    anti = c.kinds == KINDS.index("antistud")
    assert np.allclose(c.axis[anti], [0, -1, 0]) and np.allclose(c.pos[anti, 1], 24.0)


def test_primitives_are_classified_by_their_descriptions():
    assert classify_primitive("stud.dat", "Stud") == "stud"
    assert classify_primitive("stud2.dat", "Stud Open") == "stud"
    assert classify_primitive("stug-2x2.dat", "Stud Group  2 x  2") is None  # its studs are found inside it
    assert classify_primitive("stud4.dat", "Stud Tube Open") is None
    assert classify_primitive("48\\axlehole.dat", "Technic Axle Hole Closed") == "axlehole"
    assert classify_primitive("connect.dat", "Technic Connector") == "pin"
    assert classify_primitive("peghole.dat", "Technic Peg Hole") == "pinhole"
    assert classify_primitive("wpin.dat", "Wheel Holding Pin") == "wheelpin"
    assert classify_primitive("4-4cyli.dat", "Cylinder 1.0") is None


@pytest.mark.parametrize("key", ["tractor", "eb", "truck", "crossing"])
def test_connections_mean_attached_and_never_reach_across_a_gap(key):
    from smartshapes.parts.contact import detect_contacts

    a = load_assembly(model_path(key))
    g = a.graph
    touching = {tuple(e) for e in detect_contacts(a.vertices, a.faces).tolist()}
    edges = {tuple(e) for e in g.edges.tolist()}
    assert edges <= touching  # a mate or a contact edge is always between touching parts
    assert len(edges) < len(touching)  # bricks merely side by side are not attached
    studs = sum(1 for k in g.kinds if k == "stud")
    assert studs >= 0.5 * len(edges)  # most LEGO connections are studs in anti-studs
    assert g.n_components() <= 2  # the truck's and the crossing's driver stand apart


def test_sub_models_are_substructures_with_interchangeable_classes():
    g = load_assembly(model_path("crossing")).graph
    by_name = {s["name"]: s for s in g.substructures}
    classes = {s["class"] for s in g.substructures if s["name"].startswith("6071 - Minifig")}
    assert classes == {"minifig"}  # five different minifigs, one class
    assert by_name["6071 - Door back.ldr"]["class"] == by_name["6071 - Door front.ldr"]["class"]
    assert by_name["6071 - Door back.ldr"]["parent"] == by_name["6071 - Building.ldr"]["id"]
    members = g.substructure_parts()
    assert len(members[by_name["6071 - Building.ldr"]["id"]]) == 171  # its own parts and its doors'
    tractor = load_assembly(model_path("tractor")).graph
    wheel_classes = {s["class"] for s in tractor.substructures if "wheel" in s["name"]}
    assert len(wheel_classes) == 1  # front and rear wheel sub-models


def test_an_mpd_whose_sub_models_double_at_each_level_fails_fast_and_clearly(tmp_path):
    lib = require_shared("ldraw")
    lines = ["0 FILE m0.ldr", "1 16 0 0 0 1 0 0 0 1 0 0 0 1 m1.ldr", "1 16 40 0 0 1 0 0 0 1 0 0 0 1 m1.ldr", "0 NOFILE"]
    for k in range(1, 40):
        lines += [f"0 FILE m{k}.ldr", f"1 16 0 0 0 1 0 0 0 1 0 0 0 1 m{k + 1}.ldr", f"1 16 0 -24 0 1 0 0 0 1 0 0 0 1 m{k + 1}.ldr", "0 NOFILE"]
    lines += ["0 FILE m40.ldr", "1 4 0 0 0 1 0 0 0 1 0 0 0 1 3001.dat", "0 NOFILE"]
    bomb = tmp_path / "bomb.mpd"
    bomb.write_text("\n".join(lines) + "\n")
    assert len(lines) < 170
    t = time.perf_counter()
    with pytest.raises(BadFile, match=r"expands to 1,099,511,627,776 part instances .* limit of 200,000"):
        read_ldraw(bomb, library=lib)
    assert time.perf_counter() - t < 2.0
    with pytest.raises(BadFile, match="limit of 8"):
        load_assembly(bomb, library=lib, max_parts=8)
    loop = tmp_path / "loop.mpd"
    loop.write_text("0 FILE a.ldr\n1 16 0 0 0 1 0 0 0 1 0 0 0 1 b.ldr\n0 NOFILE\n0 FILE b.ldr\n1 16 0 0 0 1 0 0 0 1 0 0 0 1 a.ldr\n0 NOFILE\n")
    with pytest.raises(BadFile, match="references itself"):
        read_ldraw(loop, library=lib)


def test_deeply_nested_json_is_a_clear_error_naming_the_file(tmp_path):
    from smartshapes.parts.shape_graph import load_graph, load_rules

    deep = tmp_path / "deep.graph.json"
    deep.write_text("[" * 200_000 + "]" * 200_000)
    for loader in (load_graph, load_rules, load_assembly):
        with pytest.raises(SmartShapesError, match=r"deep\.graph\.json.*nested (too deeply|\d+ levels deep)"):
            loader(deep)
    g = json.loads((tmp_path / "ok.json").write_text("{}") and "{}")
    assert g == {}
    bbox = tmp_path / "bbox.graph.json"
    node = {"id": "a", "type": "T", "bbox": json.loads("[" * 500 + "]" * 500)}
    bbox.write_text(json.dumps({"format": "smartshapes.parts.graph", "version": 1, "nodes": [node], "edges": []}))
    with pytest.raises((BadInput, BadFile), match="bbox"):
        load_graph(bbox)


def test_cuts_of_one_or_two_connections_are_exactly_those_a_brute_force_finds():
    from smartshapes.parts.candidates import small_cuts
    from smartshapes.parts.shape_graph import ShapeGraph

    def brute(g):
        G = g.to_networkx()
        comp = {v: i for i, c in enumerate(nx.connected_components(G)) for v in c}
        size = {i: sum(1 for c in comp.values() if c == i) for i in set(comp.values())}
        E = [tuple(e) for e in g.edges.tolist()]
        out = set()
        for k in (1, 2):
            for es in itertools.combinations(range(len(E)), k):
                H = G.copy()
                H.remove_edges_from([E[i] for i in es])
                a, b = E[es[0]]
                if nx.has_path(H, a, b) or (k == 2 and any(not nx.has_path(nx.restricted_view(G, [], [E[i]]), *E[i]) for i in es)):
                    continue
                for S in (nx.node_connected_component(H, a), nx.node_connected_component(H, b)):
                    if len(S) <= size[comp[a]] // 2:
                        out.add(tuple(sorted(S)))
        return out

    rng = np.random.default_rng(5)
    for t in range(25):
        n = int(rng.integers(4, 13))
        G = nx.gnm_random_graph(n, int(rng.integers(n - 1, 2 * n)), seed=int(rng.integers(10**6)))
        e = np.array(list(G.edges()), dtype=np.int64).reshape(-1, 2)
        g = ShapeGraph([f"n{i}" for i in range(n)], ["T"] * n, np.zeros((n, 2, 3)), e)
        assert {tuple(s.tolist()) for _, s in small_cuts(g, seed=t)} == brute(g)
    tractor = load_assembly(model_path("tractor")).graph
    assert {tuple(s.tolist()) for _, s in small_cuts(tractor)} == brute(tractor)


def test_the_checks_see_a_brick_pushed_into_another_and_a_substructure_that_does_not_clip_on():
    from smartshapes.parts.plausibility import assess, interpenetrations
    from smartshapes.parts.substitute import docked_substitution

    a = load_assembly(model_path("tractor"))
    g = a.graph
    assert interpenetrations(a, np.arange(g.n), inputs=[a]) == []  # the input has none
    # a brick pushed 8 LDU down into the plate under it
    k = g.names.index("3001.dat")
    pushed = a.copy()
    pushed.vertices[k] = a.vertices[k] - [0.0, 0.0, 8.0]
    pushed.graph.poses[k][:3, 3] -= [0.0, 0.0, 8.0]
    pushed.local = a.local
    pushed.refresh_bboxes()
    hits = interpenetrations(pushed, np.array([k]), inputs=[a])
    assert hits and max(h["volume"] for h in hits) > 1000
    # the rear axle (studded under the chassis) docked where the front axle is, then 3 LDU off
    mem = g.substructure_parts()
    sid = {s["name"]: s["id"] for s in g.substructures}
    s1, s2 = mem[sid["front_axle.ldr"]], mem[sid["rear_axle.ldr"]]
    from smartshapes.parts.docking import dock

    d = dock(a, s1, a, s2)
    assert d is not None and d.realised == d.neighbours
    T = d.transform
    p_good, f_good = assess(a, s1, a, s2, docked_substitution(a, s1, a, s2, T, tag="c").assembly, in_object=True, inputs=[a])
    assert "attachments" not in p_good and f_good["attachments"]["realised"] == f_good["attachments"]["needed"] >= 1
    off = T.copy()
    off[:3, 3] += [3.0, 0.0, 0.0]
    p_off, f_off = assess(a, s1, a, s2, docked_substitution(a, s1, a, s2, off, tag="c").assembly, in_object=True, inputs=[a])
    assert "attachments" in p_off and "clips on" in " ".join(p_off["attachments"])


def test_a_wheel_turned_on_its_axle_looks_the_same_and_a_moved_brick_does_not():
    from smartshapes.parts.plausibility import geometry_key, looks_same

    a = load_assembly(model_path("truck"))
    g = a.graph
    k = g.names.index("6014.dat")  # a wheel rim: its axle is its local z
    turned = a.copy()
    local = a.local[k][1]
    axis = np.array([0.0, 0.0, 1.0])
    half = local @ (2.0 * np.outer(axis, axis) - np.eye(3)).T
    assert np.array_equal(np.unique(np.round(local * 10), axis=0), np.unique(np.round(half * 10), axis=0))  # symmetric under the half turn
    u = g.poses[k][:3, :3] @ axis
    u /= np.linalg.norm(u)
    R = 2.0 * np.outer(u, u) - np.eye(3)  # half a turn about the axle
    c = g.poses[k][:3, :3] @ (0.5 * (local.min(axis=0) + local.max(axis=0))) + g.poses[k][:3, 3]
    turned.vertices[k] = (a.vertices[k] - c) @ R.T + c
    turned.graph.poses[k][:3, :3] = R @ g.poses[k][:3, :3]
    turned.graph.poses[k][:3, 3] = R @ (g.poses[k][:3, 3] - c) + c
    turned.refresh_bboxes()
    assert geometry_key(turned) == geometry_key(a) and looks_same(turned, a)
    moved = a.copy()
    b = g.names.index("3001.dat")
    moved.vertices[b] = a.vertices[b] + [20.0, 0, 0]
    moved.graph.poses[b][:3, 3] += [20.0, 0, 0]
    moved.refresh_bboxes()
    assert geometry_key(moved) != geometry_key(a)


def test_render_shows_ldraw_colours_and_outlines_the_inserted_parts():
    import io

    from PIL import Image

    from smartshapes.parts.render import render_views

    a = load_assembly(model_path("truck"))
    g = a.graph
    minifig = [g.ids[i] for i in g.substructure_parts()[next(s["id"] for s in g.substructures if "minifig" in s["name"])]]
    plain = np.asarray(Image.open(io.BytesIO(render_views(a, size=200))).convert("RGB")).astype(int)
    lined = np.asarray(Image.open(io.BytesIO(render_views(a, size=200, outline=minifig))).convert("RGB")).astype(int)
    assert plain.shape[1] == 600  # three views side by side
    magenta = np.abs(lined - [230, 0, 126]).sum(axis=2) < 60
    assert magenta.sum() > 50 and (np.abs(plain - [230, 0, 126]).sum(axis=2) < 60).sum() < magenta.sum() / 5
    # the truck is yellow in LDraw colour 14: its colour shows, not a palette's
    yellow = (plain[..., 0] > 180) & (plain[..., 1] > 140) & (plain[..., 2] < 90)
    assert yellow.mean() > 0.02
