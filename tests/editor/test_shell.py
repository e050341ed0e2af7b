"""The editor shell: adapter error handling, pages, file flow (in Python) and the browser smoke tests."""

from __future__ import annotations

import logging
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from smartshapes.core.element import Element
from smartshapes.editor.adapter import ClickEvent, ViserAdapter, escape_markdown
from smartshapes.editor.pages import get_page_spec, ray_triangle_hit, register_page, registered_pages
from smartshapes.editor.pages.terrain import MAX_SIDE, display_stride, terrain_display_mesh
from smartshapes.errors import BadFile, BadInput, EditorError, MissingFile


# --- without a browser ------------------------------------------------------------------------------
@pytest.fixture
def ui():
    adapter = ViserAdapter()
    adapter.start(port=0)
    with adapter.folder("test"):
        adapter.add_status_line()
    yield adapter
    adapter.stop()


def test_a_smartshapes_error_in_a_callback_is_shown_and_the_editor_thread_survives(ui):
    def bad():
        raise BadInput("Grow seed must be >= 0, got -1")

    assert ui.run(bad).result(timeout=10) is None
    assert ui.status.level == "error" and ui.status.text == "Grow seed must be >= 0, got -1"
    assert ui._status_widget.content == "**Error:** " + escape_markdown("Grow seed must be >= 0, got -1")
    assert ui.run(lambda: 42).result(timeout=10) == 42  # the editor thread still works


def test_any_other_exception_shows_internal_error_and_logs_the_traceback(ui, caplog):
    def broken():
        return {}["missing"]

    with caplog.at_level(logging.ERROR, logger="smartshapes.editor"):
        ui.run(broken).result(timeout=10)
    assert ui.status.text.startswith("internal error: KeyError: 'missing'")
    assert any(r.exc_info and r.exc_info[0] is KeyError for r in caplog.records)


def test_browser_events_are_converted_and_run_in_order_on_one_thread(ui):
    import asyncio
    import threading
    from types import SimpleNamespace

    seen = []
    handler = ui._handler(
        lambda e: seen.append((e.instance_index, threading.get_ident())), lambda e: ClickEvent(e.client_id, np.zeros(3), np.ones(3), (0.5, 0.5), e.i)
    )
    events = [SimpleNamespace(client_id=7, i=i) for i in range(50)] + [SimpleNamespace(client_id=None, i=99)]
    # viser awaits handlers on its own event loop thread; do the same here (the main thread may
    # already run Playwright's loop when browser tests ran first)
    loop = asyncio.new_event_loop()
    t = threading.Thread(target=lambda: [loop.run_until_complete(handler(e)) for e in events])
    t.start()
    t.join(60)
    loop.close()
    ui.wait_idle()
    assert [i for i, _ in seen] == list(range(50))  # in order; the client-less echo is ignored
    assert len({t for _, t in seen}) == 1 and seen[0][1] != threading.get_ident()


