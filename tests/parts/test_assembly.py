"""Assemblies: loading every input kind, sidecars, contact detection, saving and reopening the GLB + graph pair."""

from __future__ import annotations

import json

import numpy as np
import pytest

from parts.helpers import model_path

from smartshapes.errors import BadFile, MissingFile, UnsupportedFormat
from smartshapes.examples.assemblies import GENERATORS, castle
from smartshapes.parts.assembly import box_mesh, load_assembly, save_assembly, type_from_name
from smartshapes.parts.contact import detect_contacts


def _three_boxes(gap: float = 0.0):
    """Boxes A [0,1]^3, B touching A's +x face (plus ``gap``), C far away on top of B."""
    A = box_mesh([0, 0, 0], [1, 1, 1])
    B = box_mesh([1 + gap, 0, 0], [2 + gap, 1, 1])
    C = box_mesh([1 + gap, 0, 1], [2 + gap, 1, 1.5])
    return [A, B, C]


def test_contact_joins_touching_parts_and_the_tolerance_is_relative_to_the_smaller_part():
    boxes = _three_boxes()
    E = detect_contacts([b[0] for b in boxes], [b[1] for b in boxes])
    assert sorted(map(tuple, E.tolist())) == [(0, 1), (0, 2), (1, 2)]  # C's bottom edge touches A's top edge
    diag_c = float(np.linalg.norm([1, 1, 0.5]))
    for gap, joined in ((0.01 * diag_c, True), (0.05 * diag_c, False)):
        boxes = _three_boxes(gap)
        E = detect_contacts([b[0] for b in boxes], [b[1] for b in boxes], contact_tol=0.02)
        assert ((0, 1) in set(map(tuple, E.tolist()))) is joined


@pytest.mark.parametrize("kind", list(GENERATORS))
def test_contact_detection_finds_exactly_the_connections_each_generator_lists(kind):
    for seed in range(3):
        a = GENERATORS[kind](seed)
        E = detect_contacts(a.vertices, a.faces)
        assert set(map(tuple, E.tolist())) == set(map(tuple, a.graph.edges.tolist())), f"{kind} seed {seed}"


def test_ldraw_tractor_gives_a_connected_planar_shape_graph_of_20_parts():
    import networkx as nx

    a = load_assembly(model_path("tractor"))
    g = a.graph
    assert g.n == 20 and g.n_components() == 1 and g.units == "LDU"
    assert nx.check_planarity(g.to_networkx())[0]
    assert g.rigid.all()  # LEGO parts are rigid by default
    assert set(g.types) == {"Plate", "Brick", "Wheel", "Tyre", "Slope"}
    # each tyre is connected to its wheel (the rim inside it)
    for i, t in enumerate(g.types):
        if t == "Tyre":
            assert "Wheel" in {g.types[j] for j in g.neighbours()[i]}


def test_skip_types_leaves_out_the_minifigs():
    a = load_assembly(model_path("truck"), skip_types=["Minifig"])
    assert a.n == 101 and "Minifig" not in a.graph.types


def test_graph_json_and_glb_pair_round_trips(tmp_path):
    a = castle(3)
    glb, js = save_assembly(a, tmp_path / "castle")
    assert glb.name == "castle.glb" and js.name == "castle.graph.json"
    d = json.loads(js.read_text())
    assert d["format"] == "smartshapes.parts.graph" and d["mesh"] == "castle.glb"
    b = load_assembly(js)
    assert b.graph.ids == a.graph.ids and b.graph.types == a.graph.types
    assert np.array_equal(b.graph.edges, a.graph.edges) and np.array_equal(b.graph.rigid, a.graph.rigid)
    for va, vb in zip(a.vertices, b.vertices):
        assert va.shape == vb.shape and np.allclose(va, vb, atol=1e-5)  # GLB stores float32
    assert np.allclose(b.graph.poses, a.graph.poses)


def test_a_mesh_whose_components_are_the_parts_reads_its_labels_from_the_sidecar(tmp_path):
    import trimesh

    boxes = _three_boxes()
    offs = np.cumsum([0] + [len(b[0]) for b in boxes])
    V = np.concatenate([b[0] for b in boxes])
    F = np.concatenate([b[1] + o for b, o in zip(boxes, offs[:-1])])
    ply = tmp_path / "three.ply"
    trimesh.Trimesh(V, F, process=False).export(ply)
    with pytest.raises(BadFile, match="unnamed connected components.*labels sidecar"):
        load_assembly(ply)
    side = tmp_path / "three.labels.json"  # found automatically beside the model
    side.write_text(json.dumps({"labels": ["Wall", "Door", "Roof"], "rigid": ["Roof"]}))
    a = load_assembly(ply)
    assert a.graph.types == ["Wall", "Door", "Roof"] and a.graph.rigid.tolist() == [False, False, True]
    assert len(a.graph.edges) == 3
    side.write_text(json.dumps({"labels": ["Wall", "Door"]}))
    with pytest.raises(BadFile, match="lists 2 types but the model has 3 parts"):
        load_assembly(ply)


def test_obj_groups_are_parts_typed_by_their_names_and_connections_can_be_listed(tmp_path):
    boxes = _three_boxes()
    lines, off = [], 1
    for name, (V, F) in zip(["Wall_1", "Wall_2", "Roof_1"], boxes):
        lines.append(f"o {name}")
        lines += [f"v {x} {y} {z}" for x, y, z in V]
        lines += [f"f {a + off} {b + off} {c + off}" for a, b, c in F]
        off += len(V)
    obj = tmp_path / "house.obj"
    obj.write_text("\n".join(lines) + "\n")
    a = load_assembly(obj)
    assert sorted(a.graph.types) == ["Roof", "Wall", "Wall"] and len(a.graph.edges) == 3
    side = tmp_path / "conn.json"
    side.write_text(json.dumps({"connections": [["Wall_1", "Wall_2"], ["Wall_2", "Roof_1"]]}))
    b = load_assembly(obj, labels=side)
    assert len(b.graph.edges) == 2
    side.write_text(json.dumps({"connections": [["Wall_1", "Chimney"]]}))
    with pytest.raises(BadFile, match="'Chimney'.*not in house.obj"):
        load_assembly(obj, labels=side)


def test_single_part_missing_and_unknown_files_are_clear_errors(tmp_path):
    import trimesh

    one = tmp_path / "one.stl"
    trimesh.creation.box().export(one)
    with pytest.raises(BadFile, match="1 part; an assembly needs at least two parts"):
        load_assembly(one)
    with pytest.raises(MissingFile):
        load_assembly(tmp_path / "absent.glb")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(UnsupportedFormat):
        load_assembly(tmp_path / "x.txt")
    bad = tmp_path / "bad.graph.json"
    bad.write_text(
        json.dumps(
            {"format": "smartshapes.parts.graph", "version": 1, "nodes": [{"id": "a", "type": "T"}, {"id": "b", "type": "T"}], "edges": [["a", "zz"]]}
        )
    )
    with pytest.raises(BadFile, match="connects '…', which is not a node"):
        load_assembly(bad)


def test_type_from_name_drops_trailing_numbers_only():
    assert [type_from_name(n) for n in ("Wall_3", "tower.02", "Brick", "2x4")] == ["Wall", "tower", "Brick", "2x4"]