def test_every_adapter_builder_works_against_the_pinned_viser(ui):
    """Each scene/GUI builder pages may call, with its documented arguments (catches viser API drift)."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    F = np.array([[0, 1, 2]])
    rng = np.random.default_rng(0)
    nodes = [
        ui.add_frame("/t"),
        ui.add_mesh("/t/simple", V, F, color=(10, 20, 30)),
        ui.add_mesh("/t/coloured", V, F, vertex_colors=rng.random((3, 3))),
        ui.add_batched_meshes("/t/batch", V, F, rng.random((5, 3)), scales=rng.random((5, 3)) + 0.5, colors=rng.integers(0, 255, (5, 3))),
        ui.add_point_cloud("/t/points", rng.random((20, 3)), (255, 0, 0)),
        ui.add_line_segments("/t/lines", rng.random((4, 2, 3))),
        ui.add_spline("/t/spline", rng.random((5, 3))),
        ui.add_image("/t/image", rng.integers(0, 255, (8, 8, 3), dtype=np.uint8), 2.0, 2.0),
        ui.add_gizmo("/t/gizmo", position=(1, 2, 3)),
        ui.add_label("/t/label", "hello", position=(0, 0, 1)),
        ui.add_grid("/t/grid"),
    ]
    nodes[3].on_click(lambda e: None)
    nodes[7].on_drag(lambda e: None, modifier="shift")
    nodes[8].on_change(lambda e: None)
    nodes[4].update(point_size=0.2)
    with pytest.raises(EditorError, match="no property 'nope'"):
        nodes[4].update(nope=1)
    assert np.allclose(nodes[8].position, (1, 2, 3))
    nodes[1].visible = False
    assert not nodes[1].visible
    ui.remove("/t/simple")
    ui.remove("/t/never-added")  # no-op
    tabs = ui.tab_group()
    with tabs.tab("A"):
        widgets = [
            ui.slider("s", 0, 10, 1, 3),
            ui.number("n", 2.5, min=0),
            ui.text("t", "x"),
            ui.dropdown("d", ["a", "b"], "b"),
            ui.checkbox("c", True),
            ui.upload_button("u", lambda e: None),
            ui.button("b", lambda e: None),
            ui.markdown("*m*"),
        ]
    assert [w.value for w in widgets[:5]] == [3, 2.5, "x", "b", True]
    widgets[3].options = ["b", "c"]
    assert widgets[3].options == ("b", "c")
    widgets[0].value = 7
    assert widgets[0].value == 7
    modal = ui.modal("Really?")
    with modal:
        ui.markdown("inside")
    modal.remove()
    with pytest.raises(BadInput, match="at least one option"):
        ui.dropdown("empty", [])
    ui.set_camera((1, 1, 1), (0, 0, 0), fov=1.0)
    with pytest.raises(BadInput, match="must be finite and differ"):
        ui.set_camera((0, 0, 0), (0, 0, 0))


def test_a_mesh_sent_again_is_skipped_and_new_geometry_updates_the_node_in_place(ui):
    """Issue 18 item 11: identical content is not resent; a one-colour mesh with new vertices keeps
    its node (an update of its arrays, no remove + add); another look builds a new node."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    F = np.array([[0, 1, 2]])
    a = ui.add_mesh("/inc/m", V, F, color=(10, 20, 30))
    sent = ui.sent_nodes
    assert ui.add_mesh("/inc/m", V, F, color=(10, 20, 30)) is a and ui.sent_nodes == sent
    b = ui.add_mesh("/inc/m", V + 1, F, color=(10, 20, 30))
    assert b is a and ui.sent_nodes == sent + 1
    assert np.allclose(a._handle.vertices, V + 1)
    V4 = np.vstack([V, [[1, 1, 0]]])
    F2 = np.array([[0, 1, 2], [1, 3, 2]])
    assert ui.add_mesh("/inc/m", V4, F2, color=(10, 20, 30)) is a  # another vertex count: still in place
    assert a._handle.faces.shape == (2, 3)
    c = ui.add_mesh("/inc/m", V4, F2, color=(200, 20, 30))  # another colour: a new node
    assert c is not a


def test_a_tiled_mesh_resends_only_the_tiles_that_changed(ui):
    """Issue 18 item 11: a heightmap mesh in 4 x 4 tiles; raising one corner re-sends one tile."""
    from smartshapes.core.heightmap import Heightmap

    z = np.zeros((33, 33))
    V, F = Heightmap(z).to_mesh()
    C = np.full((len(V), 3), 120, np.uint8)
    C[::7] = 200  # not one colour: sent as GLB, like the terrain
    nodes = ui.add_tiled_mesh("/tiles", V, F, vertex_colors=C)
    assert len(nodes) == 16 and sum(len(n._handle.glb_data) > 0 for n in nodes) == 16
    sent = ui.sent_nodes
    assert len(ui.add_tiled_mesh("/tiles", V, F, vertex_colors=C)) == 16 and ui.sent_nodes == sent
    V2 = V.copy()
    V2[(V[:, 0] < 3) & (V[:, 1] < 3), 2] = 1.0  # a corner
    ui.add_tiled_mesh("/tiles", V2, F, vertex_colors=C)
    assert ui.sent_nodes == sent + 1


def test_an_unlit_mesh_is_a_glb_with_an_unlit_material_and_its_colours():
    import io
    import json
    import struct

    import trimesh

    from smartshapes.editor.adapter import _unlit_glb

    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    F = np.array([[0, 1, 2], [1, 3, 2]])
    C = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [9, 9, 9]], np.uint8)
    glb = _unlit_glb(V, F, C, double_sided=True)
    assert glb[:4] == b"glTF" and struct.unpack("<I", glb[8:12])[0] == len(glb)
    (n,) = struct.unpack("<I", glb[12:16])
    doc = json.loads(glb[20 : 20 + n])
    assert "KHR_materials_unlit" in doc["materials"][0]["extensions"] and doc["materials"][0]["doubleSided"]
    m = trimesh.load(io.BytesIO(glb), file_type="glb", force="mesh", process=False)
    assert np.allclose(m.vertices, V) and (m.faces == F).all()
    binary = glb[20 + n + 8 :]
    colours = np.frombuffer(binary, np.uint8, offset=V.size * 4, count=4 * len(V)).reshape(-1, 4)
    assert (colours[:, :3] == C).all() and (colours[:, 3] == 255).all()


def test_only_the_adapter_imports_viser():
    import re

    root = Path(__file__).resolve().parents[2] / "src" / "smartshapes"
    offenders = [
        str(f.relative_to(root))
        for f in root.rglob("*.py")
        if f.name != "adapter.py" and re.search(r"^\s*(import viser|from viser)", f.read_text(encoding="utf-8"), re.M)
    ]
    assert offenders == []


def test_escape_markdown_keeps_file_names_literal():
    assert escape_markdown("my_terrain_v2*.npy") == r"my\_terrain\_v2\*.npy"


def test_mesh_vertices_that_no_face_uses_may_be_nan_but_used_ones_may_not():
    V = np.array([[0, 0, 0], [1, 0, 0], [np.nan, 0, 0], [0, 1, 0]], float)
    V2, F2, kept = ViserAdapter._mesh_arrays("/m", V, np.array([[0, 1, 3]]))
    assert np.isfinite(V2).all() and kept.tolist() == [0, 1, 3] and F2.tolist() == [[0, 1, 2]]
    with pytest.raises(BadInput, match="NaN"):
        ViserAdapter._mesh_arrays("/m", V, np.array([[0, 1, 2]]))


def test_ray_triangle_hit_finds_the_nearest_face():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 2], [1, 0, 2], [0, 1, 2]], float)
    F = np.array([[0, 1, 2], [3, 4, 5]])
    assert ray_triangle_hit([0.2, 0.2, 5], [0, 0, -1], V, F) == (1, 3.0)
    assert ray_triangle_hit([0.2, 0.2, 1], [0, 0, -1], V, F) == (0, 1.0)
    assert ray_triangle_hit([0.9, 0.9, 5], [0, 0, -1], V, F)[0] == -1  # outside both triangles
    assert ray_triangle_hit([0.2, 0.2, -1], [0, 0, -1], V, F)[0] == -1  # pointing away


def test_every_registered_page_has_a_unique_name_and_title_and_home_comes_first():
    specs = registered_pages()
    assert [s.name for s in specs][:3] == ["home", "tree", "terrain"]
    assert len({s.title for s in specs}) == len(specs)
    with pytest.raises(BadInput, match="choose one of: home, tree, terrain"):
        get_page_spec("nope")
    with pytest.raises(BadInput, match="already used"):
        register_page("other", "Terrain", object)


def test_terrain_display_mesh_never_exceeds_the_side_limit():
    from smartshapes.core.heightmap import Heightmap

    for n in (2, 129, 130, 257, 1000):
        assert (n - 1) // display_stride((n, 7)) + 1 <= MAX_SIDE
    hm = Heightmap(np.random.default_rng(0).random((300, 200)))
    V, F, colors = terrain_display_mesh(hm)
    assert len(V) <= MAX_SIDE**2 and colors.shape == (len(V), 3) and colors.dtype == np.uint8


@pytest.fixture
def app():
    from smartshapes.editor.app import EditorApp

    a = EditorApp(port=0, root="/")  # the tests open shared data and tmp files
    a.start()
    yield a
    a.stop()


def test_tree_saves_and_reopens_as_the_same_complex_object(app, tmp_path: Path):
    app.ui.call(app.activate, "tree")
    tree = app.pages["tree"]
    app.ui.call(tree.regenerate, 5)
    path = app.ui.call(app.save_path, tmp_path / "t.json")
    assert not tree.document.dirty
    saved = tree.document.state.copy()
    app.ui.call(tree.regenerate, 6)
    app.ui.call(app.open_path, path)
    assert tree.document.state.same_as(saved) and not tree.document.can_undo
    assert app.ui.status.text == f"opened {path} in Tree (complex object)"


def test_opening_a_file_routes_it_to_the_page_that_reads_it(app, tmp_path: Path):
    from smartshapes.core.io import save_heightmap
    from smartshapes.examples.terrain import fbm_terrain

    hm = fbm_terrain((20, 30), seed=4)
    save_heightmap(hm, tmp_path / "small.asc")
    assert app.active.name == "home"
    page = app.ui.call(app.open_path, tmp_path / "small.asc")
    assert page.name == "terrain" and app.active is page
    assert page.document.state.shape == (20, 30) and np.allclose(page.document.state.z, hm.z)
    with pytest.raises(BadInput, match="no editor tool opens .xyz"):
        app.ui.call(app.open_path, tmp_path / "thing.xyz")


def test_terrain_saves_in_the_format_of_its_extension_and_reopens_the_same(app, tmp_path: Path):
    app.ui.call(app.activate, "terrain")
    doc = app.pages["terrain"].document
    original = doc.state
    for name in ("t.asc", "t.tif", "t.npy"):
        path = app.ui.call(app.save_path, tmp_path / name)
        assert path.exists() and app.ui.status.text == f"saved {path}"
        app.ui.call(app.open_path, path)
        assert doc.state is not original and doc.path == path
        assert np.allclose(doc.state.z, original.z)
    assert doc.to_bytes().startswith(b"ncols")  # the download is ESRI ASCII


def test_bad_heightmaps_raise_file_errors_and_keep_the_current_terrain(app, tmp_path: Path):
    app.ui.call(app.activate, "terrain")
    before = app.pages["terrain"].document.state
    with pytest.raises(MissingFile, match="does not exist"):
        app.ui.call(app.open_path, tmp_path / "nope.asc")
    (tmp_path / "corrupt.npy").write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(BadFile, match="corrupt.npy"):
        app.ui.call(app.open_path, tmp_path / "corrupt.npy")
    assert app.pages["terrain"].document.state is before


def test_uploaded_files_open_without_a_path_and_downloads_give_the_file_bytes(app, tmp_path: Path):
    app.ui.call(app.activate, "tree")
    page = app.pages["tree"]
    tree = page.grow(7)
    app.ui.call(page.open_bytes, "a.json", tree.to_json().encode())
    assert page.document.state.same_as(tree) and page.document.path is None
    assert Element.from_json(page.document.to_bytes().decode()).same_as(tree)
    with pytest.raises(EditorError, match="opens .json files"):
        app.ui.call(page.open_bytes, "a.png", b"x")


def test_home_page_has_nothing_to_undo_or_save(app):
    with pytest.raises(EditorError, match="Home page has nothing to undo"):
        app.ui.call(app.undo)
    with pytest.raises(EditorError, match="nothing to save"):
        app.ui.call(app.save_path, "x.json")


def test_an_unknown_tool_or_a_bad_start_file_fails_before_serving(tmp_path: Path):
    from smartshapes.editor.app import EditorApp

    with pytest.raises(BadInput, match="unknown editor tool 'forest'"):
        EditorApp(port=0, tool="forest")
    app = EditorApp(port=0, path=tmp_path / "missing.asc")
    with pytest.raises(MissingFile):
        app.start()
    assert not app.ui.running


def test_picking_the_trunk_axis_selects_the_trunk(app):
    app.ui.call(app.activate, "tree")
    page = app.pages["tree"]
    trunk = page.document.state.children[0]
    mid = (trunk.params["start"] + trunk.params["end"]) / 2
    event = ClickEvent(1, mid + [5.0, 0.0, 0.0], np.array([-1.0, 0.0, 0.0]), (0.5, 0.5))
    app.ui.call(page._on_click, event)
    assert page.selected == trunk.id
    assert trunk.id in page.selection_info.content


# --- in the browser ---------------------------------------------------------------------------------
@pytest.mark.browser
def test_chromium_has_webgl2(browser):
    assert browser.webgl_renderer
    page = browser.new_page()
    try:
        assert page.evaluate("() => !!document.createElement('canvas').getContext('webgl2')")
    finally:
        page.close()


@pytest.mark.browser
def test_shell_loads_and_renders_the_example_scene(editor_page):
    shot = editor_page.screenshot("home")
    assert editor_page.is_not_blank(shot.read_bytes())
    assert editor_page.status_text() == "Status: showing Home"
    for label in ("Open", "Save", "Undo", "Redo", "Download"):
        assert editor_page.page.get_by_role("button", name=label, exact=True).is_visible()


def _show_tree(editor_page) -> bytes:
    home = editor_page.frame()
    editor_page.choose("Tool", "Tree (complex object)")
    editor_page.wait_for(lambda: editor_page.app.active.name == "tree", 30, what="the Tree page")
    editor_page.wait_page_camera()
    return editor_page.wait_for_picture(different_from=home, min_difference=3.0)


@pytest.mark.browser
def test_switching_to_the_tree_page_shows_the_tree(editor_page):
    home = editor_page.frame()
    tree = _show_tree(editor_page)
    path = editor_page.screenshot("tree")
    assert editor_page.is_not_blank(path.read_bytes())
    assert editor_page.image_difference(tree, home) > 3.0
    assert editor_page.page.get_by_text("121 branches").is_visible()


@pytest.mark.browser
def test_clicking_a_branch_in_the_3d_view_selects_it(editor_page):
    _show_tree(editor_page)
    page = editor_page.app.pages["tree"]
    trunk = page.document.state.children[0]
    editor_page.click_world(0.5 * (trunk.params["start"] + trunk.params["end"]))
    editor_page.wait_for(lambda: page.selected is not None, 30, what="a branch to be selected")
    assert page.selected == trunk.id
    editor_page.wait_for(lambda: editor_page.page.get_by_text(trunk.id).first.is_visible(), 10, what="the selection panel")
    editor_page.screenshot("branch-selected")


@pytest.mark.browser
def test_regenerate_then_undo_restores_exactly_the_previous_tree(editor_page):
    first = _show_tree(editor_page)
    doc = editor_page.app.pages["tree"].document
    before = doc.copy_state()
    editor_page.fill_text("Grow seed", 3)
    editor_page.click_text("Regenerate")
    editor_page.wait_for(lambda: doc.state.params.get("seed") == 3, 30, what="the tree grown from seed 3")
    assert not doc.state.same_as(before)
    editor_page.wait_for_picture(different_from=first, min_difference=1.0)
    editor_page.screenshot("regenerated")
    editor_page.click_text("Undo")
    editor_page.wait_for(lambda: doc.state.same_as(before), 30, what="Undo to restore the seed-0 tree")
    editor_page.wait_for(lambda: "undid: regenerate tree (seed 3)" in editor_page.status_text(), 10, what="the undo message")
    editor_page.click_text("Redo")
    editor_page.wait_for(lambda: doc.state.params.get("seed") == 3, 30, what="Redo to bring seed 3 back")


@pytest.mark.browser
def test_opening_a_missing_or_corrupt_heightmap_shows_the_error_and_the_editor_keeps_running(editor_page, tmp_path: Path):
    editor_page.choose("Tool", "Terrain")
    editor_page.wait_for(lambda: editor_page.app.active.name == "terrain", 30, what="the Terrain page")
    terrain = editor_page.app.pages["terrain"].document.state

    missing = tmp_path / "missing_dem.asc"
    editor_page.fill_text("Path", missing)
    editor_page.click_text("Open")
    editor_page.wait_for(lambda: "does not exist" in editor_page.status_text(), 30, what="the missing-file error")
    assert editor_page.status_text().startswith(f"Error: {missing}")

    corrupt = tmp_path / "corrupt.npy"
    corrupt.write_bytes(b"\x93NUMPY\x01\x00garbage")
    editor_page.fill_text("Path", corrupt)
    editor_page.click_text("Open")
    editor_page.wait_for(lambda: str(corrupt) in editor_page.status_text(), 30, what="the corrupt-file error")
    assert editor_page.status_text().startswith("Error:")
    editor_page.screenshot("bad-heightmap")
    assert editor_page.app.pages["terrain"].document.state is terrain

    with urllib.request.urlopen(editor_page.app.url, timeout=10) as response:  # the server still answers
        assert response.status == 200
    editor_page.click_text("Undo")
    editor_page.wait_for(lambda: editor_page.status_text() == "Status: nothing to undo", 30, what="the editor to answer a click")


@pytest.mark.browser
def test_dragging_a_scene_node_reports_start_updates_and_end_where_the_pointer_is(editor_page):
    app = editor_page.app
    events = []
    centre = np.array(app.ui.call(app.active.camera)[1])  # the point the Home camera looks at
    quad_v = centre + np.array([[-150.0, -150, 300], [150, -150, 300], [150, 150, 300], [-150, 150, 300]])
    quad_f = np.array([[0, 1, 2], [0, 2, 3]])

    def add_probe():
        node = app.ui.add_mesh("/home/probe", quad_v, quad_f, color=(200, 30, 30), side="double")
        node.on_drag(events.append)

    before = editor_page.frame()
    app.ui.call(add_probe)
    editor_page.wait_for_picture(different_from=before, min_difference=0.5)
    start, end = centre + [-80.0, 0, 300], centre + [80.0, 40, 300]
    editor_page.drag_world(start, end)
    editor_page.wait_for(lambda: events and events[-1].phase == "end", 30, what="the drag to end")
    phases = [e.phase for e in events]
    assert phases[0] == "start" and phases[-1] == "end" and "update" in phases
    assert all(e.node == "/home/probe" and e.client_id is not None for e in events)
    release = np.array(editor_page.to_screen(end))
    assert np.linalg.norm(np.array(editor_page.to_screen(events[-1].end_position)) - release) < 3.0  # pixels
    assert np.linalg.norm(np.array(editor_page.to_screen(events[0].start_position)) - editor_page.to_screen(start)) < 3.0
